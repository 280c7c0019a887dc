"""Gain design aid for auv_6dof: trim, linearisation, closed-loop eigenvalues (Prestero 6-DOF).

The AUV_6DOF pitch and heading gains come from here (docs/controller.md):

1. ``trim_level_flight(p, u)``: least squares on ``plant.remus6dof.rhs`` for
   straight level flight at surge speed u: unknowns roll, pitch, v, w, rudder,
   stern plane, rpm; equations nu_dot = 0 and z_dot = 0.
2. ``linearise(p, x0, u0)``: central differences of the 15-state rhs (fin and
   propeller lags included) with respect to the state and the three commands.
3. ``closed_loop_max_real(...)``: the law of this package, linearised (no
   saturation, no e_max, adaptation off: PD on s), closed around (2);
   returns the largest real part of the eigenvalues (the zero eigenvalues of
   x, y and of the depth/heading integrators of the free position are left out).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from remus_cosim.plant.remus6dof import rhs


def _state(p, u: float, z: np.ndarray):
    phi, th, v, w, dr, ds, n = z
    x = np.zeros(15)
    x[3], x[4], x[6], x[7], x[8], x[12], x[13], x[14] = phi, th, u, v, w, dr, ds, n
    cmd = np.zeros(12)
    cmd[0], cmd[1], cmd[2] = dr, ds, n
    return x, cmd


def trim_level_flight(p, u: float = 1.5):
    """(x0, u0, z) with z = [phi, theta, v, w, rudder, stern_plane, rpm] at trim."""
    def residual(z):
        x, cmd = _state(p, u, z)
        d = rhs(0.0, x, cmd, p)
        return np.r_[d[6:12], d[2]]

    sol = least_squares(residual, [0, 0, 0, 0, 0, 0, p.rpm_nominal], xtol=1e-14, ftol=1e-14)
    if np.abs(sol.fun).max() > 1e-9:
        raise RuntimeError(f"trim_level_flight: no trim at u = {u} m/s "
                           f"(residual {np.abs(sol.fun).max():.2e})")
    x0, u0 = _state(p, u, sol.x)
    return x0, u0, sol.x


def linearise(p, x0: np.ndarray, u0: np.ndarray):
    """A (15 x 15), B (15 x 3: rudder, stern plane, rpm commands)."""
    f = lambda x, c: rhs(0.0, x, c, p)  # noqa: E731
    A = np.zeros((15, 15))
    B = np.zeros((15, 3))
    for i in range(15):
        d = np.zeros(15)
        d[i] = 1e-6
        A[:, i] = (f(x0 + d, u0) - f(x0 - d, u0)) / 2e-6
    for j, step in enumerate((1e-6, 1e-6, 1e-3)):
        d = np.zeros(12)
        d[j] = step
        B[:, j] = (f(x0, u0 + d) - f(x0, u0 - d)) / (2 * step)
    return A, B


def closed_loop_max_real(p, Lambda=(1.0, 1.0, 1.0), Kv=(20.0, 30.0, 30.0),
                         lookahead: float = 4.0, u: float = 1.5) -> float:
    """Largest real part of the closed-loop eigenvalues (channels surge, pitch, heading)."""
    x0, u0, z = trim_level_flight(p, u)
    A, B = linearise(p, x0, u0)
    lu, lt, lp = Lambda
    ku, kt, kp = Kv
    E = np.eye(15)
    zdot, thdot, psidot = A[2], A[4], A[5]
    N = kp * (-lp * E[5] - psidot)
    theta_d = E[2] / lookahead  # -atan((z_d - z)/Delta) linearised, z_d = 0
    M = kt * (lt * (theta_d - E[4]) + (zdot / lookahead - thdot))
    X = ku * (-E[6])
    dT_dn = 2 * p.X_prop_nominal * z[6] / p.rpm_nominal**2
    K = np.vstack([N / (p.N_uudr * u * u), M / (p.M_uuds * u * u), X / dT_dn])
    ev = np.linalg.eigvals(A + B @ K)
    return float(ev[np.abs(ev) > 1e-9].real.max())
