"""The validator against the real FMUs: ranges and choices from their modelDescription,
encodings, ``--set`` attribution, and what a changed run says about its reference."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from remus_cosim.fmus.testing import built_fmus
from remus_cosim.runner.cli import main
from remus_cosim.runner.master import master_for
from remus_cosim.scenarios.schema import load_scenario, read_interface

pytestmark = [pytest.mark.fmu]

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    return next(iter(built_fmus(tmp_path_factory.mktemp("fmus")).values())).parent


def _validate(fmu_dir, capsys, scenario="paper_steering", *sets):
    args = ["validate", str(scenario if "/" in str(scenario) else SCENARIOS / f"{scenario}.toml"),
            "--fmu-dir", str(fmu_dir)]
    for s in sets:
        args += ["--set", s]
    status = main(args)
    out = capsys.readouterr()
    assert "Traceback" not in out.err
    return status, out.out + out.err


def test_the_modelDescription_declares_ranges_and_choices(fmu_dir):
    ctrl = read_interface(fmu_dir / "RbfSmcController.fmu")
    assert ctrl.variables["mode"].items == {"paper_steering": 1, "paper_diving": 2,
                                            "auv_6dof": 3}
    plant = read_interface(fmu_dir / "RemusPlant.fmu")
    assert plant.variables["substeps"].min == 1.0 and plant.variables["m"].min == 0.0


@pytest.mark.parametrize("setting, message", [
    ("plant.substeps=0", "plant.substeps = 0 is below its minimum 1 (RemusPlant's "
                         "modelDescription)"),
    ("plant.m=-30", "plant.m = -30 is below its minimum 0"),
    ("controller.Gamma=-5", "controller.Gamma[1] = -5 is below its minimum -1"),
    ('controller.mode="bogus"', "controller.mode is a choice; got 'bogus', expected one of "
                                "its item names: 'paper_steering', 'paper_diving', 'auv_6dof'"),
    ("plant.eta0=[0, 0, nan, 0, 0, 0]", "plant.eta0[3] = nan is not finite"),
    ("plant.substeps=4294967296", "plant.substeps = 4294967296 does not fit FMI's 32-bit"),
    # one past the largest 32-bit Integer, on either side (2**32 alone cannot tell a
    # signed bound from an unsigned one)
    ("plant.substeps=2147483648", "plant.substeps = 2147483648 does not fit FMI's 32-bit"),
    ("plant.substeps=-2147483649", "plant.substeps = -2147483649 does not fit FMI's 32-bit"),
])
def test_a_parameter_the_fmu_would_refuse_fails_validation(fmu_dir, capsys, setting, message):
    status, text = _validate(fmu_dir, capsys, "paper_steering", setting)
    assert status == 2
    path = "components." + setting.split("=")[0].replace(".", ".start.", 1)
    # reported against the command line, where the value came from
    assert f"--set {setting}: {path}: {message}" in text


def test_values_inside_the_range_pass(fmu_dir, capsys):
    status, text = _validate(fmu_dir, capsys, "paper_steering", "plant.substeps=3",
                             'controller.mode="paper_steering"', "plant.m=30.5")
    assert status == 0, text
    # the largest 32-bit Integer fits (the current's seed declares it as its maximum)
    status, text = _validate(fmu_dir, capsys, "remus6dof_depth_heading_gauss_markov",
                             "current.seed=2147483647")
    assert status == 0, text


def test_a_file_value_is_reported_against_the_file(fmu_dir, capsys, tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(f'extends = "{SCENARIOS / "paper_steering.toml"}"\n'
                 "[components.plant.start]\nsubsteps = 0\n")
    status, text = _validate(fmu_dir, capsys, f)
    assert status == 2
    assert f"{f}: components.plant.start.substeps: plant.substeps = 0 is below" in text


def test_simulation_overrides_are_attributed_to_the_command_line(fmu_dir, capsys):
    status, text = _validate(fmu_dir, capsys, "paper_steering", "simulation.stop=inf")
    assert status == 2
    assert "--set simulation.stop=inf: simulation.stop: Input should be a finite number" in text
    status, text = _validate(fmu_dir, capsys, "paper_steering", "simulation.step=1e-12")
    assert status == 2
    assert "--set simulation.step=1e-12: simulation: (stop - start) / step = 1e+14" in text


def test_a_file_that_is_not_utf8(fmu_dir, capsys, tmp_path):
    f = tmp_path / "latin1.toml"
    f.write_bytes(b"schema_version = 1\n# d\xe9part\n[simulation]\nstop = 1.0\nstep = 0.1\n")
    status, text = _validate(fmu_dir, capsys, f)
    assert status == 2
    assert f"{f}: not UTF-8 text: byte 0xe9 at line 2 (offset 22)" in text


def test_a_changed_run_says_its_reference_was_not_compared(fmu_dir, capsys, tmp_path):
    status = main(["run", "paper_diving", "--out", str(tmp_path), "--fmu-dir", str(fmu_dir),
                   "--quiet", "--no-plots", "--set", "simulation.stop=1"])
    out = capsys.readouterr().out
    assert status == 0
    assert "reference result not compared: --set simulation.stop=1 changes the run the " \
           "reference was made with" in out
    assert "reference result: FAIL" not in out and "reference result: PASS" not in out
    assert "reference" not in json.loads((tmp_path / "metrics.json").read_text())


def test_an_unchanged_value_keeps_the_reference(fmu_dir):
    sc = load_scenario(SCENARIOS / "paper_diving.toml", fmu_dir=fmu_dir,
                       overrides=["simulation.stop=50.0"])  # the file's own value
    assert sc.reference_result is not None and sc.notes == []


def test_the_master_names_the_fmu_whose_outputs_are_not_finite_after_init(fmu_dir):
    """Bypass the validator: the controller refuses Gamma = -5 and outputs NaN; the
    plant would only see it at its first step. The master names the controller."""
    sc = load_scenario(SCENARIOS / "paper_steering.toml", fmu_dir=fmu_dir,
                       overrides=["simulation.stop=1.0"])
    sc.binding.starts["controller"]["Gamma[1]"] = -5.0
    master, fmus = master_for(sc, log_stream=sys.stderr)
    try:
        result = master.run()
    finally:
        fmus.close()
    assert result.status == "failed" and result.steps_done == 0
    assert result.message.startswith("controller: fmi2ExitInitializationMode failed at t = 0 s "
                                      "(step 0): controller.")
    assert "= nan after initialisation" in result.message
    assert any("parameter Gamma[1] = -5.0 is below its minimum -1.0" in line
               for line in result.log)


def test_a_long_sweep_starts_at_once(fmu_dir, tmp_path):
    """100 000 values: the first run starts (and its folder is written) right away."""
    f = tmp_path / "sweep.toml"
    values = ", ".join(str(100.0 + i * 1e-3) for i in range(100_000))
    f.write_text(f'extends = "{SCENARIOS / "paper_diving.toml"}"\n'
                 "[simulation]\nstop = 0.05\n"
                 f'[sweep]\nvariable = "plant.divergence_limit"\nvalues = [{values}]\n')
    out = tmp_path / "out"
    p = subprocess.Popen([sys.executable, "-m", "remus_cosim.runner.cli", "run", str(f),
                          "--out", str(out), "--fmu-dir", str(fmu_dir), "--no-plots"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        first = p.stdout.readline()  # the [1/100000] line comes before the first run
        assert first.startswith("[1/100000] sweep [plant.divergence_limit=100.0] -> "), first
        second = p.stdout.readline()  # the first run's summary: it has finished
        assert second.startswith("sweep [plant.divergence_limit=100.0]: 5 steps"), second
        meta = json.loads((out / "plant.divergence_limit=100.0" / "run.json").read_text())
        assert meta["status"] == "completed"
    finally:
        p.send_signal(signal.SIGTERM)
        try:
            p.communicate(timeout=300)
        except subprocess.TimeoutExpired:
            p.kill()
            raise
    assert p.returncode == 130
    time.sleep(0)  # nothing left running
