"""Initialization Mode: outputs read there follow the values set there (FMI 2.0, 4.2.4).

The slaves recompute their outputs on demand between fmi2EnterInitializationMode
and fmi2ExitInitializationMode (fmus.base); the InitialUnknowns dependencies
say which inputs each initial output reads. Step Mode keeps the class's own
get/set methods (no per-step cost).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import read_model_description

from remus_cosim.controller.api import Measurement, Reference
from remus_cosim.controller.rbf_smc import preset


def _enter(inst, **start):
    inst.slave.setupExperiment(startTime=0.0)
    inst.set(**start)
    inst.slave.enterInitializationMode()


def test_plant_outputs_follow_parameters_and_current_set_in_initialization_mode(make):
    plant = make("RemusFossenPlant", initialize=False)
    _enter(plant)
    assert plant.get("eta").tolist() == [0.0] * 6  # from the start values
    plant.set(eta0=[1.0, 2.0, 3.0, 0.0, 0.0, 0.5], nu0=[1.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert plant.get("eta").tolist() == [1.0, 2.0, 3.0, 0.0, 0.0, 0.5]
    assert plant.get("depth") == 3.0
    assert plant.get("speed") == 1.5
    # speed through the water reads the current input (its InitialUnknowns dependency)
    plant.set(current_ned=[1.5 * math.cos(0.5), 1.5 * math.sin(0.5), 0.0])
    assert plant.get("speed") == pytest.approx(0.0, abs=1e-12)
    plant.set(current_ned=[0.0, 0.0, 0.0])
    plant.slave.exitInitializationMode()
    assert plant.get("speed") == 1.5 and plant.get("eta")[5] == 0.5
    plant.step(0.05)
    assert plant.get("eta")[0] > 1.0  # stepping from the state set in Initialization Mode


def test_controller_answers_the_inputs_set_in_initialization_mode(make):
    ctrl = make("RbfSmcController", initialize=False)
    _enter(ctrl, mode="paper_steering")
    law = preset("paper_steering")
    ref = Reference(eta_d=np.r_[11.0, 0, 0, 0, 0, 0], eta_d_dot=np.r_[0, 2.0, 0, 0, 0, 0],
                    eta_d_ddot=np.zeros(6))
    ctrl.set(eta_d=ref.eta_d, eta_d_dot=ref.eta_d_dot)
    for x in (1.0, 3.0):  # every read after a set sees that set
        meas = Measurement(eta=np.r_[x, 0, 0, 0, 0, 0], eta_dot=np.r_[0.05, 0.05, 0, 0, 0, 0],
                           nu=np.r_[0.05, 0.05, 0, 0, 0, 0])
        ctrl.set(eta=meas.eta, eta_dot=meas.eta_dot, nu=meas.nu)
        _, out = law.step(law.initial_state(), meas, ref, 0.0, 0.0)
        np.testing.assert_allclose(ctrl.get("tau"), out.tau, rtol=1e-13, atol=1e-12)
    assert ctrl.get("tau")[0] == pytest.approx(out.tau[0])
    ctrl.slave.exitInitializationMode()
    np.testing.assert_allclose(ctrl.get("tau"), out.tau, rtol=1e-13, atol=1e-12)


def test_a_bad_parameter_read_in_initialization_mode_is_reported_once_at_exit(make):
    plant = make("RemusFossenPlant", initialize=False)
    _enter(plant)
    plant.set(rho=-1.0)
    assert plant.get("eta").tolist() == [0.0] * 6  # not computed; nothing logged yet
    assert not [m for s, _, m in plant.messages if s >= 3]
    plant.slave.exitInitializationMode()
    errors = [m for s, _, m in plant.messages if s >= 3]
    assert len(errors) == 1 and "rho: must be > 0" in errors[0]
    assert math.isnan(plant.get("eta")[0])


def test_step_mode_runs_the_class_methods():
    from remus_cosim.fmus.models.remus_plant import RemusPlant

    slave = RemusPlant(instance_name="py")
    slave.setup_experiment(0.0)
    slave.enter_initialization_mode()
    assert "get_real" in vars(slave) and "set_real" in vars(slave)  # the on-demand shadows
    slave.exit_initialization_mode()
    assert slave.initialized
    for name in ("get_real", "set_real", "get_integer", "set_integer", "get_boolean",
                 "set_boolean", "get_string", "set_string"):
        assert name not in vars(slave), name


def test_initial_unknowns_declare_the_inputs_they_read(fmu_paths):
    def deps(fmu):
        md = read_model_description(str(fmu_paths[fmu]))
        inputs = {v.name for v in md.modelVariables if v.causality == "input"}
        return ({u.variable.name: {d.name for d in u.dependencies} for u in md.initialUnknowns},
                inputs)

    plant, inputs = deps("RemusFossenPlant")
    assert plant["speed"] & inputs == {"current_ned[1]", "current_ned[2]", "current_ned[3]"}
    assert "eta0[1]" in plant["speed"]
    assert not plant["eta[1]"] & inputs and not plant["rudder_actual"] & inputs
    ctrl, inputs = deps("RbfSmcController")
    assert ctrl["tau[1]"] & inputs == inputs and "mode" in ctrl["tau[1]"]
    ref, inputs = deps("Reference")
    assert ref["eta_d[6]"] & inputs == {f"eta[{i}]" for i in range(1, 7)}
    assert "radius" in ref["eta_d[6]"]
    current, inputs = deps("OceanCurrent")
    assert not inputs and current["current_ned[1]"]  # parameters only
