"""The native PidController (fmus/native/models/pid_controller.c) equals the python kind.

Both kinds are built once per session, driven with the same inputs (recorded from real
closed-loop runs of shipped scenarios, one per mode, and off-nominal ones: large errors that
saturate, the water speed, random inputs) and the same parameters (every mode and preset,
every surge_speed item, freeze_when_saturated both ways, tau_max, e_max, the depth loop and
allocation parameters); the outputs must agree within 1e-9 relative at every step. A
parameter problem is refused at fmi2ExitInitializationMode with the python kind's message,
and a step whose output becomes non-finite is discarded by both, state untouched.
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

MODEL = "PidController"
STOP = 15.0  # s of each recorded closed loop (1501 steps)


@pytest.fixture(scope="module")
def pid_twins(tmp_path_factory):
    out = tmp_path_factory.mktemp("pid_twins")
    return build_twins(MODEL, out, recording=("RemusPlant", "Reference"))


@pytest.fixture(scope="module")
def pid_recorded(pid_twins, tmp_path_factory):
    """mode -> (inputs, start values) of a python-kind closed loop flown by the PID."""
    tmp = tmp_path_factory.mktemp("pid_recorded")
    d = pid_twins["dir"]
    return {
        "paper_steering": record_inputs("paper_steering_pid.toml", d, tmp, STOP),
        "paper_diving": record_inputs("paper_diving_pd.toml", d, tmp, STOP,
                                      overrides=("controller.Ki=[0, 0, 50, 0, 50, 0]",)),
        "auv_6dof": record_inputs("remus6dof_depth_heading_pid.toml", d, tmp, STOP),
    }


def _twins(pid_twins, start, rows, what):
    py = drive(pid_twins["python"], start, rows)
    nat = drive(pid_twins["native"], start, rows)
    return py, nat, assert_twins(py, nat, what)


@pytest.mark.parametrize("mode", ["paper_steering", "paper_diving", "auv_6dof"])
def test_recorded_closed_loop(pid_twins, pid_recorded, mode):
    rows, start = pid_recorded[mode]
    py, nat, worst = _twins(pid_twins, start, rows, mode)
    assert py.status == ["ok"] * (len(rows) - 1)
    # the law did something: the channel torques move over the run
    tau = py.outputs[:, [py.output_names.index(f"tau[{i}]") for i in range(1, 7)]]
    assert np.ptp(tau, axis=0).max() > 1.0
    assert worst < 1e-12  # identical operation order: equal to round-off, in fact bit for bit


OPTIONS = {
    # the mode presets (gains -1), and explicit gains in every slot
    "steering_explicit": ("paper_steering", {"Kp": [150, 120, 1, 1, 1, 1],
                                             "Ki": [10, 20, 1, 1, 1, 1],
                                             "Kd": [0, 60, 1, 1, 1, 1]}),
    "diving_tau_max_no_freeze": ("paper_diving", {"tau_max": [0, 0, 30, 0, 5, 0],
                                                  "freeze_when_saturated": False}),
    "diving_tau_max_freeze": ("paper_diving", {"tau_max": [0, 0, 30, 0, 5, 0]}),
    "diving_e_max": ("paper_diving", {"e_max": [-1, -1, 0.05, -1, 0.02, -1]}),
    "auv_water": ("auv_6dof", {"surge_speed": "water"}),
    "auv_no_clip_tau_max": ("auv_6dof", {"e_max": [0, 0, 0, 0, 0, 0],
                                         "tau_max": [2, 0, 0, 0, 1.5, 0.5]}),
    "auv_no_freeze_depth_loop": ("auv_6dof", {"freeze_when_saturated": False,
                                              "depth_lookahead": 2.5, "depth_theta_max": 0.1,
                                              "depth_ki": 0.3}),
    "auv_alloc_reverse": ("auv_6dof", {"alloc_rpm_min": -1500.0, "alloc_u_min": 1.2,
                                       "alloc_fin_limit": 0.1, "alloc_X_prop_nominal": 5.0,
                                       "alloc_rpm_nominal": 1200.0, "alloc_N_uudr": -4.0,
                                       "alloc_M_uuds": -8.0, "e_max": [-1, -1, -1, -1, 0.5, 1]}),
    "auv_gains": ("auv_6dof", {"Kp": [40, 0, 0, 0, 10, 50], "Ki": [0, 0, 0, 0, 3, 0],
                               "Kd": [1, 0, 0, 0, 0, 5]}),
}


def _off_nominal(rows: np.ndarray, seed: int) -> np.ndarray:
    """The recorded inputs with big jumps of the reference and noisy measurements (the
    limits and the anti-windup act), and a water speed apart from nu[1]."""
    rng = np.random.default_rng(seed)
    out = rows.copy()
    n = len(out)
    out[:, 18:24] += np.where(np.arange(n)[:, None] % 400 < 200, 3.0, -2.0) * \
        np.array([1, 1, 4, 0, 0.3, 1.5])
    out[:, 0:18] += rng.normal(0.0, 0.02, (n, 18))
    out[:, 37] = out[:, 12] - 0.25 + rng.normal(0.0, 0.01, n)  # u_water
    return out


@pytest.mark.parametrize("case", sorted(OPTIONS))
def test_options_off_nominal(pid_twins, pid_recorded, case):
    mode, extra = OPTIONS[case]
    rows, start = pid_recorded[mode]
    rows = _off_nominal(rows[:800], seed=len(case))
    py, nat, _ = _twins(pid_twins, {**start, "mode": mode, **extra}, rows, case)
    assert py.status == ["ok"] * (len(rows) - 1)


def test_options_take_effect(pid_twins, pid_recorded):
    """The option cases are not the default in disguise: each changes the outputs, in both
    kinds (the python kind once ignored alloc_*)."""
    rows, _ = pid_recorded["auv_6dof"]
    rows = _off_nominal(rows[:300], seed=1)
    for kind in ("python", "native"):
        base = drive(pid_twins[kind], {"mode": "auv_6dof"}, rows).outputs
        for case in ("auv_water", "auv_no_clip_tau_max", "auv_no_freeze_depth_loop",
                     "auv_alloc_reverse"):
            _, extra = OPTIONS[case]
            other = drive(pid_twins[kind], {"mode": "auv_6dof", **extra}, rows).outputs
            assert not np.array_equal(base, other), (kind, case)


def test_random_inputs_every_mode(pid_twins):
    rng = np.random.default_rng(7)
    for mode in ("paper_steering", "paper_diving", "auv_6dof"):
        rows = rng.normal(0.0, 1.0, (300, 38))
        rows[:, 12] += 1.5  # nu[1]
        rows[:, 36] += 1.5  # u_d
        _twins(pid_twins, {"mode": mode, "tau_max": [80, 80, 80, 80, 80, 80]}, rows, mode)


ERRORS = [
    ({"mode": "paper_steering", "Kp": [-0.5, 0, 0, 0, 0, 0]},
     "parameter Kp[1] = -0.5 is negative (use -1.0 for the mode preset)"),
    ({"Kp": [-2, 0, 0, 0, 0, 0]}, "parameter Kp[1] = -2.0 is below its minimum -1.0"),
    ({"mode": "auv_6dof", "Kd": [-1, -1, -1, -1, -1, -0.5]}, "parameter Kd[6] = -0.5"),
    ({"mode": "paper_diving", "e_max": [-1, -1, -0.5, -1, -1, -1]},
     "parameter e_max[3] = -0.5 is negative"),
    ({"alloc_N_uudr": 6.15}, "N_uudr=6.15"),
    ({"alloc_u_min": 0.0}, "AllocationParams.u_min must be positive"),
    # whole numbers as Python's repr writes them (2500.0, not 2.5e+03)
    ({"alloc_rpm_min": 2500.0}, "rpm_min (2500.0) must be below rpm_max (2000.0)"),
    ({"depth_lookahead": 0.0}, "DepthToPitch.lookahead must be a positive number, got 0.0"),
    ({"depth_theta_max": 0.0}, "DepthToPitch.theta_max must be a positive number"),
]


@pytest.mark.parametrize("start,words", ERRORS, ids=[w.split(" ")[-1] for _, w in ERRORS])
def test_parameter_errors(pid_twins, start, words):
    rows = np.zeros((2, 38))
    py = drive(pid_twins["python"], start, rows)
    nat = drive(pid_twins["native"], start, rows)
    # the native kind refuses with fmi2Error; the python kind logs the same error (pythonfmu
    # returns fmi2OK from there) and its outputs are NaN
    assert not nat.init_ok
    assert np.isnan(py.outputs[0]).all() or not py.init_ok
    assert any(words in m for m in nat.messages), nat.messages
    # the python kind's words exactly
    def failed(d):
        return [m for m in d.messages if m.startswith("controller: initialization failed")]
    assert failed(nat) and failed(nat) == failed(py)


def test_a_gain_of_an_unused_slot_is_not_checked(pid_twins):
    """per_dof reads only the mode's channels: Kp[3] = -0.5 is fine in paper_steering."""
    rows = np.zeros((3, 38))
    nat = drive(pid_twins["native"], {"mode": "paper_steering", "Kp": [-1, -1, -0.5, -1, -1, -1]},
                rows)
    assert nat.init_ok and nat.status == ["ok", "ok"]


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
def test_non_finite_step_is_discarded(pid_twins, pid_recorded):
    rows, start = pid_recorded["paper_steering"]
    rows = rows[:60].copy()
    rows[30, 18] = 1e308  # eta_d[1]: e finite, Kp e overflows to inf
    py, nat, _ = _twins(pid_twins, start, rows, "discard")
    assert nat.status[30] == "discard" and nat.status.count("discard") == 1
    assert any("discarded: controller output or state became non-finite" in m
               for m in nat.messages), nat.messages
    # the refused step left the outputs (and the state) as they were: the next step goes on
    assert np.array_equal(nat.outputs[31], nat.outputs[30])
    assert np.isfinite(nat.outputs[32:]).all()


def test_closed_loop_trajectories(tmp_path, pid_twins):
    """The 6-DOF depth/heading manoeuvre flown by either kind of the controller (plant and
    reference the python kind): the same trajectories, step for step."""
    scenario, overrides = ("remus6dof_depth_heading_pid.toml", ())
    py, nat = closed_loops(scenario, pid_twins, MODEL, tmp_path, 15.0, overrides)
    worst = assert_same_trajectories(py, nat, scenario)
    assert worst < 1e-12
    depth = py.column("plant.depth")
    assert np.ptp(depth) > 0.1  # the manoeuvre has begun: the depth moves


def test_fmu_state_holds_the_whole_state(pid_twins, pid_recorded):
    """The state saved after step 300 (serialised and read back) repeats steps 301.. exactly:
    the integrators and the depth loop's integral are in it."""
    rows, start = pid_recorded["auv_6dof"]
    rows = _off_nominal(rows[:600], seed=5)
    first, again = state_replay(pid_twins["native"], start, rows, 300)
    assert len(first) == 299 and np.array_equal(first, again)


def test_initial_outputs_follow_the_inputs(pid_twins, pid_recorded):
    """Read in Initialization Mode, the outputs are the law at the inputs set so far, in
    both kinds alike (rows of the recorded 6-DOF loop, one after the other)."""
    rows, start = pid_recorded["auv_6dof"]
    rows = rows[::150]
    py = outputs_in_initialization_mode(pid_twins["python"], start, rows)
    nat = outputs_in_initialization_mode(pid_twins["native"], start, rows)
    assert np.array_equal(py, nat)
    assert len({tuple(r) for r in nat}) == len(rows)  # they moved with the inputs
