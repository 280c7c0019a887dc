"""Allocation of the commanded surge force X, pitch moment M and yaw moment N to actuators.

Model of the actuators (Prestero 2001, the plant's coefficients):

    N = N_uudr u^2 delta_r,     Y = Y_uudr u^2 delta_r      (rudder)
    M = M_uuds u^2 delta_s,     Z = Z_uuds u^2 delta_s      (stern planes)
    X = X_prop_nominal (n / n_nominal) |n / n_nominal|      (propeller)

inverted at the current surge speed u (floored at ``u_min`` so the fins are
not asked for infinite angles near rest), then saturated. The side forces Y
and Z come along with the moments; the vehicle is underactuated and they are
not allocated. Sign convention (docs/architecture.md): N_uudr < 0, so a
positive rudder gives a negative yaw moment (turn to port); M_uuds < 0, so a
positive stern plane gives a negative pitch moment (nose down).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class AllocationParams:
    """Actuator coefficients. Defaults: Prestero (2001), see shared notes remus-models.md."""

    Y_uudr: float = 9.64  # N s^2/m^2/rad
    N_uudr: float = -6.15  # N s^2/m/rad
    Z_uuds: float = -9.64
    M_uuds: float = -6.15
    X_prop_nominal: float = 3.86  # N at rpm_nominal
    rpm_nominal: float = 1500.0
    fin_limit: float = 0.2374  # rad, 13.6 deg
    rpm_min: float = 0.0  # no reversing (our choice)
    rpm_max: float = 2000.0  # rpm (our choice; the plant clips with its own limit)
    u_min: float = 0.5  # m/s, floor of the speed used to invert the fin terms (our choice)

    def __post_init__(self):
        if not (self.N_uudr < 0 and self.M_uuds < 0):
            raise ValueError(
                f"AllocationParams: the project convention needs N_uudr < 0 and M_uuds < 0 "
                f"(got N_uudr={self.N_uudr}, M_uuds={self.M_uuds})")
        for name in ("X_prop_nominal", "rpm_nominal", "fin_limit", "u_min"):
            if not getattr(self, name) > 0:
                raise ValueError(f"AllocationParams.{name} must be positive, "
                                 f"got {getattr(self, name)}")
        if not self.rpm_min < self.rpm_max:
            raise ValueError(f"AllocationParams: rpm_min ({self.rpm_min}) must be below "
                             f"rpm_max ({self.rpm_max})")

    @classmethod
    def from_params(cls, p, **overrides) -> AllocationParams:
        """Copy the coefficients from a plant parameter set (plant.params.RemusParams)."""
        kw = {k: float(getattr(p, k)) for k in
              ("Y_uudr", "N_uudr", "Z_uuds", "M_uuds", "X_prop_nominal", "rpm_nominal",
               "fin_limit")}
        # the plant's thrust limit, expressed as a propeller speed through the rpm mapping
        kw["rpm_max"] = kw["rpm_nominal"] * float(np.sqrt(p.thrust_limit / p.X_prop_nominal))
        kw.update(overrides)
        return cls(**kw)

    def thrust(self, rpm: float) -> float:
        r = rpm / self.rpm_nominal
        return self.X_prop_nominal * r * abs(r)

    def limits(self, u: float) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of (X, M, N) reachable at surge speed u."""
        lo, hi = self.limits_scalar(u)
        return np.array(lo), np.array(hi)

    def limits_scalar(self, u: float) -> tuple[list[float], list[float]]:
        """``limits`` as two lists of 3 numbers."""
        u2 = max(u * u, self.u_min ** 2)
        m = abs(self.M_uuds) * u2 * self.fin_limit
        n = abs(self.N_uudr) * u2 * self.fin_limit
        return [self.thrust(self.rpm_min), -m, -n], [self.thrust(self.rpm_max), m, n]


@dataclass(frozen=True)
class ActuatorCommands:
    rudder: float  # rad
    stern_plane: float  # rad
    propeller_rpm: float  # rpm
    saturated: tuple[bool, bool, bool]  # X, M, N hit a limit


def allocate(a: AllocationParams, X: float, M: float, N: float, u: float) -> ActuatorCommands:
    """Invert the fin and propeller terms at speed u, then saturate."""
    u2 = max(u * u, a.u_min ** 2)
    dr = N / (a.N_uudr * u2)
    ds = M / (a.M_uuds * u2)
    n = a.rpm_nominal * np.sign(X) * np.sqrt(abs(X) / a.X_prop_nominal)
    sat = (not a.rpm_min <= n <= a.rpm_max, abs(ds) > a.fin_limit, abs(dr) > a.fin_limit)
    return ActuatorCommands(
        rudder=float(np.clip(dr, -a.fin_limit, a.fin_limit)),
        stern_plane=float(np.clip(ds, -a.fin_limit, a.fin_limit)),
        propeller_rpm=float(np.clip(n, a.rpm_min, a.rpm_max)), saturated=sat)


def _clip(x: float, lo: float, hi: float) -> float:
    """float(np.clip(x, lo, hi)) for lo <= hi: a tie keeps x, NaN stays NaN."""
    x = x if (x >= lo or x != x) else lo
    return float(x if (x <= hi or x != x) else hi)


def allocate_scalar(a: AllocationParams, X: float, M: float, N: float,
                    u: float) -> tuple[float, float, float]:
    """(rudder, stern_plane, propeller_rpm) of ``allocate`` (same arithmetic, in Python
    floats: np.sign(0.0) and np.sign(-0.0) are 0.0, np.sqrt is the IEEE square root)."""
    u2 = max(u * u, a.u_min ** 2)
    dr = N / (a.N_uudr * u2)
    ds = M / (a.M_uuds * u2)
    sgn = 1.0 if X > 0.0 else (-1.0 if X < 0.0 else (0.0 if X == 0.0 else X))
    n = a.rpm_nominal * sgn * math.sqrt(abs(X) / a.X_prop_nominal)
    return (_clip(dr, -a.fin_limit, a.fin_limit), _clip(ds, -a.fin_limit, a.fin_limit),
            _clip(n, a.rpm_min, a.rpm_max))
