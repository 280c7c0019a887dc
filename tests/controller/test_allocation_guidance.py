"""Allocation (round trip through the plant's own fin terms) and guidance (LOS, depth loop)."""

import numpy as np
import pytest

from remus_cosim.controller.allocation import AllocationParams, allocate
from remus_cosim.controller.guidance import (
    CircleLos,
    DepthToPitch,
    LineLos,
    WaypointLos,
    WaypointState,
)
from remus_cosim.plant.params import load_parameter_set
from remus_cosim.plant.remus6dof import tau_actuators

P = load_parameter_set()
A = AllocationParams.from_params(P)


@pytest.mark.parametrize("u", [0.8, 1.5, 2.2])
@pytest.mark.parametrize("fractions", [(0.3, -0.5, 0.2), (0.05, 0.9, -0.99), (0.8, 0.0, 0.0)])
def test_round_trip_through_the_plants_fin_terms(u, fractions):
    _, hi = A.limits(u)  # reachable X, M, N at this speed
    X, M, N = np.array(fractions) * hi
    cmd = allocate(A, X, M, N, u)
    assert cmd.saturated == (False, False, False)
    nu_r = np.array([u, 0, 0, 0, 0, 0.0])
    tau = tau_actuators(nu_r, cmd.rudder, cmd.stern_plane, cmd.propeller_rpm, P)
    np.testing.assert_allclose([tau[0], tau[4], tau[5]], [X, M, N], rtol=1e-12, atol=1e-12)
    # the side forces come along (underactuated): Y = (Y_uudr / N_uudr) N, Z = (Z_uuds / M_uuds) M
    assert tau[1] == pytest.approx(P.Y_uudr / P.N_uudr * N)
    assert tau[2] == pytest.approx(P.Z_uuds / P.M_uuds * M)


def test_allocation_signs_follow_the_project_convention():
    # a positive yaw moment (turn to starboard) needs a negative rudder (positive turns to port)
    assert allocate(A, 0, 0, 1.0, 1.5).rudder < 0
    # a negative pitch moment (nose down) needs a positive stern plane
    assert allocate(A, 0, -1.0, 0, 1.5).stern_plane > 0
    assert allocate(A, 2.0, 0, 0, 1.5).propeller_rpm > 0
    # 3.86 N is Prestero's nominal thrust at 1500 rpm
    assert allocate(A, 3.86, 0, 0, 1.5).propeller_rpm == pytest.approx(1500.0)


def test_allocation_saturates_and_says_so():
    cmd = allocate(A, 50.0, 100.0, -100.0, 1.5)
    assert cmd.saturated == (True, True, True)
    assert cmd.stern_plane == -P.fin_limit and cmd.rudder == P.fin_limit
    assert cmd.propeller_rpm == pytest.approx(A.rpm_max)
    assert A.thrust(A.rpm_max) == pytest.approx(P.thrust_limit)
    lo, hi = A.limits(1.5)
    np.testing.assert_allclose(hi[1:], 6.15 * 1.5**2 * P.fin_limit)
    # near rest the inversion uses u_min, not u -> 0
    assert np.isfinite(allocate(A, 0, 0.1, 0.1, 0.0).rudder)
    with pytest.raises(ValueError, match="N_uudr < 0"):
        AllocationParams(N_uudr=6.15)


def test_line_los_signs():
    los = LineLos((0.0, 0.0), (100.0, 0.0), lookahead=4.0)  # due north
    assert los.heading(10.0, 0.0) == pytest.approx(0.0)
    # vehicle to starboard (east) of a north-going line: steer to port (psi_d < 0)
    assert los.heading(10.0, 4.0) == pytest.approx(-np.pi / 4)
    assert los.heading(10.0, -4.0) == pytest.approx(np.pi / 4)


def test_circle_los_signs():
    c = CircleLos(centre=(0.0, 0.0), radius=10.0, direction=1, lookahead=4.0)
    # on the circle at phi = 0 (north of the centre), moving with phi increasing: east
    assert c.heading(10.0, 0.0) == pytest.approx(np.pi / 2)
    # inside the circle (the centre is to starboard): steer to port, towards the circle
    assert c.heading(6.0, 0.0) < np.pi / 2
    assert c.heading(14.0, 0.0) > np.pi / 2
    assert CircleLos((0.0, 0.0), 10.0, -1).heading(10.0, 0.0) == pytest.approx(-np.pi / 2)


def test_waypoints_switch_legs():
    w = WaypointLos(((0.0, 0.0), (20.0, 0.0), (20.0, 20.0)), lookahead=4.0, accept_radius=2.0)
    st, psi = w.step(WaypointState(), 5.0, 0.0)
    assert st.k == 0 and psi == pytest.approx(0.0)
    st, psi = w.step(st, 19.0, 0.5)
    # on leg 1 (eastward along x = 20) the vehicle at x = 19 is 1 m to starboard
    assert st.k == 1 and psi == pytest.approx(np.pi / 2 - np.arctan(1.0 / 4.0))
    with pytest.raises(ValueError, match="at least 2"):
        WaypointLos(((0.0, 0.0),))


def test_depth_to_pitch():
    d = DepthToPitch(lookahead=4.0, theta_max=0.35, ki=0.0)
    th, _, clipped = d.pitch_command(5.0, 0.0, 4.0, 0.0)  # 1 m above the set-point
    assert th == pytest.approx(-np.arctan(0.25)) and not clipped  # nose down, dive
    th, thd, clipped = d.pitch_command(50.0, 0.0, 0.0, 0.0)
    assert th == -0.35 and thd == 0.0 and clipped
    # analytic rate against a finite difference along z(t) = 4 + 0.3 t, z_d(t) = 5 + 0.1 t,
    # with the integral of z_d - z = 1 - 0.2 t
    di = DepthToPitch(ki=0.02)
    f = lambda t: di.pitch_command(5 + 0.1 * t, 0.1, 4 + 0.3 * t, 0.3, z_int=1.0 + t - 0.1 * t * t)  # noqa: E731
    fd = (f(1e-6)[0] - f(-1e-6)[0]) / 2e-6
    assert f(0.0)[1] == pytest.approx(fd, rel=1e-6)
