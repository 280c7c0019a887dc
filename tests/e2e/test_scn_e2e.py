"""End to end: the shipped scenarios with the real FMUs, through `remus-cosim run`.

Acceptance figures of issue 5 and regression against the committed
reference results (scenarios/reference/<scenario>.csv, one row per second,
tolerances stated in each scenario's [reference_result]). Each scenario
runs once per session; the tests read its result folder.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import subproc

from remus_cosim.fmus.testing import built_fmus
from remus_cosim.runner.cli import main
from remus_cosim.runner.master import read_csv
from remus_cosim.scenarios.schema import load_scenario

pytestmark = [pytest.mark.e2e, pytest.mark.fmu]

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
_RUNS: dict[str, Path] = {}


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    paths = built_fmus(tmp_path_factory.mktemp("fmus"))
    return next(iter(paths.values())).parent


@pytest.fixture(scope="session")
def run(fmu_dir, tmp_path_factory):
    """run(name, *extra_args) -> result folder (each distinct run once per session)."""

    def _run(name: str, *extra: str, plots: bool = False) -> Path:
        key = " ".join((name, *extra))
        if key not in _RUNS:
            out = tmp_path_factory.mktemp(name)
            args = ["run", str(SCENARIOS / f"{name}.toml"), "--out", str(out),
                    "--fmu-dir", str(fmu_dir), "--quiet", *extra]
            if not plots:
                args.append("--no-plots")
            assert main(args) == 0
            _RUNS[key] = out
        return _RUNS[key]

    return _run


def metrics(folder: Path) -> dict:
    return json.loads((folder / "metrics.json").read_text())


def column(folder: Path, name: str) -> tuple[np.ndarray, np.ndarray]:
    cols, data = read_csv(folder / "results.csv")
    return data[:, 0], data[:, 1 + cols.index(name)]


def test_paper_steering_converges_onto_the_circle(run):
    out = run("paper_steering", plots=True)
    m = metrics(out)
    rms = m["errors"]["position"]["rms"]
    print(f"paper_steering: RMS position error after 20 s = {rms:.4f} m")
    assert rms <= 0.6
    assert m["circles"]["circle"]["rms"] <= 0.6
    meta = json.loads((out / "run.json").read_text())
    assert meta["status"] == "completed" and meta["steps_done"] == 10000
    assert set(meta["fmus"]) == {"plant", "controller", "reference"}
    assert all(f["guid"] for f in meta["fmus"].values())
    for fig in ("fig03_path", "fig04_positions", "fig05_velocities", "fig06_f_hat",
                "fig07_control"):
        assert (out / f"{fig}.png").stat().st_size > 10_000


@pytest.mark.slow
def test_remus6dof_circle_keeps_the_paper_radius(run):
    m = metrics(run("remus6dof_circle"))
    ct = m["circles"]["circle"]["rms"]
    print(f"remus6dof_circle: cross-track RMS after 60 s = {ct:.3f} m")
    assert ct < 0.5
    assert m["controls"]["plant.rudder_actual"]["peak_fraction_of_limit"] <= 1.0 + 1e-9


def test_paper_diving_regulates_without_offset(run):
    out = run("paper_diving")
    t, z = column(out, "plant.eta[3]")
    _, theta = column(out, "plant.eta[5]")
    late = t >= 10.0
    assert np.max(np.abs(z[late])) < 0.01
    assert np.max(np.abs(theta[late])) < 0.01
    # no steady offset: the last 10 s average is far inside the 1 cm band
    assert abs(np.mean(z[t >= 40.0])) < 1e-3


def test_pd_baseline_shows_the_buoyancy_offset(run):
    out = run("paper_diving_pd")
    t, z = column(out, "plant.eta[3]")
    offset = np.mean(z[t >= 40.0])
    # (B - W) / (Kv Lambda) = (306 - 299) N / 200 N/m = 3.5 cm, the vehicle floats up (z < 0)
    print(f"paper_diving_pd: steady depth offset = {offset * 100:.2f} cm")
    assert offset == pytest.approx(-0.035, abs=0.002)


@pytest.mark.slow
def test_remus6dof_depth_heading_settles(run):
    out = run("remus6dof_depth_heading")
    m = metrics(out)
    depth, heading = m["settling"]["depth"], m["settling"]["heading"]
    print(f"remus6dof_depth_heading: settling depth {depth['settling_time']} s, heading "
          f"{heading['settling_time']} s (steps at t = 10 s); fin total variation "
          f"{m['controls']['plant.rudder_actual']['total_variation_per_s']:.4g} rad/s (rudder), "
          f"{m['controls']['plant.stern_plane_actual']['total_variation_per_s']:.4g} rad/s "
          "(stern plane)")
    assert depth["settling_time"] is not None and depth["settling_time"] <= 120.0
    assert heading["settling_time"] is not None and heading["settling_time"] <= 120.0
    for fin in ("plant.rudder_actual", "plant.stern_plane_actual"):
        assert m["controls"][fin]["peak_fraction_of_limit"] <= 1.0 + 1e-9
        # no chatter: far less than one full-range swing (2 x 0.26 rad) per second
        assert m["controls"][fin]["total_variation_per_s"] < 0.1


@pytest.mark.parametrize("name", ["paper_steering", "paper_diving", "paper_diving_pd",
                                  pytest.param("remus6dof_depth_heading",
                                               marks=pytest.mark.slow),
                                  pytest.param("remus6dof_depth_heading_fossen",
                                               marks=pytest.mark.slow),
                                  pytest.param("remus6dof_circle", marks=pytest.mark.slow),
                                  pytest.param("remus6dof_circle_fossen",
                                               marks=pytest.mark.slow)])
def test_matches_committed_reference_result(run, name):
    m = metrics(run(name))
    ref = m["reference"]
    print(f"{name}: worst {ref['worst_variable']} at {ref['worst_excess']:.3g} of the "
          f"tolerance (atol {ref['atol']:g}, rtol {ref['rtol']:g})")
    assert ref["missing"] == []
    assert ref["pass"], ref


def test_failing_fmu_leaves_partial_results_and_names_itself(fmu_dir, tmp_path, capsys):
    status = main(["run", str(SCENARIOS / "paper_diving.toml"), "--out", str(tmp_path),
                   "--fmu-dir", str(fmu_dir), "--quiet", "--no-plots",
                   "--set", "plant.divergence_limit=0.62", "--set", "simulation.stop=2.0"])
    err = capsys.readouterr().err
    assert status == 1
    # the plant refuses the step that takes heave speed |w| past the limit (step 59 since
    # the controller's first command answers the initial state, issue 12; step 58 before)
    assert "plant: fmi2DoStep failed at t = 0.59 s (step 59)" in err
    assert "[DISCARD] plant t=0.59 s:" in err and "divergence_limit" in err
    assert "partial results (60 rows, up to t = 0.59 s)" in err
    cols, data = read_csv(tmp_path / "results.csv")
    assert data.shape[0] == 60 and data[-1, 0] == pytest.approx(0.59)
    meta = json.loads((tmp_path / "run.json").read_text())
    assert meta["status"] == "failed" and meta["steps_done"] == 59


def test_ctrl_c_on_the_command_line_leaves_partial_results(fmu_dir, tmp_path):
    import signal
    import subprocess
    import sys

    p = subprocess.Popen([sys.executable, "-m", "remus_cosim.runner.cli", "run",
                          str(SCENARIOS / "paper_steering.toml"), "--out", str(tmp_path),
                          "--fmu-dir", str(fmu_dir), "--no-plots"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    seen = b""
    while b"t=" not in seen:  # the progress bar shows simulated time: the loop is running
        chunk = p.stderr.read(1)
        assert chunk, seen.decode(errors="replace")
        seen += chunk
    p.send_signal(signal.SIGINT)
    try:
        _, err = p.communicate(timeout=subproc.SLOW)
    except subprocess.TimeoutExpired as e:
        p.kill()
        pytest.fail(f"no exit {subproc.SLOW} s after Ctrl-C:\n{subproc.describe(e)}")
    err = (seen + err).decode(errors="replace")
    assert p.returncode == 130, err
    assert "paper_steering: interrupted: Ctrl-C at t = " in err and "Traceback" not in err
    assert err.count("interrupted") == 1  # said once
    cols, data = read_csv(tmp_path / "results.csv")
    assert 1 < data.shape[0] < 10001
    meta = json.loads((tmp_path / "run.json").read_text())
    assert meta["status"] == "interrupted" and meta["rows"] == data.shape[0]


SHIPPED = sorted(p.stem for p in SCENARIOS.glob("*.toml"))


@pytest.mark.parametrize("name", SHIPPED)
def test_every_shipped_scenario_validates_against_the_real_fmus(fmu_dir, name, capsys):
    assert main(["validate", str(SCENARIOS / f"{name}.toml"), "--fmu-dir", str(fmu_dir)]) == 0
    assert ": OK: " in capsys.readouterr().out


@pytest.mark.slow
def test_ocean_current_fmu_equals_the_plant_start_value(run):
    """The constant OceanCurrent component gives the same run as the start value."""
    short = ("--set", "simulation.stop=30.0")
    a = run("remus6dof_depth_heading", *short)
    b = run("remus6dof_depth_heading_gauss_markov", *short,
            "--set", 'current.current_model="constant"')
    cols_a, da = read_csv(a / "results.csv")
    cols_b, db = read_csv(b / "results.csv")
    _, cur = column(b, "current.current_ned[1]")
    assert cur == pytest.approx(-0.3 * np.sqrt(0.5), abs=1e-15)
    for name in ("plant.eta[3]", "plant.eta[6]", "plant.nu[1]", "plant.rudder_actual"):
        x, y = da[:, 1 + cols_a.index(name)], db[:, 1 + cols_b.index(name)]
        # the two spell 0.3 (cos, sin) 225 deg differently in the last bit only
        assert np.max(np.abs(x - y)) < 1e-9, name


def test_report_compares_runs_on_one_page(run, tmp_path, capsys):
    a, b = run("paper_diving"), run("paper_diving_pd")
    assert main(["plot", str(b)]) == 0
    out = tmp_path / "report.html"
    assert main(["report", str(a), str(b), "--out", str(out)]) == 0
    page = out.read_text()
    assert "paper_diving (" in page and "paper_diving_pd (" in page
    assert "errors / depth_z / rms" in page and "settling / depth_z / settling_time" in page
    assert page.count("data:image/png;base64,") == 4  # the PD run's Figs. 8-11
    assert main(["report", str(tmp_path), "--out", str(out)]) == 2


def test_event_acts_at_its_time_on_real_fmus(run):
    base = run("paper_steering", plots=True)
    ev = run("paper_steering_current_step", "--set", "simulation.stop=52.0")
    t, x = column(ev, "plant.nu[1]")
    _, x0 = column(base, "plant.nu[1]")
    x0 = x0[: len(x)]
    k50 = int(round(50.0 / 0.01))
    # identical up to and including t = 50 s (the event applies before the step from 50 s)
    assert np.array_equal(x[: k50 + 1], x0[: k50 + 1])
    # the current then shows in the relative-velocity dynamics at the next row
    assert np.all(x[k50 + 1:] != x0[k50 + 1:])


def test_gauss_seidel_differs_from_jacobi_by_the_one_step_delay_only(run):
    j = run("paper_diving")
    g = run("paper_diving_gs")
    t, zj = column(j, "plant.eta[3]")
    _, zg = column(g, "plant.eta[3]")
    # same loop, one step less delay plant -> controller: close, not identical
    assert 0.0 < np.max(np.abs(zj - zg)) < 0.02
    assert metrics(g)["settling"]["depth_z"]["settling_time"] < 6.0


def test_sweep_writes_one_folder_per_value(fmu_dir, tmp_path):
    assert main(["run", "paper_steering_gamma_sweep", "--out", str(tmp_path), "--fmu-dir",
                 str(fmu_dir), "--quiet", "--no-plots", "--set", "simulation.stop=0.5"]) == 0
    folders = sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith("."))
    assert folders == [f"controller.Gamma={g}" for g in ("100.0", "15.0", "5.0", "50.0")]
    meta = json.loads((tmp_path / "controller.Gamma=50.0" / "run.json").read_text())
    assert meta["scenario_content"]["components"]["controller"]["start"]["Gamma"] == 50.0


# --- Plant swap (issue 6): the same controller FMU on Fossen's REMUS 100 ----------------

def _resolved(name: str, fmu_dir: Path) -> dict:
    return load_scenario(SCENARIOS / f"{name}.toml", fmu_dir=fmu_dir).model_dump()


def test_depth_heading_fossen_differs_from_its_base_by_the_plant_fmu_only(fmu_dir):
    base = _resolved("remus6dof_depth_heading", fmu_dir)
    swap = _resolved("remus6dof_depth_heading_fossen", fmu_dir)
    assert swap["components"]["plant"]["fmu"] == "RemusFossenPlant"
    # everything but the plant's fmu line and the committed regression data is the base's
    for d in (base, swap):
        d["components"]["plant"].pop("fmu")
        d.pop("reference_result")
        d.pop("description")
    assert swap == base


@pytest.mark.slow
def test_report_compares_the_two_plants_under_one_controller(run, tmp_path):
    a, b = run("remus6dof_depth_heading"), run("remus6dof_depth_heading_fossen")
    for folder in (a, b):
        m = metrics(folder)
        print(f"{folder.name}: settling depth {m['settling']['depth']['settling_time']} s, "
              f"heading {m['settling']['heading']['settling_time']} s; rudder variation "
              f"{m['controls']['plant.rudder_actual']['total_variation_per_s']:.3g} rad/s")
        assert m["settling"]["depth"]["settling_time"] <= 120.0
        assert m["settling"]["heading"]["settling_time"] <= 120.0
    out = tmp_path / "plants.html"
    assert main(["report", str(a), str(b), "--out", str(out)]) == 0
    page = out.read_text()
    assert "remus6dof_depth_heading (" in page and "remus6dof_depth_heading_fossen (" in page
    assert "settling / depth / settling_time" in page
    assert "controls / plant.rudder_actual / total_variation_per_s" in page


@pytest.mark.slow
def test_circle_with_the_fmu_line_alone_turns_at_fossens_turning_limit(run):
    # The one-line swap runs, but the paper's 10 m circle is tighter than Fossen's
    # vehicle can turn: with the rudder at the controller's 13.6 deg limit it circles
    # at its turning radius (22.4 m open loop at 1.48 m/s with Fossen's cross-flow
    # station sum, docs/fossen.md; 21.1 m with the exact integral), outside the
    # circle. This is why remus6dof_circle_fossen also changes the circle.
    out = run("remus6dof_circle", "--set", "plant.fmu=RemusFossenPlant")
    t, x = column(out, "plant.eta[1]")
    _, y = column(out, "plant.eta[2]")
    _, u = column(out, "plant.nu[1]")
    _, v = column(out, "plant.nu[2]")
    _, r = column(out, "plant.nu[6]")
    _, rudder = column(out, "plant.rudder_actual")
    late = t >= 100.0
    radius = np.hypot(u, v)[late] / np.abs(r[late])
    saturated = np.mean(np.abs(rudder[late]) >= 0.2374 - 1e-6)
    print(f"remus6dof_circle with RemusFossenPlant: turning radius {np.mean(radius):.2f} m, "
          f"rudder at its limit {saturated:.0%} of the time after 100 s")
    assert np.mean(radius) == pytest.approx(22.4, abs=0.3)
    assert saturated > 0.9
    assert np.min(np.hypot(x[late] - 1.0, y[late])) > 10.0  # never reaches the circle
    # the base's reference result is Prestero's vehicle: not compared after the swap
    assert "reference" not in metrics(out)
    notes = json.loads((out / "run.json").read_text())["notes"]
    assert notes == ["reference result not compared: --set plant.fmu=RemusFossenPlant "
                     "swaps an FMU"]


# --- Navigation sensors (issue 12 §3) ------------------------------------------------

SENSOR_VARIANTS = [("remus6dof_depth_heading_sensors", "remus6dof_depth_heading"),
                   ("remus6dof_depth_heading_sensors_fossen", "remus6dof_depth_heading_fossen"),
                   ("remus6dof_circle_sensors", "remus6dof_circle"),
                   ("remus6dof_circle_sensors_fossen", "remus6dof_circle_fossen")]


@pytest.mark.parametrize("name, base_name", SENSOR_VARIANTS)
def test_sensor_variants_differ_from_their_base_by_the_sensors_and_connections(
        fmu_dir, name, base_name):
    base, var = _resolved(base_name, fmu_dir), _resolved(name, fmu_dir)
    assert var["components"].pop("sensors")["fmu"] == "NavigationSensors"
    conns = {(c["from_"], c["to"]) for c in var.pop("connections")}
    base_conns = {(c["from_"], c["to"]) for c in base.pop("connections")}
    # the plant's measured outputs go through the sensors; nothing else is rewired
    rewired = {(f"plant.{p}", f"{dst}.{p}") for p, dst in
               (("eta", "controller"), ("eta_dot", "controller"), ("nu", "controller"),
                ("eta", "reference"))}
    assert base_conns - conns == rewired
    assert conns - base_conns == {("plant.eta", "sensors.eta_true"),
                                  ("plant.nu", "sensors.nu_true")} | {
        (f"sensors.{a.split('.')[1]}", b) for a, b in rewired}
    assert set(var["outputs"].pop("variables")) - set(base["outputs"].pop("variables")) == {
        "sensors.eta", "sensors.nu"}
    for d in (base, var):
        d.pop("reference_result", None)
        d.pop("description")
    assert var == base


@pytest.mark.slow
def test_sign_term_chatters_on_sensor_noise_and_the_boundary_layer_does_not(run):
    """The chattering table's claim (README): on the same noise, sgn(s) moves the fins
    more than sat/tanh, with no better tracking; on the true state sat/tanh hardly move."""
    from remus_cosim.analysis.chattering import figures, markdown
    from remus_cosim.controller.rbf_smc import preset

    # tanh is the auv_6dof preset's own robust term: the scenarios' runs as they are (which
    # other tests run too) are the tanh runs
    assert preset("auv_6dof").robust == "tanh"
    rows = {}
    for robust in ("sign", "tanh"):
        for scenario in ("remus6dof_depth_heading_sensors", "remus6dof_depth_heading"):
            out = run(scenario) if robust == "tanh" else \
                run(scenario, "--set", f'controller.robust="{robust}"')
            cols, data = read_csv(out / "results.csv")
            rows[robust, scenario] = figures(
                data[:, 0], lambda n, c=cols, d=data: d[:, 1 + c.index(n)],
                f"RBF-SMC, {robust}", scenario.endswith("sensors"), 60.0)
    sign, tanh = rows["sign", "remus6dof_depth_heading_sensors"], \
        rows["tanh", "remus6dof_depth_heading_sensors"]
    print(f"sensors: fin TV sign {sign.rudder_tv:.4f} / {sign.stern_tv:.4f} rad/s, "
          f"tanh {tanh.rudder_tv:.4f} / {tanh.stern_tv:.4f} rad/s")
    assert sign.rudder_tv > 1.5 * tanh.rudder_tv and sign.stern_tv > 1.5 * tanh.stern_tv
    assert sign.depth_rms > 0.9 * tanh.depth_rms  # the chatter buys no tracking
    ideal = rows["tanh", "remus6dof_depth_heading"]
    assert ideal.rudder_tv < 0.01 * tanh.rudder_tv  # the noise is what moves the fins
    assert rows["sign", "remus6dof_depth_heading"].rudder_tv > 100 * ideal.rudder_tv
    # the published table (README, docs/controller.md) is what these runs give
    for doc in ("README.md", "docs/controller.md"):
        text = (SCENARIOS.parent / doc).read_text().replace("**", "")
        for row in rows.values():
            assert markdown([row], 60.0).splitlines()[2] in text, (doc, row.label)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["remus6dof_depth_heading_sensors",
                                  "remus6dof_depth_heading_sensors_fossen"])
def test_depth_heading_on_sensors_settles_within_the_fin_limits(run, name):
    m = metrics(run(name))
    for ch in ("depth", "heading"):
        assert m["settling"][ch]["settling_time"] is not None
        assert m["settling"][ch]["settling_time"] <= 120.0
    assert m["errors"]["depth"]["rms"] < 0.02  # m, true depth after 130 s
    for fin in ("plant.rudder_actual", "plant.stern_plane_actual"):
        assert m["controls"][fin]["peak_fraction_of_limit"] <= 1.0 + 1e-9


@pytest.mark.slow
def test_circle_on_dead_reckoning_stays_near_the_circle(run):
    out = run("remus6dof_circle_sensors")
    m = metrics(out)
    t, x = column(out, "plant.eta[1]")
    _, xm = column(out, "sensors.eta[1]")
    _, y = column(out, "plant.eta[2]")
    _, ym = column(out, "sensors.eta[2]")
    drift = np.hypot(xm - x, ym - y)
    print(f"remus6dof_circle_sensors: cross-track RMS {m['circles']['circle']['rms']:.3f} m, "
          f"dead-reckoning error at the end {drift[-1]:.3f} m")
    assert 0.0 < drift[-1] < 2.0  # the navigation drifts, slowly
    assert m["circles"]["circle"]["rms"] < 1.0


def test_parameter_file_equals_the_shipped_set_it_copies(run, fmu_dir, tmp_path):
    """A coefficient file of one's own (``parameter_file``) reaches the plant: a copy of the
    printed set gives the printed set's run, which differs from the default set's."""
    import shutil

    from remus_cosim.plant.params import DATA_DIR

    shutil.copy(DATA_DIR / "prestero2001_printed.toml", tmp_path / "my_set.toml")
    text = (SCENARIOS / "paper_diving.toml").read_text()
    mine = tmp_path / "mine.toml"
    mine.write_text(text.replace('fmu = "RemusPlant"',
                                 'fmu = "RemusPlant"\nparameter_file = "my_set.toml"', 1)
                    .replace('file = "reference/', f'file = "{SCENARIOS}/reference/'))
    short = ("--set", "simulation.stop=20.0")
    a = tmp_path / "a"
    assert main(["run", str(mine), "--out", str(a), "--fmu-dir", str(fmu_dir), "--quiet",
                 "--no-plots", *short]) == 0
    printed = run("paper_diving", *short, "--set", 'plant.parameter_set="prestero2001_printed"')
    default = run("paper_diving", *short)
    for name in ("plant.eta[3]", "plant.eta[5]", "controller.tau[3]"):
        _, x = column(a, name)
        _, y = column(printed, name)
        _, z = column(default, name)
        np.testing.assert_array_equal(x, y, err_msg=name)
        assert np.max(np.abs(x - z)) > 1e-6, name  # the sets differ where it shows


def test_parameter_file_problems_are_reported(fmu_dir, tmp_path, capsys):
    text = (SCENARIOS / "paper_diving.toml").read_text()
    bad = tmp_path / "bad.toml"
    (tmp_path / "broken.toml").write_text('name = "x"\n[rigid_body]\nm = { value = 1 }\n')
    bad.write_text(text.replace('fmu = "RemusPlant"',
                                'fmu = "RemusPlant"\nparameter_file = "broken.toml"', 1)
                   .replace('fmu = "RbfSmcController"',
                            'fmu = "RbfSmcController"\nparameter_file = "broken.toml"', 1))
    assert main(["validate", str(bad), "--fmu-dir", str(fmu_dir)]) == 2
    err = capsys.readouterr().err
    assert "components.plant.parameter_file: broken.toml: [rigid_body] m: missing unit" in err
    assert ("components.controller.parameter_file: controller (RbfSmcController) has no "
            "coefficient parameters") in err
    assert "Traceback" not in err
