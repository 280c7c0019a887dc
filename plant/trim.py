"""Equilibria (trim) and linearisation of Prestero's 6-DOF model, solved for, not waited for.

An equilibrium at fixed fin angles and propeller speed has constant body
velocities nu and constant roll and pitch (phi, theta); heading, position
and depth may change at constant rates (a straight run, a steady turn, a
steady dive or a helix). Unknowns ``z = [u, v, w, p, q, r, phi, theta]``;
equations ``nu_dot = 0, phi_dot = 0, theta_dot = 0`` (8 x 8), solved with
scipy.optimize.root (MINPACK hybrd) on the fast RHS. The actuator states are
set to their (saturated) commands, so the 15-state x is an equilibrium of
the full model including the lags.

The vehicle is open-loop unstable (see docs/plant.md): equilibria exist but
are not attractors, and several can coexist at one rudder angle (the
classic spiral-manoeuvre hysteresis of a directionally unstable hull). Use
``find_equilibria`` with several guesses to see them all.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import root

from .params import RemusParams
from .remus6dof import EulerSingularityError, make_fast_rhs, saturate_fin

STATE_NAMES = ("u", "v", "w", "p", "q", "r", "phi", "theta")
_IDX = (6, 7, 8, 9, 10, 11, 3, 4)  # positions of STATE_NAMES in the 15-state x


@dataclass(frozen=True)
class Equilibrium:
    """A steady motion of the 6-DOF model (SI units, radians)."""

    params_name: str
    rudder: float  # rad (saturated)
    stern_plane: float  # rad (saturated)
    rpm: float
    nu: tuple[float, float, float, float, float, float]
    phi: float
    theta: float
    eta_dot: tuple[float, float, float, float, float, float]  # at psi = 0
    residual: float  # max |equation| at the solution

    @property
    def speed(self) -> float:
        """Speed through the water |(u, v, w)| [m/s]."""
        return math.sqrt(self.nu[0] ** 2 + self.nu[1] ** 2 + self.nu[2] ** 2)

    @property
    def yaw_rate(self) -> float:
        """psi_dot [rad/s]; negative = turning to port."""
        return self.eta_dot[5]

    @property
    def dive_rate(self) -> float:
        """z_dot [m/s]; positive = going deeper."""
        return self.eta_dot[2]

    @property
    def turn_radius(self) -> float:
        """Horizontal ground speed / |psi_dot| [m] (inf when not turning)."""
        vh = math.hypot(self.eta_dot[0], self.eta_dot[1])
        return math.inf if abs(self.yaw_rate) < 1e-12 else vh / abs(self.yaw_rate)

    @property
    def drift_angle(self) -> float:
        """Sideslip beta = atan2(v, u) [rad]."""
        return math.atan2(self.nu[1], self.nu[0])

    def state(self, x: float = 0.0, y: float = 0.0, z: float = 0.0,
              psi: float = 0.0) -> np.ndarray:
        """The 15-state vector of this equilibrium at the given position and heading."""
        return np.array([x, y, z, self.phi, self.theta, psi, *self.nu,
                         self.rudder, self.stern_plane, self.rpm])

    def inputs(self) -> list[float]:
        """The 12-entry input list (no external force, no current)."""
        return [self.rudder, self.stern_plane, self.rpm] + [0.0] * 9


def _residual_fn(params: RemusParams, u: list[float]):
    f = make_fast_rhs(params)
    x = [0.0] * 15
    x[12], x[13], x[14] = u[0], u[1], u[2]

    def F(z: np.ndarray) -> list[float]:
        for k, i in enumerate(_IDX):
            x[i] = float(z[k])
        try:
            d = f(x, u)
        except EulerSingularityError:
            return [1e6] * 8  # steer the solver away from theta = +/-90 deg
        return [d[6], d[7], d[8], d[9], d[10], d[11], d[3], d[4]]

    return F, f


def solve_equilibrium(params: RemusParams, rudder: float = 0.0, stern_plane: float = 0.0,
                      rpm: float | None = None, guess: Iterable[float] | None = None,
                      tol: float = 1e-10) -> Equilibrium:
    """Solve for the equilibrium nearest ``guess`` (default: straight flight at the
    closed-form speed). Raises RuntimeError if the solver does not reach ``tol``."""
    rpm = params.rpm_nominal if rpm is None else float(rpm)
    dr, ds = saturate_fin(float(rudder), params), saturate_fin(float(stern_plane), params)
    u = [dr, ds, rpm] + [0.0] * 9
    F, f = _residual_fn(params, u)
    if guess is None:
        z0 = np.zeros(8)
        z0[0] = max(straight_flight_speed(params, rpm), 0.1)
    else:
        z0 = np.array(list(guess), dtype=float)
        if z0.shape != (8,):
            raise ValueError(f"solve_equilibrium: guess must have 8 entries {STATE_NAMES}, "
                             f"got {z0.shape}")
    sol = root(F, z0, method="hybr", tol=1e-14)
    res = float(np.max(np.abs(F(sol.x))))
    if not res < tol:
        raise RuntimeError(f"solve_equilibrium: no equilibrium found near {z0.tolist()} "
                           f"(rudder {rudder}, stern_plane {stern_plane}, rpm {rpm}): "
                           f"residual {res:.3g}, solver says: {sol.message}")
    z = sol.x
    x = [0.0, 0.0, 0.0, z[6], z[7], 0.0, *z[:6], dr, ds, rpm]
    d = f(x, u)
    return Equilibrium(params.name, dr, ds, rpm, tuple(float(a) for a in z[:6]), float(z[6]),
                       float(z[7]), tuple(float(a) for a in d[:6]), res)


def find_equilibria(params: RemusParams, rudder: float = 0.0, stern_plane: float = 0.0,
                    rpm: float | None = None,
                    guesses: Iterable[Iterable[float]] | None = None) -> list[Equilibrium]:
    """All distinct equilibria reached from a grid of guesses (yaw rate -0.6..0.6 rad/s,
    pitch -0.5..0.3 rad), sorted by yaw rate. Only forward motion (u > 0)."""
    if guesses is None:
        u0 = max(straight_flight_speed(params, params.rpm_nominal if rpm is None else rpm), 0.1)
        guesses = [[u0, 0, 0, 0, 0, r0, 0, th0]
                   for r0 in np.linspace(-0.6, 0.6, 13) for th0 in (-0.5, 0.0, 0.3)]
    found: list[Equilibrium] = []
    for g0 in guesses:
        try:
            eq = solve_equilibrium(params, rudder, stern_plane, rpm, guess=g0)
        except RuntimeError:
            continue
        z = np.array([*eq.nu, eq.phi, eq.theta])
        if eq.nu[0] <= 0.0 or abs(eq.phi) > math.pi / 2:
            continue
        if not any(np.allclose(z, [*e.nu, e.phi, e.theta], atol=1e-6) for e in found):
            found.append(eq)
    return sorted(found, key=lambda e: e.yaw_rate)


def straight_flight_speed(params: RemusParams, rpm: float | None = None) -> float:
    """Closed-form surge balance T + X_u|u| u|u| = 0 -> u = sqrt(T / -X_u|u|) [m/s]."""
    from .remus6dof import thrust_from_rpm

    T = thrust_from_rpm(params.rpm_nominal if rpm is None else float(rpm), params)
    return math.copysign(math.sqrt(abs(T) / -params.X_uabsu), T)


def linearize(params: RemusParams, eq: Equilibrium, eps: float = 1e-6) -> np.ndarray:
    """A = d[nu_dot, phi_dot, theta_dot]/d[u, v, w, p, q, r, phi, theta] at eq (central
    differences of the fast RHS, actuators held). x, y, z, psi are neutral and left out."""
    u = eq.inputs()
    f = make_fast_rhs(params)
    x0 = eq.state()
    A = np.zeros((8, 8))
    rows = [6, 7, 8, 9, 10, 11, 3, 4]
    for j, i in enumerate(_IDX):
        dx = np.zeros(15)
        dx[i] = eps
        fp = np.array(f((x0 + dx).tolist(), u))
        fm = np.array(f((x0 - dx).tolist(), u))
        A[:, j] = (fp[rows] - fm[rows]) / (2.0 * eps)
    return A


def sway_yaw_stability_determinant(params: RemusParams, u: float) -> float:
    """Straight-line stability determinant Y_v N_r - N_v (Y_r - m u) of the linear sway-yaw
    model at surge speed u, with Y_v = Y_uv u, Y_r = Y_ur u, N_v = N_uv u, N_r = N_ur u
    (Prestero's linear terms; the quadratic drag vanishes at v = r = 0). Negative means
    open-loop unstable in sway-yaw (Munk moment N_uv beats the fins and N_ur damping)."""
    Y_v, Y_r = params.Y_uv * u, params.Y_ur * u
    N_v, N_r = params.N_uv * u, params.N_ur * u
    return Y_v * N_r - N_v * (Y_r - params.m * u)
