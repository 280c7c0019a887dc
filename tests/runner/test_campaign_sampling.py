"""Samplers, statistics and the Sobol path, without FMUs (function campaigns and pure math)."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from remus_cosim.analysis.campaign_stats import describe, paired
from remus_cosim.runner.campaign import run_campaign
from remus_cosim.runner.campaign_spec import load_campaign
from remus_cosim.runner.testfunctions import ishigami_indices

PI = "3.141592653589793"


def _function_campaign(tmp_path, sampler="random", runs=8, factors=None, extra=""):
    factors = factors or {f"x{i}": f'{{ dist = "uniform", low = -{PI}, high = {PI} }}'
                          for i in (1, 2, 3)}
    body = "\n".join(f'{k} = {v}' for k, v in factors.items())
    runs_line = f"runs = {runs}\n" if runs is not None else ""
    p = tmp_path / f"{sampler}_{runs}.toml"
    p.write_text(f'schema_version = 1\nfunction = "remus_cosim.runner.testfunctions:ishigami"\n'
                 f'{runs_line}seed = 42\nsampler = "{sampler}"\n{extra}\n[factors]\n{body}\n'
                 '[metrics]\ncollect = ["y"]\n')
    return p


def test_random_run_i_depends_only_on_seed_and_i(tmp_path):
    a = load_campaign(_function_campaign(tmp_path, runs=3)).design
    b = load_campaign(_function_campaign(tmp_path, runs=7)).design
    assert a.shape == (3, 3) and b.shape == (7, 3)
    assert np.array_equal(a, b[:3])  # bit for bit: more runs do not move the first ones
    assert np.all(np.abs(b) <= math.pi)


def test_lhs_puts_one_point_in_every_stratum(tmp_path):
    n = 16
    X = load_campaign(_function_campaign(tmp_path, "lhs", runs=n)).design
    for j in range(3):
        strata = np.floor((X[:, j] + math.pi) / (2 * math.pi) * n).astype(int)
        assert sorted(strata) == list(range(n))


def test_grid_is_the_full_factorial_first_factor_slowest(tmp_path):
    p = _function_campaign(tmp_path, "grid", runs=None, factors={
        "x1": "[1.0, 2.0]", "x2": '{ dist = "uniform", low = 0.0, high = 1.0, levels = 3 }',
        "x3": '{ dist = "choice", values = [5.0, 6.0] }'})
    X = load_campaign(p).design
    assert X.shape == (12, 3)
    assert X[:, 0].tolist() == [1.0] * 6 + [2.0] * 6
    assert X[:6, 1].tolist() == [0.0, 0.0, 0.5, 0.5, 1.0, 1.0]
    assert X[:6, 2].tolist() == [5.0, 6.0] * 3


def test_seed_factor_differs_per_run_and_not_per_sampler(tmp_path):
    fac = {"x1": f'{{ dist = "uniform", low = -{PI}, high = {PI} }}', "x2": '{ dist = "seed" }',
           "x3": '{ dist = "uniform", low = 0.0, high = 1.0 }'}
    r = load_campaign(_function_campaign(tmp_path, "random", runs=5, factors=fac)).design
    lhs = load_campaign(_function_campaign(tmp_path, "lhs", runs=5, factors=fac)).design
    assert np.array_equal(r[:, 1], lhs[:, 1])
    assert len(set(r[:, 1])) == 5 and np.all(r[:, 1] == np.round(r[:, 1]))
    assert np.all((r[:, 1] >= 0) & (r[:, 1] < 2 ** 31))


def test_distributions_have_their_moments(tmp_path):
    fac = {"x1": '{ dist = "normal", mean = 2.0, std = 0.5 }',
           "x2": '{ dist = "lognormal", median = 3.0, sigma = 0.2 }',
           "x3": '{ dist = "truncnormal", mean = 0.0, std = 1.0, low = 0.0, high = 1.0 }'}
    X = load_campaign(_function_campaign(tmp_path, "lhs", runs=4000, factors=fac)).design
    assert np.mean(X[:, 0]) == pytest.approx(2.0, abs=0.01)
    assert np.std(X[:, 0]) == pytest.approx(0.5, rel=0.02)
    assert np.median(X[:, 1]) == pytest.approx(3.0, rel=0.01)
    assert np.std(np.log(X[:, 1])) == pytest.approx(0.2, rel=0.02)
    assert X[:, 2].min() >= 0.0 and X[:, 2].max() <= 1.0
    # half-normal-like on [0, 1]: mean of N(0,1) truncated to [0, 1] is 0.4599
    assert np.mean(X[:, 2]) == pytest.approx(0.4599, abs=0.01)


def test_truncnormal_bounds_are_standardised_by_the_std(tmp_path):
    """With std != 1 the bounds (low - mean) / std differ from low - mean: the draw's mean
    and range are scipy's truncnorm on [low, high] (the std = 1 case cannot tell)."""
    from scipy import stats

    mean, std, low, high = 1.0, 2.0, 0.0, 3.0
    fac = {"x1": f'{{ dist = "truncnormal", mean = {mean}, std = {std}, low = {low}, '
                 f'high = {high} }}'}
    X = load_campaign(_function_campaign(tmp_path, "lhs", runs=4000, factors=fac)).design
    a, b = (low - mean) / std, (high - mean) / std
    exact = stats.truncnorm.mean(a, b, loc=mean, scale=std)  # 1.4124
    # one draw per stratum of 4000: the mean is within 1e-3 of the exact one (its
    # standard error is ~1e-5; unstandardised bounds give a mean off by 0.2)
    assert np.mean(X[:, 0]) == pytest.approx(exact, abs=1e-3)
    assert X[:, 0].min() >= low and X[:, 0].max() <= high
    assert X[:, 0].min() < low + 0.01 and X[:, 0].max() > high - 0.01  # the whole range


def test_seed_column_j_of_run_i_is_seed_sequence_seed_i_j(tmp_path):
    """Two seed factors (the benchmarks': current and sensor seeds), not next to each other:
    column j is the factor's index in the file, and the two columns of a run differ."""
    fac = {"x1": '{ dist = "uniform", low = 0.0, high = 1.0 }', "x2": '{ dist = "seed" }',
           "x3": '{ dist = "uniform", low = 0.0, high = 1.0 }', "x4": '{ dist = "seed" }'}
    X = load_campaign(_function_campaign(tmp_path, "random", runs=6, factors=fac)).design
    for i in range(6):
        for j in (1, 3):
            word = np.random.SeedSequence([42, i, j]).generate_state(1, dtype=np.uint32)[0]
            assert X[i, j] == int(word) & 0x7FFFFFFF, (i, j)
        assert X[i, 1] != X[i, 3]


def test_a_sobol_design_is_the_same_bits_when_loaded_again(tmp_path):
    a = load_campaign(_function_campaign(tmp_path, "sobol", runs=64)).design
    b = load_campaign(_function_campaign(tmp_path, "sobol", runs=64)).design
    assert a.shape == (64 * 5, 3)
    assert a.tobytes() == b.tobytes()
    other = _function_campaign(tmp_path, "sobol", runs=64)
    other.write_text(other.read_text().replace("seed = 42", "seed = 43"))
    assert not np.array_equal(load_campaign(other).design, a)  # the seed decides it


def test_sensitivity_ranks_by_spearman_not_pearson():
    from scipy import stats

    from remus_cosim.analysis.campaign_stats import spearman

    x = np.linspace(0.0, 1.0, 50)
    y = np.exp(8.0 * x)
    assert stats.pearsonr(x, y).statistic < 0.8  # a linear correlation would say so
    assert spearman(x, y)["rho"] == pytest.approx(1.0, abs=1e-12)
    assert spearman(x, -y ** 3)["rho"] == pytest.approx(-1.0, abs=1e-12)
    # ranks: one outlier does not move it
    z = x.copy()
    z[-1] = 1e9
    assert spearman(x, z)["rho"] == pytest.approx(1.0, abs=1e-12)


def test_sobol_indices_of_ishigami_match_the_analytic_values(tmp_path):
    """The whole campaign path (design, workers, journal, tables, SALib) on Ishigami."""
    p = _function_campaign(tmp_path, "sobol", runs=1024)
    plan = load_campaign(p)
    assert plan.n_runs == 1024 * (3 + 2)
    meta = run_campaign(plan, tmp_path / "out", workers=2, report=False, progress=False)
    assert meta["status"] == "completed" and meta["done"] == 5120
    import json

    sob = json.loads((tmp_path / "out" / "summary.json").read_text())
    idx = sob["sensitivity"]["sobol"]["function"]["y"]
    exact = ishigami_indices()
    for i, name in enumerate(("x1", "x2", "x3")):
        for key in ("S1", "ST"):
            got, conf = idx[name][key], idx[name][f"{key}_conf"]
            assert abs(got - exact[key][i]) <= conf, (name, key, got, exact[key][i], conf)
            assert conf < 0.1  # intervals tight enough for the check to mean something
    # the indices and their intervals are SALib's own for these runs and the campaign seed
    # (95 %, the bootstrap seeded by the campaign seed: repeatable)
    import pyarrow.parquet as pq
    from SALib.analyze import sobol as salib_sobol

    runs = pq.read_table(tmp_path / "out" / "runs.parquet").to_pydict()
    assert runs["run"] == list(range(5120))
    problem = {"num_vars": 3, "names": ["x1", "x2", "x3"], "bounds": [[0.0, 1.0]] * 3}
    own = salib_sobol.analyze(problem, np.array(runs["y"]), calc_second_order=False,
                              conf_level=0.95, num_resamples=200, seed=42)
    for i, name in enumerate(("x1", "x2", "x3")):
        for key in ("S1", "S1_conf", "ST", "ST_conf"):
            assert idx[name][key] == float(own[key][i]), (name, key)


def test_describe_and_paired_on_known_numbers():
    v = np.array([1.0, 2.0, 3.0, 4.0, np.nan])
    d = describe(v, np.arange(5))
    assert d["n"] == 4 and d["missing"] == 1
    assert d["mean"] == 2.5 and d["p50"] == 2.5 and d["min_run"] == 0 and d["max_run"] == 3
    assert d["p95"] == pytest.approx(3.85)  # numpy's linear interpolation
    a = np.array([1.0, 2.0, 3.0, 5.0])
    b = np.array([2.0, 2.0, 4.0, 4.0])  # differences -1, 0, -1, 1
    p = paired(a, b)
    assert p["n"] == 4 and p["mean_diff"] == pytest.approx(-0.25)
    # t interval: 3.182446 * std(d, ddof=1) / 2 with std = 0.957427
    assert p["ci95"][1] - p["mean_diff"] == pytest.approx(3.182446 * 0.957427 / 2, rel=1e-5)
    assert p["win_rate"] == pytest.approx((2 + 0.5) / 4)  # lower is better; a tie counts half
    assert paired(a, b, lower_is_better=False)["win_rate"] == pytest.approx((1 + 0.5) / 4)


def _code_campaign(tmp_path, function):
    p = tmp_path / "code.toml"
    p.write_text(f'schema_version = 1\nfunction = "{function}"\nruns = 2\nsampler = "random"\n'
                 '[factors]\nx1 = { dist = "uniform", low = 0, high = 1 }\n'
                 '[metrics]\ncollect = ["y"]\n')
    return p


def test_validate_never_imports_the_function_a_campaign_names(tmp_path):
    # `this` prints the Zen of Python when imported; a module that does not exist
    # would be "cannot import" if validate imported it
    for function in ("this:zen", "no_such_module_here:f", "os:system"):
        p = subprocess.run([sys.executable, "-m", "remus_cosim.runner.cli", "validate",
                            str(_code_campaign(tmp_path, function))],
                           capture_output=True, text=True, timeout=120)
        assert p.returncode == 0, p.stderr
        assert "Beautiful is better" not in p.stdout + p.stderr
        assert "was not imported" in p.stderr and f"--allow-function {function}" in p.stderr


def test_running_a_function_that_is_not_shipped_needs_the_opt_in(tmp_path):
    path = _code_campaign(tmp_path, "this:zen")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "remus_cosim.runner.cli", "campaign", str(path), "--out",
           str(out), "--fmu-dir", str(tmp_path), "--quiet"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    assert "Beautiful is better" not in p.stdout + p.stderr
    assert "--allow-function this:zen" in p.stderr and not out.exists()
    # named on the command line, it is imported (and `this` has no function zen)
    p = subprocess.run(cmd + ["--allow-function", "this:zen"], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 2 and "has no function 'zen'" in p.stderr, p.stderr
    assert "Traceback" not in p.stderr


def test_a_function_that_calls_exit_is_an_error_row(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    (tmp_path / "exiting_fn.py").write_text("import sys\n\ndef f(x1):\n    sys.exit(3)\n")
    plan = load_campaign(_code_campaign(tmp_path, "exiting_fn:f"))
    meta = run_campaign(plan, tmp_path / "out", workers=1, progress=False, report=False)
    assert meta["status"] == "completed" and meta["done"] == 2
    rows = [json.loads(line) for line in (tmp_path / "out" / "journal.jsonl").read_text()
            .splitlines()]
    assert [r["status"] for r in rows] == ["error", "error"]
    assert all("SystemExit: 3" in r["reason"] for r in rows)
