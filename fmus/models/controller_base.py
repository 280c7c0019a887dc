"""Shared slave of the controller FMUs (RbfSmcController, PidController): identical ports.

Each doStep(t, h) calls ``controller.step(state, meas, ref, t, h)`` of the
controller package with the measurement and reference on the input ports:
the outputs written are those at time t (computed from the inputs at t) and
the internal state (weights, integrators) is advanced to t + h. Seen from
the master, the outputs after doStep(t, h) are the controller's answer to
the inputs set before it. The initial outputs are the answer to the inputs
set in Initialization Mode (read there or after fmi2ExitInitializationMode),
with the state left untouched: in every host that propagates the plant's
initial outputs there, row 0 is the law applied to the initial measurement.

Per-DOF parameter vectors (``Lambda[1..6]`` etc.) are indexed like eta; the
mode picks which entries are used (paper_steering: 1, 2; paper_diving: 3, 5;
auv_6dof: 1 = surge speed, 5 = pitch, 6 = heading).

``surge_speed`` (auv_6dof): "ground" (default) regulates the surge speed and
allocates the fins on the measured ``nu[1]`` (velocity over ground, body
axes), "water" on the input ``u_water`` (speed through the water, e.g. the
plant's or the sensors' ``u_water``); controller.api, docs/controller.md.
"""

from __future__ import annotations

from dataclasses import fields

import numpy as np

from remus_cosim.controller.allocation import AllocationParams
from remus_cosim.controller.api import MODE_CHANNELS, SURGE_SPEEDS, Measurement, Reference
from remus_cosim.controller.guidance import DepthToPitch

from ..base import Diverged, ParameterProblem, PortSlave, all_finite
from ..ports import (
    ETA_DDOT_UNITS,
    ETA_DOT_UNITS,
    ETA_LABELS,
    ETA_UNITS,
    NU_LABELS,
    NU_UNITS,
    SIGN_RUDDER,
    SIGN_STERN,
    TAU_LABELS,
    TAU_UNITS,
    Port,
    vector,
)

MODES = tuple(MODE_CHANNELS)
MODE_TEXT = ('"paper_steering" (x, y -> tau[1], tau[2]), "paper_diving" (z, theta -> '
             'tau[3], tau[5]), "auv_6dof" (surge speed u_d, depth through pitch, heading; '
             'allocated to propeller, stern plane and rudder)')

CONTROLLER_IO: tuple[Port, ...] = (
    *vector("eta", "input", ETA_LABELS, ETA_UNITS, "Measured position and attitude", start=0.0),
    *vector("eta_dot", "input", ETA_LABELS, ETA_DOT_UNITS, "Measured time derivative of eta",
            start=0.0),
    *vector("nu", "input", NU_LABELS, NU_UNITS, "Measured body velocity", start=0.0),
    *vector("eta_d", "input", ETA_LABELS, ETA_UNITS, "Reference eta_d", start=0.0),
    *vector("eta_d_dot", "input", ETA_LABELS, ETA_DOT_UNITS,
            "First time derivative of the reference", start=0.0),
    *vector("eta_d_ddot", "input", ETA_LABELS, ETA_DDOT_UNITS,
            "Second time derivative of the reference", start=0.0),
    Port("u_d", "input", "Surge speed reference (auv_6dof mode)", unit="m/s", start=0.0),
    Port("u_water", "input", "Surge speed through the water, e.g. plant.u_water or "
         "sensors.u_water; used with surge_speed = water (auv_6dof; ignored otherwise)",
         unit="m/s", start=0.0),
    *vector("tau", "output", TAU_LABELS, TAU_UNITS,
            "Generalised force command, body frame (connect to the plant's tau_ext in the "
            "paper modes; in auv_6dof the force the actuator commands are allocated from)"),
    Port("rudder", "output", f"Rudder command (auv_6dof, else 0); {SIGN_RUDDER}", unit="rad"),
    Port("stern_plane", "output", f"Stern-plane command (auv_6dof, else 0); {SIGN_STERN}",
         unit="rad"),
    Port("propeller_rpm", "output", "Propeller command (auv_6dof, else 0); positive pushes "
         "forward", unit="rpm"),
    *vector("s", "output", ETA_LABELS, "1",
            "Sliding variable s = de + Lambda e of the channel in this DOF slot (m/s or "
            "rad/s; 0 for unused DOFs)"),
    *vector("f_hat", "output", TAU_LABELS, TAU_UNITS,
            "Network output f_hat (RBF-SMC) or integral term (PID) of the channel in this slot"),
    Port("W_norm", "output", "Frobenius norm of all network weights (0 without a network)",
         unit="1"),
    Port("theta_d", "output", "Pitch set-point of the depth outer loop (auv_6dof, else 0)",
         unit="rad"),
)

_ALLOC_DEFAULT = AllocationParams()
_DEPTH_DEFAULT = DepthToPitch()
_DEPTH_UNITS = {"lookahead": "m", "theta_max": "rad"}  # ki: rad/(m s), declared "1"
_ALLOC_UNITS = {"Y_uudr": "kg/(m.rad)", "N_uudr": "kg/rad", "Z_uuds": "kg/(m.rad)",
                "M_uuds": "kg/rad", "X_prop_nominal": "N", "rpm_nominal": "rpm",
                "fin_limit": "rad", "rpm_min": "rpm", "rpm_max": "rpm", "u_min": "m/s"}

CONTROLLER_COMMON_PARAMETERS: tuple[Port, ...] = (
    *(Port(f"depth_{f.name}", "parameter",
           f"Depth outer loop (auv_6dof): {f.name}, theta_d = clip(-atan((z_d - z) / "
           "lookahead) - ki int(z_d - z) dt, +/-theta_max); default: controller package",
           unit=_DEPTH_UNITS.get(f.name, "1"), start=float(getattr(_DEPTH_DEFAULT, f.name)),
           min=0.0)
      for f in fields(DepthToPitch)),
    *(Port(f"alloc_{f.name}", "parameter",
           f"Actuator allocation coefficient {f.name} (auv_6dof; default Prestero 2001 or "
           "the controller package's choice)", unit=_ALLOC_UNITS[f.name],
           start=float(getattr(_ALLOC_DEFAULT, f.name)))
      for f in fields(AllocationParams)),
    *vector("tau_max", "parameter", TAU_LABELS, TAU_UNITS,
            "Output limit |tau| <= tau_max of the channel in this slot; 0: no limit",
            start=0.0, min=0.0),
    Port("freeze_when_saturated", "parameter", "Hold the weights or integral of a channel "
         "whose output was clipped (anti-windup)", type="Boolean", start=True),
    Port("surge_speed", "parameter", "Surge speed the surge channel regulates and the fin "
         "allocation and its limits use (auv_6dof; ignored otherwise): ground = the measured "
         "nu[1] (over ground), water = the input u_water (through the water, what the fins' "
         "lift follows; connect it)", type="Integer", start="ground", choices=SURGE_SPEEDS),
)


E_MAX_PORTS: tuple[Port, ...] = vector(
    "e_max", "parameter", ETA_LABELS, "1",
    "Clip of the error e inside s and the P/I terms, s = de + Lambda clip(e, +/-e_max) "
    "(computed torque: in the Kp term) (m or rad); -1: the mode preset (auv_6dof: "
    "[-, 0.2, 0.2] on pitch and heading, else none); 0: no clip", start=-1.0, min=-1.0)


def per_dof(v: np.ndarray, channels: tuple[int, ...], preset, name: str, sentinel=-1.0):
    """Per-channel array from a per-DOF parameter vector; ``sentinel`` entries take the preset."""
    preset = np.broadcast_to(np.asarray(preset, dtype=float), (len(channels),))
    out = []
    for k, i in enumerate(channels):
        x = float(v[i])
        if x == sentinel:
            out.append(float(preset[k]))
        elif x < 0:
            raise ParameterProblem(f"parameter {name}[{i + 1}] = {x!r} is negative "
                                   f"(use {sentinel} for the mode preset)")
        else:
            out.append(x)
    return np.array(out)


class ControllerSlave(PortSlave):
    """Base of the controller FMUs. Subclasses implement ``make_controller()``."""

    DEFAULT_EXPERIMENT = (0.0, 100.0, 0.01)

    def make_controller(self):
        raise NotImplementedError

    def channels(self) -> tuple[int, ...]:
        return MODE_CHANNELS[self.item("mode")]

    def common_options(self) -> dict:
        v = self.v
        ch = self.channels()
        tau_max = self.vec("tau_max")[list(ch)]
        alloc = AllocationParams(**{f.name: v[f"alloc_{f.name}"] for f in fields(AllocationParams)})
        return {
            # 0 = no limit; the library wants finite limits, so the largest float stands in
            "tau_max": (None if np.all(tau_max == 0)
                        else np.where(tau_max == 0, np.finfo(float).max, tau_max)),
            # (ComputedTorqueController has no such port: nothing to hold)
            "freeze_when_saturated": bool(v.get("freeze_when_saturated", True)),
            "depth_loop": DepthToPitch(**{f.name: v[f"depth_{f.name}"]
                                          for f in fields(DepthToPitch)}),
            # the mode parameter holds its item number: compare the item name
            "alloc": alloc if self.item("mode") == "auv_6dof" else None,
            "surge_speed": self.item("surge_speed"),
        }

    def e_max(self, preset) -> np.ndarray | None:
        """Per-channel e_max from the e_max[1..6] ports: -1 preset, 0 no clip (inf)."""
        ch = self.channels()
        pre = np.full(len(ch), np.inf) if preset is None else \
            np.broadcast_to(np.asarray(preset, dtype=float), (len(ch),))
        v = self.vec("e_max")
        out = []
        for k, i in enumerate(ch):
            x = float(v[i])
            if x == -1.0:
                out.append(float(pre[k]))
            elif x == 0.0:
                out.append(np.inf)
            elif x < 0.0:
                raise ParameterProblem(f"parameter e_max[{i + 1}] = {x!r} is negative "
                                       "(-1: preset, 0: no clip)")
            else:
                out.append(x)
        return None if preset is None and np.all(np.isinf(out)) else np.array(out)

    INPUTS = ("eta", "eta_dot", "nu", "eta_d", "eta_d_dot", "eta_d_ddot")
    OUTPUTS = ("tau", "rudder", "stern_plane", "propeller_rpm", "s", "f_hat", "W_norm",
               "theta_d")
    INITIAL_INPUTS = dict.fromkeys(OUTPUTS, (*INPUTS, "u_d", "u_water"))

    def measurement(self) -> tuple[Measurement, Reference]:
        # one array for the six input vectors (a per-step path), handed out as views:
        # a fresh array each step, and the library does not keep or modify its inputs
        a = self.read_ports(self.INPUTS)
        # u_water only where the law reads it (surge_speed = water), so an unused input
        # is never checked
        meas = Measurement(eta=a[0:6], eta_dot=a[6:12], nu=a[12:18],
                           u_water=self.v["u_water"] if self._water else None)
        ref = Reference(eta_d=a[18:24], eta_d_dot=a[24:30], eta_d_ddot=a[30:36],
                        u_d=self.v["u_d"])
        return meas, ref

    _water = False  # surge_speed = water: pass u_water to the law (set in setup)

    def setup(self) -> None:
        self._water = self.item("surge_speed") == "water"
        self.ctrl = self.make_controller()
        self.state = self.ctrl.initial_state()
        meas, ref = self.measurement()
        _, out = self.ctrl.step(self.state, meas, ref, self.start_time, 0.0)
        self.write_outputs(out)

    def write_outputs(self, out) -> None:
        self.write_ports(self.OUTPUTS, [
            *out.tau.tolist(), float(out.rudder), float(out.stern_plane),
            float(out.propeller_rpm), *out.s.tolist(), *out.f_hat.tolist(), float(out.W_norm),
            float(out.theta_d)])

    def step(self, t: float, h: float) -> None:
        meas, ref = self.measurement()
        state, out = self.ctrl.step(self.state, meas, ref, t, h)
        if not all_finite(out.tau, out.s, out.f_hat, state.W, state.z, state.filt):
            raise Diverged(f"controller output or state became non-finite at t = {t!r}: "
                           f"tau = {out.tau.tolist()}")
        self.state = state
        self.write_outputs(out)

    def internal_state(self) -> dict:
        return {"state": self.state}

    def restore_internal_state(self, state: dict) -> None:
        self.state = state["state"]
