"""A plain-numpy closed loop (plant + controller + reference), no FMI: the monolithic baseline.

Time grid t_k = t0 + k h (integer counter). With ``delay=1`` (default) the
plant integrates [t_k, t_k+1] with the controller output computed at t_{k-1}
from the plant outputs at t_{k-1}: what a Jacobi co-simulation master gives
when the controller's outputs become visible after its doStep. ``delay=0``
applies the output computed from y_k at once (an ideal sampled controller).
In the paper modes the controller's tau goes to the plant's ``tau_ext``; in
``auv_6dof`` only the actuator commands (rudder, stern plane, rpm) are applied.
"""

from __future__ import annotations

import numpy as np

from remus_cosim.plant.interface import PlantInputs

from .api import Measurement


def simulate(plant, controller, reference, eta0, nu0, t_end: float, h: float, delay: int = 1,
             current_ned=(0.0, 0.0, 0.0), t0: float = 0.0,
             x0: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """Run and return arrays t, eta, nu, eta_d, tau, s, f_hat, W_norm, rudder, stern_plane,
    propeller_rpm (row k at t_k; the outputs are those computed at t_k) and the final
    controller ``state``. ``x0``: the plant's full initial state (default
    ``plant.initial_state(eta0, nu0)``), e.g. with the propeller already spinning."""
    if delay not in (0, 1):
        raise ValueError(f"delay must be 0 or 1 steps, got {delay}")
    if not (h > 0 and t_end > t0):
        raise ValueError(f"need h > 0 and t_end > t0, got h={h}, t0={t0}, t_end={t_end}")
    n = int(round((t_end - t0) / h))
    cur = np.asarray(current_ned, dtype=float)
    x = (plant.initial_state(np.asarray(eta0, dtype=float), np.asarray(nu0, dtype=float))
         if x0 is None else np.array(x0, dtype=float))
    st = controller.initial_state()
    applied = PlantInputs(current_ned=cur)
    actuated = getattr(controller, "mode", None) == "auv_6dof"
    rec = {k: [] for k in ("t", "eta", "nu", "eta_d", "tau", "s", "f_hat", "W_norm", "rudder",
                           "stern_plane", "propeller_rpm", "theta_d")}
    for k in range(n + 1):
        t = t0 + k * h
        y = plant.outputs(x, applied)
        ref = reference.evaluate(t, y.eta)
        st, out = controller.step(st, Measurement(y.eta, y.eta_dot, y.nu), ref, t, h)
        for key, val in (("t", t), ("eta", y.eta), ("nu", y.nu), ("eta_d", ref.eta_d),
                         ("tau", out.tau), ("s", out.s), ("f_hat", out.f_hat),
                         ("W_norm", out.W_norm), ("rudder", out.rudder),
                         ("stern_plane", out.stern_plane),
                         ("propeller_rpm", out.propeller_rpm), ("theta_d", out.theta_d)):
            rec[key].append(val)
        if k == n:
            break
        # paper modes drive the plant through tau_ext; auv_6dof only through the
        # actuators (its tau is what was allocated, not an extra force)
        tau_ext = np.zeros(6) if actuated else out.tau
        new = PlantInputs(rudder=out.rudder, stern_plane=out.stern_plane,
                          propeller_rpm=out.propeller_rpm, tau_ext=tau_ext, current_ned=cur)
        if delay == 0:
            applied = new
        x = plant.step(x, applied, t, h)
        if not np.all(np.isfinite(x)):
            raise FloatingPointError(f"closed loop diverged at t = {t + h:.3f} s "
                                     f"({controller.name} on {type(plant).__name__})")
        applied = new
    result = {k: np.array(v) for k, v in rec.items()}
    result["state"] = st
    return result
