"""Ocean current models: constant, first-order Gauss-Markov, piecewise schedule.

All return the current velocity in NED, ``v_c = [V cos(beta), V sin(beta), w_c]``
[m/s], where V is the horizontal speed, beta the direction the water moves
TOWARD measured clockwise from north [rad] (Fossen 2011 sec. 8.3), and w_c
the vertical component (positive down). The plants take it through the
relative velocity nu_r = nu - [R^T v_c; 0].

Pure step API: ``state = model.initial_state()``, then
``state, current_ned = model.step(state, h)`` advances by h and returns the
current at the new time; ``model.current(state)`` gives it without stepping.
``step(state, h, t_new=...)`` sets the new time exactly (a master's
``t0 + k h`` grid) instead of ``t + h``.
The state is a frozen dataclass holding everything, including the random
generator's state (``to_dict``/``from_dict`` save and restore it as plain
JSON-able data), so a restored state continues bit-identically.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np


def current_ned(speed: float, direction: float, vertical: float = 0.0) -> np.ndarray:
    """[V cos(beta), V sin(beta), w_c] in NED [m/s]."""
    return np.array([speed * math.cos(direction), speed * math.sin(direction), vertical])


def _finite(name: str, value: float, model: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{model}: {name} must be a finite number, got {value!r}")
    return float(value)


def _check_h(h: float, model: str) -> float:
    if not isinstance(h, (int, float)) or not math.isfinite(h) or h < 0.0:
        raise ValueError(f"{model}.step: h must be finite and >= 0, got {h!r}")
    return float(h)


@dataclass(frozen=True)
class CurrentState:
    """Whole state of a current model: time, step count, speed, direction, RNG state."""

    t: float = 0.0
    k: int = 0
    speed: float = 0.0  # m/s
    direction: float = 0.0  # rad
    rng_state: dict[str, Any] | None = field(default=None, compare=True)

    def to_dict(self) -> dict[str, Any]:
        return {"t": self.t, "k": self.k, "speed": self.speed, "direction": self.direction,
                "rng_state": _copy_state(self.rng_state)}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CurrentState:
        return cls(t=float(d["t"]), k=int(d["k"]), speed=float(d["speed"]),
                   direction=float(d["direction"]), rng_state=_copy_state(d.get("rng_state")))


def _copy_state(s: dict[str, Any] | None) -> dict[str, Any] | None:
    if s is None:
        return None
    return {k: (_copy_state(v) if isinstance(v, dict) else v) for k, v in s.items()}


@dataclass(frozen=True)
class ConstantCurrent:
    """Constant current: speed [m/s], direction [rad, toward, from north], vertical [m/s, down]."""

    speed: float = 0.0
    direction: float = 0.0
    vertical: float = 0.0

    def __post_init__(self) -> None:
        for name in ("speed", "direction", "vertical"):
            _finite(name, getattr(self, name), "ConstantCurrent")
        if self.speed < 0.0:
            raise ValueError(f"ConstantCurrent: speed must be >= 0, got {self.speed!r} "
                             "(use the direction for the sense)")

    def initial_state(self) -> CurrentState:
        return CurrentState(speed=self.speed, direction=self.direction)

    def current(self, state: CurrentState) -> np.ndarray:
        return current_ned(self.speed, self.direction, self.vertical)

    def step(self, state: CurrentState, h: float,
             t_new: float | None = None) -> tuple[CurrentState, np.ndarray]:
        h = _check_h(h, "ConstantCurrent")
        t = state.t + h if t_new is None else float(t_new)
        new = replace(state, t=t, k=state.k + 1)
        return new, self.current(new)


@dataclass(frozen=True)
class GaussMarkovCurrent:
    """First-order Gauss-Markov speed and direction (Fossen 2011 eq. 8.5), seeded.

    Each of x in {speed, direction} obeys dx/dt = -(x - x_mean)/T + w(t) with
    white noise w scaled so that x has the stationary standard deviation
    ``*_sigma``. It is discretised exactly over each step h:

        x_{k+1} = x_mean + a (x_k - x_mean) + sigma sqrt(1 - a^2) n_k,  a = exp(-h/T),

    with n_k standard normal from numpy's PCG64 seeded by ``seed``. The speed is
    then clipped to [0, max_speed] (as Fossen's saturation). Deterministic
    under the seed for a given sequence of step sizes (a different h gives a
    different, statistically equivalent realisation). The process starts at
    its means.
    """

    mean_speed: float = 0.2  # m/s
    speed_sigma: float = 0.05  # m/s, stationary standard deviation
    speed_time_constant: float = 100.0  # s
    mean_direction: float = 0.0  # rad
    direction_sigma: float = 0.2  # rad
    direction_time_constant: float = 200.0  # s
    max_speed: float = 1.0  # m/s
    vertical: float = 0.0  # m/s, positive down, constant
    seed: int = 0

    def __post_init__(self) -> None:
        m = "GaussMarkovCurrent"
        for name in ("mean_speed", "speed_sigma", "speed_time_constant", "mean_direction",
                     "direction_sigma", "direction_time_constant", "max_speed", "vertical"):
            _finite(name, getattr(self, name), m)
        for name in ("speed_time_constant", "direction_time_constant"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{m}: {name} must be > 0, got {getattr(self, name)!r}")
        for name in ("speed_sigma", "direction_sigma", "mean_speed"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{m}: {name} must be >= 0, got {getattr(self, name)!r}")
        if self.max_speed < self.mean_speed:
            raise ValueError(f"{m}: max_speed ({self.max_speed}) must be >= mean_speed "
                             f"({self.mean_speed})")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"{m}: seed must be a non-negative integer, got {self.seed!r}")

    def initial_state(self) -> CurrentState:
        rng = np.random.Generator(np.random.PCG64(self.seed))
        return CurrentState(speed=self.mean_speed, direction=self.mean_direction,
                            rng_state=_copy_state(rng.bit_generator.state))

    def current(self, state: CurrentState) -> np.ndarray:
        return current_ned(state.speed, state.direction, self.vertical)

    def step(self, state: CurrentState, h: float,
             t_new: float | None = None) -> tuple[CurrentState, np.ndarray]:
        h = _check_h(h, "GaussMarkovCurrent")
        t = state.t + h if t_new is None else float(t_new)
        if state.rng_state is None:
            raise ValueError("GaussMarkovCurrent.step: state has no rng_state; "
                             "start from initial_state()")
        bg = np.random.PCG64()
        bg.state = _copy_state(state.rng_state)
        n_speed, n_dir = np.random.Generator(bg).standard_normal(2).tolist()
        a_s = math.exp(-h / self.speed_time_constant)
        a_d = math.exp(-h / self.direction_time_constant)
        speed = (self.mean_speed + a_s * (state.speed - self.mean_speed)
                 + self.speed_sigma * math.sqrt(1.0 - a_s * a_s) * n_speed)
        speed = min(max(speed, 0.0), self.max_speed)
        direction = (self.mean_direction + a_d * (state.direction - self.mean_direction)
                     + self.direction_sigma * math.sqrt(1.0 - a_d * a_d) * n_dir)
        new = CurrentState(t=t, k=state.k + 1, speed=speed, direction=direction,
                           rng_state=_copy_state(bg.state))
        return new, self.current(new)


@dataclass(frozen=True)
class ScheduledCurrent:
    """Piecewise schedule: rows (t_start [s], speed [m/s], direction [rad], vertical [m/s]).

    ``interpolation="hold"`` keeps each row's values until the next row's
    t_start; ``"linear"`` interpolates between rows (speed, direction and
    vertical separately). Before the first row the first row holds, after the
    last the last.
    """

    rows: tuple[tuple[float, float, float, float], ...]
    interpolation: str = "hold"

    def __post_init__(self) -> None:
        m = "ScheduledCurrent"
        if self.interpolation not in ("hold", "linear"):
            raise ValueError(f"{m}: interpolation must be 'hold' or 'linear', "
                             f"got {self.interpolation!r}")
        if len(self.rows) == 0:
            raise ValueError(f"{m}: rows must not be empty")
        rows = []
        for i, row in enumerate(self.rows):
            if len(row) != 4:
                raise ValueError(f"{m}: rows[{i}] must be (t_start, speed, direction, vertical), "
                                 f"got {row!r}")
            rows.append(tuple(_finite(f"rows[{i}][{j}]", v, m) for j, v in enumerate(row)))
            if rows[-1][1] < 0.0:
                raise ValueError(f"{m}: rows[{i}] speed must be >= 0, got {rows[-1][1]!r}")
            if i and rows[i][0] <= rows[i - 1][0]:
                raise ValueError(f"{m}: rows[{i}] t_start {rows[i][0]} must be after "
                                 f"rows[{i - 1}] t_start {rows[i - 1][0]}")
        object.__setattr__(self, "rows", tuple(rows))

    def _values(self, t: float) -> tuple[float, float, float]:
        rows = self.rows
        if t <= rows[0][0]:
            return rows[0][1:]
        for i in range(len(rows) - 1):
            t0, t1 = rows[i][0], rows[i + 1][0]
            if t < t1:
                if self.interpolation == "hold":
                    return rows[i][1:]
                a = (t - t0) / (t1 - t0)
                return tuple(v0 + a * (v1 - v0) for v0, v1 in zip(rows[i][1:], rows[i + 1][1:],
                                                                   strict=True))
        return rows[-1][1:]

    def initial_state(self) -> CurrentState:
        speed, direction, _ = self._values(0.0)
        return CurrentState(speed=speed, direction=direction)

    def current(self, state: CurrentState) -> np.ndarray:
        return current_ned(*self._values(state.t))

    def step(self, state: CurrentState, h: float,
             t_new: float | None = None) -> tuple[CurrentState, np.ndarray]:
        h = _check_h(h, "ScheduledCurrent")
        t = state.t + h if t_new is None else float(t_new)
        speed, direction, vertical = self._values(t)
        new = CurrentState(t=t, k=state.k + 1, speed=speed, direction=direction)
        return new, current_ned(speed, direction, vertical)
