"""The native RemusFossenPlant against the python kind: same outputs at every step.

Both kinds are built once per session; both are instantiated with the same parameters and
driven with the same inputs: the plant's inputs of a python-kind closed-loop run of a
shipped scenario (remus6dof_depth_heading_fossen, the RBF-SMC controller flying a depth
and heading step through a current), and off-nominal sequences that reach each branch of
the right-hand side (clipped commands, flow from astern, no flow at all, the exact
cross-flow integral, station sums above the tabulated count, a CG off the centre line,
RK4 substeps). Parameter errors must be refused at fmi2ExitInitializationMode with the
python kind's message, and a diverged step discarded with the state kept.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from remus_cosim.fmus.build import build_fmu
from remus_cosim.fmus.native.build import build_native_fmu, compiler_available
from remus_cosim.fmus.testing import Instance
from remus_cosim.runner.run import run_scenario
from remus_cosim.scenarios.schema import load_scenario

pytestmark = pytest.mark.fmu

MODEL = "RemusFossenPlant"
SCENARIO = Path(__file__).resolve().parents[3] / "scenarios" / "remus6dof_depth_heading_fossen.toml"
RECORD_STOP = 40.0  # s of the closed loop recorded (4000 steps of 0.01 s)
RTOL = 1e-9
ATOL = 1e-12  # floor for values that pass through zero (body rates, eta_dot)
INPUTS = ("rudder", "stern_plane", "propeller_rpm", "tau_ext", "current_ned")


@pytest.fixture(scope="module")
def fossen_kinds(tmp_path_factory):
    """{"python": path, "native": path} of RemusFossenPlant, built once for this module."""
    cc = None if compiler_available(None) is None else "gcc"
    if compiler_available(cc) is not None:
        pytest.skip(f"no C compiler: {compiler_available(cc)}")
    root = tmp_path_factory.mktemp("fossen_kinds")
    return {"python": build_fmu(MODEL, root / "python"),
            "native": build_native_fmu(MODEL, root / "native", cc=cc)}


@pytest.fixture(scope="module")
def fossen_recording(tmp_path_factory, fossen_kinds):
    """(plant start values, connections, rows) of a python-kind run of the shipped scenario."""
    root = tmp_path_factory.mktemp("fossen_recording")
    fmu_dir = root / "fmus"
    fmu_dir.mkdir()
    shutil.copy(fossen_kinds["python"], fmu_dir / f"{MODEL}.fmu")
    for other in ("RbfSmcController", "Reference"):
        build_fmu(other, fmu_dir)
    sc = load_scenario(SCENARIO, overrides=[f"simulation.stop={RECORD_STOP!r}"],
                       fmu_dir=fmu_dir)
    run_scenario(sc, root / "run", progress=False, plots=False)
    meta = json.loads((root / "run" / "run.json").read_text())
    assert meta["status"] == "completed", meta["message"]
    content = meta["scenario_content"]
    plant = content["components"]["plant"]
    with open(root / "run" / "results.csv", newline="") as f:
        rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]
    return plant["start"], content["connections"], rows


def pair(kinds, start: dict) -> tuple[Instance, Instance]:
    return (Instance(kinds["python"], "py", start_values=start),
            Instance(kinds["native"], "c", start_values=start))


def assert_same(py: Instance, c: Instance, where: str) -> None:
    a, b = py.outputs(), c.outputs()
    assert a.keys() == b.keys()
    for k, x in a.items():
        y = b[k]
        assert abs(x - y) <= RTOL * abs(x) + ATOL, f"{where}: {k} python {x!r} native {y!r}"


def drive(kinds, start: dict, inputs: list[dict], h: float) -> None:
    """Step both kinds through ``inputs``; every output compared after every step."""
    py, c = pair(kinds, start)
    try:
        assert_same(py, c, "after initialization")
        for k, u in enumerate(inputs):
            py.step(h, u)
            c.step(h, u)
            assert_same(py, c, f"step {k} (t = {py.t:.4g})")
    finally:
        py.free()
        c.free()


def recorded_inputs(rows: list[dict], connections: list[dict]) -> list[dict]:
    """The plant's inputs at each step: its connected sources at the step's start (Jacobi)."""
    wired = [(c["to"].split(".", 1)[1], c["from"]) for c in connections
             if c["to"].startswith("plant.")]
    assert wired, "the recorded run drives no plant input"
    out = []
    for r in rows[:-1]:
        u = {}
        for port, source in wired:
            if source in r:
                u[port] = r[source]
            else:  # a vector: source[1], source[2], ...
                u[port] = [r[f"{source}[{i}]"] for i in range(1, 7) if f"{source}[{i}]" in r]
        out.append(u)
    return out


def test_closed_loop_recording_gives_the_same_trajectory(fossen_kinds, fossen_recording):
    start, connections, rows = fossen_recording
    inputs = recorded_inputs(rows, connections)
    assert len(inputs) == round(RECORD_STOP / 0.01)
    py, c = pair(fossen_kinds, start)
    try:
        for k, u in enumerate(inputs):
            py.step(0.01, u)
            c.step(0.01, u)
            assert_same(py, c, f"step {k}")
            # the python kind replays its own closed-loop run: the inputs are the run's
            rec = rows[k + 1]
            for name in ("eta[3]", "eta[6]", "nu[1]"):
                assert py.get(name) == rec[f"plant.{name}"], (k, name)
        # the run dived and turned: the comparison covered a manoeuvre, not a rest state
        assert c.get("eta[3]") > start["eta0"][2] + 3.0
        assert abs(c.get("eta[6]")) > 0.3
    finally:
        py.free()
        c.free()


def off_nominal_inputs(n: int, seed: int, rpm_mean: float = 1200.0) -> list[dict]:
    """Commands beyond the limits (clipped), external forces, a 3-D current."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        out.append({"rudder": 0.5 * math.sin(0.02 * k) + 0.05 * rng.standard_normal(),
                    "stern_plane": 0.4 * math.cos(0.017 * k),
                    "propeller_rpm": rpm_mean + 900.0 * math.sin(0.011 * k),
                    "tau_ext": (rng.standard_normal(6) * [5, 5, 5, 0.5, 0.5, 0.5]).tolist(),
                    "current_ned": [0.4 * math.cos(0.003 * k), -0.3, 0.05]})
    return out


CASES = {
    # name: (parameters and start values, rpm mean)
    "defaults": ({"eta0": [0, 0, 5, 0, 0, 0], "nu0": [1.5, 0, 0, 0, 0, 0]}, 1200.0),
    "exact_crossflow_integral": ({"crossflow_strips": 0, "nu0": [1.0, 0.2, 0, 0, 0, 0.1]},
                                 1200.0),
    "odd_station_count": ({"crossflow_strips": 7, "nu0": [1.0, 0.3, 0, 0, 0, -0.2]}, 1200.0),
    # above the tabulated count: the prefix sums are formed when needed
    "many_stations": ({"crossflow_strips": 301, "nu0": [1.0, 0.3, 0, 0, 0, 0.2]}, 1200.0),
    # a CG off the centre line: the full inverse mass matrix, no sparsity pattern
    "cg_off_centre_line": ({"x_g": 0.01, "y_g": -0.004, "z_b": -0.005,
                            "eta0": [0, 0, 5, 0.1, 0.05, 1.0]}, 1200.0),
    "through_water_substeps": ({"nu0_through_water": True, "substeps": 4,
                                "nu0": [1.2, 0, 0, 0, 0, 0], "current_ned": [0.3, -0.2, 0.0],
                                "eta0": [0, 0, 5, 0, 0.1, 0.7]}, 1200.0),
    # the propeller clipped at 0 rpm much of the time: a current from ahead pushes the
    # vehicle astern (u_r < 0, the mirrored lifting body)
    "flow_from_astern": ({"nu0": [-0.5, 0, 0, 0, 0, 0]}, -200.0),
    "other_coefficients": ({"rho": 1000.0, "T_yaw": 2.0, "zeta_roll": 0.0, "damping_fade": 0.0,
                            "KT_0": 0.3, "rpm_min": 100.0, "fin_limit_deg": 25.0,
                            "thrust_deduction": 0.0, "CL_stern_plane": 0.9}, 1200.0),
}


@pytest.mark.parametrize("case", list(CASES))
def test_off_nominal_inputs_give_the_same_outputs(fossen_kinds, case):
    start, rpm = CASES[case]
    drive(fossen_kinds, start, off_nominal_inputs(400, seed=len(case), rpm_mean=rpm), h=0.05)


def test_no_flow_and_straight_flight_take_their_own_branches(fossen_kinds):
    """At rest (U_r = 0: drag only, no lift angle) and with r == 0 exactly (station j = 0)."""
    at_rest = [{"propeller_rpm": 0.0}] * 20
    drive(fossen_kinds, {}, at_rest, h=0.05)
    straight = [{"propeller_rpm": 1500.0}] * 100
    drive(fossen_kinds, {"nu0": [1.0, 0, 0, 0, 0, 0]}, straight, h=0.05)


def init_messages(kinds, start: dict) -> dict[str, str]:
    """Each kind's error at fmi2ExitInitializationMode; its outputs NaN, its steps refused.

    (The python kind's fmi2ExitInitializationMode returns fmi2OK after logging the error at
    fmi2Error, see fmus/base.py; the status itself is the framework's, not compared here.)"""
    out = {}
    for kind, path in kinds.items():
        inst = Instance(path, kind, initialize=False)
        try:
            inst.slave.setupExperiment(startTime=0.0)
            inst.set(**start)
            inst.slave.enterInitializationMode()
            try:
                inst.slave.exitInitializationMode()
            except FMICallException as exc:
                assert exc.status == 3  # fmi2Error
            assert all(math.isnan(y) for y in inst.outputs().values()), kind
            errors = [m for status, _, m in inst.messages if status == 3]
            assert len(errors) == 1, (kind, inst.messages)
            assert errors[0].startswith(f"{kind}: initialization failed: "), errors[0]
            with pytest.raises(FMICallException) as refused:
                inst.slave.doStep(0.0, 0.05)
            assert refused.value.status in (2, 3), kind  # fmi2Discard / fmi2Error
            out[kind] = errors[0]
        finally:
            inst.free()
    return out


@pytest.mark.parametrize("start,expected", [
    ({"diameter": 1.6}, "diameter: must be < length for a prolate spheroid, got 1.6 >= 1.6"),
    ({"rho": -1.0}, "rho: must be > 0, got -1.0"),
    ({"thrust_deduction": 1.0}, "thrust_deduction: must be in [0, 1), got 1.0"),
    ({"rpm_min": 1600.5}, "rpm_min: must be <= rpm_max, got 1600.5 > 1525.0"),
    ({"z_g": 0.0}, "z_g: the CG must lie below the CB (z_g > z_b) for the roll and pitch "
                   "natural frequencies, got z_g=0.0, z_b=0.0"),
    ({"T_yaw": 0.0, "zeta_pitch": -0.5},
     "T_yaw: must be > 0, got 0.0; zeta_pitch: must be >= 0, got -0.5"),
    ({"eta0": [0, 0, 0, 0, math.pi / 2, 0]}, "eta0[4] (theta) at +/-90 deg"),
])
def test_parameter_errors_are_refused_with_the_python_kinds_message(fossen_kinds, start,
                                                                     expected):
    logs = init_messages(fossen_kinds, start)
    for kind, text in logs.items():
        assert expected in text, f"{kind}: {text}"


def discard_message(inst: Instance, h: float, u: dict) -> str:
    with pytest.raises(Exception) as exc:
        inst.step(h, u)
    assert getattr(exc.value, "status", None) == 2, inst.log_text()  # fmi2Discard
    text = inst.messages[-1][2]
    prefix = f"{inst.slave.instanceName}: "
    assert text.startswith(prefix), text
    return text[len(prefix):]


@pytest.mark.parametrize("start,h,u,expected", [
    # a substep beyond 2.5 times the 0.1 s fin lag
    ({}, 0.5, {"propeller_rpm": 1000.0},
     "substep h/substeps = 0.5 s exceeds 0.25 s (RK4 would be unstable on the 0.1 s actuator "
     "lag); raise substeps to at least 2"),
    # a force no vehicle survives: the state leaves the floats, caught where Python raises
    # (math.ceil of the cross-flow station index of a NaN flow) or after the step
    ({}, 0.05, {"tau_ext": [1e308, 0, 0, 0, 0, 0]}, "failed: cannot convert float NaN to integer"),
    ({"crossflow_strips": 0}, 0.05, {"tau_ext": [1e308, 0, 0, 0, 0, 0]},
     "state diverged at t = 0.05 (non-finite entries [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11]) "
     "over a step of 0.05 s"),
    ({"divergence_limit": 1.0, "nu0": [0.99, 0, 0, 0, 0, 0]}, 0.05,
     {"tau_ext": [500.0, 0, 0, 0, 0, 0]}, "nu[1] = "),
])
def test_a_diverged_step_is_discarded_and_the_state_kept(fossen_kinds, start, h, u, expected):
    py, c = pair(fossen_kinds, start)
    try:
        ok = {"propeller_rpm": 1000.0, "rudder": 0.1}
        for inst in (py, c):
            inst.step(0.05, ok)
        mp, mc = discard_message(py, h, u), discard_message(c, h, u)
        assert expected in mp and expected in mc, (mp, mc)
        assert mc == mp
        # nothing changed: the next good step agrees with the python kind's
        for inst in (py, c):
            inst.set(tau_ext=[0.0] * 6)
            inst.step(0.05, ok)
        assert_same(py, c, "after the discarded step")
    finally:
        py.free()
        c.free()


def test_the_comparison_catches_a_diameter_changed_by_1e_8(fossen_kinds):
    """The tolerance is tight enough to see a parameter change far below any physical one."""
    inputs = off_nominal_inputs(200, seed=3)
    py = Instance(fossen_kinds["python"], "py", start_values={})
    c = Instance(fossen_kinds["native"], "c",
                 start_values={"diameter": 0.19 * (1 + 1e-8)})
    try:
        with pytest.raises(AssertionError):
            for u in inputs:
                py.step(0.05, u)
                c.step(0.05, u)
                assert_same(py, c, "perturbed")
    finally:
        py.free()
        c.free()


def _fma(a: float, b: float, c: float) -> float:
    """a * b + c rounded once (math.fma needs Python 3.13)."""
    return float(Fraction(a) * Fraction(b) + Fraction(c))


def numpy_blas_is_the_mirrored_one() -> bool:
    """numpy's 3x3 ``A @ x`` rounds as the OpenBLAS Haswell kernel the C mirrors.

    The C writes numpy's products (the outputs' rotations, H^T M H, np.linalg.inv) in the
    order and with the fused steps of numpy's OpenBLAS on x86-64; another BLAS or kernel
    agrees to rounding only (the 1e-9 tests above), not bit for bit."""
    rng = np.random.default_rng(1)
    for _ in range(100):
        A, x = rng.standard_normal((3, 3)), rng.standard_normal(3)
        want = [_fma(A[i, 2], x[2], _fma(A[i, 0], x[0], A[i, 1] * x[1])) for i in range(3)]
        if (A @ x).tolist() != want:
            return False
    return True


def test_bit_for_bit_where_numpy_runs_the_mirrored_kernels(fossen_kinds, fossen_recording):
    """Every output identical on the recording and with a CG off the centre line (the full
    inverse mass matrix): a right-looking LU, or a division where OpenBLAS multiplies by the
    reciprocal, changes the last bits of M^-1 and shows here, not at 1e-9."""
    if not numpy_blas_is_the_mirrored_one():
        pytest.skip("numpy's BLAS rounds 3x3 products differently from the mirrored kernels")
    start, connections, rows = fossen_recording
    runs = [(start, recorded_inputs(rows, connections), 0.01),
            (CASES["cg_off_centre_line"][0], off_nominal_inputs(400, seed=9), 0.05)]
    for start_values, inputs, h in runs:
        py, c = pair(fossen_kinds, start_values)
        try:
            for k, u in enumerate(inputs):
                py.step(h, u)
                c.step(h, u)
                a, b = py.outputs(), c.outputs()
                assert a == b, (k, {n: (a[n], b[n]) for n in a if a[n] != b[n]})
        finally:
            py.free()
            c.free()
