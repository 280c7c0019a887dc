"""Baseline controllers with the same interface as RbfSmc (config, initial_state, step).

- ``pd(mode)``: the RBF-SMC law with Gamma = 0 and no robust term,
  tau = Kv s = Kv (de + Lambda e) (paper gains of the mode).
- ``boundary_layer_smc(mode)``: tau = Kv s + k sat(s/phi), no adaptation
  (Slotine and Li 1991, Ch. 7.2 boundary layer).
- ``Pid``: tau = Kp e + Ki int(e) + Kd de per channel. The integral is
  advanced exactly over the step with e held (z_{k+1} = z_k + h e_k) and held
  while the output is clipped (anti-windup, as the RBF-SMC freezing).
- ``ComputedTorque``: tau = M J^-1 (a - Jdot nu) + C(nu) nu + D(nu) nu + G(eta),
  a = eta_d_ddot + Kd de + Kp e, with a NOMINAL model (plant.paper_models)
  built from its OWN parameter copy, so model mismatch can be studied by
  giving it another parameter set. Paper modes (and custom with a model).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .allocation import AllocationParams
from .api import (
    ControllerOutputs,
    ControllerState,
    Measurement,
    Reference,
    advance_filters,
    assemble_outputs,
    channel_signals,
    per_channel,
    resolve_channels,
    saturate,
)
from .guidance import DepthToPitch
from .rbf_smc import RbfSmc, preset


def pd(mode: str, **overrides) -> RbfSmc:
    """PD on s: the mode's RBF-SMC preset with Gamma = 0 and no robust term."""
    kw = {"Gamma": 0.0, "robust": "none", "name": "PD"}
    kw.update(overrides)
    return preset(mode, **kw)


def boundary_layer_smc(mode: str, k: float = 1.0, phi: float = 0.05, **overrides) -> RbfSmc:
    """Boundary-layer SMC: tau = Kv s + k sat(s/phi), no adaptation (W stays 0)."""
    kw = {"Gamma": 0.0, "robust": "sat", "phi": phi, "eps_N": k, "b_d": 0.0,
          "name": "BoundaryLayerSMC"}
    kw.update(overrides)
    return preset(mode, **kw)


#: PID gains per mode (None in Pid takes these). Paper modes: from the paper's PD-on-s
#: gains, Kp = Kv Lambda = 200, Kd = Kv = 100, and Ki = 100 (our choice; Routh-stable for
#: masses up to Kd Kp / Ki = 200 kg, the heaviest paper channel is 66 kg). auv_6dof
#: (surge, pitch, heading): the AUV_6DOF RBF-SMC gains (Kp = Kv Lambda, Kd = Kv, the same
#: e_max; surge is first order) with Ki = 1 for pitch and heading (our choice: Ki = 3
#: oscillates on a 10 m LOS circle, 3.4 m RMS) and Kp / 4 for surge.
PID_PRESETS = {
    "paper_steering": dict(Kp=200.0, Ki=100.0, Kd=100.0),
    "paper_diving": dict(Kp=200.0, Ki=100.0, Kd=100.0),
    "custom": dict(Kp=200.0, Ki=100.0, Kd=100.0),
    "auv_6dof": dict(Kp=[20.0, 30.0, 30.0], Ki=[5.0, 1.0, 1.0], Kd=[0.0, 30.0, 30.0],
                     e_max=[np.inf, 0.2, 0.2]),
}


@dataclass(frozen=True, eq=False)
class Pid:
    """Per-channel PID; gains left None take PID_PRESETS[mode]."""

    mode: str = "custom"
    channels: tuple[int, ...] | None = None
    Kp: object = None
    Ki: object = None
    Kd: object = None
    tau_max: object = None
    freeze_when_saturated: bool = True
    depth_loop: DepthToPitch = field(default_factory=DepthToPitch)
    alloc: AllocationParams | None = None
    e_max: object = "preset"  # clip of e in the P and I terms; "preset": PID_PRESETS[mode]
    name: str = "PID"

    def __post_init__(self):
        ch = resolve_channels(self.mode, self.channels)
        n = len(ch)
        object.__setattr__(self, "channels", ch)
        for k in ("Kp", "Ki", "Kd"):
            v = getattr(self, k)
            v = PID_PRESETS[self.mode][k] if v is None else v
            object.__setattr__(self, k, per_channel(k, v, n))
        e_max = PID_PRESETS[self.mode].get("e_max") if isinstance(self.e_max, str) \
            else self.e_max
        object.__setattr__(self, "e_max", per_channel("e_max", e_max, n, positive=True,
                                                      allow_none=True, allow_inf=True))
        object.__setattr__(self, "tau_max", per_channel("tau_max", self.tau_max, n,
                                                        positive=True, allow_none=True))
        if self.mode == "auv_6dof" and self.alloc is None:
            object.__setattr__(self, "alloc", AllocationParams())

    def replace(self, **kw) -> Pid:
        return replace(self, **kw)

    def initial_state(self) -> ControllerState:
        n = len(self.channels)
        return ControllerState(W=np.zeros((n, 0)), z=np.zeros(n), filt=np.zeros(n), k=0)

    def step(self, state: ControllerState, meas: Measurement, ref: Reference, t: float,
             h: float) -> tuple[ControllerState, ControllerOutputs]:
        sig = channel_signals(self.mode, self.channels, meas, ref, self.depth_loop,
                              state.filt)
        integral = self.Ki * state.z
        e = sig.e if self.e_max is None else np.clip(sig.e, -self.e_max, self.e_max)
        tau_raw = self.Kp * e + integral + self.Kd * sig.de
        lo = hi = None
        if self.tau_max is not None:
            lo, hi = -self.tau_max, self.tau_max
        if self.mode == "auv_6dof":
            alo, ahi = self.alloc.limits(meas.nu[0])
            lo = alo if lo is None else np.maximum(lo, alo)
            hi = ahi if hi is None else np.minimum(hi, ahi)
        tau, sat = saturate(tau_raw, lo, hi)
        active = ~sat if self.freeze_when_saturated else np.ones_like(sat)
        z = np.where(active, state.z + h * e, state.z)
        # s reported with Lambda = Kp / Kd so the figures compare with the SMC laws
        lam = np.divide(self.Kp, self.Kd, out=np.zeros_like(self.Kp), where=self.Kd > 0)
        s = np.where(sig.first_order, e, sig.de + lam * e)
        new = ControllerState(W=state.W.copy(), z=z,
                              filt=advance_filters(self.mode, state.filt, sig, h), k=state.k + 1)
        return new, assemble_outputs(self.mode, self.channels, tau, s, integral, 0.0, meas, sig,
                                     self.alloc)


@dataclass(frozen=True, eq=False)
class ComputedTorque:
    """Computed torque on a nominal reduced model (paper modes, or custom with ``model``).

    ``params``: the controller's own parameter copy (default: prestero2001);
    ``model``: any object with M(), C(nu), D(nu), G(eta), J(eta) in the channel
    coordinates (default: the paper model of the mode built from ``params``).
    Gains default to a critically damped error dynamics with omega_n = 2 rad/s
    (Kp = 4, Kd = 4; our choice, matching Lambda = 2 of the paper).
    """

    mode: str = "paper_diving"
    channels: tuple[int, ...] | None = None
    Kp: object = 4.0
    Kd: object = 4.0
    params: object = None
    model: object = None
    tau_max: object = None
    name: str = "ComputedTorque"

    def __post_init__(self):
        if self.mode == "auv_6dof":
            raise ValueError("ComputedTorque supports the paper modes and custom models, "
                             "not auv_6dof (use Pid, pd or RbfSmc there)")
        ch = resolve_channels(self.mode, self.channels)
        object.__setattr__(self, "channels", ch)
        n = len(ch)
        object.__setattr__(self, "Kp", per_channel("Kp", self.Kp, n))
        object.__setattr__(self, "Kd", per_channel("Kd", self.Kd, n))
        object.__setattr__(self, "tau_max", per_channel("tau_max", self.tau_max, n,
                                                        positive=True, allow_none=True))
        if self.model is None:
            from remus_cosim.plant.paper_models import DivingModel, SteeringModel
            from remus_cosim.plant.params import load_parameter_set

            p = self.params if self.params is not None else load_parameter_set()
            if self.mode == "paper_diving":
                model = DivingModel(p)
            elif self.mode == "paper_steering":
                model = SteeringModel(p)
            else:
                raise ValueError("ComputedTorque with mode='custom' needs a model")
            object.__setattr__(self, "model", model)

    def replace(self, **kw) -> ComputedTorque:
        return replace(self, **kw)

    def initial_state(self) -> ControllerState:
        n = len(self.channels)
        return ControllerState(W=np.zeros((n, 0)), z=np.zeros(n), filt=np.zeros(n), k=0)

    def inverse_dynamics(self, eta: np.ndarray, nu: np.ndarray, a: np.ndarray):
        """(tau, n) with tau = M J^-1 (a - Jdot nu) + n, n = C(nu) nu + D(nu) nu + G(eta):
        the generalised force that gives eta_ddot = a on the nominal model (channel
        coordinates)."""
        J = self.model.J(eta)
        # Jdot nu by a directional difference along eta_dot = J nu (J depends on eta only)
        d = 1e-6
        Jdot = (self.model.J(eta + d * (J @ nu)) - J) / d
        nu_dot = np.linalg.solve(J, a - Jdot @ nu)
        n_term = self.model.C(nu) @ nu + self.model.D(nu) @ nu + self.model.G(eta)
        return self.model.M() @ nu_dot + n_term, n_term

    def step(self, state: ControllerState, meas: Measurement, ref: Reference, t: float,
             h: float) -> tuple[ControllerState, ControllerOutputs]:
        idx = list(self.channels)
        sig = channel_signals(self.mode, self.channels, meas, ref)
        a = sig.x_d_ddot + self.Kd * sig.de + self.Kp * sig.e
        tau_raw, n_term = self.inverse_dynamics(meas.eta[idx], meas.nu[idx], a)
        lo, hi = (None, None) if self.tau_max is None else (-self.tau_max, self.tau_max)
        tau, _ = saturate(tau_raw, lo, hi)
        s = sig.de + self.Kp / np.where(self.Kd > 0, self.Kd, 1.0) * sig.e
        new = ControllerState(W=state.W.copy(), z=state.z.copy(), filt=state.filt.copy(),
                              k=state.k + 1)
        return new, assemble_outputs(self.mode, self.channels, tau, s, n_term, 0.0, meas, sig,
                                     None)


def paper_f(mode: str, meas: Measurement, ref: Reference, Lambda=2.0, params=None) -> np.ndarray:
    """The paper's unknown function f(x) of eq. (14), what f_hat estimates (Figs. 6, 10).

    f = M eta_r_ddot + C eta_r_dot + D eta_r_dot + G with eta_r_dot = eta_d_dot + Lambda e,
    taken here as the force that gives eta_ddot = eta_d_ddot + Lambda de on the paper model
    of the mode (``params``: default prestero2001), so that M sdot = f - tau and the ideal
    network output is f. Returns a 6-vector with f in the mode's channel slots.
    """
    ct = ComputedTorque(mode=mode, params=params)
    idx = list(ct.channels)
    sig = channel_signals(mode, ct.channels, meas, ref)
    lam = per_channel("Lambda", Lambda, len(idx), positive=True)
    f, _ = ct.inverse_dynamics(meas.eta[idx], meas.nu[idx], sig.x_d_ddot + lam * sig.de)
    out = np.zeros(6)
    out[idx] = f
    return out


CONTROLLERS = ("rbf_smc", "pd", "pid", "smc", "computed_torque")


def make_controller(kind: str, mode: str, **overrides):
    """Any controller of this package by name, with the mode's defaults."""
    if kind == "rbf_smc":
        return preset(mode, **overrides)
    if kind == "pd":
        return pd(mode, **overrides)
    if kind == "smc":
        return boundary_layer_smc(mode, **overrides)
    if kind == "pid":
        return Pid(mode=mode, **overrides)
    if kind == "computed_torque":
        return ComputedTorque(mode=mode, **overrides)
    raise ValueError(f"unknown controller {kind!r}; known: {CONTROLLERS}")
