"""The paper's two experiments closed in plain numpy (h = 0.01 s, controller one step late).

Figures measured (docs/controller.md): steering RMS 0.537 m (Gamma = 15) and
0.057 m (Gamma = 100) over 20..100 s; diving |z| = 0.23 mm, |theta| = 7e-5 rad
at 10 s; PD leaves (B - W)/(Kv Lambda) = 7 N / 200 N/m = 3.5 cm.
"""

import numpy as np
import pytest

from remus_cosim.controller.baselines import ComputedTorque, Pid, pd
from remus_cosim.controller.paper_runs import diving_run, steering_run
from remus_cosim.controller.rbf_smc import preset
from remus_cosim.plant.params import load_parameter_set


def test_steering_circle_paper_gains_gamma15():
    r = steering_run(preset("paper_steering"), t_end=100.0)
    assert r["rms_after_20"] <= 0.6
    assert np.all(np.isfinite(r["W_norm"])) and r["W_norm"].max() < 1e3


def test_steering_circle_gamma100_tracks_ten_times_better():
    r = steering_run(preset("paper_steering", Gamma=100.0), t_end=40.0)
    assert r["rms_after_20"] <= 0.1


def test_diving_regulates_and_pd_shows_the_buoyancy_offset():
    r = diving_run(preset("paper_diving"), t_end=10.0)
    assert abs(r["z_end"]) < 0.01 and abs(r["theta_end"]) < 0.01
    p = load_parameter_set()
    r_pd = diving_run(pd("paper_diving"), t_end=10.0)
    # at rest, Kv Lambda e_z balances G_z = B - W (eq. 6): z = -(B - W) / (Kv Lambda)
    assert r_pd["z_end"] == pytest.approx(-(p.B - p.W) / (100.0 * 2.0), rel=1e-3)
    assert abs(r_pd["z_end"]) > 0.03


def test_pid_and_computed_torque_baselines_regulate_diving():
    assert abs(diving_run(Pid(mode="paper_diving"), t_end=10.0)["z_end"]) < 0.01
    ct = diving_run(ComputedTorque(mode="paper_diving"), t_end=10.0)
    assert abs(ct["z_end"]) < 1e-4 and abs(ct["theta_end"]) < 1e-4


def test_computed_torque_with_a_wrong_model_copy_leaves_an_offset():
    # its own parameter copy: 5 N less buoyancy than the plant -> a steady depth error
    p = load_parameter_set()
    ct = ComputedTorque(mode="paper_diving", params=p.replace(B=p.B - 5.0))
    r = diving_run(ct, t_end=10.0)
    # M J^-1 Kp e balances the 5 N model error: e = 5 / ((m - Z_wdot) Kp)
    assert abs(r["z_end"]) == pytest.approx(5.0 / ((p.m - p.Z_wdot) * 4.0), rel=0.05)


def test_paper_f_at_rest_is_the_restoring_force_the_loop_supplies():
    from remus_cosim.controller.api import Measurement, Reference
    from remus_cosim.controller.baselines import paper_f

    p = load_parameter_set()
    f = paper_f("paper_diving", Measurement(np.zeros(6), np.zeros(6), np.zeros(6)),
                Reference(np.zeros(6)))
    # eq. 6 at rest: f = G(0) = [B - W, -(B x_b - W x_g)]
    np.testing.assert_allclose(f[[2, 4]], [p.B - p.W, -(p.B * p.x_b - p.W * p.x_g)])
    r = diving_run(preset("paper_diving"), t_end=10.0)
    last = r["t"] >= 9.0
    # the settled loop delivers f on average (f_hat plus the chattering sgn term)
    assert np.mean(r["tau"][last, 2]) == pytest.approx(f[2], abs=0.05)
    assert 0.8 * f[2] < r["f_hat"][-1, 2] < 1.0 * f[2]
