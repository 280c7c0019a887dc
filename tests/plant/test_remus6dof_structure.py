"""Structure of the 6-DOF model: M SPD, C skew, fast path = reference, finite differences."""

import math

import numpy as np
import pytest

from remus_cosim.plant import remus6dof as r6
from remus_cosim.plant.params import load_parameter_set

SETS = {"prestero2001": load_parameter_set(),
        "prestero2001_printed": load_parameter_set("prestero2001_printed")}
SYM = SETS["prestero2001"]
# every offset nonzero, so no term of the fast path hides behind a zero coefficient
OFFSET = SYM.replace(x_g=0.011, y_g=-0.017, x_b=0.023, y_b=0.007, z_b=-0.013, name="offsets")


def _random_state_input(rng, current=True):
    x = rng.normal(size=15) * 0.3
    x[6] += 1.5
    x[12:14] = rng.uniform(-0.3, 0.3, size=2)  # beyond the fin limit on purpose
    x[14] = rng.normal() * 1500.0
    u = rng.normal(size=12) * 0.3
    u[2] = rng.normal() * 3000.0  # both signs, sometimes beyond the thrust limit
    u[3:9] = rng.normal(size=6) * 5.0
    if not current:
        u[9:12] = 0.0
    return x, u


@pytest.mark.parametrize("name", list(SETS))
def test_mass_matrix_symmetric_positive_definite(name):
    Mm = r6.M(SETS[name])
    np.testing.assert_array_equal(Mm, Mm.T)
    assert np.all(np.linalg.eigvalsh(Mm) > 0.0)
    np.testing.assert_array_equal(r6.M_A(SETS[name]), r6.M_A(SETS[name]).T)
    Mo = r6.M(OFFSET)
    np.testing.assert_array_equal(Mo, Mo.T)
    assert np.all(np.linalg.eigvalsh(Mo) > 0.0)


@pytest.mark.parametrize("params", [SYM, OFFSET], ids=["sym", "offsets"])
def test_coriolis_does_no_work(params):
    rng = np.random.default_rng(1)
    for _ in range(20):
        nu = rng.normal(size=6)
        for Cm in (r6.C_RB(nu, params), r6.C_A(nu, params), r6.C(nu, params)):
            np.testing.assert_allclose(Cm, -Cm.T, atol=1e-14)
            assert abs(nu @ Cm @ nu) <= 1e-12 * (1.0 + nu @ nu)


def test_rigid_body_coriolis_matches_newton_euler():
    # C_RB(nu) nu = [m (w x v + w x (w x r_g)); I w x ... ] (Fossen 2011 eq. 3.49)
    p = OFFSET
    rng = np.random.default_rng(2)
    rg = np.array([p.x_g, p.y_g, p.z_g])
    Io = np.diag([p.I_xx, p.I_yy, p.I_zz])
    for _ in range(5):
        nu = rng.normal(size=6)
        v, w = nu[:3], nu[3:]
        f = p.m * (np.cross(w, v) + np.cross(w, np.cross(w, rg)))
        mo = np.cross(w, Io @ w) + p.m * np.cross(rg, np.cross(w, v))
        np.testing.assert_allclose(r6.C_RB(nu, p) @ nu, np.concatenate([f, mo]), atol=1e-13)


def test_restoring_vector_figures():
    p = SYM
    g0 = r6.g(np.zeros(6), p)
    np.testing.assert_allclose(g0, [0, 0, p.B - p.W, 0, 0, 0], atol=1e-13)  # buoyant: up
    th = 0.3
    gt = r6.g(np.array([0, 0, 0, 0.0, th, 0]), p)
    assert gt[4] == pytest.approx(p.z_g * p.W * math.sin(th))  # nose-up -> restoring nose-down
    gp = r6.g(np.array([0, 0, 0, 0.2, 0.0, 0]), p)
    assert gp[3] == pytest.approx(p.z_g * p.W * math.sin(0.2))


@pytest.mark.parametrize("params", [SYM, SETS["prestero2001_printed"], OFFSET,
                                    SYM.replace(fin_time_constant=0.0, prop_time_constant=0.0)],
                         ids=["sym", "printed", "offsets", "no-lag"])
def test_fast_path_equals_reference(params):
    rng = np.random.default_rng(3)
    for k in range(30):
        x, u = _random_state_input(rng, current=k % 3 != 0)
        ref = r6.rhs(0.0, x, u, params)
        fast = r6.rhs_fast(0.0, x, u, params)
        np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-12)


def test_rhs_is_pure():
    rng = np.random.default_rng(4)
    x, u = _random_state_input(rng)
    x0, u0 = x.copy(), u.copy()
    a = r6.rhs(0.0, x, u, SYM)
    b = r6.rhs(0.0, x, u, SYM)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(x, x0)
    np.testing.assert_array_equal(u, u0)


def test_finite_differences_of_the_kinematics_and_forces():
    """d(eta_dot)/d(nu) = J(eta) and d(nu_dot)/d(tau_ext) = M^-1, by central differences."""
    p = SYM
    rng = np.random.default_rng(5)
    x, u = _random_state_input(rng)
    eps = 1e-6
    Jfd = np.zeros((6, 6))
    Bfd = np.zeros((6, 6))
    for j in range(6):
        dx = np.zeros(15)
        dx[6 + j] = eps
        Jfd[:, j] = (r6.rhs(0, x + dx, u, p)[:6] - r6.rhs(0, x - dx, u, p)[:6]) / (2 * eps)
        du = np.zeros(12)
        du[3 + j] = eps
        Bfd[:, j] = (r6.rhs(0, x, u + du, p)[6:12] - r6.rhs(0, x, u - du, p)[6:12]) / (2 * eps)
    np.testing.assert_allclose(Jfd, r6.J(x[:6]), atol=1e-8)
    np.testing.assert_allclose(Bfd, np.linalg.inv(r6.M(p)), atol=1e-8)


def test_finite_differences_of_the_matrix_form():
    """nu_dot = M^-1 (tau - C nu - D nu - g): its Jacobian in nu against central differences
    of the scalar fast path (two independent codings of the same equations)."""
    p = SYM
    rng = np.random.default_rng(6)
    x, u = _random_state_input(rng, current=False)
    u[9:12] = 0.0
    f = r6.make_fast_rhs(p)
    Minv = np.linalg.inv(r6.M(p))

    def nu_dot_matrix(nu):
        eta = x[:6]
        dr, ds, n = r6.actuator_positions(x, u, p)
        tau = r6.tau_actuators(nu, dr, ds, n, p) + u[3:9]
        return Minv @ (tau - r6.C(nu, p) @ nu - r6.D(nu, p) @ nu - r6.g(eta, p))

    eps = 1e-6
    for j in range(6):
        dx = np.zeros(15)
        dx[6 + j] = eps
        fd = (np.array(f(list(x + dx), list(u))) - np.array(f(list(x - dx), list(u))))[6:12]
        dnu = dx[6:12]
        fd_m = nu_dot_matrix(x[6:12] + dnu) - nu_dot_matrix(x[6:12] - dnu)
        np.testing.assert_allclose(fd / (2 * eps), fd_m / (2 * eps), rtol=1e-6, atol=1e-7)


def test_euler_singularity_is_reported():
    x = np.zeros(15)
    x[4] = math.radians(89.5)
    u = np.zeros(12)
    with pytest.raises(r6.EulerSingularityError, match="theta = 89.500 deg"):
        r6.rhs(0.0, x, u, SYM)
    with pytest.raises(r6.EulerSingularityError, match="singular"):
        r6.rhs_fast(0.0, x, u, SYM)
    x[4] = math.radians(88.9)
    assert np.all(np.isfinite(r6.rhs_fast(0.0, x, u, SYM)))
    plant = r6.Remus6DOFPlant(SYM)
    with pytest.raises(r6.EulerSingularityError):
        plant.initial_state(np.array([0, 0, 0, 0, -math.pi / 2, 0]), np.zeros(6))


@pytest.mark.parametrize("params", [SYM, OFFSET,
                                    SYM.replace(fin_time_constant=0.0, prop_time_constant=0.0)],
                         ids=["sym", "offsets", "no-lag"])
def test_inlined_rk4_equals_rk4_step_on_the_reference_rhs(params):
    from remus_cosim.plant.integrators import rk4_step

    rk4 = r6.make_fast_rk4(params)
    rng = np.random.default_rng(7)
    for k in range(6):
        x, u = _random_state_input(rng, current=k % 2 == 0)
        if params.fin_time_constant == 0.0:  # lag-free states hold the saturated command
            x[12:14] = np.clip(u[:2], -params.fin_limit, params.fin_limit)
            x[14] = u[2]
        fast = np.array(rk4(x.tolist(), u.tolist(), 0.02, 2))
        ref = rk4_step(lambda t, y, u=u: r6.rhs(t, y, u, params), 0.0, x, 0.02, substeps=2)
        np.testing.assert_allclose(fast, ref, rtol=1e-12, atol=1e-12)


def test_plant_outputs():
    plant = r6.Remus6DOFPlant(SYM)
    eta0 = np.array([1.0, 2.0, 3.0, 0.1, -0.2, 0.5])
    nu0 = np.array([1.2, 0.1, -0.05, 0.01, 0.02, -0.03])
    x = plant.initial_state(eta0, nu0)
    assert x.shape == (plant.n_states,) == (15,)
    from remus_cosim.plant.interface import PlantInputs

    inp = PlantInputs(rudder=0.1, stern_plane=-0.05, propeller_rpm=1200.0,
                      current_ned=np.array([0.2, -0.1, 0.0]))
    out = plant.outputs(x, inp)
    np.testing.assert_array_equal(out.eta, eta0)
    np.testing.assert_array_equal(out.nu, nu0)
    np.testing.assert_allclose(out.eta_dot, r6.J(eta0) @ nu0, rtol=1e-15)
    assert out.depth == 3.0
    nu_r = nu0[:3] - r6.rotation(*eta0[3:]).T @ np.array([0.2, -0.1, 0.0])
    assert out.speed == pytest.approx(np.linalg.norm(nu_r), rel=1e-14)
    assert (out.rudder_actual, out.stern_plane_actual, out.propeller_rpm_actual) == (0, 0, 0)
    x1 = plant.step(x, inp, 0.0, 0.1)
    assert x1 is not x and np.all(x == plant.initial_state(eta0, nu0))  # input not mutated
    out1 = plant.outputs(x1, inp)
    assert 0.0 < out1.rudder_actual < 0.1 and -0.05 < out1.stern_plane_actual < 0.0
    with pytest.raises(ValueError, match="tau_ext must have 6 entries"):
        plant.step(x, PlantInputs(tau_ext=np.zeros(3)), 0.0, 0.1)


def test_initial_state_with_spinning_propeller_holds_cruise():
    from remus_cosim.plant import trim
    from remus_cosim.plant.interface import PlantInputs

    p = SYM.replace(B=SYM.W)
    eq = trim.solve_equilibrium(p)
    plant = r6.Remus6DOFPlant(p)
    x = plant.initial_state(eq.state()[:6], np.array(eq.nu), actuators=(0.0, 0.0, 1500.0))
    np.testing.assert_array_equal(x, eq.state())
    x1 = plant.step(x, PlantInputs(propeller_rpm=1500.0), 0.0, 0.01)
    assert np.max(np.abs(x1[3:] - x[3:])) < 1e-12
    x = plant.initial_state(np.zeros(6), np.zeros(6), actuators=(1.0, -1.0, 0.0))
    assert (x[12], x[13]) == (p.fin_limit, -p.fin_limit)


def test_bad_step_arguments_are_named():
    from remus_cosim.plant.interface import PlantInputs

    plant = r6.Remus6DOFPlant(SYM)
    x = plant.initial_state(np.zeros(6), np.zeros(6))
    with pytest.raises(ValueError, match=r"non-finite input\(s\) rudder=nan"):
        plant.step(x, PlantInputs(rudder=float("nan")), 0.0, 0.1)
    with pytest.raises(ValueError, match=r"current_ned\[2\]=inf"):
        plant.step(x, PlantInputs(current_ned=np.array([0, 0, np.inf])), 0.0, 0.1)
    with pytest.raises(ValueError, match="h must be finite and >= 0"):
        plant.step(x, PlantInputs(), 0.0, -0.1)
    with pytest.raises(ValueError, match="state must have 15 entries"):
        plant.step(x[:12], PlantInputs(), 0.0, 0.1)
    with pytest.raises(ValueError, match="substeps must be a positive integer"):
        r6.Remus6DOFPlant(SYM, substeps=0)
