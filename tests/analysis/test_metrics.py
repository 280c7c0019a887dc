"""Metrics on signals with known answers."""

import math

import numpy as np
import pytest

from remus_cosim.analysis.metrics import (
    after,
    control_figures,
    error_signal,
    overshoot_percent,
    rms,
    settling_time,
)

t = np.linspace(0.0, 10.0, 1001)  # 0.01 s grid


def test_error_norm_and_rms_after_transient():
    # desired circle, actual offset by (3, 4): error norm 5 everywhere
    xd, yd = np.cos(t), np.sin(t)
    e = error_signal([xd + 3, yd + 4], [xd, yd])
    assert np.allclose(e, 5.0)
    assert rms(after(t, e, 2.0)) == pytest.approx(5.0)
    assert len(after(t, e, 2.0)) == 801


def test_angle_error_wraps():
    e = error_signal([np.full_like(t, math.pi - 0.1)], [np.full_like(t, -math.pi + 0.1)],
                     angle=True)
    assert np.allclose(e, 0.2)


def test_settling_time_of_first_order_step():
    tau = 1.0
    y = 1.0 - np.exp(-t / tau)
    # 2 % band: exp(-t) = 0.02 -> t = ln 50 = 3.912 s; the first grid point inside
    ts = settling_time(t, y, 1.0, 0.02)
    assert ts == pytest.approx(math.log(50.0), abs=0.011)
    assert ts >= math.log(50.0)
    assert overshoot_percent(y, 1.0) == 0.0


def test_settling_and_overshoot_of_second_order_step():
    zeta, wn = 0.5, 2.0
    wd = wn * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)
    y = 1 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1 - zeta**2)
    expected_os = 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))  # 16.3 %
    assert overshoot_percent(y, 1.0) == pytest.approx(expected_os, rel=1e-3)
    ts = settling_time(t, y, 1.0)
    assert np.all(np.abs(y[t >= ts] - 1.0) <= 0.02)
    assert np.abs(y[t < ts][-1] - 1.0) > 0.02


def test_never_settles_is_none():
    assert settling_time(t, np.sin(t), 0.5) is None


def test_control_figures():
    u = np.sin(2 * math.pi * t)  # 10 periods
    f = control_figures(t, u, limit=2.0)
    assert f["integral_sq"] == pytest.approx(5.0, rel=1e-4)  # mean of sin^2 is 1/2
    assert f["integral_abs"] == pytest.approx(20 / math.pi, rel=1e-3)
    assert f["total_variation_per_s"] == pytest.approx(4.0, rel=1e-3)  # 4 per period
    assert f["peak"] == pytest.approx(1.0, abs=1e-3)
    assert f["peak_fraction_of_limit"] == pytest.approx(0.5, abs=1e-3)


def test_compare_reference_pass_fail_and_partial(tmp_path):
    from remus_cosim.analysis.metrics import compare_reference

    ref = tmp_path / "ref.csv"
    tr = np.arange(0.0, 10.01, 1.0)
    np.savetxt(ref, np.column_stack([tr, np.sin(tr)]), delimiter=",", header="time,p.x",
               comments="")
    x = np.sin(t)[:, None]
    ok = compare_reference(t, ["p.x"], x, ref, atol=1e-9, rtol=0.0)
    assert ok["pass"] and ok["worst_excess"] < 1e-6 and ok["rows_compared"] == 11
    bad = compare_reference(t, ["p.x"], x + 2e-9, ref, atol=1e-9, rtol=0.0)
    assert not bad["pass"] and bad["worst_excess"] == pytest.approx(2.0, rel=1e-3)
    half = compare_reference(t[:501], ["p.x"], x[:501], ref, atol=1e-9, rtol=0.0)
    assert not half["pass"] and not half["covers_reference"] and half["rows_compared"] == 6
    missing = compare_reference(t, ["q.y"], x, ref, atol=1e-9, rtol=0.0, variables=["p.x"])
    assert missing["missing"] == ["p.x"] and not missing["pass"]


def test_overshoot_and_settling_of_a_downward_step():
    """15 -> 5 undershooting to 4: 10 % of the 10 m step; the 2 % band is 0.2 m around 5
    (a band taken from |target| = 5 would be 0.1 m and settle a sample later)."""
    from remus_cosim.analysis.metrics import overshoot_percent, settling_time

    t = np.arange(7.0)
    y = np.array([15.0, 9.0, 4.0, 5.5, 4.85, 5.05, 5.0])
    assert overshoot_percent(y, 5.0) == pytest.approx(10.0)
    assert settling_time(t, y, 5.0) == 4.0


def test_overshoot_and_settling_of_a_step_from_a_non_zero_start():
    """10 -> 12 peaking at 12.3: 15 % of the 2 m step (not 2.5 % of 12); the band is
    0.04 m (2 % of the step, not 0.24 m from |target|)."""
    from remus_cosim.analysis.metrics import overshoot_percent, settling_time

    t = np.arange(7.0)
    y = np.array([10.0, 11.0, 12.3, 11.9, 12.03, 12.0, 12.0])
    assert overshoot_percent(y, 12.0) == pytest.approx(15.0)
    assert settling_time(t, y, 12.0) == 4.0
