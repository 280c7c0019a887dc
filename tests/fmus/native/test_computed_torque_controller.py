"""The native ComputedTorqueController (fmus/native/models/computed_torque_controller.c) equals
the python kind.

Both kinds are built once per session and driven with the same inputs: recorded from real
closed loops of shipped scenarios flown by computed torque (paper_steering, paper_diving, and
the 6-DOF depth/heading manoeuvre with the controller swapped to auv_6dof computed torque),
and off nominal (reference jumps, noise, a water speed apart from nu[1], random inputs).
Every mode and parameter_set item, the presets and explicit gains, e_max, tau_max, both
surge_speed items, the depth loop and allocation parameters; the outputs must agree within
1e-9 relative at every step. Parameter problems are refused at fmi2ExitInitializationMode
with the python kind's words, a non-finite step is discarded, and the nominal 6-DOF model's
Euler singularity fails the step as in the python kind.
"""

from __future__ import annotations

import numpy as np
import pytest

from .controller_twins import (
    assert_same_trajectories,
    assert_twins,
    build_twins,
    closed_loops,
    drive,
    outputs_in_initialization_mode,
    record_inputs,
    state_replay,
)

pytestmark = pytest.mark.fmu

MODEL = "ComputedTorqueController"
STOP = 15.0  # s of each recorded closed loop (1501 steps)
SETS = ("prestero2001", "prestero2001_printed")


@pytest.fixture(scope="module")
def ct_twins(tmp_path_factory):
    out = tmp_path_factory.mktemp("ct_twins")
    return build_twins(MODEL, out, recording=("RemusPlant", "Reference"))


@pytest.fixture(scope="module")
def ct_recorded(ct_twins, tmp_path_factory):
    """mode -> (inputs, start values) of a python-kind closed loop flown by computed torque."""
    tmp = tmp_path_factory.mktemp("ct_recorded")
    d = ct_twins["dir"]
    return {
        "paper_steering": record_inputs("paper_steering_computed_torque.toml", d, tmp, STOP),
        "paper_diving": record_inputs("paper_diving_computed_torque.toml", d, tmp, STOP),
        "auv_6dof": record_inputs("remus6dof_depth_heading_pid.toml", d, tmp, STOP,
                                  overrides=(f"controller.fmu={MODEL}",)),
    }


def _twins(ct_twins, start, rows, what):
    py = drive(ct_twins["python"], start, rows)
    nat = drive(ct_twins["native"], start, rows)
    return py, nat, assert_twins(py, nat, what)


@pytest.mark.parametrize("mode", ["paper_steering", "paper_diving", "auv_6dof"])
@pytest.mark.parametrize("parameter_set", SETS)
def test_recorded_closed_loop(ct_twins, ct_recorded, mode, parameter_set):
    rows, start = ct_recorded[mode]
    start = {**start, "mode": mode, "parameter_set": parameter_set}
    py, nat, worst = _twins(ct_twins, start, rows, f"{mode} {parameter_set}")
    assert py.status == ["ok"] * (len(rows) - 1)
    f_hat = py.outputs[:, [py.output_names.index(f"f_hat[{i}]") for i in range(1, 7)]]
    assert np.ptp(f_hat, axis=0).max() > 0.1  # the model term moves over the run
    assert worst < 1e-12  # the same operations in the same order: bit for bit, in fact


def test_parameter_sets_differ(ct_twins, ct_recorded):
    """The printed set's nominal model is another model (Y_vabsv, M_qabsq), in both kinds."""
    for mode in ("paper_steering", "paper_diving", "auv_6dof"):
        rows, start = ct_recorded[mode]
        for kind in ("python", "native"):
            a = drive(ct_twins[kind], {**start, "parameter_set": SETS[0]}, rows[:400]).outputs
            b = drive(ct_twins[kind], {**start, "parameter_set": SETS[1]}, rows[:400]).outputs
            assert not np.array_equal(a, b), (mode, kind)


OPTIONS = {
    "steering_gains_tau_max": ("paper_steering", {"Kp": [9, 1, 1, 1, 1, 1],
                                                  "Kd": [0, 3, 1, 1, 1, 1],
                                                  "tau_max": [20, 0, 0, 0, 0, 0]}),
    "diving_e_max": ("paper_diving", {"e_max": [-1, -1, 0.3, -1, 0.05, -1],
                                      "tau_max": [0, 0, 0, 0, 8, 0]}),
    "diving_printed_gains": ("paper_diving", {"parameter_set": "prestero2001_printed",
                                              "Kp": [1, 1, 16, 1, 1, 1],
                                              "Kd": [1, 1, 8, 1, 0, 1]}),
    "auv_water": ("auv_6dof", {"surge_speed": "water"}),
    "auv_no_clip_tau_max": ("auv_6dof", {"e_max": [0, 0, 0, 0, 0, 0],
                                         "tau_max": [3, 0, 0, 0, 2, 0.8]}),
    "auv_depth_loop": ("auv_6dof", {"depth_lookahead": 2.0, "depth_theta_max": 0.15,
                                    "depth_ki": 0.2}),
    "auv_alloc": ("auv_6dof", {"alloc_rpm_min": -1000.0, "alloc_u_min": 1.0,
                               "alloc_fin_limit": 0.12, "alloc_X_prop_nominal": 4.5,
                               "alloc_M_uuds": -7.0, "alloc_N_uudr": -5.0,
                               "alloc_rpm_max": 1700.0}),
    "auv_printed_gains": ("auv_6dof", {"parameter_set": "prestero2001_printed",
                                       "Kp": [1.0, 0, 0, 0, 3.0, 1.5],
                                       "Kd": [0, 0, 0, 0, 0, 2.5]}),
}


def _off_nominal(rows: np.ndarray, seed: int) -> np.ndarray:
    """The recorded inputs with jumps of the reference and noisy measurements (the limits
    act), and a water speed apart from nu[1]."""
    rng = np.random.default_rng(seed)
    out = rows.copy()
    n = len(out)
    out[:, 18:24] += np.where(np.arange(n)[:, None] % 400 < 200, 2.0, -1.5) * \
        np.array([1, 1, 3, 0, 0.2, 1.0])
    out[:, 0:18] += rng.normal(0.0, 0.02, (n, 18))
    out[:, 30:36] += rng.normal(0.0, 0.05, (n, 6))  # eta_d_ddot
    out[:, 37] = out[:, 12] - 0.3 + rng.normal(0.0, 0.01, n)  # u_water
    return out


@pytest.mark.parametrize("case", sorted(OPTIONS))
def test_options_off_nominal(ct_twins, ct_recorded, case):
    mode, extra = OPTIONS[case]
    rows, start = ct_recorded[mode]
    rows = _off_nominal(rows[:800], seed=len(case))
    py, nat, _ = _twins(ct_twins, {**start, "mode": mode, **extra}, rows, case)
    assert py.status == ["ok"] * (len(rows) - 1)


def test_options_take_effect(ct_twins, ct_recorded):
    rows, start = ct_recorded["auv_6dof"]
    rows = _off_nominal(rows[:300], seed=3)
    for kind in ("python", "native"):
        base = drive(ct_twins[kind], {**start, "mode": "auv_6dof"}, rows).outputs
        for case in ("auv_water", "auv_no_clip_tau_max", "auv_depth_loop", "auv_alloc"):
            _, extra = OPTIONS[case]
            other = drive(ct_twins[kind], {**start, "mode": "auv_6dof", **extra}, rows).outputs
            assert not np.array_equal(base, other), (kind, case)


def test_random_inputs_every_mode(ct_twins):
    rng = np.random.default_rng(11)
    for mode in ("paper_steering", "paper_diving", "auv_6dof"):
        rows = rng.normal(0.0, 0.4, (300, 38))
        rows[:, 12] += 1.5  # nu[1]
        rows[:, 36] += 1.5  # u_d
        _twins(ct_twins, {"mode": mode, "tau_max": [60, 60, 60, 60, 60, 60]}, rows, mode)


ERRORS = [
    ({"mode": "paper_diving", "Kp": [-1, -1, -0.5, -1, -1, -1]},
     "parameter Kp[3] = -0.5 is negative (use -1.0 for the mode preset)"),
    ({"mode": "auv_6dof", "Kd": [-1, -1, -1, -1, -0.25, -1]}, "parameter Kd[5] = -0.25"),
    ({"mode": "auv_6dof", "e_max": [-1, -1, -1, -1, -1, -0.5]},
     "parameter e_max[6] = -0.5 is negative (-1: preset, 0: no clip)"),
    # the common options are checked before the gains, as the python kind builds them
    ({"alloc_M_uuds": 1.0, "Kp": [-1, -1, -0.5, -1, -1, -1]}, "M_uuds=1.0"),
    ({"depth_theta_max": 0.0}, "DepthToPitch.theta_max must be a positive number, got 0.0"),
]


@pytest.mark.parametrize("start,words", ERRORS, ids=[w.split(" ")[-1] for _, w in ERRORS])
def test_parameter_errors(ct_twins, start, words):
    rows = np.zeros((2, 38))
    py = drive(ct_twins["python"], start, rows)
    nat = drive(ct_twins["native"], start, rows)
    assert not nat.init_ok
    assert np.isnan(py.outputs[0]).all() or not py.init_ok

    def failed(d):
        return [m for m in d.messages if m.startswith("controller: initialization failed")]
    assert any(words in m for m in failed(nat)), nat.messages
    assert failed(nat) == failed(py)


def test_euler_singularity(ct_twins, ct_recorded):
    """auv_6dof near theta = 90 deg: the nominal model's kinematics are refused, at
    initialisation and in a step, with the python kind's words."""
    rows, start = ct_recorded["auv_6dof"]
    start = {**start, "mode": "auv_6dof"}
    rows = rows[:20].copy()
    rows[10, 4] = 1.56  # eta[5] = theta, 89.4 deg
    py = drive(ct_twins["python"], start, rows)
    nat = drive(ct_twins["native"], start, rows)
    # the step is refused (fmi2Discard, logged as an error) and the next ones go on
    # the same step refused: fmi2Discard natively, fmi2Error from the python kind's guard
    assert nat.status == ["ok"] * 10 + ["discard"] + ["ok"] * 8
    assert py.status == ["ok"] * 10 + ["error"] + ["ok"] * 8
    assert np.array_equal(nat.outputs[11], nat.outputs[10])
    py.status = list(nat.status)  # the statuses are checked above; the values next
    assert_twins(py, nat, "singular step")

    def singular(d):
        return [m for m in d.messages if "ZYX Euler angles are singular" in m]
    assert singular(nat) and singular(nat)[0] == singular(py)[0]
    assert "step at t = 0.1 failed: EulerSingularityError('pitch theta = 89.381 deg" \
        in singular(nat)[0]
    at_start = rows[10:12]
    py = drive(ct_twins["python"], start, at_start)
    nat = drive(ct_twins["native"], start, at_start)
    assert not nat.init_ok and singular(nat) == singular(py)[:1]


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
@pytest.mark.filterwarnings("ignore:invalid value encountered:RuntimeWarning")
def test_non_finite_step_is_discarded(ct_twins, ct_recorded):
    rows, start = ct_recorded["paper_diving"]
    rows = rows[:60].copy()
    rows[30, 32] = 1e308  # eta_d_ddot[3]: a finite input, M J^-1 a overflows
    py, nat, _ = _twins(ct_twins, start, rows, "discard")
    assert nat.status[30] == "discard" and nat.status.count("discard") == 1
    assert any("discarded: controller output or state became non-finite" in m
               for m in nat.messages), nat.messages
    assert np.array_equal(nat.outputs[31], nat.outputs[30])
    assert np.isfinite(nat.outputs[32:]).all()


def test_closed_loop_trajectories(tmp_path, ct_twins):
    """The 6-DOF depth/heading manoeuvre flown by either kind of the controller (plant and
    reference the python kind): the same trajectories, step for step."""
    scenario, overrides = ("remus6dof_depth_heading_pid.toml", (f"controller.fmu={MODEL}",))
    py, nat = closed_loops(scenario, ct_twins, MODEL, tmp_path, 15.0, overrides)
    worst = assert_same_trajectories(py, nat, scenario)
    assert worst < 1e-12
    depth = py.column("plant.depth")
    assert np.ptp(depth) > 0.1  # the manoeuvre has begun: the depth moves


def test_fmu_state_holds_the_whole_state(ct_twins, ct_recorded):
    """The state saved after step 300 (serialised and read back) repeats steps 301.. exactly:
    the integrators and the depth loop's integral are in it."""
    rows, start = ct_recorded["auv_6dof"]
    rows = _off_nominal(rows[:600], seed=5)
    first, again = state_replay(ct_twins["native"], start, rows, 300)
    assert len(first) == 299 and np.array_equal(first, again)


def test_initial_outputs_follow_the_inputs(ct_twins, ct_recorded):
    """Read in Initialization Mode, the outputs are the law at the inputs set so far, in
    both kinds alike (rows of the recorded 6-DOF loop, one after the other)."""
    rows, start = ct_recorded["auv_6dof"]
    rows = rows[::150]
    py = outputs_in_initialization_mode(ct_twins["python"], start, rows)
    nat = outputs_in_initialization_mode(ct_twins["native"], start, rows)
    assert np.array_equal(py, nat)
    assert len({tuple(r) for r in nat}) == len(rows)  # they moved with the inputs
