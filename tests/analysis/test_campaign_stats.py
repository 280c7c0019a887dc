"""Campaign statistics against independent figures: scipy, closed forms, a planted effect."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pyarrow as pa
import pytest
from scipy import stats

from remus_cosim.analysis.campaign_stats import (
    holm,
    paired,
    spearman,
    spearman_table,
    summarize,
    wilson,
)

Z95 = 1.959963984540054


def _plan(n_runs: int, factor_names: list[str], metric: str = "y"):
    factors = tuple(SimpleNamespace(name=f, is_seed=False) for f in factor_names)
    campaign = SimpleNamespace(metrics=SimpleNamespace(higher_is_better=[], pass_={}),
                               sampler="random", seed=0)
    return SimpleNamespace(name="planted", n_runs=n_runs, labels=("only",), factors=factors,
                           metric_names=(metric,), campaign=campaign)


def _runs(X: np.ndarray, y: np.ndarray, names: list[str], passed=None) -> pa.Table:
    n = len(y)
    cols = {"run": pa.array(np.arange(n)), "variant": pa.array(["only"] * n),
            "status": pa.array(["completed"] * n), "y": pa.array(y)}
    for j, f in enumerate(names):
        cols[f] = pa.array(X[:, j])
    if passed is not None:
        cols["pass"] = pa.array(passed)
    return pa.table(cols)


# --------------------------------------------------------------- planted dependence
N_PLANTED, K_NOISE, SEEDS = 60, 40, 40


def _planted(seed: int):
    """y = x0 + noise (rho about 0.7) among 40 factors that y does not depend on."""
    rng = np.random.default_rng(seed)
    names = ["signal"] + [f"noise{j}" for j in range(K_NOISE)]
    X = rng.uniform(0, 1, (N_PLANTED, len(names)))
    y = X[:, 0] + 0.25 * rng.standard_normal(N_PLANTED)
    return names, X, y


def test_planted_factor_is_found_and_noise_is_not_marked():
    """n = 60 samples, 1 real factor among 41, 40 campaigns: Holm finds it in every one and
    marks a noise factor in at most 5 (a family-wise 5 % level gives 2 on average; more than
    5 has probability 1.4 % under binomial(40, 0.05)). Marking by the uncorrected p < 0.05
    marks a noise factor in most campaigns (about 2 noise factors in each)."""
    found, noise_marked, raw_marked = 0, 0, 0
    for seed in range(SEEDS):
        names, X, y = _planted(seed)
        rows = spearman_table({f: X[:, j] for j, f in enumerate(names)}, y)
        found += rows["signal"]["significant"]
        noise_marked += any(rows[f]["significant"] for f in names[1:])
        raw_marked += any(rows[f]["p"] < 0.05 for f in names[1:])
        assert rows["signal"]["n"] == N_PLANTED
    assert found == SEEDS
    assert noise_marked <= 5
    assert raw_marked >= SEEDS // 2  # what the correction is for


def test_summary_holds_the_sensitivity_rows():
    names, X, y = _planted(1)
    s = summarize(_plan(N_PLANTED, names), _runs(X, y, names))
    rows = s["sensitivity"]["spearman"]["only"]["y"]
    assert set(rows) == set(names)
    assert set(rows["signal"]) == {"rho", "n", "p", "ci95", "p_holm", "significant"}
    assert rows["signal"]["significant"] and rows["signal"]["p_holm"] < 0.05
    assert "Holm" in s["methods"]["spearman_correction"]


def test_planted_factor_interval_covers_its_rho_and_noise_intervals_cover_zero():
    names, X, y = _planted(3)
    s = summarize(_plan(N_PLANTED, names), _runs(X, y, names))
    rows = s["sensitivity"]["spearman"]["only"]["y"]
    lo, hi = rows["signal"]["ci95"]
    assert 0 < lo < rows["signal"]["rho"] < hi < 1
    covering = sum(rows[f]["ci95"][0] < 0 < rows[f]["ci95"][1] for f in names[1:])
    assert covering >= K_NOISE - 5  # 95 % intervals: about 2 of 40 miss


# --------------------------------------------------------------- p-values and intervals
def test_spearman_p_equals_scipys_and_the_t_closed_form():
    rng = np.random.default_rng(7)
    x = rng.normal(size=25)
    y = 0.4 * x + rng.normal(size=25)
    x[3] = np.nan  # pairs with a missing value are left out, as scipy on the rest
    y[10] = np.inf
    r = spearman(x, y)
    ok = np.isfinite(x) & np.isfinite(y)
    ref = stats.spearmanr(x[ok], y[ok])
    assert r["n"] == 23
    assert r["rho"] == pytest.approx(ref.statistic, rel=1e-12)
    assert r["p"] == pytest.approx(ref.pvalue, rel=1e-12)
    # independent: Pearson's r of the ranks, t with n - 2 degrees of freedom
    rx, ry = stats.rankdata(x[ok]), stats.rankdata(y[ok])
    rho = np.corrcoef(rx, ry)[0, 1]
    t = rho * math.sqrt((23 - 2) / (1 - rho * rho))
    assert r["p"] == pytest.approx(2 * stats.t.sf(abs(t), 21), rel=1e-9)


def test_few_samples_get_the_exact_permutation_p_not_the_t_approximation():
    x = np.arange(6.0)
    r = spearman(x, x ** 3)  # rho = 1: scipy's t approximation says p = 0
    assert r["rho"] == 1.0 and stats.spearmanr(x, x ** 3).pvalue == 0.0
    assert r["p"] == pytest.approx(2 / math.factorial(6), rel=1e-12)  # the orderings 1..6, 6..1
    assert r["ci95"] == [None, None]
    # with 46 factors, Holm does not mark it: 46 * 2 / 720 > 0.05
    rows = spearman_table({"a": x, **{f"n{i}": np.roll(x, i) for i in range(1, 46)}}, x ** 3)
    assert not rows["a"]["significant"]
    # 8 untied samples: against every ordering counted directly
    rng = np.random.default_rng(2)
    x8, y8 = rng.permutation(8).astype(float), rng.permutation(8).astype(float)
    r8 = spearman(x8, y8)
    from itertools import permutations

    null = np.array([1 - 6 * sum((i - j) ** 2 for i, j in enumerate(pm)) / (8 * 63)
                     for pm in permutations(range(8))])
    assert r8["p"] == pytest.approx(np.mean(np.abs(null) >= abs(r8["rho"]) - 1e-12), rel=1e-12)
    assert r8["p"] != pytest.approx(stats.spearmanr(x8, y8).pvalue, rel=1e-3)


def test_spearman_interval_is_fisher_z_with_fiellers_variance():
    rng = np.random.default_rng(1)
    x = rng.normal(size=12)
    y = x + rng.normal(size=12)
    r = spearman(x, y)
    half = Z95 * math.sqrt(1.06 / 9)
    assert r["ci95"][0] == pytest.approx(math.tanh(math.atanh(r["rho"]) - half), rel=1e-9)
    assert r["ci95"][1] == pytest.approx(math.tanh(math.atanh(r["rho"]) + half), rel=1e-9)
    # not Pearson's 1 / (n - 3): that interval is narrower
    assert r["ci95"][1] - r["ci95"][0] > (math.tanh(math.atanh(r["rho"]) + Z95 / 3)
                                          - math.tanh(math.atanh(r["rho"]) - Z95 / 3))


def test_spearman_without_variation_or_samples_says_none():
    assert spearman(np.ones(10), np.arange(10.0))["rho"] is None
    r = spearman(np.array([1.0, 2.0]), np.array([2.0, 1.0]))
    assert r["rho"] is None and r["n"] == 2 and r["p"] is None


def test_holm_step_down_and_not_benjamini_hochberg():
    adj = holm({"a": 0.01, "b": 0.04, "c": 0.03, "d": 0.005, "e": None})
    # sorted 0.005, 0.01, 0.03, 0.04 times 4, 3, 2, 1, made monotone
    assert adj == pytest.approx({"a": 0.03, "b": 0.06, "c": 0.06, "d": 0.02, "e": None})
    # Benjamini-Hochberg would give c and b 0.04: c would survive at 5 %, here it does not
    assert holm({"x": 0.9, "y": 0.8}) == {"x": 1.0, "y": 1.0}


def _wilson_by_roots(k: int, n: int) -> tuple[float, float]:
    """The bounds as the roots of (k/n - p)^2 = z^2 p (1 - p) / n (a quadratic in p)."""
    ph, z2 = k / n, Z95 * Z95
    roots = np.sort(np.roots([1 + z2 / n, -(2 * ph + z2 / n), ph * ph]).real)
    return float(roots[0]), float(roots[1])


@pytest.mark.parametrize(("k", "n"), [(0, 10), (5, 10), (8, 10), (10, 10), (1, 3), (37, 120)])
def test_wilson_equals_its_closed_form(k, n):
    lo, hi = wilson(k, n)
    rlo, rhi = _wilson_by_roots(k, n)
    assert lo == pytest.approx(max(rlo, 0.0), abs=1e-12)
    assert hi == pytest.approx(min(rhi, 1.0), abs=1e-12)


def test_wilson_published_values_and_not_wald():
    # 0 of 10: Wald gives [0, 0]; Wilson's upper bound is 0.2775
    assert wilson(0, 10) == pytest.approx((0.0, 0.27753), abs=5e-5)
    assert wilson(5, 10) == pytest.approx((0.23659, 0.76341), abs=5e-5)
    assert wilson(0, 0) == (None, None)


def test_paired_p_equals_scipys_paired_t():
    rng = np.random.default_rng(5)
    a = rng.normal(1.0, 1.0, 15)
    b = a - 0.3 + rng.normal(0, 0.5, 15)
    a[2] = np.nan
    d = paired(a, b)
    ok = np.isfinite(a) & np.isfinite(b)
    assert d["n"] == 14
    assert d["p"] == pytest.approx(stats.ttest_rel(a[ok], b[ok]).pvalue, rel=1e-12)
    assert d["significant"] == (d["ci95"][0] > 0 or d["ci95"][1] < 0)


def test_pass_rate_carries_its_wilson_interval():
    names, X, y = _planted(0)
    passed = np.arange(N_PLANTED) < 12
    s = summarize(_plan(N_PLANTED, names), _runs(X, y, names, passed=passed))
    v = s["variants"]["only"]
    assert v["pass_rate"] == pytest.approx(0.2) and v["passed"] == 12
    assert v["pass_ci95"] == pytest.approx(list(_wilson_by_roots(12, 60)), abs=1e-12)
