"""Warnings said before a campaign runs: too few samples, pass criteria the run can not meet."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest
from campaign_cases import SHORT, write_campaign
from scipy import stats

from remus_cosim.fmus.testing import built_fmus
from remus_cosim.runner.campaign_spec import Pass
from remus_cosim.runner.campaign_warnings import campaign_warnings, smallest_detectable_rho
from remus_cosim.runner.cli import main
from remus_cosim.scenarios.schema import Metrics


def _plan(n: int, k: int, stop: float = 20.0, transient: float = 0.0, sampler="random",
          passes=None, metrics=()):
    factors = tuple(SimpleNamespace(name=f"f{i}", is_seed=False) for i in range(k))
    campaign = SimpleNamespace(sampler=sampler, metrics=SimpleNamespace(
        pass_={m: Pass(**c) for m, c in (passes or {}).items()}))
    variant = SimpleNamespace(label="v", start=0.0, stop=stop,
                              metrics=Metrics(transient=transient))
    return SimpleNamespace(n_runs=n, factors=factors, campaign=campaign, variants=(variant,),
                           metric_names=tuple(metrics))


def test_fewer_samples_than_factors_is_said():
    ws = campaign_warnings(_plan(12, 47))
    assert len(ws) == 1 and "12 samples for 47 sampled factors" in ws[0]
    # the advice: the fewest samples with which |rho| = 0.5 survives Holm over 47 factors
    n = int(ws[0].split("runs = ")[1].split()[0])
    # and no fewer than the factors
    assert n >= 47 and smallest_detectable_rho(n, 47) <= 0.5
    assert n == 47 or smallest_detectable_rho(n - 1, 47) > 0.5
    ws = campaign_warnings(_plan(3, 4))
    n = int(ws[0].split("runs = ")[1].split()[0])
    assert smallest_detectable_rho(n, 4) <= 0.5 < smallest_detectable_rho(n - 1, 4)
    assert campaign_warnings(_plan(200, 47)) == []


def test_a_design_that_finds_only_huge_correlations_is_said():
    # Holm's first step at 5 % / 47 two-sided, Fisher z with Fieller's variance 1.06 / 47
    z = stats.norm.isf(0.05 / 94)
    assert smallest_detectable_rho(50, 47) == pytest.approx(math.tanh(z * math.sqrt(1.06 / 47)))
    assert smallest_detectable_rho(50, 47) == pytest.approx(0.455, abs=0.001)
    assert campaign_warnings(_plan(50, 47)) == []
    # 8 samples, 6 factors: not fewer than factors, but only |rho| above 0.84 can be found
    ws = campaign_warnings(_plan(8, 6))
    assert len(ws) == 1 and "only |rho| above 0.84" in ws[0]


def test_sobol_designs_are_not_judged_by_rank_correlation():
    assert campaign_warnings(_plan(12, 47, sampler="sobol")) == []


def test_settling_by_60_s_in_a_20_s_run_is_said():
    ws = campaign_warnings(_plan(200, 2, passes={
        "settling.heading.settling_time": {"max": 60.0}}))
    assert len(ws) == 1
    assert "<= 60 s in a run of 20 s" in ws[0] and "0 %" in ws[0]
    # within the run: nothing to say
    assert campaign_warnings(_plan(200, 2, passes={
        "settling.heading.settling_time": {"max": 15.0}})) == []


def test_impossible_minimum_time_and_transient_covering_the_run_are_said():
    ws = campaign_warnings(_plan(200, 2, passes={"paths.survey.completion_time": {"min": 30}}))
    assert len(ws) == 1 and "impossible" in ws[0] and "every run fails" in ws[0]
    ws = campaign_warnings(_plan(200, 2, transient=25.0,
                                 passes={"errors.depth.rms_all": {"max": 1.0}}))
    assert len(ws) == 1 and "transient (25 s)" in ws[0]
    assert campaign_warnings(_plan(200, 2, transient=5.0,
                                   passes={"errors.depth.rms_all": {"max": 1.0}})) == []


def test_collected_metrics_judged_after_the_stop_are_said():
    ws = campaign_warnings(_plan(200, 2, transient=130.0, metrics=(
        "errors.depth.rms", "errors.depth.rms_all", "settling.depth.settling_time")))
    assert ws == ["the metrics' transient (130 s) is not before the stop time (20 s): "
                  "errors.depth.rms will have no value"]
    assert campaign_warnings(_plan(200, 2, transient=10.0, metrics=("errors.depth.rms",))) == []


def test_few_samples_for_a_pass_rate_are_said():
    ws = campaign_warnings(_plan(6, 0, passes={"errors.depth.rms_all": {"max": 1.0}}))
    assert len(ws) == 1 and "6 samples for a pass rate" in ws[0]


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    return next(iter(built_fmus(tmp_path_factory.mktemp("fmus")).values())).parent


@pytest.mark.fmu
def test_validate_says_the_warnings_and_still_accepts(tmp_path, fmu_dir, capsys):
    text = SHORT.format(runs=12, sampler="random").replace(
        'pass = { "errors.depth.rms_all" = { max = 5.0 } }',
        'pass = { "settling.heading.settling_time" = { max = 60.0 } }').replace(
        'collect = ["errors.depth.rms_all",', 'collect = ["settling.heading.settling_time", '
                                             '"errors.depth.rms_all",')
    path = write_campaign(tmp_path, text)
    assert main(["validate", str(path), "--fmu-dir", str(fmu_dir)]) == 0
    err = capsys.readouterr().err
    assert "warning: 12 samples for" in err and "sampled factors" in err
    assert "settling.heading.settling_time <= 60 s in a run of 4 s" in err
