"""The paper's reduced models (eq. 5, eq. 6 as read in paper.md) and their 6-DOF embedding."""

import math

import numpy as np
import pytest

from remus_cosim.plant.integrators import rk4_solve, solve_ivp_reference
from remus_cosim.plant.interface import PlantInputs
from remus_cosim.plant.paper_models import (
    U_NOMINAL,
    DivingModel,
    PaperDivingPlant,
    PaperSteeringPlant,
    SteeringModel,
    diving_rhs,
    steering_rhs,
)
from remus_cosim.plant.params import load_parameter_set

P = load_parameter_set()


def test_diving_matrices_entry_by_entry():
    d = DivingModel(P)
    assert d.u_nominal == U_NOMINAL == 1.5
    M = d.M()
    assert M[0, 0] == pytest.approx(30.48 + 35.5)
    assert M[1, 1] == pytest.approx(3.45 + 4.88)  # I_yy - M_qdot = 8.33 (paper.md)
    assert M[0, 1] == pytest.approx(1.93) and M[1, 0] == pytest.approx(1.93)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    C = d.C(np.zeros(2))
    u = 1.5
    np.testing.assert_allclose(C, [[28.6 * u, -(30.48 - 5.22) * u], [-24.0 * u, 2.0 * u]])
    D = d.D(np.array([-0.2, 0.5]))
    np.testing.assert_allclose(D, [[131.0 * 0.2, 0.632 * 0.5], [-3.18 * 0.2, 9.40 * 0.5]])
    G = d.G(np.array([0.0, 0.3]))
    np.testing.assert_allclose(G, [math.cos(0.3) * 7.0, math.sin(0.3) * 299.0 * 0.0196])


def test_steering_matrices():
    s = SteeringModel(P)
    np.testing.assert_allclose(s.M(), np.diag([30.48 + 0.93, 30.48 + 35.5]))
    np.testing.assert_allclose(s.C(np.array([2.0, 0.1])), [[0, 0], [0, 28.6 * 2.0]])
    np.testing.assert_allclose(s.D(np.array([-2.0, 0.1])), np.diag([1.62 * 2.0, 131.0 * 0.1]))
    np.testing.assert_array_equal(s.G(np.zeros(2)), 0.0)


def test_diving_buoyant_vehicle_rises_and_levels():
    # B > W: at rest and level the net force is upward (negative w_dot)
    xd = diving_rhs(0.0, np.zeros(4), np.zeros(2), P)
    assert xd[2] < 0.0
    np.testing.assert_allclose(xd[2:], np.linalg.solve(DivingModel(P).M(), [-7.0, 0.0]))
    # nose-up pitch: z_g below the CB gives a nose-down restoring moment
    xd = diving_rhs(0.0, np.array([0.0, 0.2, 0.0, 0.0]), np.zeros(2), P.replace(B=P.W))
    Mi = np.linalg.inv(DivingModel(P).M())
    assert (Mi @ [0.0, -299.0 * 0.0196 * math.sin(0.2)])[1] == pytest.approx(xd[3])
    assert xd[3] < 0.0


def test_steering_surge_decays_under_drag():
    xd = steering_rhs(0.0, np.array([0.0, 0.0, 1.5, 0.0]), np.zeros(2), P)
    assert xd[0] == 1.5 and xd[2] == pytest.approx(-1.62 * 1.5**2 / (30.48 + 0.93))
    # thrust balancing drag keeps the surge speed
    xd = steering_rhs(0.0, np.array([0.0, 0.0, 1.5, 0.0]), np.array([1.62 * 2.25, 0.0]), P)
    assert xd[2] == pytest.approx(0.0, abs=1e-14)


def test_steering_current_drifts_with_the_water():
    # Surge is decoupled in eq. 5, so the relative speed follows the closed form of
    # quadratic drag: u_r(t) = u_r0 / (1 + k u_r0 t), k = -X_u|u| / (m - X_udot).
    # Quadratic drag makes the decay algebraic (~1/t), not exponential.
    c = np.array([0.3, -0.2, 0.0])
    _, xs = rk4_solve(lambda t, x: steering_rhs(t, x, np.zeros(2), P, current_ned=c),
                      0.0, np.zeros(4), 0.05, 4000)
    k = -P.X_uabsu / (P.m - P.X_udot)
    t = 200.0
    u_r = -0.3 / (1.0 + k * 0.3 * t)
    assert xs[-1, 2] - c[0] == pytest.approx(u_r, rel=1e-6)
    v_r = xs[:, 3] - c[1]
    assert np.all(np.diff(np.abs(v_r)) <= 0.0) and abs(v_r[-1]) < 0.1 * abs(v_r[0])
    assert xs[-1, 0] > 0.0 and xs[-1, 1] < 0.0  # carried downstream


@pytest.mark.parametrize("cls", [PaperDivingPlant, PaperSteeringPlant])
def test_plant_embedding_holds_other_entries(cls):
    plant = cls(P, substeps=2)
    eta0 = np.array([1.0, 2.0, 3.0, 0.1, 0.2, 0.3])
    nu0 = np.array([0.5, 0.05, 0.05, 0.01, 0.02, 0.03])
    x = plant.initial_state(eta0, nu0)
    assert x.shape == (plant.n_states,) == (12,)
    tau = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    inp = PlantInputs(tau_ext=tau, rudder=0.1, stern_plane=0.1, propeller_rpm=1500.0)
    x1 = x
    for k in range(10):
        x1 = plant.step(x1, inp, 0.01 * k, 0.01)
    i, j = plant._idx
    moving = {i, j, 6 + i, 6 + j}
    held = [k for k in range(12) if k not in moving]
    np.testing.assert_array_equal(x1[held], x[held])
    assert all(x1[k] != x[k] for k in moving)
    out = plant.outputs(x1, inp)
    assert out.depth == x1[2]
    assert out.rudder_actual == 0.0 and out.propeller_rpm_actual == 0.0
    nonzero = sorted(np.flatnonzero(out.eta_dot))
    assert nonzero == sorted([i, j])


def test_diving_plant_matches_reduced_rhs_with_tau_slots():
    plant = PaperDivingPlant(P)
    x = plant.initial_state(np.array([0, 0, 0.6, 0, 0.3, 0]), np.array([0, 0, 0.5, 0, 0.5, 0]))
    inp = PlantInputs(tau_ext=np.array([9.0, 9.0, 4.0, 9.0, -1.0, 9.0]))
    full = plant.rhs(0.0, x, inp)
    red = diving_rhs(0.0, np.array([0.6, 0.3, 0.5, 0.5]), np.array([4.0, -1.0]), P)
    np.testing.assert_allclose(full[[2, 4, 8, 10]], red, rtol=0, atol=0)
    assert full[2] == pytest.approx(math.cos(0.3) * 0.5)


def test_steering_plant_paper_initial_state_and_solve_ivp():
    # paper 5.1 initial state [x, y, u, v] = [1, 0, 0.05, 0.05]
    plant = PaperSteeringPlant(P, substeps=1)
    x = plant.initial_state(np.array([1.0, 0, 0, 0, 0, 0]), np.array([0.05, 0.05, 0, 0, 0, 0]))
    inp = PlantInputs(tau_ext=np.array([5.0, -3.0, 0, 0, 0, 0]))
    xs = x
    for k in range(300):
        xs = plant.step(xs, inp, 0.01 * k, 0.01)
    ref = solve_ivp_reference(lambda t, y: plant.rhs(t, y, inp), (0.0, 3.0), x, t_eval=[3.0])[-1]
    np.testing.assert_allclose(xs, ref, rtol=0, atol=1e-9)


def test_bad_construction():
    with pytest.raises(ValueError, match="substeps must be a positive integer"):
        PaperDivingPlant(P, substeps=0)
    with pytest.raises(ValueError, match="u_nominal must be finite"):
        PaperDivingPlant(P, u_nominal=float("nan"))
    with pytest.raises(ValueError, match="eta0 and nu0 must have 6"):
        PaperSteeringPlant(P).initial_state(np.zeros(4), np.zeros(6))


@pytest.mark.parametrize("cls", [PaperDivingPlant, PaperSteeringPlant])
def test_fast_step_equals_matrix_step(cls):
    rng = np.random.default_rng(9)
    for params in (P, P.replace(x_g=0.01, x_b=-0.02, z_b=0.005)):
        plant = cls(params, substeps=3)
        for _ in range(10):
            x = plant.initial_state(rng.normal(size=6) * 0.5, rng.normal(size=6) * 0.5)
            inp = PlantInputs(tau_ext=rng.normal(size=6) * 10.0,
                              current_ned=rng.normal(size=3) * 0.3)
            a = plant.step(x, inp, 0.0, 0.05)
            b = plant.step_reference(x, inp, 0.0, 0.05)
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
