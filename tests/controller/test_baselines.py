"""Baselines on the 1-DOF mass with drag and bias: the offsets each one leaves."""

import numpy as np
import pytest
from ctrl_test_plants import MassDragBias

from remus_cosim.controller.api import Measurement, Reference
from remus_cosim.controller.baselines import Pid, boundary_layer_smc, make_controller
from remus_cosim.controller.closed_loop import simulate
from remus_cosim.controller.rbf_smc import RbfSmc
from remus_cosim.controller.reference import Constant

Z6 = np.zeros(6)
REF = Constant(eta_d=(1.0, 0, 0, 0, 0, 0))
BIAS = 3.0


def run(c, t_end=20.0):
    return simulate(MassDragBias(mass=2.0, drag=0.5, bias=BIAS), c, REF, Z6, Z6, t_end, 0.01)


def test_boundary_layer_smc_offset_is_inside_its_layer():
    # at rest: Kv Lambda e + k sat(Lambda e / phi) = -bias; inside the layer
    # e = -bias / (Kv Lambda + k Lambda / phi)
    kv, lam, k, phi = 10.0, 2.0, 2.0, 0.5
    c = RbfSmc(mode="custom", channels=(0,), Lambda=lam, Kv=kv, Gamma=0.0, robust="sat",
               phi=phi, eps_N=k, b_d=0.0)
    e = 1.0 - run(c)["eta"][-1, 0]
    assert e == pytest.approx(-BIAS / (kv * lam + k * lam / phi), rel=1e-3)


def test_pid_removes_the_offset():
    c = Pid(mode="custom", channels=(0,), Kp=20.0, Ki=10.0, Kd=10.0)
    r = run(c, 30.0)
    assert abs(1.0 - r["eta"][-1, 0]) < 1e-3
    # its integral term took over the bias
    assert r["f_hat"][-1, 0] == pytest.approx(-BIAS, abs=0.01)


def test_pid_integral_is_held_while_clipped():
    c = Pid(mode="custom", channels=(0,), Kp=20.0, Ki=10.0, Kd=10.0, tau_max=1.0)
    st = c.initial_state()
    meas = Measurement(Z6, Z6, Z6)
    ref = Reference(np.r_[1.0, 0, 0, 0, 0, 0])
    st, out = c.step(st, meas, ref, 0.0, 0.01)
    assert out.tau[0] == 1.0 and st.z[0] == 0.0
    free = Pid(mode="custom", channels=(0,), Kp=20.0, Ki=10.0, Kd=10.0)
    assert free.step(free.initial_state(), meas, ref, 0.0, 0.01)[0].z[0] == pytest.approx(0.01)


def test_make_controller_names_the_unknown_kind():
    assert boundary_layer_smc("paper_diving").robust == "sat"
    with pytest.raises(ValueError, match="unknown controller 'lqr'"):
        make_controller("lqr", "paper_diving")
