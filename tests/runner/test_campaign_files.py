"""Campaign files: every bad one refused with its key path and status 2, no traceback."""

from __future__ import annotations

import pytest
from campaign_cases import SHORT, write_campaign

from remus_cosim.fmus.testing import built_fmus
from remus_cosim.runner.campaign_spec import is_campaign_file, load_campaign
from remus_cosim.runner.cli import main
from remus_cosim.scenarios.schema import ScenarioError

pytestmark = pytest.mark.fmu

GOOD = SHORT.format(runs=6, sampler="random")


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    return next(iter(built_fmus(tmp_path_factory.mktemp("fmus")).values())).parent


def _edit(old: str, new: str, text: str = GOOD) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


SPEED = '"current.speed" = { dist = "uniform", low = 0.0, high = 0.5 }'

# (case, campaign text, key path expected in the message, words expected in it)
MISLEADING = [
    ("a factor and a variant on one variable",
     _edit('"controller.fmu" = ["RbfSmcController", "PidController"]',
           '"current.speed" = [0.1, 0.2]'),
     "factors.current.speed", "also a variant (variants.current.speed)"),
    ("a factor and a variant group on one variable",
     _edit('"controller.fmu" = ["RbfSmcController", "PidController"]',
           '[variants.flow]\nslow = ["current.speed=0.1"]\nfast = ["current.speed=0.3"]'),
     "factors.current.speed", "also a variant (variants.flow)"),
    ("a vector factor and one of its elements",
     _edit(SPEED, SPEED + '\n"plant.eta0" = { dist = "uniform", low = 0.0, high = 1.0 }\n'
                          '"plant.eta0[3]" = { dist = "uniform", low = 0.0, high = 5.0 }'),
     "factors.plant.eta0[3]", "also set by the factor plant.eta0"),
    ("pass min = nan", _edit('{ max = 5.0 }', '{ min = nan }'),
     "metrics.pass.errors.depth.rms_all", "min = nan is not a bound"),
    ("pass max = nan", _edit('{ max = 5.0 }', '{ max = nan }'),
     "metrics.pass.errors.depth.rms_all", "max = nan is not a bound"),
    ("a factor on the parameter set of a scaled plant",
     _edit(SPEED, SPEED + '\n"plant.parameter_set" = [1, 2]'),
     "factors.plant.parameter_set", "a factor on the set is refused"),
    ("a variant of the parameter set of a scaled plant",
     _edit('"controller.fmu" = ["RbfSmcController", "PidController"]',
           '"plant.parameter_set" = ["prestero2001", "prestero2001_printed"]'),
     "variants.plant.parameter_set", "a variant of the set is refused"),
    ("stop before the transient under a pass criterion",
     _edit('collect = ["errors.depth.rms_all", ', 'collect = ["errors.depth.rms", ',
           _edit('{ "errors.depth.rms_all" = { max = 5.0 } }',
                 '{ "errors.depth.rms" = { max = 5.0 } }')),
     "metrics.pass.errors.depth.rms", "is not after metrics.transient = 130 s"),
]

BAD = [*MISLEADING,
    ("unknown key", _edit("seed = 11", "seed = 11\nrns = 5"), "rns", "unknown key"),
    ("runs zero", _edit("runs = 6", "runs = 0"), "runs", "greater than or equal to 1"),
    ("runs negative", _edit("runs = 6", "runs = -3"), "runs", "greater than or equal to 1"),
    ("no runs for random", _edit("runs = 6\n", ""), "runs", "required with sampler"),
    ("unknown variable", _edit(SPEED, SPEED.replace("current.speed", "current.sped")),
     "factors.current.sped", "no scalar variable 'sped'"),
    ("unknown component", _edit(SPEED, SPEED.replace("current.speed", "curent.speed")),
     "factors.curent.speed", "unknown component 'curent'"),
    ("factor on an output", _edit(SPEED, '"plant.depth" = { dist = "uniform", low = 0.0, '
                                         'high = 1.0 }'),
     "factors.plant.depth", "is an output"),
    ("factor on a connected input", _edit(SPEED, SPEED.replace("current.speed",
                                                               "plant.current_ned[1]")),
     "factors.plant.current_ned[1]", "fed by a connection"),
    ("vector element out of range", _edit(SPEED, '"plant.eta0[7]" = [1.0, 2.0]'),
     "factors.plant.eta0[7]", "eta0[1] .. eta0[6]"),
    ("uniform bounds", _edit(SPEED, SPEED.replace("high = 0.5", "high = -0.5")),
     "factors.current.speed", "low < high"),
    ("normal std", _edit(SPEED, '"current.speed" = { dist = "normal", mean = 0.2, std = 0.0 }'),
     "factors.current.speed", "std > 0"),
    ("lognormal median", _edit(SPEED, '"current.speed" = { dist = "lognormal", median = -1.0, '
                                      'sigma = 0.5 }'),
     "factors.current.speed", "median > 0"),
    ("truncnormal bounds", _edit(SPEED, '"current.speed" = { dist = "truncnormal", mean = 0.2, '
                                        'std = 0.1, low = 0.5, high = 0.0 }'),
     "factors.current.speed", "low < high"),
    ("unknown distribution", _edit(SPEED, '"current.speed" = { dist = "gamma", k = 2.0 }'),
     "factors.current.speed", "gamma"),
    ("draws outside the declared range", _edit(SPEED, SPEED.replace("low = 0.0", "low = -0.5")),
     "factors.current.speed", "outside its declared range [0.0, ]"),
    ("normal reaching past the declared minimum",
     _edit(SPEED, '"current.speed" = { dist = "normal", mean = 0.1, std = 0.1 }'),
     "factors.current.speed", "use truncnormal"),
    ("seed on a Real", _edit(SPEED, '"current.speed" = { dist = "seed" }'),
     "factors.current.speed", "needs an Integer variable"),
    ("variant naming a missing FMU", _edit('"PidController"]', '"NoSuchController"]'),
     "variants (NoSuchController)", "NoSuchController"),
    ("variant values repeated", _edit('"PidController"]', '"RbfSmcController"]'),
     "variants.controller.fmu", "repeated values"),
    ("group alternative not a --set",
     _edit('"controller.fmu" = ["RbfSmcController", "PidController"]',
           '[variants.controller]\nrbf = []\nsat = ["controller.robust sat"]'),
     "variants.controller.sat[0]", "comp.var=VALUE"),
    ("group alternative the scenario refuses",
     _edit('"controller.fmu" = ["RbfSmcController", "PidController"]',
           '[variants.controller]\nrbf = []\nsat = ["controller.robust=satt"]'),
     "variants (sat)", "satt"),
    ("sobol with a list", _edit('sampler = "random"', 'sampler = "sobol"',
                                _edit(SPEED, '"current.speed" = [0.1, 0.2]')),
     "factors", "continuous factors"),
    ("sobol runs not a power of 2", _edit('sampler = "random"', 'sampler = "sobol"'),
     "sampler", "power of 2"),
    ("grid with a normal", _edit('sampler = "random"', 'sampler = "grid"',
                                 _edit("runs = 6\n", "")),
     "factors.current.direction", "grid sampler needs levels"),
    ("unknown metric", _edit('collect = ["errors.depth.rms_all"', 'collect = ["errors.depth.rmss"'),
     "metrics.collect[0]", "did you mean 'errors.depth.rms'"),
    ("pass on an uncollected metric", _edit('pass = { "errors.depth.rms_all"',
                                            'pass = { "errors.depth.max"'),
     "metrics.pass.errors.depth.max", "not a collected metric"),
    ("pass min above max", _edit("{ max = 5.0 }", "{ min = 6.0, max = 5.0 }"),
     "metrics.pass", "is above max"),
    ("unknown coefficient group", _edit('coefficients = "hydrodynamic"',
                                        'coefficients = "hydro"'),
     "uncertainty[0].coefficients", "no coefficient group 'hydro'"),
    ("uncertainty on a missing component", _edit('component = "plant"', 'component = "hull"'),
     "uncertainty[0].component", "unknown component 'hull'"),
    ("traces off the grid", _edit("every = 0.5", "every = 0.015"), "traces.every",
     "not a whole multiple of the step"),
    ("trace of an unknown metric", _edit("every = 0.5", 'every = 0.5\nsignals = ["error.pitch"]'),
     "traces.signals[0]", "the base scenario's metrics give error.depth, error.heading"),
    ("missing base", _edit('base = "remus6dof_depth_heading_gauss_markov"',
                           'base = "no_such_scenario.toml"'), "base", "not found"),
    ("base and function", _edit('set = [', 'function = "math:sin"\nset = ['), "base",
     "exactly one of base"),
    ("bad --set on the base", _edit('"simulation.stop=4.0"', '"simulation.stop=-4.0"'),
     "base", "stop"),
    ("schema version", _edit("schema_version = 1", "schema_version = 2"), "",
     "schema_version 2 is not supported"),
]


@pytest.mark.parametrize("case,text,key,words", BAD, ids=[b[0] for b in BAD])
def test_bad_campaign_is_refused_with_its_key_path(case, text, key, words, tmp_path, fmu_dir,
                                                   capsys):
    path = write_campaign(tmp_path, text)
    assert main(["validate", str(path), "--fmu-dir", str(fmu_dir)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if words in ln]
    assert lines, f"{case}: no line says {words!r}:\n{err}"
    assert any(f"{path}: {key}" in ln for ln in lines), f"{case}: key {key!r} not named:\n{err}"
    # the run command refuses the same file before running anything
    out = tmp_path / "out"
    assert main(["campaign", str(path), "--fmu-dir", str(fmu_dir), "--out", str(out),
                 "--quiet"]) == 2
    assert not out.exists()


def test_not_utf8_and_not_toml_are_refused(tmp_path, fmu_dir, capsys):
    p = tmp_path / "latin1.toml"
    p.write_bytes(GOOD.replace("short test campaign", "caf\xe9").encode("latin-1"))
    with pytest.raises(ScenarioError, match="not UTF-8"):
        load_campaign(p, fmu_dir=fmu_dir)
    q = tmp_path / "broken.toml"
    q.write_text(GOOD + "\n[[[")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_campaign(q, fmu_dir=fmu_dir)


def test_every_problem_is_listed_at_once(tmp_path, fmu_dir, capsys):
    text = _edit("runs = 6", "runs = 6", _edit(SPEED, SPEED.replace("current.speed",
                                                                   "current.sped")))
    text = _edit('coefficients = "hydrodynamic"', 'coefficients = "hydro"', text)
    text = _edit("every = 0.5", "every = 0.015", text)
    path = write_campaign(tmp_path, text)
    assert main(["validate", str(path), "--fmu-dir", str(fmu_dir)]) == 2
    err = capsys.readouterr().err
    for key in ("factors.current.sped", "uncertainty[0].coefficients", "traces.every"):
        assert f"{path}: {key}" in err, key
    assert "3 problems in" in err


def test_workers_below_one_is_refused(tmp_path, fmu_dir, capsys):
    path = write_campaign(tmp_path)
    assert main(["campaign", str(path), "--fmu-dir", str(fmu_dir), "--out",
                 str(tmp_path / "o"), "--workers", "0"]) == 2
    assert "--workers 0" in capsys.readouterr().err


def test_validate_tells_campaigns_from_scenarios(tmp_path, fmu_dir, capsys):
    path = write_campaign(tmp_path)
    assert is_campaign_file(path)
    assert main(["validate", str(path), "--fmu-dir", str(fmu_dir)]) == 0
    out = capsys.readouterr().out
    assert "OK: campaign of 6 samples x 2 variants (RbfSmcController, PidController)" in out
    # 3 factors + one per hydrodynamic coefficient of Prestero's set (44)
    plan = load_campaign(path, fmu_dir=fmu_dir)
    assert len(plan.factors) == 3 + 44
    assert plan.factors[3].name == "plant.X_udot" and plan.factors[3].nominal == (-0.93,)
    assert plan.factors[3].variables == ("X_udot",)


def test_variant_groups_cross_with_plain_variants(tmp_path, fmu_dir):
    """A group's alternatives are labelled --set lists, crossed with the other keys."""
    text = _edit('"controller.fmu" = ["RbfSmcController", "PidController"]',
                 '"plant.fmu" = ["RemusPlant", "RemusFossenPlant"]\n'
                 '[variants.controller]\nrbf = []\n'
                 'bl-smc = ["controller.Gamma=0", "controller.robust=sat"]\n'
                 'pid = ["controller.fmu=PidController"]')
    plan = load_campaign(write_campaign(tmp_path, text), fmu_dir=fmu_dir)
    assert [v.label for v in plan.variants] == [
        "RemusPlant/rbf", "RemusPlant/bl-smc", "RemusPlant/pid", "RemusFossenPlant/rbf",
        "RemusFossenPlant/bl-smc", "RemusFossenPlant/pid"]
    bl = plan.variants[4]
    assert bl.overrides == ('plant.fmu="RemusFossenPlant"', "controller.Gamma=0",
                            "controller.robust=sat")
    assert bl.fmus["plant"].startswith("RemusFossenPlant")
    assert bl.starts["controller"]["Gamma[1]"] == 0.0
    assert plan.variants[5].fmus["controller"].startswith("PidController")
    # the hydrodynamic uncertainty: each plant's own coefficients (Prestero 44, Fossen 13),
    # each applied only where the variant's plant has it, with that plant's nominal value
    scales = [f for f in plan.factors if f.component == "plant"]
    prestero = [f for f in scales if f.applies_to(0)]
    fossen = [f for f in scales if f.applies_to(3)]
    assert len(prestero) == 44 and len(fossen) == 13
    x_udot = next(f for f in scales if f.name == "plant.X_udot")
    assert x_udot.nominal_in(0) == (-0.93,) and x_udot.nominal_in(3) is None


def test_shipped_campaigns_validate(fmu_dir, capsys):
    from remus_cosim.scenarios import SHIPPED_DIR

    files = sorted((SHIPPED_DIR / "campaigns").glob("*.toml"))
    assert len(files) >= 4
    for f in files:
        assert main(["validate", str(f), "--fmu-dir", str(fmu_dir)]) == 0, \
            capsys.readouterr().err


def test_stop_before_the_transient_without_a_criterion_is_a_warning(tmp_path, fmu_dir, capsys):
    text = _edit('collect = ["errors.depth.rms_all", ',
                 'collect = ["errors.depth.rms", "errors.depth.rms_all", ')
    path = write_campaign(tmp_path, text)
    assert main(["validate", str(path), "--fmu-dir", str(fmu_dir)]) == 0
    err = capsys.readouterr().err
    assert "warning: simulation.stop = 4 s is not after metrics.transient = 130 s" in err
    assert "errors.depth.rms judge nothing" in err
