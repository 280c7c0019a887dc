"""The design of a campaign: one row of factor values per run.

Every sampler draws points in the unit cube and maps them through each
factor's inverse distribution function, so all four share one mapping:

- ``random``: row i from numpy's generator seeded by ``SeedSequence([seed, i])``:
  run i's numbers depend on (campaign seed, i) only, not on the number of runs.
- ``lhs``: scipy.stats.qmc.LatinHypercube (seeded), stratified per factor.
- ``sobol``: SALib's Saltelli design for first-order and total Sobol indices
  (``runs`` base samples N, ``N (D + 2)`` runs; N a power of 2).
- ``grid``: the full factorial of every factor's levels, first factor slowest.

Seed factors (``dist = "seed"``) are never sampled: run i's seed for factor j
is drawn from ``SeedSequence([seed, i, j])`` with every sampler.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from .campaign_spec import Choice, LogNormal, Normal, Seed, TruncNormal, Uniform

# unbounded distributions never see exactly 0 or 1 (Sobol' points can be 0)
_EPS = 2.0 ** -53


def seed_value(seed: int, run: int, column: int) -> int:
    """The seed a seed factor takes in a run (fits an FMI Integer)."""
    state = np.random.SeedSequence([seed, run, column]).generate_state(1, dtype=np.uint32)
    return int(state[0] & 0x7FFFFFFF)


def ppf(spec, u: np.ndarray) -> np.ndarray:
    """Map unit-cube values through a factor's inverse distribution function."""
    from scipy import stats

    u = np.asarray(u, dtype=float)
    if isinstance(spec, tuple) or isinstance(spec, Choice):
        values = np.asarray(spec if isinstance(spec, tuple) else spec.values, dtype=float)
        idx = np.minimum((u * len(values)).astype(int), len(values) - 1)
        return values[idx]
    if isinstance(spec, Uniform):
        return spec.low + u * (spec.high - spec.low)
    uc = np.clip(u, _EPS, 1.0 - _EPS)
    if isinstance(spec, Normal):
        return stats.norm.ppf(uc, loc=spec.mean, scale=spec.std)
    if isinstance(spec, TruncNormal):
        a, b = (spec.low - spec.mean) / spec.std, (spec.high - spec.mean) / spec.std
        return stats.truncnorm.ppf(uc, a, b, loc=spec.mean, scale=spec.std)
    if isinstance(spec, LogNormal):
        return spec.median * np.exp(spec.sigma * stats.norm.ppf(uc))
    raise TypeError(f"no inverse distribution for {spec!r}")


def sobol_problem(names: list[str]) -> dict:
    """SALib's problem for the unit cube of the sampled factors."""
    return {"num_vars": len(names), "names": names, "bounds": [[0.0, 1.0]] * len(names)}


def planned_rows(campaign, factors) -> int:
    """How many rows design_matrix would draw, counted without drawing (exact ints)."""
    sampled = [f for f in factors if not isinstance(f.spec, Seed)]
    if campaign.sampler == "grid":
        return math.prod(_n_levels(f) for f in sampled)
    n = int(campaign.runs or 0)
    return n * (len(sampled) + 2) if campaign.sampler == "sobol" else n


def _n_levels(f) -> int:
    spec = f.spec
    n = getattr(spec, "levels", None)
    if isinstance(n, int) and not isinstance(spec, tuple):
        return n
    levels = f.levels
    return len(levels) if levels is not None else 1


def design_matrix(campaign, factors) -> np.ndarray:
    """runs x factors, float64 (seeds are whole numbers below 2**31: exact)."""
    sampled = [j for j, f in enumerate(factors) if not isinstance(f.spec, Seed)]
    seeds = [j for j, f in enumerate(factors) if isinstance(f.spec, Seed)]
    d = len(sampled)
    s = campaign.seed
    if campaign.sampler == "grid":
        levels = [factors[j].levels for j in sampled]
        rows = list(itertools.product(*levels)) if levels else [()]
        if campaign.runs is not None and campaign.runs != len(rows):
            raise ValueError(f"runs = {campaign.runs} but the grid has {len(rows)} points; "
                             "leave runs out for a grid")
        n = len(rows)
        X = np.empty((n, len(factors)))
        if d:
            X[:, sampled] = np.asarray(rows, dtype=float)
    else:
        n_base = int(campaign.runs)
        if campaign.sampler == "random":
            U = np.empty((n_base, d))
            for i in range(n_base):
                U[i] = np.random.default_rng(np.random.SeedSequence([s, i])).random(d)
        elif campaign.sampler == "lhs":
            from scipy.stats import qmc

            U = qmc.LatinHypercube(d=max(d, 1), seed=np.random.default_rng(s)).random(n_base)
            U = U[:, :d]
        elif campaign.sampler == "sobol":
            if n_base & (n_base - 1):
                raise ValueError(f"runs = {n_base}: the sobol sampler needs a power of 2 "
                                 f"(e.g. {2 ** math.ceil(math.log2(n_base))}); it then makes "
                                 f"runs x (factors + 2) = {n_base * (d + 2)} runs or so")
            from SALib.sample import sobol as salib_sobol

            names = [factors[j].name for j in sampled]
            U = salib_sobol.sample(sobol_problem(names), n_base, calc_second_order=False,
                                   scramble=True, seed=s)
        else:  # pragma: no cover - the schema allows nothing else
            raise ValueError(campaign.sampler)
        n = U.shape[0]
        X = np.empty((n, len(factors)))
        for col, j in enumerate(sampled):
            X[:, j] = ppf(factors[j].spec, U[:, col])
    for j in seeds:
        X[:, j] = [seed_value(s, i, j) for i in range(n)]
    for j, f in enumerate(factors):
        if f.vtype == "Integer" and not isinstance(f.spec, Seed):
            X[:, j] = np.round(X[:, j])
        elif f.vtype == "Boolean":
            X[:, j] = X[:, j] != 0
    return X
