"""Small test plants with known answers (Plant protocol of plant/interface.py, 1 DOF in eta[0])."""

from __future__ import annotations

import numpy as np

from remus_cosim.controller.rbf import RbfLayer
from remus_cosim.plant.integrators import rk4_step
from remus_cosim.plant.interface import PlantInputs, PlantOutputs


class _OneDof:
    """State [x, v]; reads tau_ext[0]; reports x in eta[0], v in eta_dot[0] and nu[0]."""

    n_states = 2
    mass = 1.0

    def initial_state(self, eta0, nu0):
        return np.array([eta0[0], nu0[0]], dtype=float)

    def accel(self, t, x, tau):
        raise NotImplementedError

    def step(self, x, inputs: PlantInputs, t, h):
        tau = float(inputs.tau_ext[0])
        return rk4_step(lambda tt, xx: np.array([xx[1], self.accel(tt, xx, tau)]), t, x, h)

    def outputs(self, x, inputs=None):
        eta = np.zeros(6)
        nu = np.zeros(6)
        eta[0], nu[0] = x
        return PlantOutputs(eta=eta, nu=nu, eta_dot=nu.copy(), depth=0.0, speed=abs(x[1]),
                            rudder_actual=0.0, stern_plane_actual=0.0, propeller_rpm_actual=0.0)


class MassDragBias(_OneDof):
    """m xdd = tau + bias - d xd |xd| - k x: a mass with quadratic drag, an unknown constant
    bias and (optionally) a spring, which makes set-points beyond tau_max reachable only
    part way, with the error held constant (the wind-up test)."""

    def __init__(self, mass=2.0, drag=0.5, bias=3.0, stiffness=0.0):
        self.mass, self.drag, self.bias, self.stiffness = mass, drag, bias, stiffness

    def accel(self, t, x, tau):
        return (tau + self.bias - self.drag * x[1] * abs(x[1]) - self.stiffness * x[0]) / self.mass


class ExactRbfPlant(_OneDof):
    """A plant whose unknown part in the paper's eq. (14) is exactly W*^T h([e, de]).

    With a constant set-point eta_d and e = eta_d - x, s = de + Lambda e:
    M xdd = tau - W*^T h(e, de) - M Lambda xd   gives   M sdot = W*^T h - tau,
    so with the RBF-SMC law the weight error W~ = W* - W is known and the
    paper's L = M s^2 / 2 + |W~|^2 / (2 Gamma) has Ldot = -Kv s^2 - k |s| <= 0.
    """

    def __init__(self, layer: RbfLayer, W_star, mass=2.0, Lambda=2.0, eta_d=0.0):
        self.layer, self.W_star = layer, np.asarray(W_star, dtype=float)
        self.mass, self.Lambda, self.eta_d = mass, Lambda, eta_d

    def f(self, x):
        e, de = self.eta_d - x[0], -x[1]
        return float(self.W_star @ self.layer.activations(np.array([e, de])))

    def accel(self, t, x, tau):
        return (tau - self.f(x) - self.mass * self.Lambda * x[1]) / self.mass
