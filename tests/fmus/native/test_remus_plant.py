"""The native RemusPlant gives the python kind's numbers, step for step.

Both kinds are built once; each case instantiates both with the same parameters and drives
them with the same inputs: the controller's commands recorded from python-kind closed-loop
runs of shipped scenarios (6dof, paper_diving, paper_steering in a current), and off-nominal
sequences (every dynamics, both parameter sets, coefficient overrides, no actuator lag,
substeps, nu0_through_water). Every output agrees within 1e-9 relative (absolute floor 1e-12)
at every step; parameter problems are refused at fmi2ExitInitializationMode with the python
kind's message, diverged steps discarded with it.
"""

from __future__ import annotations

import ctypes
import math
import platform
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from remus_cosim import fmus as fmus_pkg
from remus_cosim.fmus.build import build_fmu
from remus_cosim.fmus.kinds import cached_fmus
from remus_cosim.fmus.native.build import build_native_fmu, compiler_available
from remus_cosim.fmus.testing import Instance, free_all
from remus_cosim.plant.params import DATA_DIR
from remus_cosim.runner.master import master_for
from remus_cosim.scenarios import SHIPPED_DIR
from remus_cosim.scenarios.schema import load_scenario

pytestmark = pytest.mark.fmu

SRC = Path(fmus_pkg.__file__).parent / "native" / "src"


def _numpy_openblas_x86_64() -> bool:
    """numpy's BLAS is OpenBLAS on x86-64: the kernels whose summation order the C mirrors
    (a 6 x 6 matrix-vector product, dgesv's LU and triangular solves)."""
    cfg = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
    return platform.machine() in ("x86_64", "AMD64") and "openblas" in cfg["name"].lower()


SAME_BLAS = pytest.mark.skipif(not _numpy_openblas_x86_64(),
                               reason="numpy's BLAS is not OpenBLAS on x86-64: the python kind "
                                      "may round a few ulps otherwise (1e-9 still holds)")

RTOL, FLOOR = 1e-9, 1e-12
RECORD_STOP = 20.0  # s of each recorded closed-loop run
OUTPUTS = ("eta", "nu", "eta_dot", "depth", "speed", "u_water", "rudder_actual",
           "stern_plane_actual", "propeller_rpm_actual")


@pytest.fixture(scope="module")
def remus_plant_kinds(tmp_path_factory):
    """{"python": .fmu, "native": .fmu} of RemusPlant."""
    out = tmp_path_factory.mktemp("remus_plant")
    cc = None if compiler_available() is None else "gcc"
    return {"python": build_fmu("RemusPlant", out / "python"),
            "native": build_native_fmu("RemusPlant", out / "native", cc=cc)}


@pytest.fixture(scope="module")
def remus_plant_scenario_fmus(tmp_path_factory):
    """A python-kind FMU folder for the closed loops (plant, controller, reference)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("REMUS_COSIM_FMU_CACHE", str(tmp_path_factory.mktemp("cache")))
        return cached_fmus(["RemusPlant", "RbfSmcController", "Reference"], kind="python")


@pytest.fixture(scope="module")
def remus_plant_recorded(remus_plant_scenario_fmus):
    """Scenario -> (plant start values, h, [{plant input: value}] per step) from python-kind
    closed-loop runs."""
    fmu_dir = remus_plant_scenario_fmus
    out = {}
    for name in ("remus6dof_depth_heading", "paper_diving", "paper_steering_current"):
        sc = load_scenario(SHIPPED_DIR / f"{name}.toml",
                           overrides=[f"simulation.stop={RECORD_STOP}"], fmu_dir=fmu_dir)
        master, fmus = master_for(sc)
        try:
            result = master.run(catch_signals=False)
        finally:
            fmus.close()
        assert result.status == "completed", result.message
        cols = {c: i for i, c in enumerate(result.columns)}
        feeds = []  # (result column, plant input)
        for c in sc.connections:
            if c.to.startswith("plant.") and c.from_ in cols:
                feeds.append((c.from_, c.to.removeprefix("plant.")))
            elif c.to.startswith("plant.") and f"{c.from_}[1]" in cols:
                i = 1
                while f"{c.from_}[{i}]" in cols:
                    feeds.append((f"{c.from_}[{i}]", f"{c.to.removeprefix('plant.')}[{i}]"))
                    i += 1
        assert feeds, f"{name}: no recorded plant input"
        rows = [{inp: float(result.values[k, cols[col]]) for col, inp in feeds}
                for k in range(result.n_rows)]
        start = dict(sc.components["plant"].start)
        out[name] = (start, sc.simulation.step, rows)
    return out


def _pair(kinds, **start):
    return [Instance(kinds[k], name=k, start_values=start) for k in ("python", "native")]


def _values(inst):
    return np.concatenate([np.atleast_1d(inst.get(o)) for o in OUTPUTS])


def _assert_close(py, nat, where):
    tol = RTOL * np.abs(py) + FLOOR
    bad = ~(np.abs(nat - py) <= tol)
    assert not bad.any(), (f"{where}: output {int(np.flatnonzero(bad)[0])} native "
                           f"{nat[bad][0]!r}, python {py[bad][0]!r}")


def _drive(kinds, start, h, rows):
    """Both kinds through the input rows; returns the largest relative difference."""
    pair = _pair(kinds, **start)
    try:
        worst = 0.0
        for k, row in enumerate(rows):
            a, b = _values(pair[0]), _values(pair[1])
            _assert_close(a, b, f"step {k}")
            worst = max(worst, float(np.max(np.abs(b - a) / np.maximum(np.abs(a), FLOOR))))
            for inst in pair:
                inst.step(h, row)
        return worst
    finally:
        free_all(pair)


@pytest.mark.parametrize("name", ["remus6dof_depth_heading", "paper_diving",
                                  "paper_steering_current"])
def test_recorded_closed_loop_inputs_give_the_python_numbers(remus_plant_kinds,
                                                             remus_plant_recorded, name):
    start, h, rows = remus_plant_recorded[name]
    worst = _drive(remus_plant_kinds, start, h, rows)
    assert worst <= RTOL


def _off_nominal(n=300, lag=True):
    rows = []
    for k in range(n):
        t = 0.01 * k
        rows.append({"rudder": 0.3 * math.sin(0.7 * t), "stern_plane": -0.3 * math.cos(0.4 * t),
                     "propeller_rpm": 1500.0 + 900.0 * math.sin(0.9 * t),
                     "tau_ext": [5 * math.sin(t), 2.0, -3 * math.cos(t), 0.1, 1.5 * math.sin(2 * t),
                                 -0.8],
                     "current_ned": [0.3 * math.cos(0.1 * t), -0.2, 0.05]})
    return rows


CASES = {
    "6dof_default": {},
    "6dof_printed_substeps": {"parameter_set": "prestero2001_printed", "substeps": 4},
    "6dof_no_lag_through_water": {"fin_time_constant": 0.0, "prop_time_constant": 0.0,
                                  "nu0_through_water": True, "nu0": [1.5, 0.1, 0, 0, 0, 0.05],
                                  "eta0": [0, 0, 5, 0.1, -0.2, 2.0]},
    # every offset nonzero: M is one 6 x 6 block (numpy's inverse may differ by ulps)
    "6dof_offsets_override": {"x_g": 0.01, "y_g": 0.003, "x_b": 0.002, "y_b": -0.001,
                              "z_b": 0.004, "thrust_limit": 5.0, "fin_limit": 0.2},
    "paper_diving_printed": {"dynamics": "paper_diving", "parameter_set": "prestero2001_printed",
                             "u_nominal": 2.0, "substeps": 2, "eta0": [0, 0, 1, 0, 0.2, 0]},
    "paper_steering": {"dynamics": "paper_steering", "nu0": [0.5, 0.1, 0, 0, 0, 0],
                       "nu0_through_water": True},
    "paper_steering_override": {"dynamics": "paper_steering", "Y_uv": -30.0, "m": 40.0},
}


@SAME_BLAS
@pytest.mark.parametrize("name", ["remus6dof_depth_heading", "paper_diving"])
def test_recorded_inputs_give_the_python_numbers_bit_for_bit(remus_plant_kinds,
                                                            remus_plant_recorded, name):
    """Same operations in the same order: not a single bit differs (J(eta) nu summed as
    numpy's BLAS kernel sums it, M^-1 as its dgesv computes it)."""
    start, h, rows = remus_plant_recorded[name]
    assert _drive(remus_plant_kinds, start, h, rows[:600]) == 0.0


@SAME_BLAS
def test_a_full_mass_matrix_block_gives_the_python_numbers_bit_for_bit(remus_plant_kinds):
    """Every offset nonzero couples M into one 6 x 6 block (numpy inverts it with LAPACK)."""
    assert _drive(remus_plant_kinds, CASES["6dof_offsets_override"], 0.01, _off_nominal()) == 0.0


@pytest.fixture(scope="module")
def small_inverse_lib(tmp_path_factory):
    cc = shutil.which("gcc") or shutil.which("cc")
    cmd = [cc] if cc else [sys.executable, "-m", "ziglang", "cc"]
    so = tmp_path_factory.mktemp("small_inverse") / "libsmall_inverse.so"
    subprocess.run([*cmd, "-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-fPIC",
                    "-ffp-contract=off", "-shared", str(SRC / "small_inverse.c"), "-o", str(so),
                    "-lm"], check=True, capture_output=True, text=True)
    return ctypes.CDLL(str(so))


def _c_inverse(lib, a):
    n = a.shape[0]
    m, out = np.zeros((6, 6)), np.zeros((6, 6))
    m[:n, :n] = a
    status = lib.small_inverse(n, m.ctypes.data_as(ctypes.c_void_p),
                               out.ctypes.data_as(ctypes.c_void_p))
    return status, out[:n, :n]


@SAME_BLAS
@pytest.mark.parametrize("n", range(1, 7))
def test_small_inverse_is_numpys_inverse_bit_for_bit(small_inverse_lib, n):
    rng = np.random.default_rng(n)
    for k in range(400):
        a = rng.standard_normal((n, n)) * rng.choice([1e-3, 1.0, 30.0], size=(n, n))
        if k % 3 == 0:
            a[rng.random((n, n)) < 0.3] = 0.0  # structural zeros, some singular
        try:
            want = np.linalg.inv(a)
        except np.linalg.LinAlgError:
            assert _c_inverse(small_inverse_lib, a)[0] == 1
            continue
        status, got = _c_inverse(small_inverse_lib, a)
        assert status == 0
        np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("case", list(CASES))
def test_off_nominal_inputs_give_the_python_numbers(remus_plant_kinds, case):
    assert _drive(remus_plant_kinds, CASES[case], 0.01, _off_nominal()) <= RTOL


def test_a_scenario_parameter_file_reaches_the_native_coefficients(remus_plant_kinds,
                                                                   remus_plant_scenario_fmus,
                                                                   tmp_path):
    """The scenario key parameter_file sets the coefficient parameters: both kinds take them
    (a run that differs from the default set's)."""
    text = (DATA_DIR / "prestero2001.toml").read_text()
    text = text.replace("value = -131.0,", "value = -400.0,").replace("value = 30.48,",
                                                                       "value = 31.5,")
    (tmp_path / "mine.toml").write_text(text)
    scenario = tmp_path / "s.toml"
    scenario.write_text((SHIPPED_DIR / "remus6dof_depth_heading.toml").read_text())
    sc = load_scenario(scenario, overrides=[f"plant.parameter_file={tmp_path / 'mine.toml'}"],
                       fmu_dir=remus_plant_scenario_fmus)
    start = dict(sc.binding.starts["plant"])  # the scalar start values the master sets
    assert start["m"] == 31.5 and start["Y_vabsv"] == -400.0
    rows = _off_nominal(150)
    assert _drive(remus_plant_kinds, start, 0.01, rows) <= RTOL
    own = Instance(remus_plant_kinds["native"], start_values=start)
    dflt = Instance(remus_plant_kinds["native"])
    try:
        for inst in (own, dflt):
            inst.run(50, 0.01, rows[0])
        assert not np.array_equal(_values(own), _values(dflt))
    finally:
        free_all([own, dflt])


def test_parameter_set_changes_the_numbers_in_both_kinds(remus_plant_kinds):
    """The printed set's run differs from the default's: parameter_set reaches the C."""
    runs = []
    for ps in ("prestero2001", "prestero2001_printed"):
        nat = Instance(remus_plant_kinds["native"], start_values={"parameter_set": ps,
                                                                  "nu0": [1.5, 0.3, 0, 0, 0, 0.2]})
        try:
            nat.run(100, 0.01)
            runs.append(_values(nat))
        finally:
            nat.free()
    assert not np.array_equal(runs[0], runs[1])


def _exit_init_message(path, **start):
    inst = Instance(path, start_values=start, initialize=False)
    try:
        inst.slave.setupExperiment(startTime=0.0)
        inst.set(**start)
        inst.slave.enterInitializationMode()
        try:
            inst.slave.exitInitializationMode()
        except FMICallException:
            pass
        assert all(math.isnan(x) for x in np.atleast_1d(inst.get("eta")))  # failed: NaN outputs
        return inst.log_text()
    finally:
        inst.free()


@pytest.mark.parametrize("start", [
    {"m": 0.0},
    {"fin_limit": 0.0, "rpm_nominal": 0.0},
    {"eta0": [0, 0, 0, 0, 1.56, 0]},
    {"dynamics": "paper_steering", "X_udot": 30.48},
], ids=["m_zero", "two_problems", "pitch_singular", "steering_zero_mass"])
def test_parameter_problems_refused_with_the_python_message(remus_plant_kinds, start):
    py = _exit_init_message(remus_plant_kinds["python"], **start)
    nat = _exit_init_message(remus_plant_kinds["native"], **start)
    assert "initialization failed" in nat
    assert nat.strip().splitlines()[-1].endswith(py.strip().splitlines()[-1].split(
        "initialization failed: ", 1)[1])


def _discard(path, start, inputs, steps):
    inst = Instance(path, start_values=start)
    try:
        before = _values(inst)
        for _ in range(steps):
            try:
                inst.slave.doStep(currentCommunicationPoint=inst.t, communicationStepSize=0.1)
            except FMICallException:
                return inst.log_text().strip().splitlines()[-1], before, _values(inst)
            before = _values(inst)
            inst.t += 0.1
            inst.set(**inputs)
        pytest.fail("no step was discarded")
    finally:
        inst.free()


@pytest.mark.parametrize("start, inputs", [
    ({"divergence_limit": 2.0, "nu0": [1.9, 0, 0, 0, 0, 0]}, {"propeller_rpm": 3000.0}),
    ({"dynamics": "paper_diving"}, {"tau_ext": [0, 0, 1e200, 0, 1e200, 0]}),
    ({"dynamics": "paper_steering", "divergence_limit": 1.0}, {"tau_ext": [500, 0, 0, 0, 0, 0]}),
    ({}, {"tau_ext": [0, 0, 0, 0, 1e150, 0]}),
], ids=["6dof_divergence_limit", "diving_non_finite", "steering_divergence", "6dof_pitch"])
def test_a_diverged_step_is_discarded_with_the_python_message(remus_plant_kinds, start, inputs):
    inst_inputs = dict(inputs)
    py_msg, _, _ = _discard(remus_plant_kinds["python"], start, inst_inputs, 40)
    nat_msg, before, after = _discard(remus_plant_kinds["native"], start, inst_inputs, 40)
    assert nat_msg.endswith(py_msg.split("discarded: ", 1)[1]), (nat_msg, py_msg)
    np.testing.assert_array_equal(after, before)  # nothing changed
