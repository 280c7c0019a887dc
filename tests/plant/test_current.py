"""Ocean current models: constant, Gauss-Markov (seeded, save/restore), schedule."""

import json
import math

import numpy as np
import pytest

from remus_cosim.plant.current import (
    ConstantCurrent,
    CurrentState,
    GaussMarkovCurrent,
    ScheduledCurrent,
    current_ned,
)


def test_constant_current_components():
    model = ConstantCurrent(speed=0.5, direction=math.radians(90.0), vertical=0.01)
    s = model.initial_state()
    s2, c = model.step(s, 0.1)
    np.testing.assert_allclose(c, [0.0, 0.5, 0.01], atol=1e-15)  # toward east
    assert s2.t == pytest.approx(0.1) and s2.k == 1 and s.t == 0.0  # pure: s untouched
    np.testing.assert_allclose(current_ned(1.0, math.pi, 0.0), [-1.0, 0.0, 0.0], atol=1e-15)


def _run(model, state, n, h=0.1):
    out = []
    for _ in range(n):
        state, c = model.step(state, h)
        out.append(c)
    return state, np.array(out)


def test_gauss_markov_is_deterministic_under_the_seed_and_differs_across_seeds():
    a = GaussMarkovCurrent(seed=7)
    _, xa = _run(a, a.initial_state(), 200)
    _, xb = _run(a, a.initial_state(), 200)
    np.testing.assert_array_equal(xa, xb)
    c = GaussMarkovCurrent(seed=8)
    _, xc = _run(c, c.initial_state(), 200)
    assert np.max(np.abs(xa - xc)) > 1e-3


def test_gauss_markov_state_save_restore_continues_identically():
    model = GaussMarkovCurrent(seed=3)
    s, _ = _run(model, model.initial_state(), 50)
    saved = json.dumps(s.to_dict())  # plain JSON-able data
    _, ref = _run(model, s, 50)
    restored = CurrentState.from_dict(json.loads(saved))
    assert restored == s
    _, again = _run(model, restored, 50)
    np.testing.assert_array_equal(ref, again)
    # stepping did not mutate the saved state
    assert CurrentState.from_dict(json.loads(saved)) == s


def test_gauss_markov_statistics():
    model = GaussMarkovCurrent(mean_speed=0.3, speed_sigma=0.05, speed_time_constant=5.0,
                               mean_direction=1.0, direction_sigma=0.1,
                               direction_time_constant=5.0, seed=11)
    s = model.initial_state()
    speeds, dirs = [], []
    for _ in range(10000):
        s, _ = model.step(s, 1.0)
        speeds.append(s.speed)
        dirs.append(s.direction)
    speeds, dirs = np.array(speeds), np.array(dirs)
    # 10000 steps of 1 s with T = 5 s: ~1000 independent samples, ~2 % error on sigma
    assert speeds.mean() == pytest.approx(0.3, abs=0.01)
    assert speeds.std() == pytest.approx(0.05, rel=0.1)
    assert dirs.std() == pytest.approx(0.1, rel=0.1)
    # lag-one correlation of the exact discretisation is exp(-h/T)
    x = speeds - speeds.mean()
    assert (x[1:] @ x[:-1]) / (x @ x) == pytest.approx(math.exp(-1.0 / 5.0), abs=0.02)
    assert speeds.min() >= 0.0


def test_gauss_markov_speed_clipped():
    model = GaussMarkovCurrent(mean_speed=0.0, speed_sigma=1.0, speed_time_constant=1.0,
                               max_speed=0.5, seed=1)
    s, x = _run(model, model.initial_state(), 500)
    speeds = np.hypot(x[:, 0], x[:, 1])
    assert speeds.max() <= 0.5 + 1e-12 and speeds.max() > 0.4


def test_schedule_hold_and_linear():
    rows = ((0.0, 0.1, 0.0, 0.0), (10.0, 0.3, math.pi / 2, 0.02))
    hold = ScheduledCurrent(rows)
    lin = ScheduledCurrent(rows, interpolation="linear")
    s = hold.initial_state()
    s, c = hold.step(s, 5.0)
    np.testing.assert_allclose(c, [0.1, 0.0, 0.0], atol=1e-15)
    s, c = hold.step(s, 5.0)
    np.testing.assert_allclose(c, [0.0, 0.3, 0.02], atol=1e-15)
    _, c = lin.step(lin.initial_state(), 5.0)
    np.testing.assert_allclose(c, current_ned(0.2, math.pi / 4, 0.01), atol=1e-15)
    s, c = hold.step(hold.initial_state(), 0.1, t_new=99.0)
    assert s.t == 99.0
    np.testing.assert_allclose(c, [0.0, 0.3, 0.02], atol=1e-15)


@pytest.mark.parametrize(("make", "match"), [
    (lambda: ConstantCurrent(speed=-0.1), "speed must be >= 0"),
    (lambda: ConstantCurrent(direction=float("nan")), "direction must be a finite number"),
    (lambda: GaussMarkovCurrent(speed_time_constant=0.0), "speed_time_constant must be > 0"),
    (lambda: GaussMarkovCurrent(seed=-1), "seed must be a non-negative integer"),
    (lambda: GaussMarkovCurrent(mean_speed=2.0, max_speed=1.0), "max_speed"),
    (lambda: ScheduledCurrent(()), "rows must not be empty"),
    (lambda: ScheduledCurrent(((0, 0.1, 0, 0), (0, 0.2, 0, 0))), r"rows\[1\] t_start"),
    (lambda: ScheduledCurrent(((0, 0.1, 0),)), r"rows\[0\] must be"),
    (lambda: ScheduledCurrent(((0, 0.1, 0, 0),), interpolation="cubic"), "interpolation"),
])
def test_bad_configuration(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_bad_step():
    with pytest.raises(ValueError, match="h must be finite and >= 0"):
        ConstantCurrent().step(ConstantCurrent().initial_state(), -1.0)
    with pytest.raises(ValueError, match="no rng_state"):
        GaussMarkovCurrent().step(CurrentState(), 0.1)


def test_gauss_markov_direction_has_its_own_time_constant_and_statistics():
    """Speed and direction with different time constants (2 s and 20 s): the direction's
    mean, spread and correlation time are its own. A model that used the speed's time
    constant (or sigma) for the direction fails every line below."""
    model = GaussMarkovCurrent(mean_speed=0.3, speed_sigma=0.02, speed_time_constant=2.0,
                               mean_direction=1.0, direction_sigma=0.3,
                               direction_time_constant=20.0, seed=5)
    s = model.initial_state()
    h, n = 1.0, 40000  # 2000 direction time constants
    speeds, dirs = np.empty(n), np.empty(n)
    for i in range(n):
        s, _ = model.step(s, h)
        speeds[i], dirs[i] = s.speed, s.direction
    assert dirs.mean() == pytest.approx(1.0, abs=0.05)
    assert dirs.std() == pytest.approx(0.3, rel=0.1)
    assert speeds.std() == pytest.approx(0.02, rel=0.1)

    def corr(x, lag):
        x = x - x.mean()
        return (x[lag:] @ x[:-lag]) / (x @ x)

    # exact discretisation: correlation exp(-lag h / T) for each process
    assert corr(dirs, 1) == pytest.approx(math.exp(-1.0 / 20.0), abs=0.02)
    assert corr(dirs, 20) == pytest.approx(math.exp(-1.0), abs=0.08)
    assert corr(speeds, 1) == pytest.approx(math.exp(-1.0 / 2.0), abs=0.03)
    assert abs(corr(speeds, 20)) < 0.05  # exp(-10): the speed has long forgotten
