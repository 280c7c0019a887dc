"""Scenario validation: every malformed file in bad/ through the real CLI.

Each bad/*.toml starts with ``# expect: ...`` lines: the messages (file,
key path, bad value, what is allowed) that `remus-cosim validate` must
print. Exit status 2, no traceback.
"""

import subprocess
import sys
from pathlib import Path

import pytest
from scn_fakes import write_fake_fmus

from remus_cosim.runner.cli import main
from remus_cosim.scenarios.schema import ScenarioError, load_scenario, parse_override

BAD = sorted((Path(__file__).parent / "bad").glob("*.toml"))


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    return write_fake_fmus(tmp_path_factory.mktemp("fmus"))


def expected(path: Path) -> list[str]:
    return [line.removeprefix("# expect: ").rstrip("\n")
            for line in path.read_text().splitlines() if line.startswith("# expect: ")]


def test_there_are_at_least_15_distinct_bad_files():
    assert len(BAD) >= 15
    msgs = {tuple(expected(p)) for p in BAD}
    assert len(msgs) == len(BAD)
    assert all(expected(p) for p in BAD)


@pytest.mark.parametrize("path", BAD, ids=[p.stem for p in BAD])
def test_bad_scenario_is_rejected_with_its_message(path, fmu_dir, capsys):
    status = main(["validate", str(path), "--fmu-dir", str(fmu_dir)])
    err = capsys.readouterr().err
    assert status == 2
    for msg in expected(path):
        assert msg in err, f"missing {msg!r} in:\n{err}"
    assert "Traceback" not in err
    # every problem line names the file
    lines = [ln for ln in err.splitlines() if ln and not ln.endswith(f"in {path}")]
    assert lines and all(ln.startswith(str(path)) for ln in lines), err


def test_subprocess_exit_status_2_and_no_traceback(fmu_dir):
    path = BAD[0]
    p = subprocess.run([sys.executable, "-m", "remus_cosim.runner.cli", "validate", str(path),
                        "--fmu-dir", str(fmu_dir)], capture_output=True, text=True)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    assert expected(path)[0] in p.stderr


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return p


BASE = """schema_version = 1
[simulation]
stop = 1.0
step = 0.01
[components.plant]
fmu = "RemusPlant"
[components.controller]
fmu = "RbfSmcController"
[components.reference]
fmu = "Reference"
[[connections]]
from = "plant.eta"
to = "controller.eta"
[[connections]]
from = "reference.eta_d"
to = "controller.eta_d"
[[connections]]
from = "controller.tau"
to = "plant.tau_ext"
"""


def test_all_problems_are_reported_at_once(tmp_path, fmu_dir):
    text = BASE.replace("step = 0.01", "step = 0.0\nalgoritm = 1").replace(
        'fmu = "RemusPlant"', 'fmu = "RemusPlant"\nstep_multple = 2\nstart = { modl = 1 }'
    ).replace('to = "controller.eta"', 'to = "controller.etaa"')
    p = write(tmp_path, "many.toml", text)
    with pytest.raises(ScenarioError) as e:
        load_scenario(p, fmu_dir=fmu_dir)
    paths = [pr.path for pr in e.value.problems]
    assert paths == ["simulation.algoritm", "components.plant.step_multple", "simulation.step",
                     "components.plant.start.modl", "connections[0].to"]


def test_good_scenario_binds_vectors_to_scalars(tmp_path, fmu_dir):
    p = write(tmp_path, "ok.toml", BASE.replace(
        'fmu = "RemusPlant"', 'fmu = "RemusPlant"\nstart = { eta0 = [1, 2, 3, 4, 5, 6] }'))
    sc = load_scenario(p, fmu_dir=fmu_dir)
    b = sc.binding
    assert len(b.connections) == 18
    assert (b.connections[0].src_var, b.connections[0].dst_var) == ("eta[1]", "eta[1]")
    assert b.starts["plant"]["eta0[6]"] == 6.0
    assert sc.simulation.n_steps == 100


def test_set_overrides_start_values_and_simulation(tmp_path, fmu_dir):
    p = write(tmp_path, "ok.toml", BASE)
    sc = load_scenario(p, ["controller.Gamma=50", "simulation.stop=2.0",
                           'plant.dynamics="paper_diving"'], fmu_dir=fmu_dir)
    assert sc.binding.starts["controller"]["Gamma"] == 50.0
    # an Enumeration is written by item name and bound to the FMU's integer value
    assert sc.binding.starts["plant"]["dynamics"] == 2
    assert sc.simulation.n_steps == 200
    assert parse_override("plant.dynamics=paper_diving") == ("plant", "dynamics", "paper_diving")
    assert parse_override("plant.eta0=[1,2]") == ("plant", "eta0", [1, 2])


def test_set_with_unknown_component_is_a_user_error(tmp_path, fmu_dir, capsys):
    p = write(tmp_path, "ok.toml", BASE)
    status = main(["validate", str(p), "--fmu-dir", str(fmu_dir), "--set", "plnt.x=1"])
    err = capsys.readouterr().err
    assert status == 2
    assert "--set: unknown component 'plnt' in 'plnt.x=1'; components are: controller" in err


def test_extends_merges_tables_and_replaces_arrays(tmp_path, fmu_dir):
    write(tmp_path, "base.toml", BASE)
    p = write(tmp_path, "variant.toml", 'extends = "base.toml"\n'
              '[simulation]\nstop = 2.0\n[components.controller]\nstart = { Gamma = 100.0 }\n')
    sc = load_scenario(p, fmu_dir=fmu_dir)
    assert sc.simulation.stop == 2.0 and sc.simulation.step == 0.01
    assert sc.components["controller"].fmu == "RbfSmcController"
    assert sc.binding.starts["controller"]["Gamma"] == 100.0
    assert len(sc.connections) == 3


def test_measure_overhead_runs_the_scenario_loop_with_null_components(tmp_path, fmu_dir):
    from remus_cosim.runner.master import measure_overhead

    sc = load_scenario(write(tmp_path, "ok.toml", BASE), fmu_dir=fmu_dir)
    m = measure_overhead(sc, repeats=1)
    assert m["components"] == 3 and m["steps"] == 100
    assert m["us_per_component_step"] == pytest.approx(m["loop_wall_s"] / 300 * 1e6)


def test_shipped_scenarios_by_name_and_unknown_names(fmu_dir, capsys):
    from remus_cosim.runner.run import resolve_scenario

    assert resolve_scenario("paper_diving").endswith("scenarios/paper_diving.toml")
    assert main(["validate", "no_such_scenario", "--fmu-dir", str(fmu_dir)]) == 2
    err = capsys.readouterr().err
    assert "no_such_scenario: no such scenario file" in err and "paper_steering" in err


def test_set_can_swap_a_components_fmu(tmp_path, fmu_dir):
    p = write(tmp_path, "ok.toml", BASE)
    sc = load_scenario(p, ["reference.fmu=RbfSmcController"], bind=False)
    assert sc.components["reference"].fmu == "RbfSmcController"
    with pytest.raises(ScenarioError) as e:
        load_scenario(p, ["reference.fmu=RbfSmcController"], fmu_dir=fmu_dir)
    assert ("connections[1].from: 'reference.eta_d' has causality 'input' but an output is "
            "needed; reference outputs are: tau[1..6]") in str(e.value)


def test_info_prints_the_interface(fmu_dir, capsys):
    assert main(["info", "RemusPlant", "--fmu-dir", str(fmu_dir)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("RemusPlant  (python kind, FMI 2.0, GUID {fake-RemusPlant}")
    assert "inputs:" in out and "outputs:" in out
    assert "  propeller_rpm            Real     continuous [rpm] = 0.0" in out
    assert main(["info", "Nope", "--fmu-dir", str(fmu_dir)]) == 2
    assert "Nope: FMU not found at" in capsys.readouterr().err


def test_choices_bind_item_names_to_values_for_both_kinds(tmp_path, fmu_dir):
    """An Integer choice (this project's FMUs) and an FMI Enumeration (an FMU from
    elsewhere) are both written by item name and bound to the item's value."""
    p = write(tmp_path, "ok.toml", BASE)
    sc = load_scenario(p, ['plant.dynamics="paper_steering"', 'reference.trajectory="step"'],
                       fmu_dir=fmu_dir)
    assert sc.binding.starts["plant"]["dynamics"] == 3
    assert sc.binding.starts["reference"]["trajectory"] == 3
    iface = sc.binding.interfaces["reference"]
    assert iface.variables["trajectory"].type == "Enumeration"
    assert iface.variables["trajectory"].item_name(3) == "step"
    with pytest.raises(ScenarioError, match=r"reference.trajectory is a choice; got 'helix', "
                                            r"expected one of its item names: 'circle'"):
        load_scenario(p, ['reference.trajectory="helix"'], fmu_dir=fmu_dir)
