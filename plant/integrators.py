"""Integration kept apart from the dynamics: fixed-step RK4 and an adaptive scipy reference.

A right-hand side here is ``f(t, x) -> xdot`` (bind inputs and parameters
with a closure or ``functools.partial``); it must not mutate ``x``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

Rhs = Callable[[float, np.ndarray], np.ndarray]


def rk4_step(f: Rhs, t: float, x: np.ndarray, h: float, substeps: int = 1) -> np.ndarray:
    """Advance x from t to t + h with ``substeps`` classical RK4 steps of h / substeps.

    Classical 4th-order Runge-Kutta (Butcher tableau 0, 1/2, 1/2, 1; weights
    1/6, 1/3, 1/3, 1/6). Substep times are t + k h/n (integer counter), not a
    running sum, so the grid does not drift. Returns a new array.
    """
    if substeps < 1 or int(substeps) != substeps:
        raise ValueError(f"rk4_step: substeps must be a positive integer, got {substeps!r}")
    if not np.isfinite(h) or h < 0.0:
        raise ValueError(f"rk4_step: step h must be finite and >= 0, got {h!r}")
    n = int(substeps)
    dt = h / n
    x = np.array(x, dtype=float)
    for k in range(n):
        tk = t + k * dt
        k1 = f(tk, x)
        k2 = f(tk + 0.5 * dt, x + (0.5 * dt) * k1)
        k3 = f(tk + 0.5 * dt, x + (0.5 * dt) * k2)
        k4 = f(tk + dt, x + dt * k3)
        x = x + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return x


def rk4_solve(f: Rhs, t0: float, x0: np.ndarray, h: float, n_steps: int,
              substeps: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Fixed-step trajectory: times t0 + k h (k = 0..n_steps) and the states at them."""
    xs = np.empty((n_steps + 1, len(x0)))
    xs[0] = x0
    for k in range(n_steps):
        xs[k + 1] = rk4_step(f, t0 + k * h, xs[k], h, substeps)
    return t0 + h * np.arange(n_steps + 1), xs


def solve_ivp_reference(f: Rhs, t_span: tuple[float, float], x0: np.ndarray,
                        t_eval: Sequence[float] | np.ndarray | None = None,
                        rtol: float = 1e-10, atol: float = 1e-12,
                        method: str = "DOP853") -> np.ndarray:
    """Adaptive high-accuracy reference with scipy.integrate.solve_ivp (for validation only).

    Returns the states at ``t_eval`` (rows); raises RuntimeError if the solver fails.
    """
    # Imported here, not at module level: the FMUs bundle this module, and scipy
    # loaded inside an FMU corrupts the heap when a C host finalises the embedded
    # interpreter (docs/interop.md); the FMUs never call this function.
    from scipy.integrate import solve_ivp

    sol = solve_ivp(f, t_span, np.asarray(x0, dtype=float), method=method,
                    t_eval=t_eval, rtol=rtol, atol=atol)
    if not sol.success:
        raise RuntimeError(f"solve_ivp_reference: {method} failed: {sol.message}")
    return sol.y.T
