"""The chattering table's figures (analysis.chattering) on signals with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from remus_cosim.analysis.chattering import figures, markdown


def test_figures_use_only_the_steady_phase_and_wrap_the_heading():
    t = np.arange(0.0, 100.01, 0.5)
    late = t >= 60.0
    # the rudder flips +/-0.01 rad every sample after 60 s (TV = 0.02 rad per 0.5 s) and
    # makes one large move before: the window must leave that move out
    rudder = np.where(late, 0.01 * (-1.0) ** np.arange(len(t)), 0.0)
    rudder[t < 30.0] = 0.2
    stern = np.where(late, 0.002 * t, 0.0)  # a ramp: TV = its slope
    # heading error of 0.01 rad across the +/-pi seam: 0.01 wrapped, not 2 pi - 0.01
    psi = np.full_like(t, math.pi - 0.005)
    psi_d = np.full_like(t, -math.pi + 0.005)
    z = np.full_like(t, 10.0)
    z_d = np.where(late, 10.0 + 0.03 * (-1.0) ** np.arange(len(t)), 12.0)
    cols = {"plant.rudder_actual": rudder, "plant.stern_plane_actual": stern,
            "controller.rudder": 2 * rudder, "controller.stern_plane": 2 * stern,
            "plant.eta[3]": z, "reference.eta_d[3]": z_d, "plant.eta[6]": psi,
            "reference.eta_d[6]": psi_d}
    r = figures(t, cols.__getitem__, "x", True, 60.0)
    assert r.rudder_tv == pytest.approx(0.02 / 0.5)
    assert r.stern_tv == pytest.approx(0.002)
    assert r.rudder_cmd_tv == pytest.approx(2 * r.rudder_tv)
    assert r.depth_rms == pytest.approx(0.03)  # the 2 m error before 60 s left out
    assert r.heading_rms == pytest.approx(0.01, rel=1e-9)


def test_markdown_states_units_and_the_window():
    t = np.linspace(0.0, 100.0, 201)
    zero = np.zeros_like(t)
    r = figures(t, lambda n: zero, "RBF-SMC, sign", False, 60.0)
    text = markdown([r], 60.0)
    assert "| RBF-SMC, sign | true state | 0 / 0 | 0 / 0 | 0 | 0 |" in text
    assert "(deg/s)" in text and "(cm)" in text and "t >= 60 s" in text
