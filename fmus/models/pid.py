"""PidController: per-channel PID baseline with exactly the ports of RbfSmcController.

Thin slave over ``controller.baselines.Pid``: tau = Kp e + Ki int(e) + Kd de
per channel, integral held while the output is clipped. ``f_hat`` carries the
integral term, ``s`` the sliding variable with Lambda = Kp / Kd (so figures
compare with the SMC laws), ``W_norm`` is 0. Gains -1 take the mode preset
(controller.baselines.PID_PRESETS).
"""

from __future__ import annotations

import numpy as np

from remus_cosim.controller.baselines import PID_PRESETS, Pid

from ..ports import ETA_LABELS, Port, vector
from .controller_base import (
    CONTROLLER_COMMON_PARAMETERS,
    CONTROLLER_IO,
    E_MAX_PORTS,
    MODE_TEXT,
    MODES,
    ControllerSlave,
    per_dof,
)

PRESET = -1.0


def _preset_text(gain: str) -> str:
    parts = []
    for mode in MODES:
        v = np.atleast_1d(PID_PRESETS[mode][gain])
        parts.append(f"{mode} " + (f"{v[0]:g}" if np.all(v == v[0])
                                   else "[" + ", ".join(f"{x:g}" for x in v) + "]"))
    return "; ".join(parts)


def _gain(name: str, what: str) -> tuple[Port, ...]:
    return vector(name, "parameter", ETA_LABELS, "1",
                  f"{what}; -1: the mode preset ({_preset_text(name)})", start=PRESET,
                  min=PRESET)


class PidController(ControllerSlave):
    MODEL_DESCRIPTION = ("PID baseline controller per channel, tau = Kp e + Ki int(e) + Kd de; "
                         "same ports as RbfSmcController")
    DOC_EQUATIONS = """
<p>Per channel: <code>e = eta_d - eta</code>, <code>tau = Kp e + Ki z + Kd de</code>,
<code>z_{k+1} = z_k + h e_k</code> (held while tau is clipped: anti-windup).
auv_6dof: surge speed, pitch from the depth outer loop, heading, allocated to the
actuators as in RbfSmcController.</p>
"""
    PORTS = (
        *CONTROLLER_IO,
        Port("mode", "parameter", f"Channels and preset: {MODE_TEXT}", type="Integer",
             start="paper_steering", choices=MODES),
        *_gain("Kp", "Proportional gain of the channel in this slot (N/m or N m/rad)"),
        *_gain("Ki", "Integral gain (N/(m s) or N m/(rad s))"),
        *_gain("Kd", "Derivative gain (N s/m or N m s/rad)"),
        *E_MAX_PORTS,
        *CONTROLLER_COMMON_PARAMETERS,
    )

    def make_controller(self) -> Pid:
        mode = self.item("mode")
        ch = self.channels()
        gains = {k: per_dof(self.vec(k), ch, PID_PRESETS[mode][k], k) for k in ("Kp", "Ki", "Kd")}
        return Pid(mode=mode, **gains, e_max=self.e_max(PID_PRESETS[mode].get("e_max")),
                   **self.common_options())
