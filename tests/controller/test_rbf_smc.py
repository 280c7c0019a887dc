"""Acceptance tests of issue 3 for the RBF-SMC law (1-DOF plants with known answers)."""

import numpy as np
import pytest
from ctrl_test_plants import ExactRbfPlant, MassDragBias

from remus_cosim.controller.api import ControllerState, Measurement, Reference
from remus_cosim.controller.baselines import pd
from remus_cosim.controller.closed_loop import simulate
from remus_cosim.controller.rbf import RbfLayer
from remus_cosim.controller.rbf_smc import PAPER_DIVING, PAPER_STEERING, RbfSmc, preset
from remus_cosim.controller.reference import Constant
from remus_cosim.plant.interface import PlantInputs

Z6 = np.zeros(6)
H = 0.01


def one_dof(**kw) -> RbfSmc:
    base = dict(mode="custom", channels=(0,), Lambda=2.0, Kv=10.0, eps_N=0.1, b_d=0.0,
                Gamma=15.0, widths=3.0, robust="tanh", phi=0.05)
    base.update(kw)
    return RbfSmc(**base)


def at(x=0.0, v=0.0, xd=0.0, vd=0.0):
    eta, deta, ed, ded = Z6.copy(), Z6.copy(), Z6.copy(), Z6.copy()
    eta[0], deta[0], ed[0], ded[0] = x, v, xd, vd
    return Measurement(eta, deta, deta), Reference(ed, ded)


def test_paper_defaults_are_named_and_as_printed():
    st, dv = PAPER_STEERING, PAPER_DIVING
    assert st.channels == (0, 1) and dv.channels == (2, 4)
    assert st.n_nodes == 7 and dv.n_nodes == 5
    np.testing.assert_array_equal(st.widths, np.ones(7))
    np.testing.assert_array_equal(dv.widths, 3 * np.ones(5))
    np.testing.assert_array_equal(st.Lambda, [2, 2])
    np.testing.assert_array_equal(st.Kv, [100, 100])
    np.testing.assert_array_equal(dv.Kv, [100, 100])
    assert (st.eps_N[0], st.b_d[0], dv.eps_N[0], dv.b_d[0]) == (0.75, 0.25, 0.5, 0.1)
    np.testing.assert_allclose(st.centres, 0.05 * np.tile([-1.5, -1, -0.5, 0, 0.5, 1, 1.5], (2, 1)))
    np.testing.assert_allclose(dv.centres, 0.05 * np.tile([-1, -0.5, 0, 0.5, 1], (2, 1)))
    assert st.Gamma[0] == dv.Gamma[0] == 15.0 and st.robust == dv.robust == "sign"
    assert not np.any(st.initial_state().W) and not np.any(dv.initial_state().W)
    assert preset("paper_steering", Gamma=100.0).Gamma[1] == 100.0


def test_sign_of_s_and_tau():
    c = one_dof(robust="sign", Gamma=0.0)
    st = c.initial_state()
    # below the set-point and at rest: e > 0, s = Lambda e > 0, tau pushes up
    _, out = c.step(st, *at(x=0.0, xd=0.5), 0.0, H)
    assert out.s[0] == pytest.approx(2.0 * 0.5)
    assert out.tau[0] == pytest.approx(10.0 * 1.0 + 0.1)
    # moving up fast at the set-point: de < 0, s < 0, tau brakes
    _, out = c.step(st, *at(x=0.5, v=1.0, xd=0.5), 0.0, H)
    assert out.s[0] == pytest.approx(-1.0) and out.tau[0] == pytest.approx(-10.1)
    assert out.rudder == out.stern_plane == out.propeller_rpm == 0.0
    assert np.all(out.tau[1:] == 0) and np.all(out.s[1:] == 0)
    # the weights move along h s: up for s > 0
    new, _ = one_dof().step(st, *at(x=0.0, xd=0.5), 0.0, H)
    assert np.all(new.W > 0)


def test_step_does_not_mutate_the_state():
    c = one_dof()
    st = c.initial_state()
    before = st.copy()
    c.step(st, *at(x=0.0, xd=1.0), 0.0, H)
    np.testing.assert_array_equal(st.W, before.W)
    assert st.k == before.k


def test_adaptation_removes_the_bias_offset_pd_keeps():
    plant = MassDragBias(mass=2.0, drag=0.5, bias=3.0)
    ref = Constant(eta_d=(1.0, 0, 0, 0, 0, 0))
    x0 = (Z6, Z6)
    pdc = one_dof(Gamma=0.0, robust="none")
    r_pd = simulate(plant, pdc, ref, *x0, t_end=20.0, h=H)
    # PD: Kv Lambda e + bias = 0 at rest  ->  e = -bias / (Kv Lambda) = -0.15
    e_pd = 1.0 - r_pd["eta"][-1, 0]
    assert e_pd == pytest.approx(-3.0 / (10.0 * 2.0), rel=1e-4)
    r = simulate(plant, one_dof(), ref, *x0, t_end=20.0, h=H)
    e = 1.0 - r["eta"][:, 0]
    assert abs(e[-1]) < 1e-4
    assert np.max(np.abs(e[r["t"] > 10])) < 1e-3
    W = r["W_norm"]
    assert np.all(np.isfinite(W)) and W.max() < 5.0
    assert abs(W[-1] - W[int(15 / H)]) < 1e-3  # settled, not drifting
    # the network took over the bias: f_hat -> -bias (tau = -bias at rest)
    assert r["f_hat"][-1, 0] == pytest.approx(-3.0, abs=0.02)


def _lyapunov_run(h, t_end=6.0):
    layer = RbfLayer(np.array([[-1.0, -0.5, 0.0, 0.5, 1.0], [-1.0, -0.5, 0.0, 0.5, 1.0]]), 0.5)
    W_star = np.array([2.0, -1.0, 3.0, 0.5, -2.0])
    M, Lam, Gam, Kv, k = 2.0, 2.0, 5.0, 10.0, 0.3
    plant = ExactRbfPlant(layer, W_star, mass=M, Lambda=Lam)
    c = RbfSmc(mode="custom", channels=(0,), Lambda=Lam, Kv=Kv, eps_N=k, b_d=0.0, Gamma=Gam,
               centres=layer.centres, widths=layer.widths, robust="sign")
    st = c.initial_state()
    x = plant.initial_state(np.r_[0.8, Z6[1:]], np.r_[-0.5, Z6[1:]])
    L = []
    for i in range(int(round(t_end / h))):
        meas, ref = at(x=x[0], v=x[1])
        s = -x[1] + Lam * (0.0 - x[0])
        Wt = W_star - st.W[0]
        L.append(0.5 * M * s * s + 0.5 * Wt @ Wt / Gam)
        st, out = c.step(st, meas, ref, i * h, h)
        x = plant.step(x, PlantInputs(tau_ext=out.tau), i * h, h)
    return np.array(L)


def test_lyapunov_function_does_not_increase_beyond_sampling_tolerance():
    L = _lyapunov_run(H)
    dL = np.diff(L)
    # it decreases overall; what remains is the weight error (no persistent excitation,
    # so W does not converge to W*, which the paper's argument does not claim)
    assert L[-1] < 0.5 * L[0]
    # sampled data: per-step increases exist (chattering sgn, held h and s) but are O(h^2)
    inc = max(dL.max(), 0.0)
    assert inc < 1e-4 * L[0]
    # and they are a sampling effect: halving h shrinks the worst increase at least 2x
    inc_half = max(np.diff(_lyapunov_run(H / 2)).max(), 0.0)
    assert inc_half < 0.5 * inc


def _tv(kind):
    plant = MassDragBias(mass=10.0, drag=0.5, bias=3.0)
    c = one_dof(Kv=100.0, eps_N=2.0, robust=kind, phi=0.05)
    r = simulate(plant, c, Constant(eta_d=(1.0, 0, 0, 0, 0, 0)), Z6, Z6, t_end=10.0, h=H)
    tau = r["tau"][:, 0]
    return np.sum(np.abs(np.diff(tau))), r


def test_sat_and_tanh_reduce_total_variation_of_tau():
    tv_sign, r_sign = _tv("sign")
    tv_sat, r_sat = _tv("sat")
    tv_tanh, _ = _tv("tanh")
    assert tv_sat < 0.5 * tv_sign and tv_tanh < 0.5 * tv_sign
    # the boundary layers still track
    assert abs(1.0 - r_sat["eta"][-1, 0]) < 1e-3
    assert tv_sign > 1000.0  # sgn chatters at the 0.01 s step


def test_tau_max_with_freezing_keeps_W_bounded_where_plain_adaptation_winds_up():
    # the spring needs 20 N at the set-point, beyond the 10 N limit: x stops at 0.5 with
    # e = 0.5 held, s keeps its sign and the Gaussians stay near 1 (e is small)
    plant = MassDragBias(mass=2.0, drag=0.5, bias=0.0, stiffness=20.0)
    ref = Constant(eta_d=(1.0, 0, 0, 0, 0, 0))
    wind = simulate(plant, one_dof(tau_max=10.0, freeze_when_saturated=False), ref, Z6, Z6,
                    t_end=10.0, h=H)
    frozen = simulate(plant, one_dof(tau_max=10.0), ref, Z6, Z6, t_end=10.0, h=H)
    assert np.all(np.abs(frozen["tau"][:, 0]) <= 10.0 + 1e-12)
    i5 = int(5 / H)
    assert wind["W_norm"][-1] > 2.0 * wind["W_norm"][i5]  # grows without bound
    assert wind["W_norm"][-1] > 100.0
    assert frozen["W_norm"][-1] < 10.0
    assert frozen["W_norm"][-1] == pytest.approx(frozen["W_norm"][i5], abs=1e-9)


def test_leakage_and_projection_bound_W():
    plant = MassDragBias(mass=2.0, drag=0.5, bias=0.0, stiffness=20.0)
    ref = Constant(eta_d=(1.0, 0, 0, 0, 0, 0))
    kw = dict(tau_max=10.0, freeze_when_saturated=False)
    proj = simulate(plant, one_dof(W_max=3.0, **kw), ref, Z6, Z6, t_end=10.0, h=H)
    assert proj["W_norm"].max() <= 3.0 + 1e-12
    m_nodes = 3  # one_dof uses the default 3-node layer; h_j <= 1
    for leak in ("sigma", "e"):
        r = simulate(plant, one_dof(leakage=leak, sigma=0.5, **kw), ref, Z6, Z6,
                     t_end=20.0, h=H)
        # each W_j moves towards h_j s / sigma (sigma-mod) or h_j sgn(s) / sigma (e-mod),
        # so |W| stays below sqrt(m) max|s| / sigma, resp. sqrt(m) / sigma
        bound = np.sqrt(m_nodes) * (np.abs(r["s"][:, 0]).max() if leak == "sigma" else 1.0) / 0.5
        assert 0.5 < r["W_norm"].max() <= bound
        assert np.all(np.abs(r["tau"][:, 0]) <= 10.0 + 1e-12)


def test_weight_update_is_the_exact_zoh_solution():
    c = one_dof(leakage="sigma", sigma=0.3, Gamma=4.0)
    st = ControllerState(W=np.full((1, 3), 0.7), z=np.zeros(1), filt=np.zeros(1))
    meas, ref = at(x=0.1, v=0.2, xd=0.5)
    new, out = c.step(st, meas, ref, 0.0, 0.25)
    hh = c._layer.activations(np.array([0.4, -0.2]))
    s = out.s[0]
    W_inf = hh * s / 0.3
    expected = W_inf + (0.7 - W_inf) * np.exp(-4.0 * 0.3 * 0.25)
    np.testing.assert_allclose(new.W[0], expected, rtol=1e-12)
    plain = one_dof(Gamma=4.0).step(st, meas, ref, 0.0, 0.25)[0]
    np.testing.assert_allclose(plain.W[0], 0.7 + 0.25 * 4.0 * hh * s, rtol=1e-14)


def test_save_restore_mid_run_gives_identical_outputs():
    plant = MassDragBias()
    c = one_dof(robust="sign")
    ref = Constant(eta_d=(1.0, 0, 0, 0, 0, 0))
    st, x = c.initial_state(), plant.initial_state(Z6, Z6)

    def run(st, x, k0, k1):
        outs = []
        for k in range(k0, k1):
            y = plant.outputs(x)
            st, out = c.step(st, Measurement(y.eta, y.eta_dot, y.nu), ref.evaluate(k * H),
                             k * H, H)
            x = plant.step(x, PlantInputs(tau_ext=out.tau), k * H, H)
            outs.append(np.r_[out.tau, out.s, out.f_hat, out.W_norm])
        return st, x, np.array(outs)

    st, x, _ = run(st, x, 0, 150)
    blob, x_saved = st.save(), x.copy()
    _, _, first = run(st, x, 150, 300)
    restored = ControllerState.restore(blob)
    _, _, second = run(restored, x_saved, 150, 300)
    np.testing.assert_array_equal(first, second)
    assert restored.k == 150 and ControllerState.from_dict(st.to_dict()).k == 150


def test_pd_preset_is_the_law_without_adaptation_or_robust_term():
    c = pd("paper_diving")
    assert c.Gamma[0] == 0 and c.robust == "none" and c.Kv[0] == 100.0


def test_bad_configuration_is_named():
    with pytest.raises(ValueError, match="Lambda"):
        one_dof(Lambda=[1.0, 2.0])
    with pytest.raises(ValueError, match="robust"):
        one_dof(robust="signum")
    with pytest.raises(ValueError, match="mode"):
        RbfSmc(mode="paper_flying")
    with pytest.raises(ValueError, match="fixes channels"):
        RbfSmc(mode="paper_diving", channels=(0, 1))
    with pytest.raises(ValueError, match="sigma"):
        one_dof(leakage="sigma")
    with pytest.raises(ValueError, match="rows"):
        one_dof(rbf_input="full")
    with pytest.raises(ValueError, match="eta must have 6"):
        Measurement(np.zeros(3), np.zeros(6))


def test_replace_centres_resizes_a_uniform_W0_and_full_input_works():
    from remus_cosim.controller.rbf import paper_centres

    c = preset("paper_diving").replace(centres=paper_centres(np.linspace(-1, 1, 9)))
    assert c.initial_state().W.shape == (2, 9)
    full = preset("paper_diving", rbf_input="full", rbf_input_scale=[1, 1, 1, 1, 1],
                  centres=paper_centres(np.zeros(3), 5))
    meas = Measurement(np.r_[0, 0, 0.5, 0, 0.1, 0], np.zeros(6))
    _, out = full.step(full.initial_state(), meas, Reference(np.zeros(6)), 0.0, H)
    assert out.s[2] == pytest.approx(-1.0) and np.isfinite(out.tau[2])
