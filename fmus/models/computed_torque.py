"""ComputedTorqueController: computed torque on a nominal paper model; RbfSmcController ports.

Thin slave over ``controller.baselines.ComputedTorque`` (paper modes only):
tau = M J^-1 (a - Jdot nu) + C nu + D nu + G with a = eta_d_ddot + Kd de + Kp e,
on the controller's OWN nominal model built from ``parameter_set``, one of
the shipped sets (so model mismatch is studied by giving it another set than
the plant's; it has no coefficient parameters, so no file of one's own). ``f_hat``
carries the model term C nu + D nu + G, ``W_norm`` is 0.
"""

from __future__ import annotations

import numpy as np

from remus_cosim.controller.baselines import ComputedTorque
from remus_cosim.plant.params import DEFAULT_SET, available_sets, load_parameter_set

from ..ports import ETA_LABELS, TAU_LABELS, TAU_UNITS, Port, vector
from .controller_base import CONTROLLER_IO, ControllerSlave, per_dof

MODES = ("paper_steering", "paper_diving")
SETS = tuple(available_sets())
PRESET = -1.0
_DEFAULT = ComputedTorque(mode="paper_diving")
_SHIPPED = {name: load_parameter_set(name) for name in available_sets()}  # see remus_plant


class ComputedTorqueController(ControllerSlave):
    MODEL_DESCRIPTION = ("Computed-torque baseline on a nominal paper model (paper modes); "
                         "same ports as RbfSmcController")
    DOC_EQUATIONS = """
<p><code>a = eta_d_ddot + Kd de + Kp e</code>,
<code>tau = M J^-1 (a - Jdot nu) + C(nu) nu + D(nu) nu + G(eta)</code> on the nominal
reduced model of the mode (paper eq. 5 or 6) with the coefficients of
<code>parameter_set</code>; <code>f_hat</code> = C nu + D nu + G.</p>
"""
    PORTS = (
        *CONTROLLER_IO,
        Port("mode", "parameter", 'Channels: "paper_steering" (x, y) or "paper_diving" '
             "(z, theta)", type="Integer", start="paper_diving", choices=MODES),
        *vector("Kp", "parameter", ETA_LABELS, "1/s2", "Error stiffness Kp of the channel in "
                f"this slot; -1: the default {float(_DEFAULT.Kp[0]):g}", start=PRESET,
                min=PRESET),
        *vector("Kd", "parameter", ETA_LABELS, "1/s", "Error damping Kd of the channel in "
                f"this slot; -1: the default {float(_DEFAULT.Kd[0]):g}", start=PRESET,
                min=PRESET),
        Port("parameter_set", "parameter", "Shipped coefficient set of the controller's nominal "
             "model", type="Integer", start=DEFAULT_SET, choices=SETS),
        *vector("tau_max", "parameter", TAU_LABELS, TAU_UNITS,
                "Output limit |tau| <= tau_max of the channel in this slot; 0: no limit",
                start=0.0, min=0.0),
    )

    def make_controller(self) -> ComputedTorque:
        ch = self.channels()
        params = _SHIPPED[self.item("parameter_set")]
        tau_max = self.vec("tau_max")[list(ch)]
        return ComputedTorque(
            mode=self.item("mode"), params=params,
            Kp=per_dof(self.vec("Kp"), ch, _DEFAULT.Kp[0], "Kp"),
            Kd=per_dof(self.vec("Kd"), ch, _DEFAULT.Kd[0], "Kd"),
            tau_max=(None if np.all(tau_max == 0)
                     else np.where(tau_max == 0, np.finfo(float).max, tau_max)))
