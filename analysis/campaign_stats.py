"""Campaign statistics: per-variant summaries, paired comparisons, sensitivity.

Conventions (docs/campaigns.md):

- Percentiles are numpy's default (linear interpolation between order
  statistics) over the runs that completed with a finite value; ``missing``
  counts the others (a settling time that never came, a failed run).
- Paired differences use common random numbers: variant a minus variant b
  on the same sample, over the samples where both are finite; the 95 %
  interval is Student's t on the differences. ``win_rate`` is the share of
  samples where a is better (lower, unless the metric is listed in
  ``metrics.higher_is_better``), ties counting one half.
  The paired difference also carries the two-sided p-value of the paired
  t-test and ``significant`` (p < 0.05, i.e. the 95 % interval excludes 0).
- Pass rates carry Wilson's 95 % score interval (``pass_ci95``): unlike the
  normal approximation it stays inside [0, 1] and is not empty at 0 % or
  100 %, which small campaigns give often.
- Sensitivity: Spearman's rank correlation of each metric with each factor
  (per variant, completed runs), as ``{rho, n, p, ci95, p_holm,
  significant}``: ``p`` is scipy.stats.spearmanr's two-sided p-value (its
  t approximation) from ``EXACT_BELOW`` samples on; below that, and without
  ties, the exact permutation p-value over every ordering (the t
  approximation gives p = 0 at |rho| = 1, which 6 samples give one factor
  in 360 by chance: 46 factors would mark one in 8 campaigns). The
  95 % interval is Fisher's z transform with Fieller's variance for rank
  correlations, 1.06 / (n - 3); ``p_holm`` is Holm's step-down adjustment
  over the factors tested for that variant and metric (a family-wise 5 %
  level: with 47 factors and no effect, one is marked in 5 % of campaigns
  at most, not 2.35 factors on average), and ``significant`` is
  ``p_holm < 0.05``. With the sobol sampler, SALib's first-order and total
  indices with 95 % bootstrap intervals (seeded by the campaign seed, so
  repeatable).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np

ALPHA = 0.05  # the level of every interval (95 %) and test here
FIELLER_VAR = 1.06  # Var(atanh(rho_s)) ~ 1.06 / (n - 3) for Spearman's rho (Fieller et al.)
EXACT_BELOW = 10  # exact permutation p-values below this many samples (9! orderings at most)
_NULL: dict[int, np.ndarray] = {}


def _null_rho(n: int) -> np.ndarray:
    """Spearman's rho of 1..n against every permutation of 1..n (sorted)."""
    if n not in _NULL:
        from itertools import permutations

        perms = np.array(list(permutations(range(n))), dtype=np.int64)
        d2 = ((perms - np.arange(n)) ** 2).sum(axis=1)
        _NULL[n] = np.sort(1 - 6 * d2 / (n * (n * n - 1)))
    return _NULL[n]


def exact_spearman_p(rho: float, n: int) -> float:
    """Two-sided permutation p-value of rho over n untied pairs: the share of orderings with
    |rho| at least as large."""
    null = np.abs(_null_rho(n))
    return float(np.mean(null >= abs(rho) - 1e-12))


def _clean(x):
    """JSON-safe: numpy scalars to floats, NaN and inf to null."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_clean(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def describe(values: np.ndarray, runs: np.ndarray) -> dict:
    """mean, std, p5/p50/p95, min/max with the run that gave them, over finite values."""
    ok = np.isfinite(values)
    v, r = values[ok], runs[ok]
    out = {"n": int(ok.sum()), "missing": int((~ok).sum())}
    if not len(v):
        return out | {k: None for k in ("mean", "std", "p5", "p50", "p95", "min", "min_run",
                                        "max", "max_run")}
    p5, p50, p95 = np.percentile(v, [5, 50, 95])
    i_min, i_max = int(np.argmin(v)), int(np.argmax(v))
    return out | {"mean": float(np.mean(v)), "std": float(np.std(v, ddof=1)) if len(v) > 1
                  else 0.0, "p5": float(p5), "p50": float(p50), "p95": float(p95),
                  "min": float(v[i_min]), "min_run": int(r[i_min]),
                  "max": float(v[i_max]), "max_run": int(r[i_max])}


def paired(a: np.ndarray, b: np.ndarray, lower_is_better: bool = True) -> dict:
    """Paired difference a - b over the samples where both are finite."""
    from scipy import stats

    ok = np.isfinite(a) & np.isfinite(b)
    d = a[ok] - b[ok]
    n = int(ok.sum())
    if n == 0:
        return {"n": 0, "mean_diff": None, "ci95": [None, None], "p": None,
                "significant": False, "win_rate": None}
    mean = float(np.mean(d))
    p = None
    if n > 1:
        sd = float(np.std(d, ddof=1))
        half = float(stats.t.ppf(1 - ALPHA / 2, n - 1) * sd / math.sqrt(n))
        if sd > 0:
            p = float(stats.ttest_1samp(d, 0.0).pvalue)
        else:  # every sample gives the same difference: certain if non-zero
            p = 1.0 if mean == 0 else 0.0
    else:
        half = math.inf
    better = d < 0 if lower_is_better else d > 0
    win = (np.sum(better) + 0.5 * np.sum(d == 0)) / n
    return {"n": n, "mean_diff": mean, "ci95": [mean - half, mean + half], "p": p,
            "significant": p is not None and p < ALPHA, "win_rate": float(win)}


def wilson(k: int, n: int, z: float | None = None) -> tuple[float, float] | tuple[None, None]:
    """Wilson's score interval for k successes in n trials (95 % unless z is given)."""
    if n <= 0:
        return (None, None)
    if z is None:
        from scipy import stats

        z = float(stats.norm.ppf(1 - ALPHA / 2))
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    # at k = 0 (k = n) the bound is 0 (1) exactly; rounding would leave 1e-17 there
    return (0.0 if k == 0 else max(0.0, centre - half), 1.0 if k == n else min(1.0, centre + half))


def spearman(x: np.ndarray, y: np.ndarray) -> dict:
    """rho, n, two-sided p and the Fisher-z 95 % interval over the pairs where both are finite
    (p exact by permutation below EXACT_BELOW untied pairs)."""
    from scipy import stats

    ok = np.isfinite(x) & np.isfinite(y)
    n = int(ok.sum())
    out = {"rho": None, "n": n, "p": None, "ci95": [None, None]}
    if n < 3 or np.ptp(x[ok]) == 0 or np.ptp(y[ok]) == 0:
        return out
    res = stats.spearmanr(x[ok], y[ok])
    rho, p = float(res.statistic), float(res.pvalue)
    untied = len(np.unique(x[ok])) == n and len(np.unique(y[ok])) == n
    if n < EXACT_BELOW and untied:
        p = exact_spearman_p(rho, n)
    out |= {"rho": rho, "p": p}
    if n > 3 and abs(rho) < 1:  # at |rho| = 1 Fisher's z is infinite: no interval
        z = math.atanh(rho)
        half = float(stats.norm.ppf(1 - ALPHA / 2)) * math.sqrt(FIELLER_VAR / (n - 3))
        out["ci95"] = [math.tanh(z - half), math.tanh(z + half)]
    return out


def holm(p: dict[str, float | None]) -> dict[str, float | None]:
    """Holm's step-down adjusted p-values over the non-null entries (monotone, at most 1)."""
    keys = sorted((k for k, v in p.items() if v is not None), key=lambda k: p[k])
    m = len(keys)
    out: dict[str, float | None] = {k: None for k in p}
    running = 0.0
    for i, k in enumerate(keys):
        running = max(running, min(1.0, (m - i) * p[k]))
        out[k] = running
    return out


def spearman_table(fac: dict[str, np.ndarray], y: np.ndarray) -> dict:
    """spearman() of y with every factor, Holm-adjusted over the factors tested."""
    rows = {f: spearman(x, y) for f, x in fac.items()}
    adj = holm({f: r["p"] for f, r in rows.items()})
    for f, r in rows.items():
        r["p_holm"] = adj[f]
        r["significant"] = adj[f] is not None and adj[f] < ALPHA
    return rows


def sobol_indices(plan, y: np.ndarray) -> dict:
    """SALib's S1 and ST (95 % intervals) of one metric over the Saltelli design."""
    from SALib.analyze import sobol as salib_sobol

    from remus_cosim.runner.sampling import sobol_problem

    names = [f.name for f in plan.factors if not f.is_seed]
    if not np.all(np.isfinite(y)):
        bad = int((~np.isfinite(y)).sum())
        return {"error": f"{bad} runs without a finite value; Sobol indices need every run"}
    res = salib_sobol.analyze(sobol_problem(names), y, calc_second_order=False,
                              conf_level=0.95, num_resamples=200, seed=plan.campaign.seed,
                              print_to_console=False)
    return {n: {"S1": float(res["S1"][i]), "S1_conf": float(res["S1_conf"][i]),
                "ST": float(res["ST"][i]), "ST_conf": float(res["ST_conf"][i])}
            for i, n in enumerate(names)}


def summarize(plan, runs) -> dict:
    """summary.json's content from the runs table (a pyarrow Table)."""
    cols = {name: runs.column(name).to_numpy(zero_copy_only=False) for name in runs.column_names}
    labels = list(plan.labels)
    variant = cols["variant"].astype(str)
    run = cols["run"].astype(np.int64)
    status = cols["status"].astype(str)
    higher = set(plan.campaign.metrics.higher_is_better)
    sampled = [f for f in plan.factors if not f.is_seed]
    out: dict = {"campaign": plan.name, "runs": plan.n_runs, "variants": {}, "pairs": [],
                 "sensitivity": {"spearman": {}},
                 "methods": {"pass_ci95": "Wilson score interval, 95 %",
                             "pairs": "paired t on a - b over common samples, 95 %",
                             "spearman_ci95": "Fisher z, variance 1.06 / (n - 3), 95 %",
                             "spearman_correction": "Holm over the factors per variant and "
                                                    "metric, family-wise 5 %",
                             "sobol_conf": "SALib bootstrap, 200 resamples, 95 %"}}
    by_variant: dict[str, dict[str, np.ndarray]] = {}
    for label in labels:
        sel = variant == label
        order = np.argsort(run[sel], kind="stable")
        r = run[sel][order]
        st = status[sel][order]
        vals = {m: cols[m][sel][order].astype(float) for m in plan.metric_names}
        # metrics of runs that did not complete do not count as values
        for m in vals:
            vals[m][st != "completed"] = np.nan
        by_variant[label] = {"run": r, **vals}
        n = int(sel.sum())
        entry = {"n": n, "completed": int((st == "completed").sum()),
                 "failure_rate": float((st != "completed").mean()) if n else None,
                 "statuses": {s: int((st == s).sum()) for s in sorted(set(st))},
                 "pass_rate": None, "metrics": {}}
        entry["pass_ci95"] = [None, None]
        if "pass" in cols:
            k = int(cols["pass"][sel].astype(bool).sum())
            entry["pass_rate"] = k / n if n else None
            entry["passed"] = k
            entry["pass_ci95"] = list(wilson(k, n))
        for m in plan.metric_names:
            entry["metrics"][m] = describe(vals[m], r)
        out["variants"][label] = entry
        # sensitivity: rank correlation with each sampled factor
        fac = {f.name: cols[f.name][sel][order].astype(float) for f in sampled}
        out["sensitivity"]["spearman"][label] = {
            m: spearman_table(fac, vals[m]) for m in plan.metric_names}
    for i, a in enumerate(labels):
        for b in labels[i + 1:]:
            A, B = by_variant[a], by_variant[b]
            common = np.intersect1d(A["run"], B["run"])
            ia = np.searchsorted(A["run"], common)
            ib = np.searchsorted(B["run"], common)
            out["pairs"].append({"a": a, "b": b, "difference": "a - b", "metrics": {
                m: paired(A[m][ia], B[m][ib], lower_is_better=m not in higher)
                for m in plan.metric_names}})
    if plan.campaign.sampler == "sobol":
        out["sensitivity"]["sobol"] = {}
        for label in labels:
            V = by_variant[label]
            if len(V["run"]) != plan.n_runs:
                out["sensitivity"]["sobol"][label] = {
                    "error": f"{len(V['run'])} of {plan.n_runs} runs done"}
                continue
            out["sensitivity"]["sobol"][label] = {m: sobol_indices(plan, V[m])
                                                  for m in plan.metric_names}
    return _clean(out)


def write_summary(path: Path, summary: dict) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    os.replace(tmp, path)
