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
    los_heading,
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


# ------------------------------------------------------------------ integral line of sight
# The guidance alone, on a kinematic unicycle in a constant current (NED, m, s):
#   x' = U cos psi + Vx,  y' = U sin psi + Vy,  psi' = wrap(psi_d - psi) / T_psi
# explicit Euler at h, the guidance stepped every step on the position at t.
U, V_SIDE, DELTA, H_KIN, T_PSI = 1.5, 0.3, 10.0, 0.05, 1.0
CRAB_OFFSET = DELTA * np.tan(np.arcsin(V_SIDE / U))  # 2.04 m: plain LOS's steady offset


def unicycle(guidance, state, t_end, pos=(0.0, 0.0), psi=0.0, current=(0.0, V_SIDE)):
    """Fly ``guidance.step(state, x, y, t) -> (state, psi_d)``; (t, x, y, states) arrays."""
    x, y = pos
    out = []
    for k in range(int(round(t_end / H_KIN)) + 1):
        t = k * H_KIN
        state, psi_d = guidance.step(state, x, y, t)
        out.append((t, x, y, state))
        dpsi = (psi_d - psi + np.pi) % (2 * np.pi) - np.pi
        x, y, psi = (x + H_KIN * (U * np.cos(psi) + current[0]),
                     y + H_KIN * (U * np.sin(psi) + current[1]), psi + H_KIN * dpsi / T_PSI)
    t, xs, ys, states = zip(*out, strict=True)
    return np.array(t), np.array(xs), np.array(ys), states


def test_plain_los_keeps_the_crab_offset_and_integral_los_removes_it():
    # a line due north, a 0.3 m/s current to the east (to starboard): plain LOS settles
    # Delta tan(asin(V/U)) to starboard (y_e > 0), integral LOS on the line
    plain = LineLos((0.0, 0.0), (1e4, 0.0), lookahead=DELTA)
    t, _, y, _ = unicycle(plain, plain.initial_state(), 300.0)
    assert y[t > 200].mean() == pytest.approx(CRAB_OFFSET, abs=0.01)
    assert np.ptp(y[t > 200]) < 1e-3
    ilos = LineLos((0.0, 0.0), (1e4, 0.0), lookahead=DELTA, integral_gain=U / 4)
    t, _, y, states = unicycle(ilos, ilos.initial_state(), 300.0)
    assert np.max(np.abs(y[t > 200])) < 0.01
    # the integral holds what plain LOS paid in cross-track: sigma y_int = Delta tan(crab)
    assert U / 4 * states[-1].y_int == pytest.approx(CRAB_OFFSET, rel=1e-3)


def test_integral_los_on_a_circle():
    # still water: plain LOS on a curve settles outside the circle (0.38 m at R = 40 m,
    # Delta = 10 m, 1.5 m/s in this kinematic model); integral LOS takes it up
    res = {}
    for sigma in (0.0, U / 4):
        c = CircleLos(centre=(0.0, 0.0), radius=40.0, lookahead=DELTA, integral_gain=sigma)
        for current in ((0.0, 0.0), (0.0, 0.1)):
            t, x, y, _ = unicycle(c, c.initial_state(), 600.0, pos=(40.0, 0.0),
                                  psi=np.pi / 2, current=current)
            res[sigma, current] = (np.hypot(x, y) - 40.0)[t > 300]
    still = (0.0, 0.0)
    assert res[0.0, still].mean() == pytest.approx(0.381, abs=0.002)  # outside
    assert np.max(np.abs(res[U / 4, still])) < 0.005
    # a current turns with the path and the integral only partly follows it: the RMS
    # radial error drops (0.63 m -> 0.37 m with 0.1 m/s), it does not vanish
    rms = {k: np.sqrt(np.mean(v**2)) for k, v in res.items()}
    assert rms[U / 4, (0.0, 0.1)] < 0.7 * rms[0.0, (0.0, 0.1)]


def test_zero_integral_gain_is_plain_los_bit_for_bit():
    rng = np.random.default_rng(3)
    line = LineLos((2.0, -1.0), (40.0, 30.0), lookahead=7.0)
    circle = CircleLos(centre=(1.0, 2.0), radius=12.0, direction=-1, lookahead=5.0)
    wps = WaypointLos(((0.0, 0.0), (30.0, 0.0), (30.0, 20.0)), lookahead=6.0)
    sl, sc, sw = line.initial_state(), circle.initial_state(), WaypointState()
    for k, (x, y) in enumerate(rng.uniform(-40, 40, size=(200, 2))):
        # the old code: psi_d = wrap(alpha - atan(y_e / Delta)), no state but the leg
        a, _, ye = line.errors(x, y)
        sl, psi = line.step(sl, x, y, 0.1 * k)
        assert psi == los_heading(a, ye, 7.0) == line.heading(x, y)
        phi, rho = np.arctan2(y - 2.0, x - 1.0), np.hypot(x - 1.0, y - 2.0)
        sc, psi = circle.step(sc, x, y, 0.1 * k)
        assert psi == los_heading(phi - np.pi / 2, -(12.0 - rho), 5.0)
        k_before = sw.k
        sw, psi = wps.step(sw, x, y, 0.1 * k)
        assert psi == los_heading(*np.array(wps.leg(sw.k).errors(x, y))[[0, 2]], 6.0)
        assert sw.k >= k_before and sl.y_int == sc.y_int == sw.y_int == 0.0


def test_integral_is_explicit_euler_over_the_elapsed_time():
    los = LineLos((0.0, 0.0), (100.0, 0.0), lookahead=4.0, integral_gain=0.5)
    s0 = los.initial_state()
    s1, psi1 = los.step(s0, 10.0, 1.0, t=2.0)  # first call: records t only
    assert (s1.y_int, s1.t_prev) == (0.0, 2.0) and psi1 == pytest.approx(-np.arctan(0.25))
    s2, psi2 = los.step(s1, 11.0, 1.0, t=2.5)
    assert s2.y_int == pytest.approx(0.5 * 4.0 * 1.0 / (16.0 + 1.0), rel=1e-15)
    assert psi2 == pytest.approx(-np.arctan((1.0 + 0.5 * s2.y_int) / 4.0), rel=1e-15)
    s3, _ = los.step(s2, 11.0, 1.0, t=3.5)  # y_int enters the denominator
    w = 1.0 + 0.5 * s2.y_int
    assert s3.y_int == pytest.approx(s2.y_int + 1.0 * 4.0 / (16.0 + w * w), rel=1e-15)
    with pytest.raises(ValueError, match="time went back"):
        los.step(s3, 11.0, 1.0, t=3.0)
    with pytest.raises(ValueError, match="needs the time t"):
        los.step(s3, 11.0, 1.0)
    with pytest.raises(ValueError, match=r"integral_gain must be a finite number >= 0.*-0\.1"):
        CircleLos(integral_gain=-0.1)


def test_integral_resets_at_a_leg_switch():
    # a lawnmower: north along y = 0, across, south along y = 50; a current to the east.
    # On the southbound leg the current is to port: the integral must change sign.
    w = WaypointLos(((0.0, 0.0), (100.0, 0.0), (100.0, 50.0), (0.0, 50.0)), lookahead=DELTA,
                    accept_radius=5.0, integral_gain=U / 4)
    t, x, y, states = unicycle(w, WaypointState(), 260.0, current=(0.0, 0.15))
    k = np.array([s.k for s in states])
    y_int = np.array([s.y_int for s in states])
    for leg in (1, 2):
        first = int(np.argmax(k == leg))
        assert y_int[first] == 0.0 and states[first].t_prev == t[first]
        assert y_int[first - 1] != 0.0
    assert y_int[k == 0][-1] > 0 and y_int[k == 2][-1] < 0
    # and the southbound leg is flown onto its line, its integral of the other sign
    end = (k == 2) & (t > t[np.argmax(k == 2)] + 80)
    assert np.max(np.abs(y[end] - 50.0)) < 0.1


def test_integral_los_zone_is_judged_on_the_cross_track_error_alone():
    """Inside the zone the integral grows whatever its own value: y_e = 1 m with sigma y_int
    = 8 m integrates (|y_e + sigma y_int| = 9 m would be outside a 5 m zone); y_e = 6 m with
    sigma y_int = -8 m is held (|y_e + sigma y_int| = 2 m would be inside)."""
    from remus_cosim.controller.guidance import LineLos, LosState

    line = LineLos((0.0, 0.0), (100.0, 0.0), lookahead=10.0, integral_gain=0.4,
                   integral_zone=5.0)
    st, _ = line.step(LosState(y_int=20.0, t_prev=0.0), 10.0, 1.0, t=0.5)
    w = 1.0 + 0.4 * 20.0
    assert st.y_int == 20.0 + 0.5 * 10.0 * 1.0 / (100.0 + w * w)
    st, _ = line.step(LosState(y_int=-20.0, t_prev=0.0), 10.0, 6.0, t=0.5)
    assert st.y_int == -20.0


def test_integral_los_zone_holds_the_integral_on_large_errors():
    """Conditional integration: y_int is held while |y_e| > zone; zone 0 always integrates
    (the old law, bit for bit)."""
    from remus_cosim.controller.guidance import LineLos, WaypointLos, WaypointState

    plain = LineLos((0.0, 0.0), (100.0, 0.0), lookahead=10.0, integral_gain=0.4)
    zoned = LineLos((0.0, 0.0), (100.0, 0.0), lookahead=10.0, integral_gain=0.4,
                    integral_zone=5.0)
    s_p, s_z = plain.initial_state(), zoned.initial_state()
    for k, y in enumerate([7.0, 6.0, 5.5, 4.0, 3.0, -6.0]):  # y_e = y (east of a north line)
        s_p, psi_p = plain.step(s_p, 10.0 + k, y, t=0.5 * k)
        s_z, psi_z = zoned.step(s_z, 10.0 + k, y, t=0.5 * k)
    # the zoned integral took only y_e = 4 and 3 (each over 0.5 s), the plain one all six
    expect = 0.0
    for y in (4.0, 3.0):
        w = y + 0.4 * expect
        expect += 0.5 * 10.0 * y / (100.0 + w * w)
    assert s_z.y_int == pytest.approx(expect, rel=1e-12)
    assert abs(s_p.y_int - s_z.y_int) > 0.1
    zero = LineLos((0.0, 0.0), (100.0, 0.0), lookahead=10.0, integral_gain=0.4,
                   integral_zone=0.0)
    s_0 = zero.initial_state()
    s_q = plain.initial_state()
    for k, y in enumerate([7.0, 2.0, -3.0]):
        s_0, a = zero.step(s_0, 1.0 * k, y, t=0.5 * k)
        s_q, b = plain.step(s_q, 1.0 * k, y, t=0.5 * k)
        assert (s_0.y_int, a) == (s_q.y_int, b)
    wl = WaypointLos(((0, 0), (100, 0), (100, 50)), lookahead=10.0, integral_gain=0.4,
                     integral_zone=5.0)
    assert wl.leg(1).integral_zone == 5.0
    st, _ = wl.step(WaypointState(), 50.0, 8.0, t=0.0)
    st, _ = wl.step(st, 51.0, 8.0, t=1.0)
    assert st.y_int == 0.0  # 8 m off: held
    with pytest.raises(ValueError, match="integral_zone"):
        LineLos((0.0, 0.0), (1.0, 0.0), integral_zone=-1.0)
