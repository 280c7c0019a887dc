"""Fossen's REMUS 100 plant: matrices, an independent matrix-form reference, manoeuvres, signs.

Manoeuvres start from rest with no current, RK4 at h = 0.05 s unless stated.
"""

import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from remus_cosim.plant.fossen import (
    MUNK_ENTRIES,
    N_STATES,
    FossenParameterError,
    FossenRemus100Params,
    FossenRemus100Plant,
    added_mass_coriolis,
    build_model,
    coriolis_from_mass,
    crossflow_integrals,
    crossflow_station_sums,
    crossflow_station_table,
    hoerner_cd_2d,
    lamb_k_factors,
    prepare_inputs,
    rhs,
    rk4_advance,
    rotation_zyx,
)
from remus_cosim.plant.integrators import rk4_step
from remus_cosim.plant.interface import PlantInputs, PlantOutputs

MODEL = build_model()
P = MODEL.params
DEG = math.pi / 180.0


def simulate(inputs, T, h=0.05, substeps=1, eta0=None, nu0=None, keep=False):
    plant = FossenRemus100Plant(substeps=substeps)
    x = plant.initial_state(np.zeros(6) if eta0 is None else eta0,
                            np.zeros(6) if nu0 is None else nu0)
    n = int(round(T / h))
    xs = [x]
    for k in range(n):
        x = plant.step(x, inputs, k * h, h)
        if keep:
            xs.append(x)
    return (np.array(xs) if keep else x), plant


# ---------------------------------------------------------------------------
# matrices


def test_mass_matrices_symmetric_positive_definite_and_as_published():
    for M in (MODEL.M_RB, MODEL.M_A, MODEL.M):
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0.0
    # m = 4/3 pi rho a b^2 of a 1.6 m x 0.19 m spheroid of seawater
    assert MODEL.m == pytest.approx(4 / 3 * math.pi * 1026 * 0.8 * 0.095**2, rel=1e-15)
    assert MODEL.m == pytest.approx(31.03, abs=0.01)
    # added mass as quoted in shared/notes/remus-models.md: diag(0.84, 29.4, 29.4, ., 3.43, 3.43)
    A = np.diag(MODEL.M_A)
    assert [round(A[0], 2), round(A[1], 1), round(A[2], 1), round(A[4], 2), round(A[5], 2)] == [
        0.84, 29.4, 29.4, 3.43, 3.43]
    assert A[3] == pytest.approx(0.3 * 0.4 * MODEL.m * 0.095**2, rel=1e-12)
    # CG offset couples surge-pitch and sway-roll by m z_g (H^T M_CG H)
    assert MODEL.M_RB[0, 4] == pytest.approx(MODEL.m * 0.02)
    assert MODEL.M_RB[1, 3] == pytest.approx(-MODEL.m * 0.02)


def test_lamb_k_factors_limits():
    # a slender spheroid tends to k1 -> 0, k2 -> 1, k' -> 1
    k1, k2, kp = lamb_k_factors(100.0, 1.0)
    assert k1 < 1e-3 and k2 > 0.999 and kp > 0.99
    # Fossen's remus100 figures
    k1, k2, kp = lamb_k_factors(0.8, 0.095)
    assert (k1, k2, kp) == pytest.approx((0.02704, 0.94870, 0.85065), abs=1e-5)
    with pytest.raises(ValueError, match="a > b > 0"):
        lamb_k_factors(0.1, 0.2)


def test_coriolis_matrices_skew_symmetric_and_munk_terms_zeroed():
    rng = np.random.default_rng(1)
    for _ in range(5):
        nu = rng.normal(size=6)
        C_RB = coriolis_from_mass(MODEL.M_RB, nu)
        C_A = added_mass_coriolis(MODEL.M_A, nu)
        np.testing.assert_allclose(C_RB, -C_RB.T, atol=1e-14)
        np.testing.assert_allclose(C_A, -C_A.T, atol=1e-14)
        for i, j in MUNK_ENTRIES:
            assert C_A[i, j] == 0.0
        # with the Munk terms zeroed, the added mass does no work and produces no Munk moment
        assert nu @ C_A @ nu == pytest.approx(0.0, abs=1e-12)


# ---------------------------------------------------------------------------
# the fast scalar right-hand side against a matrix-form reference written here


def fossen_station_loop(v_r, r, L, n):
    """The station loop of Fossen's crossFlowDrag as he describes it: x from -L/2 in steps L/n."""
    dx, xL, Y, N = L / n, -L / 2, 0.0, 0.0
    for _ in range(n + 1):
        s = v_r + xL * r
        Y += abs(s) * s * dx
        N += xL * abs(s) * s * dx
        xL += dx
    return Y, N


def reference_rhs(x, u, model=MODEL):
    """Fossen's equations in matrix form, written independently of plant.fossen's scalar code."""
    P = model.params
    eta, nu = x[:6], x[6:12]
    rud, stern, rpm = x[12:15]
    phi, theta, psi = eta[3:]
    R = rotation_zyx(phi, theta, psi)
    T = np.array([[1, math.sin(phi) * math.tan(theta), math.cos(phi) * math.tan(theta)],
                  [0, math.cos(phi), -math.sin(phi)],
                  [0, math.sin(phi) / math.cos(theta), math.cos(phi) / math.cos(theta)]])
    v_c = R.T @ np.asarray(u.current_ned, float)
    nu_r = nu - np.r_[v_c, 0, 0, 0]
    ur, vr, wr = nu_r[:3]
    U_r = np.linalg.norm(nu_r[:3])
    rho, d = P.rho, model.D_lin.copy()
    d[:2] *= math.exp(-3.0 * U_r)
    Dm = np.diag(d)
    C = coriolis_from_mass(model.M_RB, nu_r) + added_mass_coriolis(model.M_A, nu_r)
    W, (xg, yg, zg) = model.W, (P.x_g, P.y_g, P.z_g)  # W = B, CB at the CO
    cth, sth, cphi, sphi = math.cos(theta), math.sin(theta), math.cos(phi), math.sin(phi)
    g = W * np.array([0, 0, 0, -yg * cth * cphi + zg * cth * sphi, zg * sth + xg * cth * cphi,
                      -xg * cth * sphi - yg * sth])
    # propeller
    n = rpm / 60
    Dp = P.prop_diameter
    Va = 0.944 * U_r
    KT = P.KT_0 * n * n + (P.KT_max - P.KT_0) / P.J_max * Va / Dp * n
    KQ = P.KQ_0 * n * n + (P.KQ_max - P.KQ_0) / P.J_max * Va / Dp * n
    thrust, torque = 0.9 * rho * Dp**4 * KT, 0.1 * rho * Dp**5 * KQ
    # fins, Fossen's signs: delta_r = -rudder, delta_s = +stern_plane
    dr, ds = -rud, stern
    qr = 0.5 * rho * (ur**2 + vr**2) * P.rudder_area * P.CL_rudder
    qs = 0.5 * rho * (ur**2 + wr**2) * P.stern_plane_area * P.CL_stern_plane
    Yf, Zf = -qr * dr, -qs * ds
    tau = np.array([thrust - qr * dr**2 - qs * ds**2, Yf, Zf, torque, -P.x_fin * Zf,
                    P.x_fin * Yf])
    # hull lift and drag (forward flow only in this reference)
    assert ur > 0
    alpha = math.atan2(wr, ur)
    S = 0.7 * P.length * P.diameter
    AR = P.diameter**2 / S
    CL = math.pi * AR / (1 + math.sqrt(1 + (AR / 2) ** 2)) * alpha
    CD = 0.42 * math.pi * 0.095**2 / S + CL**2 / (math.pi * 0.7 * AR)
    Fd, Fl = 0.5 * rho * U_r**2 * S * CD, 0.5 * rho * U_r**2 * S * CL
    tau[0] += -math.cos(alpha) * Fd + math.sin(alpha) * Fl
    tau[2] += -math.sin(alpha) * Fd - math.cos(alpha) * Fl
    # cross-flow: Fossen's loop over 21 stations, or many strips (midpoint rule) for
    # the exact option; neither is the closed form of plant.fossen
    k = -0.5 * rho * P.diameter * P.crossflow_cd_2d
    if P.crossflow_strips:
        Yh, Nh = fossen_station_loop(vr, nu_r[5], P.length, P.crossflow_strips)
    else:
        xs = np.linspace(-0.8, 0.8, 40001)
        xm, dx = 0.5 * (xs[1:] + xs[:-1]), xs[1] - xs[0]
        s = vr + xm * nu_r[5]
        Yh, Nh = np.sum(np.abs(s) * s) * dx, np.sum(xm * np.abs(s) * s) * dx
    tau[1] += k * Yh
    tau[5] += k * Nh
    tau += np.asarray(u.tau_ext, float)
    nu_r_dot = np.linalg.solve(model.M, tau - C @ nu_r - Dm @ nu_r - g)
    w = nu[3:]
    nu_dot = nu_r_dot + np.r_[-np.cross(w, v_c), 0, 0, 0]
    act = np.array([(u.rudder - rud) / 0.1, (u.stern_plane - stern) / 0.1,
                    (u.propeller_rpm - rpm) / 1.0])
    return np.concatenate([R @ nu[:3], T @ w, nu_dot, act])


EXACT = build_model(P.replace(crossflow_strips=0))


@pytest.mark.parametrize("model", [MODEL, build_model(P.replace(x_g=0.01, y_g=-0.005)), EXACT],
                         ids=["fossen", "cg_offset_xyz", "exact_crossflow"])
def test_scalar_rhs_matches_matrix_reference(model):
    # the z-offset-only sparse M^-1, and the general path for the x, y offsets
    assert model.c[-1] == (model.params.x_g == 0.0 == model.params.y_g)
    rng = np.random.default_rng(7)
    for _ in range(6):
        x = np.concatenate([
            rng.normal(size=3) * 10, rng.normal(size=3) * 0.3,
            [rng.uniform(0.5, 2.5)], rng.normal(size=5) * 0.2,
            rng.uniform(-0.2, 0.2, size=2), [rng.uniform(0, 1525)]])
        u = PlantInputs(rudder=rng.uniform(-0.2, 0.2), stern_plane=rng.uniform(-0.2, 0.2),
                        propeller_rpm=rng.uniform(0, 1500), tau_ext=rng.normal(size=6),
                        current_ned=rng.normal(size=3) * 0.2)
        ref = reference_rhs(x, u, model)
        got = rhs(0.0, x, u, model)
        np.testing.assert_allclose(got, ref, rtol=1e-7, atol=1e-9)


def test_crossflow_integral_exact_against_fine_strips():
    xs = np.linspace(-0.8, 0.8, 200001)
    xm, dx = 0.5 * (xs[1:] + xs[:-1]), xs[1] - xs[0]
    for v, r in [(0.3, 0.0), (-0.2, 0.1), (0.05, -0.4), (0.0, 0.3), (-0.1, 0.0)]:
        s = v + xm * r
        I0, I1 = crossflow_integrals(v, r, 0.8)
        assert I0 == pytest.approx(np.sum(np.abs(s) * s) * dx, rel=1e-8, abs=1e-12)
        assert I1 == pytest.approx(np.sum(xm * np.abs(s) * s) * dx, rel=1e-8, abs=1e-12)


def test_crossflow_station_sums_equal_fossens_loop():
    # closed form of the 21-station sum against the loop, including sign changes between
    # stations, a zero crossing on a station (v = 0.08, r = 0.1: x0 = -0.8) and r = 0
    table = crossflow_station_table(1.6, 20)
    rng = np.random.default_rng(5)
    cases = [(0.3, 0.0), (-0.2, 0.1), (0.05, -0.4), (0.0, 0.3), (-0.1, 0.0), (0.0, 0.0),
             (0.08, 0.1), (0.08, -0.1), (0.0, 1e-300), *rng.normal(size=(200, 2))]
    for v, r in cases:
        got = crossflow_station_sums(v, r, table)
        want = fossen_station_loop(v, r, 1.6, 20)
        scale = 1.6 * (abs(v) + 0.8 * abs(r)) ** 2
        assert abs(got[0] - want[0]) <= 1e-14 * scale and abs(got[1] - want[1]) <= 1e-14 * scale
    # where the two definitions differ: the 21 stations span 1.05 L, so a pure sway
    # velocity gets 21/20 of the integral, the sway-yaw moment 2 v r sum(x^2) dx
    # 1.155 times it, and a pure yaw rate (sum |x|^3) 1.21 times it
    I0_sum, _ = crossflow_station_sums(0.3, 0.0, table)
    assert I0_sum / crossflow_integrals(0.3, 0.0, 0.8)[0] == pytest.approx(21 / 20, rel=1e-14)
    for (v, r), ratio in (((0.3, 0.05), 1.155), ((0.0, 0.2), 1.21)):
        _, I1_sum = crossflow_station_sums(v, r, table)
        assert I1_sum / crossflow_integrals(v, r, 0.8)[1] == pytest.approx(ratio, rel=1e-12)
    assert crossflow_station_table(1.6, 0) is None


def test_hoerner_coefficient_interpolated_like_fossens_code():
    # B/(2T) = 0.5 lies between the table points (0.4933, 1.2108) and (0.5585, 1.0836)
    want = 1.2108 + (0.5 - 0.4933) / (0.5585 - 0.4933) * (1.0836 - 1.2108)
    assert hoerner_cd_2d(0.19, 0.19) == pytest.approx(want, rel=1e-15)
    assert P.crossflow_cd_2d == hoerner_cd_2d(P.diameter, P.diameter)
    assert P.crossflow_cd_2d != 1.1977  # not the rounded constant of earlier versions
    assert hoerner_cd_2d(1.0, 100.0) == 1.9661 and hoerner_cd_2d(100.0, 1.0) == 0.5593  # clamped
    with pytest.raises(ValueError, match="beam and draft must be > 0"):
        hoerner_cd_2d(0.0, 1.0)


def test_list_rk4_equals_plant_integrators_rk4_step():
    x = np.zeros(N_STATES)
    x[6] = 1.5
    x[11] = 0.05
    u = PlantInputs(rudder=0.1, stern_plane=-0.05, propeller_rpm=1200.0,
                    current_ned=np.array([0.2, -0.1, 0.0]))
    up = prepare_inputs(MODEL, u)
    for substeps in (1, 3):
        ref = rk4_step(lambda t, y: rhs(t, y, up, MODEL), 0.0, x, 0.2, substeps)
        got = np.array(rk4_advance(x.tolist(), up, MODEL.c, 0.2, substeps))
        np.testing.assert_allclose(got, ref, rtol=1e-13, atol=1e-13)


def test_tau_ext_enters_as_generalised_force():
    x = np.zeros(N_STATES)
    x[6] = 2.0
    base = rhs(0.0, x, PlantInputs(propeller_rpm=1000.0), MODEL)
    for i in range(6):
        e = np.zeros(6)
        e[i] = 10.0
        d = rhs(0.0, x, PlantInputs(propeller_rpm=1000.0, tau_ext=e), MODEL) - base
        np.testing.assert_allclose(d[6:12], MODEL.M_inv @ e, rtol=1e-12, atol=1e-14)
        np.testing.assert_array_equal(d[:6], 0.0)


# ---------------------------------------------------------------------------
# equilibria and current


def test_at_rest_neutrally_buoyant_stays_at_rest():
    assert MODEL.W == MODEL.B
    eta0 = np.array([3.0, -2.0, 10.0, 0.0, 0.0, 1.2])
    x0 = FossenRemus100Plant().initial_state(eta0, np.zeros(6))
    np.testing.assert_array_equal(rhs(0.0, x0, PlantInputs(), MODEL), 0.0)
    x, _ = simulate(PlantInputs(), 100.0, eta0=eta0)
    np.testing.assert_array_equal(x, x0)


def test_moving_with_the_water_stays_with_it():
    current = np.array([0.3, -0.4, 0.05])
    eta0 = np.array([0.0, 0.0, 5.0, 0.0, 0.0, 0.7])
    nu0 = np.r_[rotation_zyx(0, 0, 0.7).T @ current, 0, 0, 0]
    u = PlantInputs(current_ned=current)
    plant = FossenRemus100Plant()
    x = plant.initial_state(eta0, nu0)
    for k in range(400):
        x = plant.step(x, u, 0.1 * k, 0.1)
    out = plant.outputs(x, u)
    np.testing.assert_allclose(out.eta_dot[:3], current, atol=1e-12)
    np.testing.assert_allclose(out.eta[:3], eta0[:3] + 40.0 * current, atol=1e-10)
    assert out.speed < 1e-12


def test_from_rest_in_a_current_without_thrust_drifts_with_the_water():
    current = np.array([0.5, 0.2, 0.0])
    u = PlantInputs(current_ned=current)
    plant = FossenRemus100Plant()
    xs, _ = simulate(u, 400.0, h=0.1, keep=True)
    speeds = [plant.outputs(x, u).speed for x in xs[::100]]
    assert speeds[0] == pytest.approx(np.linalg.norm(current))
    assert all(b < a for a, b in zip(speeds[:-1], speeds[1:], strict=True))
    out = plant.outputs(xs[-1], u)
    # linear surge damping M_11/20 dominates near zero relative speed: 20 s time constant
    np.testing.assert_allclose(out.eta_dot[:3], current, atol=5e-5)
    assert out.speed < 5e-5
    assert abs(out.eta[2]) < 0.01  # no spurious lift from the flow past the hull


# ---------------------------------------------------------------------------
# manoeuvres from rest, no current


def surge_balance(u):
    """X_thrust - X_drag at steady straight flight, from the issue's and Fossen's formulas."""
    n = 1525.0 / 60.0
    Dp, rho = 0.14, 1026.0
    thrust = (1 - 0.1) * rho * Dp**4 * (0.4566 * n**2
                                        + (0.1798 - 0.4566) / 0.6632 * 0.944 * u / Dp * n)
    S = 0.7 * 1.6 * 0.19
    drag = 0.5 * rho * u**2 * S * (0.42 * math.pi * 0.095**2 / S)
    M11 = MODEL.m + MODEL.m * lamb_k_factors(0.8, 0.095)[0]
    linear = M11 / 20.0 * math.exp(-3.0 * u) * u
    return thrust - drag - linear


@pytest.fixture(scope="module")
def straight():
    return simulate(PlantInputs(propeller_rpm=1525.0), 60.0)[0]


@pytest.fixture(scope="module")
def turn():
    return simulate(PlantInputs(rudder=10 * DEG, propeller_rpm=1525.0), 150.0, keep=True)[0]


@pytest.fixture(scope="module")
def dive():
    return simulate(PlantInputs(stern_plane=5 * DEG, propeller_rpm=1525.0), 120.0)[0]


def test_straight_run_reproduces_the_closed_form_surge_balance(straight):
    u_star = brentq(surge_balance, 0.1, 5.0, xtol=1e-14)
    assert 2.5 < u_star < 2.6
    assert straight[6] == pytest.approx(u_star, abs=1e-6)
    assert straight[14] == pytest.approx(1525.0, abs=1e-9)
    # the roll torque of the propeller heels the vehicle until z_g W sin(phi) balances it
    n = 1525.0 / 60.0
    Q = 0.1 * 1026 * 0.14**5 * (0.07 * n**2 + (0.0312 - 0.07) / 0.6632 * 0.944 * u_star / 0.14 * n)
    assert straight[3] == pytest.approx(math.asin(Q / (0.02 * MODEL.W)), abs=1e-6)
    np.testing.assert_allclose(straight[9:12], 0.0, atol=1e-9)  # p, q, r


def test_steady_turn_rudder_10_deg_turns_to_port(turn):
    x = turn[-1]
    xdot = rhs(0.0, x, PlantInputs(rudder=10 * DEG, propeller_rpm=1525.0), MODEL)
    assert np.abs(xdot[6:12]).max() < 1e-9  # nu steady
    u, v, r = x[6], x[7], x[11]
    assert r < 0.0  # project convention: positive rudder turns to port
    psi_dot = xdot[5]
    # Fossen's published code: 5.89 deg/s and 24.55 m (issue 12); here 5.894 and 24.58
    assert psi_dot / DEG == pytest.approx(-5.89, rel=1e-3)
    U_h = math.hypot(xdot[0], xdot[1])
    radius = U_h / abs(psi_dot)
    assert radius == pytest.approx(24.577, abs=0.005)
    # the trajectory of the last 60 s is a circle of that radius, centred to port
    pts = turn[-1200:, :2]
    A = np.c_[2 * pts, np.ones(len(pts))]
    cx, cy, c0 = np.linalg.lstsq(A, (pts**2).sum(axis=1), rcond=None)[0]
    assert math.sqrt(c0 + cx**2 + cy**2) == pytest.approx(radius, rel=1e-6)
    psi = x[5]
    to_centre = np.array([cx, cy]) - x[:2]
    port = np.array([math.sin(psi), -math.cos(psi)])  # port side in NED
    assert to_centre @ port / np.linalg.norm(to_centre) > 0.99
    assert 2.4 < u < 2.6 and v > 0.0


def test_exact_crossflow_option_turns_tighter():
    # crossflow_strips = 0: the exact strip integral; 15 % less r^2 yaw moment than the sum
    u = PlantInputs(rudder=10 * DEG, propeller_rpm=1525.0)
    plant = FossenRemus100Plant(P.replace(crossflow_strips=0))
    x = plant.initial_state(np.zeros(6), np.zeros(6))
    for k in range(3000):
        x = plant.step(x, u, k * 0.05, 0.05)
    xdot = rhs(0.0, x, u, plant.model)
    assert np.abs(xdot[6:12]).max() < 1e-9
    assert xdot[5] / DEG == pytest.approx(-6.3166, abs=5e-4)
    assert math.hypot(xdot[0], xdot[1]) / abs(xdot[5]) == pytest.approx(22.918, abs=0.005)


def test_stern_plane_5_deg_pitches_nose_down_and_dives(dive):
    xdot = rhs(0.0, dive, PlantInputs(stern_plane=5 * DEG, propeller_rpm=1525.0), MODEL)
    assert np.abs(xdot[[6, 8, 9, 10, 11]]).max() < 1e-9  # u, w, p, q, r steady
    # sway is left from the roll transient of the propeller torque and decays only
    # through quadratic cross-flow drag at speed (D_22 fades as exp(-3 U_r)): slow
    assert abs(dive[7]) < 5e-4 and abs(xdot[7]) < 1e-6
    theta, z_dot = dive[4], xdot[2]
    assert theta < 0.0 and z_dot > 0.0  # nose down, diving
    assert theta / DEG == pytest.approx(-20.86, abs=0.05)
    assert z_dot == pytest.approx(0.880, abs=0.005)


@pytest.mark.parametrize("h, substeps", [(0.02, 1), (0.2, 2)])
def test_steady_values_do_not_depend_on_the_step(turn, dive, h, substeps):
    x_t, _ = simulate(PlantInputs(rudder=10 * DEG, propeller_rpm=1525.0), 150.0, h, substeps)
    np.testing.assert_allclose(x_t[6:15], turn[-1][6:15], rtol=0, atol=1e-9)
    np.testing.assert_allclose(x_t[3:5], turn[-1][3:5], rtol=0, atol=1e-9)  # phi, theta
    x_d, _ = simulate(PlantInputs(stern_plane=5 * DEG, propeller_rpm=1525.0), 120.0, h, substeps)
    np.testing.assert_allclose(x_d[3:5], dive[3:5], atol=1e-9)
    np.testing.assert_allclose(x_d[6:15], dive[6:15], atol=1e-8)


# ---------------------------------------------------------------------------
# signs, actuators, interface, errors


def test_actuator_signs_in_the_project_convention():
    x = np.zeros(N_STATES)
    x[6] = 2.0
    x[12] = 0.1  # rudder actual
    d = rhs(0.0, x, PlantInputs(rudder=0.1), MODEL)
    tau = MODEL.M @ d[6:12]
    assert tau[1] > 0.0 and tau[5] < 0.0  # sway force to starboard at the stern, yaw to port
    x[12], x[13] = 0.0, 0.1  # stern plane actual
    d = rhs(0.0, x, PlantInputs(stern_plane=0.1), MODEL)
    tau = MODEL.M @ d[6:12]
    assert tau[2] < 0.0 and tau[4] < 0.0  # lift up at the stern, nose down


def test_actuator_limits_and_first_order_lags():
    plant = FossenRemus100Plant(substeps=4)
    x = plant.initial_state(np.zeros(6), np.zeros(6))
    u = PlantInputs(rudder=1.0, stern_plane=-1.0, propeller_rpm=5000.0)
    for k in range(10):
        x = plant.step(x, u, 0.01 * k, 0.01)
    lim = 15 * DEG
    out = plant.outputs(x, u)
    # 0.1 s on a 0.1 s lag: 1 - 1/e of the clipped command (RK4 error ~1e-10)
    assert out.rudder_actual == pytest.approx(lim * (1 - math.exp(-1)), rel=1e-8)
    assert out.stern_plane_actual == pytest.approx(-lim * (1 - math.exp(-1)), rel=1e-8)
    assert out.propeller_rpm_actual == pytest.approx(1525.0 * (1 - math.exp(-0.1)), rel=1e-8)
    for k in range(200):
        x = plant.step(x, u, 0.1 + 0.05 * k, 0.05)
    assert abs(x[12]) <= lim and abs(x[13]) <= lim and x[14] <= 1525.0
    slow = FossenRemus100Plant(substeps=100)
    x = slow.step(x, PlantInputs(propeller_rpm=-800.0), 10.0, 20.0)
    assert x[14] == pytest.approx(0.0, abs=1e-5) and x[14] >= 0.0  # no reverse


def test_outputs_follow_the_interface():
    plant = FossenRemus100Plant()
    assert plant.n_states == N_STATES == 15
    u = PlantInputs(rudder=0.05, propeller_rpm=1000.0, current_ned=np.array([0.1, 0.2, 0.0]))
    x, _ = simulate(u, 5.0)
    out = plant.outputs(x, u)
    assert isinstance(out, PlantOutputs)
    d = rhs(0.0, x, u, MODEL)
    np.testing.assert_allclose(out.eta_dot, d[:6], rtol=1e-12, atol=1e-15)
    v_r = x[6:9] - rotation_zyx(*x[3:6]).T @ u.current_ned
    assert out.speed == pytest.approx(np.linalg.norm(v_r), rel=1e-12)
    assert out.depth == x[2]
    assert (out.rudder_actual, out.stern_plane_actual, out.propeller_rpm_actual) == tuple(x[12:])
    x2 = plant.step(x, u, 5.0, 0.05)
    assert x2 is not x and not np.shares_memory(x2, x)


def test_bad_inputs_and_configuration_are_clear_errors():
    plant = FossenRemus100Plant()
    x = plant.initial_state(np.zeros(6), np.zeros(6))
    with pytest.raises(ValueError, match="rudder must be finite"):
        plant.step(x, PlantInputs(rudder=float("nan")), 0.0, 0.05)
    with pytest.raises(ValueError, match=r"tau_ext must have shape \(6,\)"):
        plant.step(x, PlantInputs(tau_ext=np.zeros(3)), 0.0, 0.05)
    with pytest.raises(ValueError, match="current_ned must be finite"):
        plant.step(x, PlantInputs(current_ned=np.array([0.0, np.inf, 0.0])), 0.0, 0.05)
    with pytest.raises(ValueError, match=r"state must have shape \(15,\)"):
        plant.step(np.zeros(12), PlantInputs(), 0.0, 0.05)
    with pytest.raises(ValueError, match="raise substeps to at least 4"):
        plant.step(x, PlantInputs(), 0.0, 1.0)
    fast = FossenRemus100Plant(P.replace(fin_time_constant=0.02))
    assert fast.max_substep == pytest.approx(0.05)
    with pytest.raises(ValueError, match=r"0.02 s actuator lag\); raise substeps to at least 2"):
        fast.step(x, PlantInputs(), 0.0, 0.1)
    with pytest.raises(ValueError, match="substeps must be a positive integer"):
        FossenRemus100Plant(substeps=0)
    with pytest.raises(ValueError, match="eta0 must have shape"):
        plant.initial_state(np.zeros(5), np.zeros(6))
    with pytest.raises(FossenParameterError, match="rho: must be > 0"):
        FossenRemus100Params(rho=-1.0)
    for bad in (-1, 2.5):
        with pytest.raises(FossenParameterError, match="crossflow_strips: must be an integer"):
            FossenRemus100Params(crossflow_strips=bad)
    with pytest.raises(FossenParameterError, match="unknown parameter"):
        FossenRemus100Params().replace(rhoo=1000.0)


def test_every_parameter_names_unit_and_source():
    for f in dataclasses.fields(FossenRemus100Params):
        assert f.metadata["unit"] and len(f.metadata["source"]) > 10, f.name


def test_rigid_body_terms_in_relative_velocity_are_exact_for_a_constant_current():
    """M_RB nu_dot + C_RB(nu) nu = M_RB nu_r_dot + C_RB(nu_r) nu_r when nu_c_dot = [-w x v_c, 0]."""
    rng = np.random.default_rng(3)
    for _ in range(5):
        nu, nu_r_dot, v_c = rng.normal(size=6), rng.normal(size=6), rng.normal(size=3)
        nu_r = nu - np.r_[v_c, 0, 0, 0]
        nu_dot = nu_r_dot + np.r_[-np.cross(nu[3:], v_c), 0, 0, 0]
        lhs = MODEL.M_RB @ nu_dot + coriolis_from_mass(MODEL.M_RB, nu) @ nu
        rhs_ = MODEL.M_RB @ nu_r_dot + coriolis_from_mass(MODEL.M_RB, nu_r) @ nu_r
        np.testing.assert_allclose(lhs, rhs_, rtol=1e-12, atol=1e-12)


def test_open_loop_stable_at_the_straight_run(straight):
    """With the Munk moment zeroed every mode decays (Prestero's model is unstable here)."""
    x = straight.copy()
    x[7] = 0.0  # the equilibrium; the run still carries a slowly decaying sway residual
    up = prepare_inputs(MODEL, PlantInputs(propeller_rpm=1525.0))
    J = np.zeros((N_STATES, N_STATES))
    for j in range(N_STATES):
        e = 1e-7 * max(1.0, abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] += e
        xm[j] -= e
        J[:, j] = (rhs(0.0, xp, up, MODEL) - rhs(0.0, xm, up, MODEL)) / (2 * e)
    keep = [3, 4, 6, 7, 8, 9, 10, 11, 12, 13, 14]  # x, y, z, psi are pure integrators
    ev = np.linalg.eigvals(J[np.ix_(keep, keep)])
    assert ev.real.max() < 0.0
    # the slowest mode is sway: only exp(-3 U_r)-faded linear damping at speed
    assert -1e-4 < ev.real.max() < -1e-5
    assert sorted(ev.real)[:2] == pytest.approx([-10.0, -10.0], abs=1e-5)  # fin lags
