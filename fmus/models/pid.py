"""PidController: per-channel PID baseline with exactly the ports of RbfSmcController.

Thin slave over ``controller.baselines.Pid``: tau = Kp e + Ki int(e) + Kd de
per channel, integral held while the output is clipped. ``f_hat`` carries the
integral term, ``s`` the sliding variable with Lambda = Kp / Kd (so figures
compare with the SMC laws), ``W_norm`` is 0.
"""

from __future__ import annotations

from controller.baselines import Pid

from ..ports import ETA_LABELS, Port, vector
from .controller_base import (
    CONTROLLER_COMMON_PARAMETERS,
    CONTROLLER_IO,
    MODE_TEXT,
    MODES,
    ControllerSlave,
)

_DEFAULT = Pid(mode="paper_steering")  # the class defaults are the same for every mode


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
        Port("mode", "parameter", f"Channels: {MODE_TEXT}", type="String",
              start="paper_steering", choices=MODES),
        *vector("Kp", "parameter", ETA_LABELS, "1", "Proportional gain of the channel in this "
                "slot (N/m or N m/rad)", start=float(_DEFAULT.Kp[0]), min=0.0),
        *vector("Ki", "parameter", ETA_LABELS, "1", "Integral gain (N/(m s) or N m/(rad s))",
                start=float(_DEFAULT.Ki[0]), min=0.0),
        *vector("Kd", "parameter", ETA_LABELS, "1", "Derivative gain (N s/m or N m s/rad)",
                start=float(_DEFAULT.Kd[0]), min=0.0),
        *CONTROLLER_COMMON_PARAMETERS,
    )

    def make_controller(self) -> Pid:
        ch = list(self.channels())
        return Pid(mode=self.v["mode"], Kp=self.vec("Kp")[ch], Ki=self.vec("Ki")[ch],
                   Kd=self.vec("Kd")[ch], **self.common_options())
