"""Physics acceptance of the 6-DOF model: rest, buoyancy, fin signs, integration, current,
linearisation, stability determinant, equilibria, committed open-loop reference runs."""

import math

import numpy as np
import pytest

from remus_cosim.plant import remus6dof as r6
from remus_cosim.plant import trim
from remus_cosim.plant.integrators import solve_ivp_reference
from remus_cosim.plant.interface import PlantInputs
from remus_cosim.plant.params import load_parameter_set
from remus_cosim.plant.reference_runs import CASES, PARAMETER_SETS, csv_path, read_csv, run_case

SETS = {name: load_parameter_set(name) for name in PARAMETER_SETS}
SYM = SETS["prestero2001"]
NEUTRAL = {name: p.replace(B=p.W) for name, p in SETS.items()}
DEG = math.pi / 180.0


def test_neutral_vehicle_at_rest_stays_at_rest_for_100_s():
    p = NEUTRAL["prestero2001"]
    plant = r6.Remus6DOFPlant(p, substeps=2)
    eta0 = np.array([10.0, -5.0, 20.0, 0.0, 0.0, 1.0])
    x = plant.initial_state(eta0, np.zeros(6))
    x0 = x.copy()
    inputs = PlantInputs()
    for k in range(1000):
        x = plant.step(x, inputs, 0.1 * k, 0.1)
    assert np.max(np.abs(x - x0)) <= 1e-12


@pytest.mark.parametrize("name", PARAMETER_SETS)
def test_buoyant_initial_acceleration_is_M_inverse_of_net_buoyancy(name):
    p = SETS[name]
    assert p.B > p.W
    x = np.zeros(15)
    xdot = r6.rhs(0.0, x, np.zeros(12), p)
    expected = np.linalg.solve(r6.M(p), [0.0, 0.0, -(p.B - p.W), 0.0, 0.0, 0.0])
    np.testing.assert_allclose(xdot[6:12], expected, rtol=1e-13, atol=1e-16)
    assert xdot[8] < 0.0  # rises
    assert xdot[10] != 0.0  # heave-pitch coupling of M (Z_qdot, M_wdot) pitches it too
    np.testing.assert_allclose(r6.rhs_fast(0.0, x, np.zeros(12), p), xdot, atol=1e-15)


def _straight(name="prestero2001"):
    p = NEUTRAL[name]
    return p, trim.solve_equilibrium(p)


def test_positive_stern_plane_gives_nose_down_and_a_dive():
    p, eq = _straight()
    pz = p.replace(fin_time_constant=0.0)
    u = eq.inputs()
    u[r6.U_STERN] = 5 * DEG
    xdot = r6.rhs(0.0, eq.state(), u, pz)
    assert xdot[10] < 0.0  # q_dot < 0: nose down
    tau = r6.tau_actuators(np.array(eq.nu), 0.0, 5 * DEG, p.rpm_nominal, p)
    assert tau[2] < 0.0 and tau[4] < 0.0  # lift up at the stern, pitching moment nose down
    plant = r6.Remus6DOFPlant(p)
    x = eq.state()
    for _ in range(200):
        x = plant.step_u(x, u, 0.01)
    assert x[4] < -2 * DEG and x[2] > 0.05  # pitched nose down, deeper


def test_positive_rudder_gives_a_turn_to_port():
    p, eq = _straight()
    pz = p.replace(fin_time_constant=0.0)
    u = eq.inputs()
    u[r6.U_RUDDER] = 5 * DEG
    xdot = r6.rhs(0.0, eq.state(), u, pz)
    assert xdot[11] < 0.0  # r_dot < 0: yaw to port
    tau = r6.tau_actuators(np.array(eq.nu), 5 * DEG, 0.0, p.rpm_nominal, p)
    assert tau[1] > 0.0 and tau[5] < 0.0  # stern pushed to starboard, yaw moment to port
    plant = r6.Remus6DOFPlant(p)
    x = eq.state()
    for _ in range(100):
        x = plant.step_u(x, u, 0.01)
    assert x[5] < -1 * DEG  # heading decreased: turned to port


def test_fin_saturation_lag_and_thrust_limit():
    p = SYM
    plant = r6.Remus6DOFPlant(p)
    x = plant.initial_state(np.zeros(6), np.array([1.5, 0, 0, 0, 0, 0]))
    inp = PlantInputs(rudder=1.0, stern_plane=-1.0, propeller_rpm=1e5)
    for _ in range(100):  # 1 s = 10 fin time constants, 1 propeller time constant
        x = plant.step(x, inp, 0.0, 0.01)
    out = plant.outputs(x, inp)
    assert out.rudder_actual == pytest.approx(p.fin_limit, rel=1e-4)
    assert out.stern_plane_actual == pytest.approx(-p.fin_limit, rel=1e-4)
    assert abs(out.rudder_actual) <= p.fin_limit
    assert out.propeller_rpm_actual == pytest.approx(1e5 * (1 - math.exp(-1.0)), rel=1e-3)
    assert r6.thrust_from_rpm(1e5, p) == p.thrust_limit
    assert r6.thrust_from_rpm(-1e5, p) == -p.thrust_limit
    assert r6.thrust_from_rpm(p.rpm_nominal, p) == pytest.approx(3.86)
    assert r6.thrust_from_rpm(-p.rpm_nominal, p) == pytest.approx(-3.86)
    assert r6.rpm_for_thrust(3.86, p) == pytest.approx(1500.0)
    # zero lag: the actuator state is the saturated command right away
    p0 = p.replace(fin_time_constant=0.0, prop_time_constant=0.0)
    plant0 = r6.Remus6DOFPlant(p0)
    x = plant0.step(plant0.initial_state(np.zeros(6), np.zeros(6)), inp, 0.0, 0.01)
    out = plant0.outputs(x, inp)
    assert (out.rudder_actual, out.stern_plane_actual) == (p.fin_limit, -p.fin_limit)
    assert out.propeller_rpm_actual == 1e5
    assert x[r6.X_RUDDER] == p.fin_limit


def _port_turn(p):
    return trim.solve_equilibrium(p, rudder=10 * DEG,
                                  guess=(0.45, 0.13, 0.02, 0.008, 0.04, -0.37, -0.1, 0.02))


def test_rk4_is_fourth_order():
    # From a perturbed steady turn: no velocity changes sign over 2 s, so |v| v terms
    # stay smooth (a sign change of v in v|v| would lower the observed order).
    p = NEUTRAL["prestero2001"]
    eq = _port_turn(p)
    x0 = eq.state()
    x0[6] += 0.1
    x0[8] += 0.02
    u = eq.inputs()
    ref = solve_ivp_reference(lambda t, y: r6.rhs_fast(t, y, u, p), (0.0, 2.0), x0,
                              t_eval=np.linspace(0.0, 2.0, 41), rtol=1e-13, atol=1e-13)
    assert np.all(np.abs(ref[:, 6:12]) > 5e-4)  # the premise: no zero crossing
    plant = r6.Remus6DOFPlant(p)
    errs = []
    for h in (0.05, 0.025, 0.0125):
        x = x0.copy()
        for _ in range(round(2.0 / h)):
            x = plant.step_u(x, u, h)
        errs.append(np.max(np.abs(x - ref[-1])))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 3.8) & (orders < 4.2)), orders


def test_substeps_equal_smaller_steps():
    p = NEUTRAL["prestero2001"]
    eq = _port_turn(p)
    a = r6.Remus6DOFPlant(p, substeps=4).step_u(eq.state(), eq.inputs(), 0.04)
    one = r6.Remus6DOFPlant(p, substeps=1)
    b = eq.state()
    for _ in range(4):
        b = one.step_u(b, eq.inputs(), 0.01)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-15)


def test_rk4_at_10_ms_agrees_with_solve_ivp_over_a_manoeuvre():
    # 5 s open loop from straight flight with rudder 5 deg and stern plane 3 deg: the
    # vehicle turns, rolls and dives, and stays bounded over this time.
    p = NEUTRAL["prestero2001"]
    eq = trim.solve_equilibrium(p)
    u = [5 * DEG, 3 * DEG, 1500.0] + [0.0] * 9
    ref = solve_ivp_reference(lambda t, y: r6.rhs_fast(t, y, u, p), (0.0, 5.0), eq.state(),
                              t_eval=[5.0], rtol=1e-10, atol=1e-12)[-1]
    plant = r6.Remus6DOFPlant(p)
    x = eq.state()
    for _ in range(500):
        x = plant.step_u(x, u, 0.01)
    assert abs(x[5]) > 1.0 and x[2] > 0.5  # a real manoeuvre: > 57 deg of heading, 0.5 m
    # stated tolerance: 1e-7 (measured 2e-8; the RK4 error at 0.01 s dominates)
    assert np.max(np.abs(x - ref)) < 1e-7


def test_uniform_current_without_thrust_carries_the_vehicle_with_the_water():
    p = NEUTRAL["prestero2001"]
    plant = r6.Remus6DOFPlant(p)
    cur = np.array([0.2, 0.2, 0.0])
    x = plant.initial_state(np.zeros(6), np.zeros(6))
    inp = PlantInputs(current_ned=cur)
    rel = [plant.outputs(x, inp).speed]
    for k in range(3000):  # 300 s
        x = plant.step(x, inp, 0.1 * k, 0.1)
        if k % 100 == 99:
            out = plant.outputs(x, inp)
            rel.append(out.speed)  # speed through the water
    speed_c = float(np.linalg.norm(cur))
    assert rel[0] == pytest.approx(speed_c)  # it starts at rest in moving water
    assert rel[-1] < 0.05 * speed_c  # and ends moving with it (quadratic drag: ~1/t decay)
    eta_dot = plant.outputs(x, inp).eta_dot
    np.testing.assert_allclose(eta_dot[:3], cur, atol=0.02)


def test_current_along_the_hull_decays_as_quadratic_drag_says():
    # Water flowing aft-to-fore along the hull, vehicle at rest: only surge (plus the tiny
    # z_g coupling) moves, u_r(t) = u_r0 / (1 + k |u_r0| t), k = -X_u|u| / (m - X_udot).
    p = NEUTRAL["prestero2001"]
    plant = r6.Remus6DOFPlant(p)
    x = plant.initial_state(np.zeros(6), np.zeros(6))
    inp = PlantInputs(current_ned=np.array([0.3, 0.0, 0.0]))
    for k in range(300):
        x = plant.step(x, inp, 0.1 * k, 0.1)
    k_drag = -p.X_uabsu / (p.m - p.X_udot)
    expected = -0.3 / (1.0 + k_drag * 0.3 * 30.0)
    assert x[6] - 0.3 == pytest.approx(expected, rel=2e-3)  # z_g couples surge to pitch


# ------------------------------------------------------------ linearisation and stability

# Eigenvalues of the 8-state linearisation [u v w p q r phi theta] about straight flight at
# 3.86 N (B = W), measured with plant.trim.linearize; regression-pinned here and quoted in
# docs/plant.md. Unstable: sway-yaw divergence (+1.023) and heave-pitch oscillation.
EIGENVALUES = {
    "prestero2001": [-2.3358, -2.1890, -0.1592, -0.0099 - 5.6150j, -0.0099 + 5.6150j,
                     0.4361 - 0.1602j, 0.4361 + 0.1602j, 1.0228],
    "prestero2001_printed": [-2.3360, -2.1890, -0.1592, -0.0078 - 4.9183j,
                             -0.0078 + 4.9183j, 0.4361 - 0.1603j, 0.4361 + 0.1603j, 1.0228],
}


def _sorted(ev):
    return np.array(sorted(ev, key=lambda z: (round(z.real, 3), z.imag)))


@pytest.mark.parametrize("name", PARAMETER_SETS)
def test_linearisation_about_straight_flight(name):
    p, eq = _straight(name)
    A = trim.linearize(p, eq)
    ev = np.linalg.eigvals(A)
    np.testing.assert_allclose(_sorted(ev), _sorted(np.array(EIGENVALUES[name])), atol=2e-4)
    assert np.sum(ev.real > 0) == 3  # open-loop unstable: the vehicle needs its autopilot
    # sway-yaw block [v, r]: one divergent real root; heave-pitch [w, q, theta]: an
    # unstable oscillatory pair
    sy = np.linalg.eigvals(A[np.ix_([1, 5], [1, 5])])
    assert np.max(sy.real) > 0.5 and np.all(sy.imag == 0)
    hp = np.linalg.eigvals(A[np.ix_([2, 4, 7], [2, 4, 7])])
    assert np.max(hp.real) > 0.1 and np.max(np.abs(hp.imag)) > 0.05
    # surge: close to the decoupled drag pole -2 |X_u|u|| u / (m - X_udot); the m z_g
    # entry of M couples surge to pitch and moves it by 2e-5 relative
    surge = -2 * -p.X_uabsu * eq.nu[0] / (p.m - p.X_udot)
    assert np.min(np.abs(ev - surge)) < 1e-4 * abs(surge)


@pytest.mark.parametrize("name", PARAMETER_SETS)
def test_sway_yaw_stability_determinant_is_negative(name):
    p = SETS[name]
    for u in (0.5, 1.5, 2.0):
        det = trim.sway_yaw_stability_determinant(p, u)
        assert det < 0.0  # pinned sign: Prestero's coefficients are straight-line unstable
    # it does not depend on the five disputed coefficients
    assert trim.sway_yaw_stability_determinant(p, 1.5) == pytest.approx(
        trim.sway_yaw_stability_determinant(SYM, 1.5), rel=1e-15)
    assert trim.sway_yaw_stability_determinant(p, 1.5) == pytest.approx(-1235.0, abs=1.0)


# ------------------------------------------------------------ equilibria

@pytest.mark.parametrize("name", PARAMETER_SETS)
def test_straight_flight_equilibrium_matches_closed_form(name):
    p, eq = _straight(name)
    u_closed = math.sqrt(3.86 / -p.X_uabsu)  # thrust = axial drag
    assert eq.nu[0] == pytest.approx(u_closed, rel=1e-3)
    assert eq.nu[0] == pytest.approx(1.5436, abs=1e-4)
    # the propeller torque K_prop is balanced by the roll restoring moment of z_g W
    assert math.sin(eq.phi) == pytest.approx(p.K_prop / (p.z_g * p.W), rel=1e-9)
    assert max(abs(a) for a in eq.nu[1:]) < 1e-10 and abs(eq.theta) < 1e-10
    xdot = r6.rhs(0.0, eq.state(), eq.inputs(), p)
    assert np.max(np.abs(xdot[3:])) < 1e-10


# Steady turn at +10 deg rudder, the branch turning to port, and steady dive at +5 deg
# stern plane (both B = W, 1500 rpm): figures quoted in docs/plant.md.
TURN = {"prestero2001": dict(speed=0.4290, yaw_rate=-0.3685, radius=1.164, drift_deg=18.42),
        "prestero2001_printed": dict(speed=1.3220, yaw_rate=-0.1988, radius=6.638,
                                     drift_deg=3.119)}
DIVE = dict(theta_deg=-28.379, dive_rate=0.6982, speed=1.5441)


@pytest.mark.parametrize("name", PARAMETER_SETS)
def test_steady_turn(name):
    p = NEUTRAL[name]
    eq = _port_turn(p)
    assert eq.residual < 1e-10
    assert eq.yaw_rate < 0.0  # positive rudder: port
    ref = TURN[name]
    assert eq.speed == pytest.approx(ref["speed"], abs=2e-4)
    assert eq.yaw_rate == pytest.approx(ref["yaw_rate"], abs=2e-4)
    assert eq.turn_radius == pytest.approx(ref["radius"], abs=2e-3)
    assert math.degrees(eq.drift_angle) == pytest.approx(ref["drift_deg"], abs=5e-3)
    xdot = r6.rhs(0.0, eq.state(psi=0.7), eq.inputs(), p)
    assert np.max(np.abs(xdot[6:])) < 1e-9 and np.max(np.abs(xdot[3:5])) < 1e-9


def test_unstable_hull_has_a_reversed_turn_branch():
    # Near zero rudder the steady turn of a straight-line unstable hull goes the "wrong"
    # way (r / delta from the linear model has the sign of -1/det): at +5 deg rudder the
    # symmetric set also has a starboard-turning equilibrium at high speed.
    p = NEUTRAL["prestero2001"]
    eqs = trim.find_equilibria(p, rudder=5 * DEG)
    rates = [e.yaw_rate for e in eqs]
    assert min(rates) < 0.0 < max(rates)
    fast = max(eqs, key=lambda e: e.speed)
    assert fast.yaw_rate > 0.0 and fast.speed > 1.4


@pytest.mark.parametrize("name", PARAMETER_SETS)
def test_steady_dive(name):
    p = NEUTRAL[name]
    eq = trim.solve_equilibrium(p, stern_plane=5 * DEG,
                                guess=(1.5, 0.0, -0.04, 0.0, 0.0, 0.0, -0.1, -0.5))
    assert eq.residual < 1e-10
    assert eq.theta < 0.0 and eq.dive_rate > 0.0  # nose down, going deeper
    assert math.degrees(eq.theta) == pytest.approx(DIVE["theta_deg"], abs=2e-3)
    assert eq.dive_rate == pytest.approx(DIVE["dive_rate"], abs=2e-4)
    assert eq.speed == pytest.approx(DIVE["speed"], abs=2e-4)
    assert abs(eq.yaw_rate) < 1e-10


def test_equilibrium_solver_reports_failure():
    # a tolerance below what double precision can reach must be reported, not ignored
    with pytest.raises(RuntimeError, match="no equilibrium found.*residual"):
        trim.solve_equilibrium(NEUTRAL["prestero2001"], tol=1e-300)
    with pytest.raises(ValueError, match="guess must have 8 entries"):
        trim.solve_equilibrium(NEUTRAL["prestero2001"], guess=[1.5, 0.0])


# ------------------------------------------------------------ committed reference runs

@pytest.mark.parametrize("name", PARAMETER_SETS)
@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_open_loop_reference_runs_regress(name, case):
    header, committed = read_csv(csv_path(name, case))
    assert header[:7] == ["t", "x", "y", "z", "phi", "theta", "psi"]
    fresh = run_case(name, case)
    assert committed.shape == fresh.shape
    np.testing.assert_allclose(fresh, committed, rtol=1e-9, atol=1e-9)
    # the runs stay bounded near their equilibrium over the committed time
    assert np.max(np.abs(committed[:, 7:13] - committed[0, 7:13])) < 0.1
