"""Performance metrics of a run: errors, settling, actuator effort, weights.

Pure functions of sampled signals (``t`` in s, values on the same grid),
plus :func:`compute_metrics` that reads the ``[metrics]`` table of a
scenario and returns the dict written to ``metrics.json``.

Definitions (the usual ones of control texts, e.g. Ogata, Modern Control
Engineering, ch. 5, for settling time and overshoot):

- error ``e(t) = ||desired(t) - actual(t)||_2`` over the listed pairs;
  RMS and max over ``t >= transient``;
- cross-track error to a circle ``| ||(x, y) - c|| - R |``, RMS and max
  over ``t >= transient``;
- 2 % settling time: the first time after which ``|y - r|`` stays within
  ``band * |r - y(0)|`` until the end (None if it never settles);
- overshoot: the largest excursion past ``r`` in the direction of the
  step, in % of ``|r - y(0)|``;
- integrals of ``tau^2`` and ``|tau|`` by the trapezoidal rule;
- total variation per second ``sum |tau_{k+1} - tau_k| / T`` (chatter);
- peak actuator use ``max |tau|``, and its ratio to a limit if given;
- max of a weight norm ``||W||``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def error_signal(actual: list[np.ndarray], desired: list[np.ndarray],
                 angle: bool = False) -> np.ndarray:
    """``||desired - actual||_2`` per sample; angle differences wrapped to (-pi, pi]."""
    d = np.array([np.asarray(b, float) - np.asarray(a, float)
                  for a, b in zip(actual, desired, strict=True)])
    if angle:
        d = np.angle(np.exp(1j * d))
    return np.sqrt(np.sum(d * d, axis=0))


def cross_track(x: np.ndarray, y: np.ndarray, centre, radius: float) -> np.ndarray:
    """Distance to a circle: ``| ||(x, y) - centre|| - radius |`` per sample."""
    return np.abs(np.hypot(x - centre[0], y - centre[1]) - radius)


def after(t: np.ndarray, x: np.ndarray, t_from: float) -> np.ndarray:
    """Samples of ``x`` at ``t >= t_from`` (with a tiny tolerance for the grid)."""
    return x[t >= t_from - 1e-9]


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else math.nan


def settling_time(t: np.ndarray, y: np.ndarray, target: float, band: float = 0.02) -> float | None:
    """First time after which ``|y - target| <= band |target - y[0]|`` holds to the end."""
    tol = band * abs(target - y[0])
    if tol == 0.0:
        tol = band  # no step: judge against an absolute band
    outside = np.nonzero(np.abs(y - target) > tol)[0]
    if len(outside) == 0:
        return float(t[0])
    last = outside[-1]
    if last == len(y) - 1:
        return None
    return float(t[last + 1])


def overshoot_percent(y: np.ndarray, target: float) -> float:
    """Largest excursion beyond ``target`` in the step's direction, % of the step."""
    step = target - y[0]
    if step == 0.0:
        return 0.0
    beyond = (y - target) * np.sign(step)
    return float(max(0.0, np.max(beyond)) / abs(step) * 100.0)


def control_figures(t: np.ndarray, u: np.ndarray, limit: float | None = None) -> dict:
    """Effort and chatter figures of one actuator signal."""
    T = float(t[-1] - t[0])
    out = {
        "integral_sq": float(np.trapezoid(u * u, t)),
        "integral_abs": float(np.trapezoid(np.abs(u), t)),
        "total_variation_per_s": float(np.sum(np.abs(np.diff(u))) / T) if T > 0 else 0.0,
        "peak": float(np.max(np.abs(u))),
    }
    if limit is not None:
        out["peak_fraction_of_limit"] = out["peak"] / limit
    return out


def compare_reference(t: np.ndarray, columns: list[str], values: np.ndarray,
                      ref_path: str | Path, atol: float, rtol: float,
                      variables: list[str] | None = None) -> dict:
    """Compare a run with a reference CSV at the reference's time points.

    Passes when ``|run - ref| <= atol + rtol |ref|`` everywhere.
    """
    from remus_cosim.runner.master import read_csv

    ref_cols, ref = read_csv(ref_path)
    names = variables if variables is not None else [c for c in ref_cols if c in columns]
    missing = [n for n in names if n not in columns or n not in ref_cols]
    covered = ref[:, 0] <= t[-1] + 1e-9  # a partial or shorter run: compare what exists
    full = bool(np.all(covered))
    ref = ref[covered]
    tr = ref[:, 0]
    worst_name, worst = None, 0.0
    per: dict[str, float] = {}
    for n in names:
        if n in missing:
            continue
        r = ref[:, 1 + ref_cols.index(n)]
        a = np.interp(tr, t, values[:, columns.index(n)])
        excess = float(np.max(np.abs(a - r) / (atol + rtol * np.abs(r))))
        per[n] = excess
        if excess > worst or worst_name is None:
            worst_name, worst = n, excess
    ok = bool(not missing and per and worst <= 1.0 and full)
    return {"file": str(ref_path), "atol": atol, "rtol": rtol, "pass": ok,
            "covers_reference": full, "rows_compared": int(len(tr)),
            "worst_variable": worst_name, "worst_excess": worst, "missing": missing,
            "excess_by_variable": per}


def compute_metrics(scenario, result) -> dict:
    """The metrics of ``[metrics]`` for a :class:`~remus_cosim.runner.master.Result`."""
    m = scenario.metrics
    t = result.times
    col = result.column
    out: dict = {"t_end": float(t[-1]), "transient": m.transient, "errors": {},
                 "settling": {}, "controls": {}, "weights": {}}
    for e in m.errors:
        actual = [col(a) for a in e.actual]
        desired = [col(d) if isinstance(d, str) else np.full_like(t, d) for d in e.desired]
        err = error_signal(actual, desired, e.angle)
        late = after(t, err, m.transient)
        out["errors"][e.name] = {"rms": rms(late), "max": float(np.max(late)) if len(late)
                                 else math.nan, "after": m.transient, "rms_all": rms(err),
                                 "final": float(err[-1])}
    for s in m.settling:
        y = col(s.signal)
        st = settling_time(t, y, s.target, s.band)
        out["settling"][s.name] = {"signal": s.signal, "target": s.target, "band": s.band,
                                   "settling_time": st,
                                   "overshoot_percent": overshoot_percent(y, s.target),
                                   "final": float(y[-1])}
    if m.circles:
        out["circles"] = {}
    for c in m.circles:
        ct = cross_track(col(c.x), col(c.y), c.centre, c.radius)
        late = after(t, ct, m.transient)
        out["circles"][c.name] = {"rms": rms(late), "max": float(np.max(late)) if len(late)
                                  else math.nan, "after": m.transient, "final": float(ct[-1])}
    for c in m.controls:
        out["controls"][c] = control_figures(t, col(c), m.limits.get(c))
    for w in m.weights:
        out["weights"][w] = {"max": float(np.max(col(w))), "final": float(col(w)[-1])}
    rr = scenario.reference_result
    if rr is not None and scenario.source is not None:
        out["reference"] = compare_reference(t, result.columns, result.values,
                                             scenario.source.parent / rr.file, rr.atol, rr.rtol,
                                             rr.variables)
    return out
