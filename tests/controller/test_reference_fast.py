"""Circle and Step evaluate on Python floats reproduce their numpy forms bit for bit."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from remus_cosim.controller.api import Reference
from remus_cosim.controller.guidance import wrap_angle
from remus_cosim.controller.reference import Circle, Step, _quintic


def _bits(r: Reference):
    return tuple(getattr(r, k).tobytes() for k in ("eta_d", "eta_d_dot", "eta_d_ddot")) + (
        struct.pack("<d", r.u_d),)


def _circle_arrays(c: Circle, t: float) -> Reference:
    """Circle.evaluate as it was (numpy scalars)."""
    R, w = c.radius, c.omega
    a = w * t + c.phase
    co, s = np.cos(a), np.sin(a)
    psi = wrap_angle(a + np.sign(w) * np.pi / 2) if w != 0 else 0.0
    p = np.array([c.centre[0] + R * co, c.centre[1] + R * s,
                  c.z + c.climb_rate * t, 0.0, 0.0, psi], dtype=float)
    v = np.array([-R * w * s, R * w * co, c.climb_rate, 0.0, 0.0, w], dtype=float)
    acc = np.array([-R * w * w * co, -R * w * w * s, 0.0, 0.0, 0.0, 0.0])
    u = abs(R * w) if c.u_d is None else c.u_d
    return Reference(p, v, acc, u)


def _step_arrays(st: Step, t: float) -> Reference:
    """Step.evaluate as it was (numpy arrays)."""
    vals = [np.asarray(v, dtype=float) for v in st.values]
    p = vals[0].copy()
    v = np.zeros(6)
    a = np.zeros(6)
    for k in range(1, len(vals)):
        jump = vals[k] - vals[k - 1]
        if st.rise_time == 0:
            if t >= st.times[k]:
                p += jump
            continue
        q, dq, ddq = _quintic((t - st.times[k]) / st.rise_time)
        p += jump * q
        v += jump * dq / st.rise_time
        a += jump * ddq / st.rise_time**2
    return Reference(p, v, a, st.u_d)


CIRCLES = [Circle(), Circle(omega=2 * np.pi / 85), Circle(omega=-0.3, phase=1.0, radius=3.0),
           Circle(omega=0.0), Circle(omega=1, radius=2), Circle(omega=-2, climb_rate=0.05, z=-0.0),
           Circle(centre=(-0.0, 0.0), omega=0.7, u_d=1.5)]


@pytest.mark.parametrize("k", range(len(CIRCLES)))
def test_circle_bit_for_bit(k):
    c = CIRCLES[k]
    rng = np.random.default_rng(k)
    ts = [0.0, -0.0, 0.01, 1e-300] + list(np.round(rng.random(3000) * 200, 2)) + \
        list(rng.normal(size=500) * 1e4)
    for t in ts:
        t = float(t)
        assert _bits(c.evaluate(t)) == _bits(_circle_arrays(c, t))
    t = np.float64(12.34)  # a numpy time goes the same way
    assert _bits(c.evaluate(t)) == _bits(_circle_arrays(c, t))


STEPS = [
    Step(times=(0.0, 10.0), values=((0, 0, 5, 0, 0, 0), (0, 0, 15, 0, 0, 0.8726646259971648)),
         u_d=1.5),
    Step(times=(0.0, 1.0, 2.5), values=((0.1, -0.0, 0.0, 0.3, 1e-310, -2.0),
                                        (-0.0, 0.0, 0.2, 0.3, -1e-310, 1.0),
                                        (0.3, 0.7, -0.0, 0.0, 0.0, -1.0))),
    Step(times=(0.0, 1.0, 2.5), values=((0.1, 0, 0, 0, 0, 0), (1, 2, 3, 4, 5, 6),
                                        (0, 0, 0, 0, 0, 0)), rise_time=0.5),
    Step(times=(0.0, 3.0), values=(np.zeros(6), np.arange(6.0)), u_d=-0.0),
]


@pytest.mark.parametrize("k", range(len(STEPS)))
def test_step_bit_for_bit(k):
    st = STEPS[k]
    rng = np.random.default_rng(10 + k)
    for t in [0.0, -0.0, 1.0, 2.5, 3.0, 10.0, -1.0] + list(rng.random(2000) * 12):
        t = float(t)
        assert _bits(st.evaluate(t)) == _bits(_step_arrays(st, t))


def test_step_without_cached_values():
    import copy

    st = copy.copy(STEPS[0])
    object.__delattr__(st, "_vals")
    assert _bits(st.evaluate(12.0)) == _bits(_step_arrays(STEPS[0], 12.0))
