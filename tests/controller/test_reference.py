"""Reference trajectories: values of the paper's circle and analytic derivatives."""

import numpy as np
import pytest

from remus_cosim.controller.reference import (
    OMEGA_85,
    Circle,
    Constant,
    Helix,
    Step,
    Waypoints,
    make_reference,
)


def test_paper_circle_as_printed():
    r = Circle().evaluate(3.0)
    assert r.eta_d[0] == pytest.approx(10 * np.cos(0.6) + 1)
    assert r.eta_d[1] == pytest.approx(10 * np.sin(0.6))
    assert Circle(omega=OMEGA_85).omega == pytest.approx(2 * np.pi / 85)
    assert r.u_d == pytest.approx(2.0)


CASES = [Circle(), Circle(omega=OMEGA_85, phase=0.3), Helix(climb_rate=0.1),
         Step(times=(0.0, 2.0), values=((0,) * 6, (1, 2, 3, 0, 0.1, 0.5)), rise_time=3.0),
         Waypoints(points=((0, 0, 0), (10, 0, 2), (10, 10, 2)), speed=1.0),
         Constant(eta_d=(1, 2, 3, 0, 0, 0))]


@pytest.mark.parametrize("traj", CASES, ids=lambda c: type(c).__name__)
def test_derivatives_are_the_analytic_ones(traj):
    d = 1e-5
    for t in np.linspace(0.1, 25.0, 37):
        r, rp, rm = traj.evaluate(t), traj.evaluate(t + d), traj.evaluate(t - d)
        dp = rp.eta_d - rm.eta_d
        dp[5] = (dp[5] + np.pi) % (2 * np.pi) - np.pi  # psi wraps
        np.testing.assert_allclose(r.eta_d_dot, dp / (2 * d), atol=1e-6)
        np.testing.assert_allclose(r.eta_d_ddot, (rp.eta_d_dot - rm.eta_d_dot) / (2 * d),
                                   atol=1e-5)


def test_waypoints_pass_each_point_at_rest():
    w = Waypoints(points=((0, 0, 0), (10, 0, 2), (10, 10, 2)), durations=(10.0, 5.0))
    r = w.evaluate(10.0)
    np.testing.assert_allclose(r.eta_d[:3], [10, 0, 2], atol=1e-12)
    np.testing.assert_allclose(r.eta_d_dot, 0.0, atol=1e-12)
    np.testing.assert_allclose(w.evaluate(99.0).eta_d[:3], [10, 10, 2])


def test_step_without_rise_time_is_a_true_step():
    s = Step(times=(0.0, 5.0), values=((0,) * 6, (0, 0, 2, 0, 0, 0)))
    assert s.evaluate(4.999).eta_d[2] == 0 and s.evaluate(5.0).eta_d[2] == 2


def test_bad_trajectories_are_named():
    with pytest.raises(ValueError, match="unknown trajectory 'square'"):
        make_reference("square")
    with pytest.raises(ValueError, match="radius"):
        make_reference("circle", radius=-1.0)
    with pytest.raises(ValueError, match="trajectory 'circle'"):
        make_reference("circle", radiu=3.0)
    with pytest.raises(ValueError, match="times must increase"):
        Step(times=(0.0, 0.0), values=((0,) * 6, (0,) * 6))
    with pytest.raises(ValueError, match="needs the measured eta"):
        make_reference("los_circle").evaluate(0.0)
