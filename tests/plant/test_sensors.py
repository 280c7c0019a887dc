"""Navigation sensors (plant.sensors): noise statistics against their parameters, timing,
dropout, dead reckoning, determinism and state round trips (issue 12 §3).

Statistical checks use fixed seeds (deterministic) and tolerances of about four standard
errors of the estimate, stated next to each.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from remus_cosim.plant.remus6dof import J
from remus_cosim.plant.sensors import (
    CHANNELS,
    HOUR,
    REMUS100,
    Channel,
    NavigationSensors,
    SensorState,
    measured_eta_dot,
)

OFF = Channel(enabled=False)
ALL_OFF = {name: OFF for name in CHANNELS}
ETA = [3.0, -2.0, 7.5, 0.02, -0.05, 0.4]
NU = [1.5, 0.05, -0.02, 0.001, 0.003, -0.01]


def sensors(**kw) -> NavigationSensors:
    return NavigationSensors(**{**ALL_OFF, **kw})


def run(s: NavigationSensors, n: int, h: float, eta=ETA, nu=NU, state=None, t0=0.0):
    """n steps on constant truth (or eta(t), nu(t) callables); rows of [eta, nu, eta_dot]."""
    state = s.initial_state(t0) if state is None else state
    rows = []
    for k in range(n):
        t = t0 + k * h
        e = eta(t) if callable(eta) else eta
        v = nu(t) if callable(nu) else nu
        state, (me, mn, md) = s.step(state, e, v, t, h, t_new=t0 + (k + 1) * h)
        rows.append(me + mn + md)
    return np.array(rows), state


# ---------------------------------------------------------------- white noise and bias
def test_white_noise_has_its_standard_deviation_zero_mean_and_no_memory():
    sigma, n = 0.004, 4000
    rows, _ = run(sensors(dvl=Channel(noise=sigma)), n, 0.1)
    err = rows[:, 6] - NU[0]  # surge from the DVL
    assert abs(err.mean()) < 4 * sigma / math.sqrt(n)
    assert err.std() == pytest.approx(sigma, rel=4 / math.sqrt(2 * n))  # ~ 4.5 %
    rho = np.corrcoef(err[:-1], err[1:])[0, 1]
    assert abs(rho) < 4 / math.sqrt(n)
    # every axis of the channel is noisy, independently
    e2 = rows[:, 7] - NU[1]
    assert e2.std() == pytest.approx(sigma, rel=4 / math.sqrt(2 * n))
    assert abs(np.corrcoef(err, e2)[0, 1]) < 4 / math.sqrt(n)


def test_constant_bias_is_the_mean_error_on_every_axis():
    rows, _ = run(sensors(attitude=Channel(bias=0.01)), 50, 0.05)
    np.testing.assert_allclose(rows[:, 3] - ETA[3], 0.01, atol=1e-15)
    np.testing.assert_allclose(rows[:, 4] - ETA[4], 0.01, atol=1e-15)
    np.testing.assert_array_equal(rows[:, 5], ETA[5])  # heading is another channel: ideal


def test_bias_walk_increments_have_the_hourly_scale_and_are_uncorrelated():
    # bias_walk is the std of the bias change over ONE HOUR: per sample period P the
    # increment's std is bias_walk sqrt(P / 3600 s), not bias_walk sqrt(P / 1 s)
    walk, period, n = 0.6, 1.0, 6000
    rows, _ = run(sensors(heading=Channel(bias_walk=walk, period=period)), n, period)
    b = rows[:, 5] - ETA[5]
    inc = np.diff(b)
    expected = walk * math.sqrt(period / HOUR)
    assert inc.std() == pytest.approx(expected, rel=4 / math.sqrt(2 * n))
    assert abs(inc.mean()) < 4 * expected / math.sqrt(n)
    assert abs(np.corrcoef(inc[:-1], inc[1:])[0, 1]) < 4 / math.sqrt(n)


def test_bias_walk_ensemble_grows_like_a_random_walk():
    # across seeds: Var b(t) = walk^2 t / 3600 s and corr(b(s), b(t)) = sqrt(s / t)
    walk, h, n, seeds = 0.06, 2.0, 100, 400
    finals, quarter = [], []
    for seed in range(seeds):
        s = NavigationSensors(**{**ALL_OFF, "gyro": Channel(bias_walk=walk, period=h)},
                              seed=seed)
        rows, _ = run(s, n, h)
        b = rows[:, 11] - NU[5]
        # published at t_k + h: row k shows the sample taken at t_k = k h
        quarter.append(b[n // 4])
        finals.append(b[n - 1])
    t_end, t_q = (n - 1) * h, (n // 4) * h
    var = np.var(finals)
    assert var == pytest.approx(walk**2 * t_end / HOUR, rel=4 * math.sqrt(2 / seeds))
    rho = np.corrcoef(quarter, finals)[0, 1]
    expected = math.sqrt(t_q / t_end)
    assert rho == pytest.approx(expected, abs=4 * (1 - expected**2) / math.sqrt(seeds))


# ---------------------------------------------------------------- timing
def ramp(t):
    return [t, 0.0, 10.0 + t, 0.0, 0.0, 0.0]


def published_sample_times(rows, h):
    """Row k is published at (k + 1) h; the ramp's depth - 10 tells which sample it shows."""
    return rows[:, 2] - 10.0


def test_sample_and_hold_at_the_period():
    h, period = 0.01, 0.1
    rows, _ = run(sensors(depth=Channel(period=period)), 100, h, eta=ramp)
    shown = published_sample_times(rows, h)
    t_pub = h * np.arange(1, 101)
    # sample at the last multiple of the period before the publishing time
    expected = np.floor((t_pub - h) / period + 1e-9) * period
    np.testing.assert_allclose(shown, expected, atol=1e-12)
    assert len(np.unique(np.round(shown, 9))) == 10  # one value per period, held


def test_a_period_off_the_step_grid_samples_on_its_own_grid():
    """0.05 s at h = 0.02 s (the missions' case): each sample is taken at the first step at
    or after a multiple of the period, 0, 0.06, 0.10, 0.16, 0.20 s; counting the period from
    the last sample instead would give 0, 0.06, 0.12, 0.18 s."""
    h, period = 0.02, 0.05
    rows, state = run(sensors(depth=Channel(period=period)), 11, h, eta=ramp)
    shown = published_sample_times(rows, h)
    taken = sorted(set(np.round(shown, 9)))
    assert taken == [0.0, 0.06, 0.1, 0.16, 0.2]
    # each is published one step after it was taken (no latency): at 0.02, 0.08, ...
    np.testing.assert_allclose(shown, [0, 0, 0, 0.06, 0.06, 0.1, 0.1, 0.1, 0.16, 0.16, 0.2],
                               atol=1e-12)
    assert state.channels[CHANNELS.index("depth")].n_samples == 5


@pytest.mark.parametrize("latency, delay", [(0.0, 0.01), (0.005, 0.01), (0.05, 0.05),
                                            (0.055, 0.06)])
def test_latency_is_the_age_with_one_step_minimum(latency, delay):
    # a sample taken at t is published at the first step end >= t + max(latency, h):
    # latency 0.05 s at h = 0.01 s gives 0.05 s, not h + latency = 0.06 s
    h = 0.01
    rows, _ = run(sensors(depth=Channel(latency=latency)), 200, h, eta=ramp)
    t_pub = h * np.arange(1, 201)
    shown = published_sample_times(rows, h)
    late = t_pub >= delay + 1e-9
    np.testing.assert_allclose(t_pub[late] - shown[late], delay, atol=1e-9)
    # before the first delivery: the true value at the start (alignment)
    np.testing.assert_allclose(shown[~late], 0.0, atol=1e-12)


def test_dropout_rate_and_hold_over_lost_samples():
    p, n = 0.3, 5000
    rows, state = run(sensors(dvl=Channel(noise=0.01, dropout=p)), n, 0.1)
    cs = state.channels[CHANNELS.index("dvl")]
    assert cs.n_samples == n
    assert cs.n_dropped / n == pytest.approx(p, abs=4 * math.sqrt(p * (1 - p) / n))
    assert cs.n_delivered == n - cs.n_dropped
    # a lost sample repeats the previous output exactly (zero-order hold)
    repeats = int(np.sum(np.diff(rows[:, 6]) == 0.0))
    first_lost = 1 if rows[0, 6] == NU[0] else 0  # the first sample lost: aligned value
    assert repeats + first_lost == cs.n_dropped


def test_dropout_one_holds_the_aligned_true_value():
    rows, state = run(sensors(depth=Channel(noise=1.0, dropout=1.0)), 20, 0.1)
    np.testing.assert_array_equal(rows[:, 2], ETA[2])
    assert state.channels[0].n_dropped == 20


# ---------------------------------------------------------------- position
def test_dead_reckoning_is_exact_on_a_straight_line_with_ideal_sensors():
    rows, _ = run(sensors(), 500, 0.1, eta=lambda t: [3.0 + 1.5 * t, -2.0, 7.5, 0, 0, 0],
                  nu=[1.5, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(rows[:, 0], 3.0 + 1.5 * 0.1 * np.arange(1, 501), rtol=1e-13)
    np.testing.assert_allclose(rows[:, 1], -2.0, atol=1e-12)


def test_dead_reckoning_drifts_sideways_with_a_heading_bias():
    # 100 s north at 1.5 m/s, compass reads 0.01 rad too far to starboard: the dead-reckoned
    # track bends east by 150 m sin(0.01) = 1.5 m while the true one stays on x
    b = 0.01
    rows, _ = run(sensors(heading=Channel(bias=b)), 1000, 0.1,
                  eta=lambda t: [1.5 * t, 0, 5, 0, 0, 0], nu=[1.5, 0, 0, 0, 0, 0])
    # the first step integrates the aligned (true) heading
    assert rows[-1, 1] == pytest.approx(1.5 * 99.9 * math.sin(b), rel=1e-12)
    assert rows[-1, 0] == pytest.approx(0.15 + 1.5 * 99.9 * math.cos(b), rel=1e-12)


def test_position_fix_resets_the_dead_reckoning():
    b, period = 0.05, 10.0
    s = sensors(heading=Channel(bias=b), fix=Channel(period=period))
    truth = lambda t: [1.5 * t, 0, 5, 0, 0, 0]  # noqa: E731
    rows, _ = run(s, 400, 0.1, eta=truth, nu=[1.5, 0, 0, 0, 0, 0])
    t_pub = 0.1 * np.arange(1, 401)
    at_fix = np.isclose(np.mod(t_pub - 0.1 + 1e-9, period), 0.0, atol=1e-6)
    # a fix taken at t_k = 10 j s is published at t_k + h and is the true position at t_k
    np.testing.assert_allclose(rows[at_fix, 0], 1.5 * (t_pub[at_fix] - 0.1), atol=1e-9)
    np.testing.assert_allclose(rows[at_fix, 1], 0.0, atol=1e-12)
    # in between the error grows again, never beyond one period of drift
    assert np.max(np.abs(rows[:, 1])) < 1.5 * period * math.sin(b) * 1.01
    assert np.max(np.abs(rows[:, 1])) > 0.5 * 1.5 * period * math.sin(b)
    # without dead reckoning the position is the fix, held between fixes
    rows2, _ = run(NavigationSensors(**{**ALL_OFF, "fix": Channel(period=period)},
                                     dead_reckoning=False), 400, 0.1, eta=truth)
    assert len(np.unique(rows2[:, 0])) == 4


def test_measured_eta_dot_is_j_of_the_measured_state():
    np.testing.assert_allclose(measured_eta_dot(ETA, NU), J(np.array(ETA)) @ np.array(NU),
                               rtol=1e-14, atol=1e-16)
    rows, _ = run(REMUS100, 30, 0.01)
    for r in rows[::7]:
        np.testing.assert_allclose(r[12:], J(r[:6]) @ r[6:12], rtol=1e-13, atol=1e-16)


def test_disabled_channels_pass_the_truth_one_step_late():
    rows, _ = run(sensors(), 10, 0.1, eta=ramp)
    np.testing.assert_allclose(rows[:, 2] - 10.0, 0.1 * np.arange(10), atol=1e-12)
    np.testing.assert_array_equal(rows[:, 6:12], np.tile(NU, (10, 1)))


# ---------------------------------------------------------------- determinism and state
def test_same_seed_same_noise_other_seed_other_noise():
    a, _ = run(REMUS100, 200, 0.01)
    b, _ = run(REMUS100, 200, 0.01)
    c, _ = run(NavigationSensors(**{n: REMUS100.channel(n) for n in CHANNELS}, seed=9), 200,
               0.01)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[:, 2], c[:, 2])


def test_one_channels_settings_leave_the_others_noise_unchanged():
    base = {n: REMUS100.channel(n) for n in CHANNELS}
    a, _ = run(NavigationSensors(**base), 300, 0.01)
    louder = NavigationSensors(**{**base, "dvl": Channel(noise=0.1, period=0.05,
                                                         dropout=0.5)})
    b, _ = run(louder, 300, 0.01)
    np.testing.assert_array_equal(a[:, 2:6], b[:, 2:6])  # depth, attitude, heading
    np.testing.assert_array_equal(a[:, 9:12], b[:, 9:12])  # gyros
    assert not np.array_equal(a[:, 6], b[:, 6])


def test_state_round_trip_through_json_continues_bit_identically():
    s = NavigationSensors(**{n: REMUS100.channel(n) for n in CHANNELS if n != "fix"},
                          fix=Channel(noise=1.0, period=0.3, latency=0.15, dropout=0.2))
    first, mid = run(s, 145, 0.01)  # samples in flight at the cut (DVL and fix latency)
    assert any(c.pending for c in mid.channels)
    restored = SensorState.from_dict(json.loads(json.dumps(mid.to_dict())))
    assert restored == mid
    cont, _ = run(s, 100, 0.01, state=mid, t0=1.45)
    again, _ = run(s, 100, 0.01, state=restored, t0=1.45)
    np.testing.assert_array_equal(again, cont)


@pytest.mark.parametrize("kw, text", [
    ({"depth": Channel(noise=-0.1)}, "NavigationSensors.depth: noise must be >= 0, got -0.1"),
    ({"dvl": Channel(dropout=1.5)}, "NavigationSensors.dvl: dropout must be in [0, 1], got 1.5"),
    ({"gyro": Channel(period=math.nan)}, "NavigationSensors.gyro: period must be a finite "
                                         "number, got nan"),
    ({"seed": -1}, "seed must be a non-negative integer, got -1"),
])
def test_impossible_parameters_are_named(kw, text):
    with pytest.raises(ValueError) as exc:
        NavigationSensors(**kw)
    assert text in str(exc.value)


def test_non_finite_truth_is_refused_with_the_values():
    s = REMUS100
    with pytest.raises(ValueError, match="eta and nu must be 6 finite numbers"):
        s.step(s.initial_state(), [0, 0, math.nan, 0, 0, 0], NU, 0.0, 0.01)


# ---------------------------------------------------------------- water speed (u_water)
U_WATER = 1.2  # m/s through the water; NU[0] = 1.5 over ground: the two differ


def run_water(s: NavigationSensors, n: int, h: float, u_water=U_WATER, state=None, t0=0.0):
    """n steps; the measured u_water after each step and, per row, [eta, nu, eta_dot]."""
    state = s.initial_state(t0) if state is None else state
    out, rows = [], []
    for k in range(n):
        t = t0 + k * h
        u = u_water(t) if callable(u_water) else u_water
        state, (me, mn, md) = s.step(state, ETA, NU, t, h, t_new=t0 + (k + 1) * h, u_water=u)
        out.append(s.u_water(state))
        rows.append(me + mn + md)
    return np.array(out), np.array(rows), state


def test_water_speed_is_appended_last():
    # its index seeds its stream: appended, the six older channels keep theirs
    assert CHANNELS[:6] == ("depth", "attitude", "heading", "gyro", "dvl", "fix")
    assert CHANNELS[6] == "water_speed"


@pytest.mark.parametrize("index, name", list(enumerate(
    ("depth", "attitude", "heading", "gyro", "dvl", "fix"))))
def test_each_older_channel_draws_from_seed_sequence_seed_and_its_old_index(index, name):
    # first sample, noise 1, no latency: measured - true = the stream's noise normals,
    # drawn after the bias-walk normals (module docstring) of SeedSequence([seed, index])
    seed = 17
    s = NavigationSensors(**{**ALL_OFF, name: Channel(noise=1.0)}, seed=seed,
                          dead_reckoning=False)
    rows, _ = run(s, 1, 0.1)
    gen = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, index])))
    where = {"depth": [2], "attitude": [3, 4], "heading": [5], "gyro": [9, 10, 11],
             "dvl": [6, 7, 8], "fix": [0, 1]}[name]
    n = len(where)
    truth = np.array(ETA + NU)[where]
    np.testing.assert_allclose(rows[0, where] - truth, gen.standard_normal(2 * n)[n:],
                               rtol=0, atol=1e-12)


def test_older_channels_are_bit_identical_whatever_the_water_speed_channel_does():
    base = {n: REMUS100.channel(n) for n in CHANNELS}
    on, rows_on, _ = run_water(NavigationSensors(**base, seed=4), 400, 0.01)
    _, rows_off, _ = run_water(NavigationSensors(**{**base, "water_speed": OFF}, seed=4), 400,
                               0.01)
    loud = Channel(noise=1.0, bias=0.5, bias_walk=3.0, dropout=0.5)
    _, rows_loud, _ = run_water(NavigationSensors(**{**base, "water_speed": loud}, seed=4), 400,
                                0.01)
    np.testing.assert_array_equal(rows_on, rows_off)
    np.testing.assert_array_equal(rows_on, rows_loud)
    assert np.std(on - U_WATER) > 0.005  # the water-speed channel itself was noisy


def test_water_speed_noise_has_its_standard_deviation_and_zero_mean():
    sigma, n = 0.01, 4000
    u, _, _ = run_water(sensors(water_speed=Channel(noise=sigma)), n, 0.1)
    err = u - U_WATER  # against the speed through the water, not NU[0] over ground
    assert abs(err.mean()) < 4 * sigma / math.sqrt(n)
    assert err.std() == pytest.approx(sigma, rel=4 / math.sqrt(2 * n))
    assert abs(np.corrcoef(err[:-1], err[1:])[0, 1]) < 4 / math.sqrt(n)


def test_water_speed_bias_is_the_error():
    u, _, _ = run_water(sensors(water_speed=Channel(bias=-0.03)), 50, 0.05)
    np.testing.assert_allclose(u - U_WATER, -0.03, atol=1e-15)


def test_water_speed_sample_and_hold_and_latency():
    h, period, latency = 0.01, 0.2, 0.1
    ramp_u = lambda t: 1.0 + t  # noqa: E731
    u, _, _ = run_water(sensors(water_speed=Channel(period=period, latency=latency)), 100, h,
                        u_water=ramp_u)
    t_pub = h * np.arange(1, 101)
    shown = u - 1.0  # the sample time the held value comes from
    late = t_pub >= latency - 1e-9
    # a sample taken every 0.2 s, published 0.1 s later and held until the next one
    expected = np.floor((t_pub[late] - latency) / period + 1e-9) * period
    np.testing.assert_allclose(shown[late], expected, atol=1e-12)
    np.testing.assert_allclose(shown[~late], 0.0, atol=1e-12)  # aligned: the truth at start
    assert len(np.unique(np.round(shown, 9))) == 5


def test_water_speed_disabled_passes_the_truth_one_step_late():
    ramp_u = lambda t: 1.0 + t  # noqa: E731
    u, _, _ = run_water(sensors(), 10, 0.1, u_water=ramp_u)
    np.testing.assert_allclose(u, 1.0 + 0.1 * np.arange(10), atol=1e-15)
    # not given: no current, the speed through the water is the surge over ground
    state, _ = sensors().step(sensors().initial_state(), ETA, NU, 0.0, 0.1)
    assert NavigationSensors.u_water(state) == NU[0]


@pytest.mark.parametrize("bad", [math.nan, math.inf, "1.2", True])
def test_non_finite_water_speed_is_refused_by_name(bad):
    with pytest.raises(ValueError, match="u_water must be a finite number, got"):
        REMUS100.step(REMUS100.initial_state(), ETA, NU, 0.0, 0.1, u_water=bad)
