"""Guidance: line-of-sight heading commands for horizontal paths and a depth -> pitch outer loop.

Line of sight after Fossen (2021, "Handbook of Marine Craft Hydrodynamics
and Motion Control", 2nd ed., Ch. 12, lookahead-based steering):

    psi_d = alpha_p - atan(y_e / Delta)

with alpha_p the path-tangential angle at the point of the path nearest the
vehicle, y_e the cross-track error (positive when the vehicle is to
starboard of the path, i.e. to the right of the direction of travel) and
Delta > 0 the lookahead distance. NED frame: x north, y east, psi from north
towards east. The commanded rate psi_d_dot is returned as 0 (the heading
channel then damps on -r); the paper does not use LOS, so this is our choice.

Depth -> pitch (our choice, the paper has no outer loop):

    theta_d = clip(-atan((z_d - z) / Delta_z) - k_i int(z_d - z), -theta_max, theta_max)

z is down and positive pitch is nose up, so a vehicle above its set-point
(z_d > z) gets a nose-down (negative) pitch command; its analytic rate
theta_d_dot = -(dz_d - dz) / (Delta_z (1 + ((z_d - z)/Delta_z)^2)) - k_i (z_d - z)
(0 while clipped).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def wrap_angle(a):
    """Wrap to [-pi, pi)."""
    if type(a) is float:  # the scalar branch below without np.ndim: the same float ops
        return (a + math.pi) % (2.0 * math.pi) - math.pi
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi if np.ndim(a) else \
        float((a + np.pi) % (2.0 * np.pi) - np.pi)


def _check_positive(name: str, v: float) -> float:
    v = float(v)
    if not (np.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a positive number, got {v}")
    return v


@dataclass(frozen=True)
class DepthToPitch:
    """Depth outer loop, line of sight in the vertical plane plus integral action:

        theta_d = clip(-atan((z_d - z) / Delta_z) - k_i int(z_d - z) dt, +/-theta_max)

    The integral is needed because a buoyant vehicle (REMUS: B - W = 7 N) holds
    depth only flying nose down; without it the steady depth error is
    Delta_z tan(theta_trim) (18 cm at Prestero's trim of -0.045 rad at 1.5 m/s,
    controller.design.trim_level_flight). The
    integral's state lives in the controller state (``ControllerState.filt``)
    and is held while theta_d is clipped (anti-windup). Defaults (our choices):
    lookahead 4 m (about 3 hull lengths of 1.33 m, Prestero 2001), pitch limit
    0.35 rad (20 deg, inside the stern planes' authority at 1.5 m/s), k_i = 0.02
    rad/(m s) (critically damps z'' = (u/Delta) e' + u k_i e at u = 1.5 m/s)."""

    lookahead: float = 4.0  # m
    theta_max: float = 0.35  # rad
    ki: float = 0.02  # rad/(m s)

    def __post_init__(self):
        _check_positive("DepthToPitch.lookahead", self.lookahead)
        _check_positive("DepthToPitch.theta_max", self.theta_max)
        if not (np.isfinite(self.ki) and self.ki >= 0):
            raise ValueError(f"DepthToPitch.ki must be >= 0, got {self.ki}")

    def pitch_command(self, z_d: float, z_d_dot: float, z: float, z_dot: float,
                      z_int: float = 0.0):
        """(theta_d, theta_d_dot, clipped) for depth set-point z_d (m, down positive);
        ``z_int`` is the integral of z_d - z so far (m s)."""
        e = z_d - z
        r = e / self.lookahead
        theta = -np.arctan(r) - self.ki * z_int
        if abs(theta) >= self.theta_max:
            return float(np.sign(theta) * self.theta_max), 0.0, True
        theta_dot = -(z_d_dot - z_dot) / (self.lookahead * (1.0 + r * r)) - self.ki * e
        return float(theta), float(theta_dot), False


def los_heading(alpha_p: float, y_e: float, lookahead: float) -> float:
    """psi_d = alpha_p - atan(y_e / Delta), wrapped to [-pi, pi)."""
    return wrap_angle(alpha_p - np.arctan(y_e / lookahead))


@dataclass(frozen=True)
class LineLos:
    """Straight line from p0 = (x0, y0) to p1 = (x1, y1), m."""

    p0: tuple[float, float]
    p1: tuple[float, float]
    lookahead: float = 4.0

    def __post_init__(self):
        _check_positive("LineLos.lookahead", self.lookahead)
        if np.hypot(self.p1[0] - self.p0[0], self.p1[1] - self.p0[1]) == 0:
            raise ValueError(f"LineLos: p0 and p1 coincide ({self.p0})")

    def errors(self, x: float, y: float):
        """(alpha_p, along-track s, cross-track y_e)."""
        a = np.arctan2(self.p1[1] - self.p0[1], self.p1[0] - self.p0[0])
        dx, dy = x - self.p0[0], y - self.p0[1]
        return float(a), float(dx * np.cos(a) + dy * np.sin(a)), \
            float(-dx * np.sin(a) + dy * np.cos(a))

    def heading(self, x: float, y: float) -> float:
        a, _, ye = self.errors(x, y)
        return los_heading(a, ye, self.lookahead)


@dataclass(frozen=True)
class CircleLos:
    """Circle of radius R about (cx, cy). direction = +1: angle phi increasing, i.e.
    x = cx + R cos(phi), y = cy + R sin(phi) with phi growing (the paper's circle,
    clockwise seen from above in NED); -1 the other way."""

    centre: tuple[float, float] = (1.0, 0.0)  # the paper's circle centre, Sec. 5.1
    radius: float = 10.0  # m, paper Sec. 5.1
    direction: int = 1
    lookahead: float = 4.0

    def __post_init__(self):
        _check_positive("CircleLos.radius", self.radius)
        _check_positive("CircleLos.lookahead", self.lookahead)
        if self.direction not in (1, -1):
            raise ValueError(f"CircleLos.direction must be +1 or -1, got {self.direction}")

    def heading(self, x: float, y: float) -> float:
        phi = np.arctan2(y - self.centre[1], x - self.centre[0])
        rho = np.hypot(x - self.centre[0], y - self.centre[1])
        alpha = phi + self.direction * np.pi / 2
        y_e = self.direction * (self.radius - rho)
        return los_heading(alpha, y_e, self.lookahead)


@dataclass
class WaypointState:
    """Index of the active segment (the only state of waypoint guidance)."""

    k: int = 0


@dataclass(frozen=True)
class WaypointLos:
    """LOS along the legs of a waypoint list; switch to the next leg when the
    vehicle is within ``accept_radius`` of the leg's end or past it."""

    waypoints: tuple[tuple[float, float], ...]
    lookahead: float = 4.0
    accept_radius: float = 2.0

    def __post_init__(self):
        if len(self.waypoints) < 2:
            raise ValueError(f"WaypointLos needs at least 2 waypoints, got {len(self.waypoints)}")
        _check_positive("WaypointLos.lookahead", self.lookahead)
        _check_positive("WaypointLos.accept_radius", self.accept_radius)

    def leg(self, k: int) -> LineLos:
        return LineLos(self.waypoints[k], self.waypoints[k + 1], self.lookahead)

    def step(self, state: WaypointState, x: float, y: float) -> tuple[WaypointState, float]:
        """Advance the leg index if due; return (new state, psi_d). The last leg is
        followed on beyond its end."""
        k = state.k
        while k < len(self.waypoints) - 2:
            leg = self.leg(k)
            _, along, _ = leg.errors(x, y)
            length = np.hypot(leg.p1[0] - leg.p0[0], leg.p1[1] - leg.p0[1])
            if np.hypot(x - leg.p1[0], y - leg.p1[1]) < self.accept_radius or along > length:
                k += 1
            else:
                break
        return WaypointState(k), self.leg(k).heading(x, y)
