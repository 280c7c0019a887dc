"""The scalar fast path of RbfSmc.step reproduces the array path bit for bit."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from remus_cosim.controller.allocation import AllocationParams, allocate, allocate_scalar
from remus_cosim.controller.api import ControllerState, Measurement, Reference
from remus_cosim.controller.rbf import grid_centres
from remus_cosim.controller.rbf_smc import PRESETS, RbfSmc, preset


def _bits(x):
    if isinstance(x, np.ndarray):
        return (x.dtype.str, x.shape, x.tobytes())
    if isinstance(x, (float, np.floating)):
        return (type(x).__name__, struct.pack("<d", float(x)))
    if isinstance(x, (bool, int, np.bool_, np.integer)):
        return (type(x).__name__, int(x))
    if hasattr(x, "__dataclass_fields__"):
        return (type(x).__name__, tuple((k, _bits(getattr(x, k))) for k in x.__dataclass_fields__))
    if isinstance(x, tuple):
        return tuple(_bits(y) for y in x)
    raise TypeError(type(x))


_SPECIAL = np.array([0.0, -0.0, 1e-310, -1e-310, 0.05, -0.05, 0.2, -0.2, 1.0, -1.0])


def _vec(rng, scale):
    v = rng.normal(size=6) * scale
    mask = rng.random(6) < 0.3
    v[mask] = rng.choice(_SPECIAL, int(mask.sum()))
    return v


def _inputs(rng, ctrl: RbfSmc):
    scale = 10.0 ** rng.integers(-4, 3)
    meas = Measurement(eta=_vec(rng, scale), eta_dot=_vec(rng, scale), nu=_vec(rng, scale))
    if rng.random() < 0.2:
        meas.eta = np.zeros(6)
        meas.eta_dot = np.full(6, -0.0)
    ref = Reference(_vec(rng, scale), _vec(rng, scale), _vec(rng, scale),
                    u_d=float(rng.choice([0.0, -0.0, 1.5, rng.normal() * scale])))
    n, m = ctrl.n_channels, ctrl.n_nodes
    W = rng.normal(size=(n, m)) * 10.0 ** rng.integers(-3, 4)
    W[rng.random((n, m)) < 0.3] = rng.choice([0.0, -0.0])
    filt = rng.normal(size=n) * rng.choice([0.0, 1.0, 30.0])
    state = ControllerState(W=W, z=rng.normal(size=n), filt=filt, k=int(rng.integers(0, 9)))
    h = float(rng.choice([0.0, 0.01, 0.05, rng.random()]))
    return state, meas, ref, h


CONFIGS = [
    PRESETS["paper_steering"], PRESETS["paper_diving"], PRESETS["auv_6dof"],
    preset("paper_steering", robust="sat", tau_max=[5.0, 20.0]),
    preset("paper_steering", robust="tanh", W_max=0.5, freeze_when_saturated=False,
           tau_max=3.0),
    preset("paper_diving", robust="none", e_max=[0.1, np.inf], W0=0.3),
    preset("auv_6dof", tau_max=[10.0, 1.0, 2.0], robust="sign"),
    preset("auv_6dof", freeze_when_saturated=False, W_max=1.0, robust="sat"),
    RbfSmc(mode="custom", channels=(5, 2, 0, 1), centres=grid_centres(-1.0, 1.0, 2),
           widths=0.7, Lambda=[1.0, 2.0, 3.0, 0.5], tau_max=[1.0, 2.0, 3.0, 0.1]),
]


@pytest.mark.parametrize("k", range(len(CONFIGS)))
def test_fast_step_bit_for_bit(k):
    ctrl = CONFIGS[k]
    assert ctrl._fast
    rng = np.random.default_rng(100 + k)
    for _ in range(1500):
        state, meas, ref, h = _inputs(rng, ctrl)
        fast = ctrl._step_scalar(state, meas, ref, h)
        slow = ctrl._step_arrays(state, meas, ref, h)
        assert _bits(fast) == _bits(slow)
        assert _bits(ctrl.step(state, meas, ref, 0.0, h)) == _bits(slow)


def test_slow_path_for_other_weights_and_configs():
    ctrl = PRESETS["paper_steering"]
    rng = np.random.default_rng(7)
    state, meas, ref, h = _inputs(rng, ctrl)
    # a float32 or wrongly shaped W goes the array way (same result or same error)
    s32 = ControllerState(W=state.W.astype(np.float32), z=state.z, filt=state.filt)
    assert _bits(ctrl.step(s32, meas, ref, 0.0, h)) == _bits(ctrl._step_arrays(s32, meas, ref, h))
    bad = ControllerState(W=np.zeros((2, 3)), z=state.z, filt=state.filt)
    with pytest.raises(ValueError):
        ctrl.step(bad, meas, ref, 0.0, h)
    assert not preset("paper_steering", leakage="sigma", sigma=0.1)._fast
    # 8 nodes or more: numpy's pairwise row sum, not reproduced by the scalar path
    assert not RbfSmc(mode="custom", channels=(0,), centres=grid_centres(-1.0, 1.0, 3))._fast


def test_allocate_scalar_and_limits():
    a = AllocationParams()
    rng = np.random.default_rng(3)
    vals = [0.0, -0.0, 1.0, -1.0, 3.86, -3.86, 1e3, -1e3, 1e-300]
    for _ in range(20000):
        X, M, N = (float(rng.choice(vals)) if rng.random() < 0.3 else rng.normal() * 10.0 **
                   rng.integers(-3, 3) for _ in range(3))
        u = float(rng.choice([0.0, -0.0, 0.5, 1.5, rng.normal() * 3]))
        c = allocate(a, X, M, N, u)
        assert _bits((c.rudder, c.stern_plane, c.propeller_rpm)) == \
            _bits(allocate_scalar(a, X, M, N, u))
        lo, hi = a.limits(u)
        lo2, hi2 = a.limits_scalar(u)
        assert _bits((lo, hi)) == _bits((np.array(lo2), np.array(hi2)))


def test_object_without_fast_attributes_takes_the_array_path():
    """A config unpickled from before the fast path (no _fast in its __dict__) still steps."""
    import copy

    ctrl = copy.copy(PRESETS["auv_6dof"])
    object.__delattr__(ctrl, "_fast")
    rng = np.random.default_rng(11)
    state, meas, ref, h = _inputs(rng, ctrl)
    assert _bits(ctrl.step(state, meas, ref, 0.0, h)) == \
        _bits(PRESETS["auv_6dof"].step(state, meas, ref, 0.0, h))
