"""campaign.html leads with the answer; the figures say n, the correction and the criterion."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pyarrow as pa

from remus_cosim.analysis.campaign_report import (
    answer_html,
    build_html,
    criterion_text,
    metric_label,
    pass_rate_figure,
    sensitivity_figure,
    trace_label,
)
from remus_cosim.analysis.campaign_stats import summarize
from remus_cosim.runner.campaign_spec import Pass

N, K = 60, 20


def _case():
    rng = np.random.default_rng(4)
    names = ["signal"] + [f"noise{j}" for j in range(K)]
    X = rng.uniform(0, 1, (N, len(names)))
    ya = X[:, 0] + 0.25 * rng.standard_normal(N)
    yb = ya + 0.5 + 0.05 * rng.standard_normal(N)  # b worse by 0.5 on every sample
    m = "errors.depth.rms"
    factors = tuple(SimpleNamespace(name=f, is_seed=False) for f in names)
    campaign = SimpleNamespace(
        metrics=SimpleNamespace(higher_is_better=[], pass_={m: Pass(max=1.0)}),
        sampler="random", seed=0, description="planted")
    plan = SimpleNamespace(name="planted", n_runs=N, labels=("a", "b"), factors=factors,
                           metric_names=(m,), campaign=campaign)
    cols = {"run": np.tile(np.arange(N), 2), "variant": ["a"] * N + ["b"] * N,
            "status": ["completed"] * (2 * N), m: np.concatenate([ya, yb]),
            "pass": np.concatenate([ya <= 1.0, yb <= 1.0])}
    for j, f in enumerate(names):
        cols[f] = np.tile(X[:, j], 2)
    runs = pa.table({k: pa.array(v) for k, v in cols.items()})
    return plan, summarize(plan, runs)


def test_the_page_opens_with_pass_rates_differences_and_surviving_sensitivities():
    plan, summary = _case()
    page = build_html(plan, summary, [])
    assert page.index("The answer") < page.index("The design") < page.index("<h2>Variants")
    answer = "\n".join(answer_html(plan, summary))
    assert "errors.depth.rms &lt;= 1" in answer and "Wilson" in answer
    k = summary["variants"]["a"]["passed"]
    assert f"<td>a</td><td>{k} / {N}</td>" in answer
    # the paired difference a - b = -0.5 excludes 0: listed, a better
    assert "1 of 1 exclude 0" in answer and "<td>a - b</td>" in answer
    # the planted factor survives Holm in both variants, no noise factor does
    sens = answer[answer.index("Sensitivities"):]
    assert sens.count("<td>signal</td>") == 2
    assert "noise" not in sens


def test_sensitivity_and_pass_figures_are_written(tmp_path):
    plan, summary = _case()
    files = sensitivity_figure(plan, summary, tmp_path) + pass_rate_figure(plan, summary,
                                                                             tmp_path)
    assert sorted(f.name for f in files) == ["pass_rate.png",
                                             "sensitivity_errors.depth.rms.png"]
    assert all(f.stat().st_size > 1000 for f in files)


def test_units_and_criterion_text():
    assert metric_label("settling.heading.settling_time") == \
        "settling.heading.settling_time [s]"
    assert metric_label("settling.depth.overshoot_percent").endswith("[%]")
    assert metric_label("weights.W.max") == "weights.W.max"
    assert trace_label("plant.eta[3]") == "plant.eta[3] [m]"
    assert trace_label("plant.eta[6]") == "plant.eta[6] [rad]"
    plan = SimpleNamespace(campaign=SimpleNamespace(metrics=SimpleNamespace(pass_={
        "a.b.c": Pass(max=60.0), "d.e.f": Pass(min=0.5, max=2.0)})))
    assert criterion_text(plan) == "a.b.c <= 60, 0.5 <= d.e.f <= 2"


def test_sobol_indices_are_drawn_with_their_intervals(tmp_path):
    plan, summary = _case()
    m = plan.metric_names[0]
    summary["sensitivity"]["sobol"] = {"a": {m: {
        "signal": {"S1": 0.7, "S1_conf": 0.05, "ST": 0.75, "ST_conf": 0.06},
        "noise0": {"S1": 0.0, "S1_conf": 0.02, "ST": 0.01, "ST_conf": 0.01}}}}
    import matplotlib.axes

    seen = []
    real = matplotlib.axes.Axes.barh

    def spy(self, *a, **kw):
        seen.append(kw.get("xerr"))
        return real(self, *a, **kw)

    matplotlib.axes.Axes.barh = spy
    try:
        files = sensitivity_figure(plan, summary, tmp_path)
    finally:
        matplotlib.axes.Axes.barh = real
    assert [f.name for f in files] == [f"sensitivity_{m}.png"]
    assert seen == [[0.06, 0.01], [0.05, 0.02]]  # ST then S1, ordered by ST
