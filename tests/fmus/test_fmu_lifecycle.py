"""Reset, several instances, FMU state get/set/serialize, and the error cases (issue 4)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

pytestmark = pytest.mark.fmu
H = 0.05

# per FMU: start values and inputs that make every internal state move
CASES = {
    "RemusPlant": ({"dynamics": "6dof", "nu0": [1.5, 0, 0, 0, 0, 0]},
                   {"rudder": 0.1, "stern_plane": 0.05, "propeller_rpm": 1500.0,
                    "current_ned": [0.2, 0.1, 0.0]}),
    "RemusFossenPlant": ({"nu0": [1.5, 0, 0, 0, 0, 0]},
                         {"rudder": 0.1, "stern_plane": 0.05, "propeller_rpm": 1200.0}),
    "RbfSmcController": ({"mode": "paper_steering"},
                         {"eta": [0.5, -0.2, 0, 0, 0, 0], "eta_d": [1.0, 0.3, 0, 0, 0, 0]}),
    "PidController": ({"mode": "auv_6dof"},
                      {"eta": [0, 0, 1.0, 0, 0, 0.2], "eta_d": [0, 0, 3.0, 0, 0, 0.5],
                       "nu": [1.4, 0, 0, 0, 0, 0], "u_d": 1.5}),
    "ComputedTorqueController": ({"mode": "paper_diving"},
                                 {"eta": [0, 0, 0.5, 0, 0.1, 0], "nu": [0, 0, 0.2, 0, 0.1, 0]}),
    "Reference": ({"trajectory": "circle"}, {}),
    "OceanCurrent": ({"current_model": "gauss_markov", "speed_time_constant": 1.0,
                      "direction_time_constant": 1.0, "seed": 3}, {}),
    # DVL samples in flight at the save (0.2 s period, 0.1 s latency), fixes, dropouts
    "NavigationSensors": ({"seed": 4, "fix_enabled": True, "fix_period": 0.15,
                           "fix_latency": 0.05, "dvl_dropout": 0.3},
                          {"eta_true": [2.0, -1.0, 5.0, 0.01, 0.02, 0.3],
                           "nu_true": [1.5, 0.02, 0.01, 0.001, 0.002, 0.01]}),
}


def run(inst, n, inputs, k0=0):
    """n steps from step index k0; the inputs grow by 5 % a step (stateless FMUs move too)."""
    rows = []
    for k in range(k0, k0 + n):
        inst.step(H, {name: np.asarray(x) * (1 + 0.05 * k) for name, x in inputs.items()})
        rows.append(list(inst.outputs().values()))
    return np.array(rows)


def test_cases_cover_every_fmu(fmu_paths):
    assert set(CASES) == set(fmu_paths)


@pytest.mark.parametrize("model", sorted(CASES))
def test_state_get_set_and_serialize_restore_exactly(make, model):
    start, inputs = CASES[model]
    inst = make(model, **start)
    run(inst, 5, inputs)
    t1 = inst.t
    saved = inst.slave.getFMUstate()
    blob = inst.slave.serializeFMUstate(saved)
    first = run(inst, 6, inputs, 5)
    assert np.ptp(first, axis=0).max() > 0  # the outputs do change after t1
    inst.slave.setFMUstate(saved)
    inst.t = t1
    again = run(inst, 6, inputs, 5)
    np.testing.assert_array_equal(again, first)
    # serialised, restored into another instance of the same FMU
    other = make(model, instance="other", **start)
    other.slave.setFMUstate(other.slave.deSerializeFMUstate(blob))
    other.t = t1
    np.testing.assert_array_equal(run(other, 6, inputs, 5), first)
    inst.slave.freeFMUstate(saved)


@pytest.mark.parametrize("model", sorted(CASES))
def test_a_saved_state_is_a_copy_its_outputs_come_back_before_any_step(make, model):
    """Restore, then read without stepping: the outputs are those at the save. A state that
    shared the instance's variables would hand back the outputs of the last step (the test
    above steps after restoring, which recomputes them from the internal state)."""
    start, inputs = CASES[model]
    inst = make(model, **start)
    run(inst, 5, inputs)
    at_save = np.array(list(inst.outputs().values()))
    saved = inst.slave.getFMUstate()
    later = run(inst, 3, inputs, 5)
    assert np.any(later[-1] != at_save)  # the outputs moved after the save
    inst.slave.setFMUstate(saved)
    np.testing.assert_array_equal(np.array(list(inst.outputs().values())), at_save)
    # restoring does not use the saved state up: it comes back again after more steps
    run(inst, 2, inputs, 5)
    inst.slave.setFMUstate(saved)
    np.testing.assert_array_equal(np.array(list(inst.outputs().values())), at_save)
    inst.slave.freeFMUstate(saved)


@pytest.mark.parametrize("model", sorted(CASES))
def test_reset_gives_a_fresh_instance(make, model):
    start, inputs = CASES[model]
    inst = make(model, **start)
    first = run(inst, 4, inputs)
    inst.reset()
    inst.initialize(start)
    np.testing.assert_array_equal(run(inst, 4, inputs), first)


def test_several_instances_interleaved_run_independently(make):
    alone = {}
    for model in ("6dof", "paper_diving"):
        i = make("RemusPlant", instance=f"alone_{model}", dynamics=model,
                 nu0=[1.5, 0, 0.1, 0, 0.05, 0])
        alone[model] = run(i, 5, {"tau_ext": [1, 2, 3, 0, 0.5, 0.2], "stern_plane": 0.05})
    a = make("RemusPlant", instance="a", dynamics="6dof", nu0=[1.5, 0, 0.1, 0, 0.05, 0])
    b = make("RemusPlant", instance="b", dynamics="paper_diving", nu0=[1.5, 0, 0.1, 0, 0.05, 0])
    ra, rb = [], []
    for k in range(5):
        for inst, rows in ((a, ra), (b, rb)):
            rows.append(run(inst, 1, {"tau_ext": [1, 2, 3, 0, 0.5, 0.2], "stern_plane": 0.05},
                            k)[0])
    np.testing.assert_array_equal(np.array(ra), alone["6dof"])
    np.testing.assert_array_equal(np.array(rb), alone["paper_diving"])
    assert not np.array_equal(alone["6dof"], alone["paper_diving"])


# ------------------------------------------------------------------ errors
def init_failure(make, model, /, **start):
    """Initialise with impossible parameters: the error is logged at fmi2Error, and every
    doStep is refused (fmi2Discard) with the same reason. fmi2ExitInitializationMode
    itself returns fmi2OK: pythonfmu 0.7.0 has no other status for it than fmi2Fatal,
    whose clean-up corrupts the heap (see fmus/base.py)."""
    inst = make(model, **start)
    assert all(math.isnan(y) for y in inst.outputs().values())
    errors = [m for status, _, m in inst.messages if status == 3]
    assert len(errors) == 1 and errors[0].startswith("inst: initialization failed: ")
    with pytest.raises(FMICallException) as exc:
        inst.slave.doStep(0.0, H)
    assert exc.value.status == 2  # fmi2Discard
    assert "refused: initialization failed" in inst.messages[-1][2]
    return errors[0]


@pytest.mark.parametrize("model, start, text", [
    ("RemusPlant", {"m": math.nan}, "parameter m = nan is not finite"),
    ("RemusPlant", {"m": -30.0}, "parameter m = -30.0 is below its minimum 0.0"),
    # an Enumeration's integer outside its items (0 is not an item: they count from 1)
    ("RemusPlant", {"dynamics": 4}, 'parameter dynamics = 4 is not one of its items '
     '1 = "6dof", 2 = "paper_diving", 3 = "paper_steering"'),
    ("RemusPlant", {"parameter_set": 0}, "parameter parameter_set = 0 is not one of its items "
     '1 = "prestero2001", 2 = "prestero2001_printed"'),
    ("OceanCurrent", {"interpolation": -1}, "parameter interpolation = -1 is not one of"),
    ("RemusPlant", {"substeps": 0}, "parameter substeps = 0 is below its minimum 1"),
    ("RemusFossenPlant", {"length": -1.6}, "length: must be > 0, got -1.6"),
    ("RbfSmcController", {"Gamma": [-5.0, -1, -1, -1, -1, -1]},
     "parameter Gamma[1] = -5.0 is below its minimum -1.0"),
    ("RbfSmcController", {"Kv": [math.nan] * 6}, "parameter Kv[1] = nan is not finite"),
    ("PidController", {"Kp": [-0.5, -1, -1, -1, -1, -1]},
     "parameter Kp[1] = -0.5 is negative"),
    ("Reference", {"radius": -3.0}, "parameter radius = -3.0 is below its minimum 0.0"),
    ("OceanCurrent", {"current_model": "gauss_markov", "speed": 2.0, "max_speed": 1.0},
     "max_speed (1.0) must be >= mean_speed (2.0)"),
    ("NavigationSensors", {"dvl_dropout": 1.5},
     "parameter dvl_dropout = 1.5 is above its maximum 1.0"),
    ("NavigationSensors", {"gyro_noise": math.nan}, "parameter gyro_noise = nan is not finite"),
    ("NavigationSensors", {"depth_period": -0.1},
     "parameter depth_period = -0.1 is below its minimum 0.0"),
])
def test_impossible_parameter_fails_initialisation_with_a_message(make, model, start, text):
    log = init_failure(make, model, **start)
    assert text in log
    assert "initialization failed" in log


def test_nan_input_refuses_the_step_and_keeps_the_state(make):
    inst = make("RemusPlant", dynamics="paper_diving", nu0=[0, 0, 0.2, 0, 0.1, 0])
    ref = make("RemusPlant", instance="ref", dynamics="paper_diving", nu0=[0, 0, 0.2, 0, 0.1, 0])
    inst.set(tau_ext=[0, 0, math.nan, 0, 0, 0])
    with pytest.raises(FMICallException) as exc:
        inst.slave.doStep(0.0, H)
    assert exc.value.status == 2  # fmi2Discard
    assert "non-finite input tau_ext[3] = nan" in inst.log_text()
    inst.set(tau_ext=[0] * 6)
    inst.step(H)
    ref.step(H)
    np.testing.assert_array_equal(inst.get("eta"), ref.get("eta"))


def test_sensors_refuse_a_nan_truth_and_keep_their_state(make):
    start = {"eta_true": [0, 0, 5.0, 0, 0, 0.2], "nu_true": [1.5, 0, 0, 0, 0, 0], "seed": 2}
    inst = make("NavigationSensors", **start)
    ref = make("NavigationSensors", instance="ref", **start)
    inst.set(eta_true=[0, 0, math.nan, 0, 0, 0.2])
    with pytest.raises(FMICallException) as exc:
        inst.slave.doStep(0.0, H)
    assert exc.value.status == 2  # fmi2Discard
    assert "non-finite input eta_true[3] = nan" in inst.log_text()
    inst.set(eta_true=[0, 0, 5.0, 0, 0, 0.2])
    for _ in range(5):
        inst.step(H)
        ref.step(H)
    np.testing.assert_array_equal(inst.get("eta"), ref.get("eta"))


def test_diverging_state_is_discarded_with_a_message(make):
    inst = make("RemusPlant", dynamics="paper_steering", divergence_limit=50.0)
    inst.set(tau_ext=[1e6, 0, 0, 0, 0, 0])
    eta_before = inst.get("eta")
    with pytest.raises(FMICallException) as exc:
        inst.slave.doStep(0.0, 1.0)
    assert exc.value.status == 2
    assert "nu[1] = " in inst.log_text()  # the surge entry, the one pushed
    assert "exceeds divergence_limit = 50.0" in inst.log_text()
    np.testing.assert_array_equal(inst.get("eta"), eta_before)


def test_library_failure_in_a_step_is_discarded_with_its_message(make):
    # Fossen's plant refuses a substep above 0.25 s (its 0.1 s fin lag)
    inst = make("RemusFossenPlant", substeps=1)
    with pytest.raises(FMICallException) as exc:
        inst.slave.doStep(0.0, 1.0)
    assert exc.value.status == 2
    assert "exceeds 0.25 s" in inst.log_text()


def test_all_finite_decides_overflowing_sums_exactly():
    from remus_cosim.fmus.base import all_finite

    assert all_finite(np.array([1.0, -2.0]), np.zeros((2, 3)))
    # huge finite entries overflow the fast sum: the exact check keeps them finite
    assert all_finite(np.array([1e308, 1e308]), np.array([-1e308]))
    assert not all_finite(np.array([1.0]), np.array([[0.0, math.nan]]))
    assert not all_finite(np.array([math.inf, -math.inf]))  # the sum is NaN
    assert not all_finite(np.array([1e308, 1e308, math.inf]))


def test_real_access_by_value_reference_lists_in_any_order(make):
    # get_real / set_real cache one name list per distinct value-reference list
    inst = make("RbfSmcController", mode="paper_steering")
    vr = {n: v.valueReference for n, v in inst.vars.items()}
    a, b = vr["eta[1]"], vr["eta[2]"]
    inst.slave.setReal([a, b], [1.5, -2.5])
    inst.slave.setReal([b, a], [7.0, 3.0])  # another list: its own mapping
    assert inst.slave.getReal([a, b]) == [3.0, 7.0]
    assert inst.slave.getReal([b, a, b]) == [7.0, 3.0, 7.0]
    assert inst.slave.getReal([a]) == [3.0]
    # (a value reference that is not a settable Real goes to pythonfmu's code, which
    # raises: fmi2Fatal, whose clean-up corrupts the heap, see fmus/base.py; not run here)


def test_flat_port_access_in_order_and_checks_the_count():
    from remus_cosim.fmus.models.remus_plant import RemusPlant

    slave = RemusPlant(instance_name="py")
    slave.write_ports(("eta", "depth"), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0])
    assert slave.read_ports(("depth", "eta")).tolist() == [7.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    assert slave.vec("eta").tolist() == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    with pytest.raises(ValueError, match="6 output values for 7 ports"):
        slave.write_ports(("eta", "depth"), [0.0] * 6)
