"""The paper's adaptive RBF neural-network sliding-mode controller (RBF-SMC), sampled-data form.

Law (paper Sec. 4, with the sign of s corrected, see shared notes paper.md):

    e     = eta_d - eta,         s = de + Lambda e                       (Sec. 4, eq. 17)
    f_hat = W^T h(x),            x = [e_i, de_i] per channel              (eq. 8-10)
    tau   = f_hat + Kv s - v,    v = -(eps_N + b_d) sgn(s)               (eq. 15)
    dW/dt = Gamma h s^T                                                  (eq. 16)

Each controlled channel i has its own network (the paper's centre matrices
have two rows: the input is [e_i, de_i]), so W holds one row of m weights
per channel and the update of row i is dW_i/dt = Gamma_i h_i s_i.

Options beyond the paper (all off in the paper presets):

- robust term ``"sign"`` (paper), ``"sat"``: sat(s/phi), ``"tanh"``: tanh(s/phi);
- leakage ``"sigma"``: dW_i/dt = Gamma_i (h_i s_i - sigma W_i) (Ioannou's
  sigma-modification) or ``"e"``: dW_i/dt = Gamma_i (h_i s_i - sigma |s_i| W_i)
  (Narendra's e-modification);
- weight-norm projection: after each step, if ||W||_F > W_max, W is scaled
  back onto the ball ||W||_F = W_max (the paper's bound ||W||_F <= W_max);
- ``e_max``: s = de + Lambda clip(e, +/-e_max), a bounded sliding surface that
  caps the commanded rate at Lambda e_max (used by AUV_6DOF: a saturated rudder
  on Prestero's REMUS, unstable in sway-yaw, otherwise ends in a spin);
- output limit tau_max per channel; with ``freeze_when_saturated`` the
  weights of a channel whose tau was clipped are held for that step
  (anti-windup). In ``auv_6dof`` the limits also include what the
  actuators can give at the current speed (``AllocationParams.limits``);
- ``surge_speed`` (auv_6dof): ``"ground"`` (default) regulates the surge speed
  and allocates on the measured ``nu[0]``, ``"water"`` on ``Measurement.u_water``
  (controller.api, docs/controller.md).

Sampled-data implementation (what ``step`` does over one communication step
[t, t + h]): the outputs at t use the weights W_k and the measurement at t.
Then h_i and s_i are held (zero-order hold, as the controller's inputs are
over a co-simulation step) and the weight ODE is integrated EXACTLY over h:

- no leakage: W_{k+1} = W_k + h Gamma h_i s_i  (forward Euler, which is
  exact here because the right-hand side is constant over the step);
- leakage with rate kappa_i = sigma (sigma-mod) or sigma |s_i| (e-mod), a
  linear ODE with constant coefficients:
  W_{k+1} = W_k + Gamma (h_i s_i - kappa_i W_k) (1 - exp(-Gamma kappa_i h)) / (Gamma kappa_i),

then the projection. So the only discretisation error is the hold of h and s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from .allocation import AllocationParams, allocate_scalar
from .api import (
    ChannelSignals,
    ControllerOutputs,
    ControllerState,
    Measurement,
    Reference,
    advance_filters,
    assemble_outputs,
    channel_signals,
    check_surge_speed,
    per_channel,
    resolve_channels,
    saturate,
    surge_u,
)
from .guidance import DepthToPitch, wrap_angle
from .rbf import RBF_INPUTS, RbfLayer, channel_input, paper_centres

_F64 = np.dtype(np.float64)
ROBUST_TERMS = ("sign", "sat", "tanh", "none")
LEAKAGES = ("none", "sigma", "e")


def robust_shape(kind: str, s: np.ndarray, phi: float) -> np.ndarray:
    """sgn(s), sat(s/phi), tanh(s/phi) or 0."""
    if kind == "sign":
        return np.sign(s)
    if kind == "sat":
        return np.clip(s / phi, -1.0, 1.0)
    if kind == "tanh":
        # libm's tanh per entry (math.tanh), not np.tanh: numpy's SIMD tanh of an array
        # depends on the CPU (AVX2, AVX-512 or none) and differs from libm in the last bit,
        # so the law's numbers would differ between machines and from the native kind
        x = np.asarray(s / phi, dtype=float)
        return np.array([math.tanh(v) for v in x.ravel().tolist()]).reshape(x.shape)
    if kind == "none":
        return np.zeros_like(s)
    raise ValueError(f"robust must be one of {ROBUST_TERMS}, got {kind!r}")


def _frobenius(W: np.ndarray) -> float:
    """||W||_F as np.linalg.norm(W) computes it for a real array (sqrt of the dot of
    the raveled array with itself), without its argument handling."""
    x = W.ravel(order="K")
    return math.sqrt(x.dot(x))


def _phi1(x: np.ndarray) -> np.ndarray:
    """(1 - exp(-x)) / x, with its limit 1 at x = 0."""
    x = np.asarray(x, dtype=float)
    out = np.ones_like(x)
    big = np.abs(x) > 1e-8
    out[big] = -np.expm1(-x[big]) / x[big]
    out[~big] = 1.0 - x[~big] / 2.0
    return out


@dataclass(frozen=True, eq=False)
class RbfSmc:
    """RBF-SMC controller configuration (frozen). Gains are scalars (same for every
    channel), per-channel vectors, or diagonal matrices (the paper writes 2 I)."""

    mode: str = "custom"
    channels: tuple[int, ...] | None = None
    Lambda: object = 2.0  # 1/s
    Kv: object = 100.0  # N s/m (N m s/rad)
    eps_N: object = 0.75  # N, bound of the network approximation error
    b_d: object = 0.25  # N, bound of the disturbance
    Gamma: object = 15.0  # adaptation gain (paper silent; project default)
    centres: object = field(default_factory=lambda: paper_centres(0.05 * np.array([-1.0, 0, 1])))
    widths: object = 1.0
    rbf_input: str = "e_de"
    rbf_input_scale: object = None
    robust: str = "sign"
    phi: float = 0.05  # boundary-layer width of sat/tanh, in units of s
    leakage: str = "none"
    sigma: float = 0.0
    W_max: float | None = None
    tau_max: object = None
    freeze_when_saturated: bool = True
    W0: object = 0.0
    depth_loop: DepthToPitch = field(default_factory=DepthToPitch)
    alloc: AllocationParams | None = None
    e_max: object = None  # clip of e inside s (bounded sliding surface); None: no clip
    surge_speed: str = "ground"  # auv_6dof: surge error and allocation on nu[0] or u_water
    name: str = "rbf_smc"

    def __post_init__(self):
        ch = resolve_channels(self.mode, self.channels)
        n = len(ch)
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass)
        set_("channels", ch)
        check_surge_speed(self.surge_speed)
        set_("Lambda", per_channel("Lambda", self.Lambda, n, positive=True))
        set_("Kv", per_channel("Kv", self.Kv, n))
        set_("eps_N", per_channel("eps_N", self.eps_N, n))
        set_("b_d", per_channel("b_d", self.b_d, n))
        set_("Gamma", per_channel("Gamma", self.Gamma, n))
        layer = RbfLayer(self.centres, self.widths)
        set_("centres", layer.centres)
        set_("widths", layer.widths)
        set_("_layer", layer)
        if self.rbf_input not in RBF_INPUTS:
            raise ValueError(f"rbf_input must be one of {RBF_INPUTS}, got {self.rbf_input!r}")
        n_in = 2 if self.rbf_input == "e_de" else 5
        if layer.n_in != n_in:
            raise ValueError(f"centres have {layer.n_in} rows but rbf_input={self.rbf_input!r} "
                             f"needs {n_in} (use rbf.paper_centres(row, {n_in}))")
        if self.robust not in ROBUST_TERMS:
            raise ValueError(f"robust must be one of {ROBUST_TERMS}, got {self.robust!r}")
        if self.robust in ("sat", "tanh") and not self.phi > 0:
            raise ValueError(f"phi must be positive for robust={self.robust!r}, got {self.phi}")
        if self.leakage not in LEAKAGES:
            raise ValueError(f"leakage must be one of {LEAKAGES}, got {self.leakage!r}")
        if self.leakage != "none" and not self.sigma > 0:
            raise ValueError(f"sigma must be positive with leakage={self.leakage!r}")
        if self.W_max is not None and not self.W_max > 0:
            raise ValueError(f"W_max must be positive or None, got {self.W_max}")
        set_("tau_max", per_channel("tau_max", self.tau_max, n, positive=True, allow_none=True))
        set_("e_max", per_channel("e_max", self.e_max, n, positive=True, allow_none=True,
                                  allow_inf=True))
        W0 = np.asarray(self.W0, dtype=float)
        W0 = np.broadcast_to(W0, (n, layer.n_nodes)).copy() if W0.ndim == 0 else W0
        if W0.shape != (n, layer.n_nodes):
            raise ValueError(f"W0 must be a scalar or ({n}, {layer.n_nodes}), got {W0.shape}")
        set_("W0", W0)
        if self.mode == "auv_6dof" and self.alloc is None:
            set_("alloc", AllocationParams())
        # constants of the scalar fast path of ``step`` (the config is frozen: its gain
        # arrays are read here once, as Python floats). Up to 7 nodes only: numpy sums a
        # row of fewer than 8 entries sequentially, longer ones pairwise (8 partial sums)
        fast = self.rbf_input == "e_de" and self.rbf_input_scale is None \
            and self.leakage == "none" and layer.n_nodes < 8
        set_("_fast", fast)
        if fast:
            den = 2.0 * layer.widths**2
            set_("_nodes", tuple(zip(layer.centres[0].tolist(), layer.centres[1].tolist(),
                                     den.tolist(), strict=True)))
            set_("_shape_W", (n, layer.n_nodes))
            # per channel: 6-DOF slot, first order, Lambda, Kv, eps_N + b_d, Gamma and the
            # clip of e (+/-e_max, +/-inf without)
            first = (True, False, False) if self.mode == "auv_6dof" else (False,) * n
            em = np.full(n, np.inf) if self.e_max is None else self.e_max
            set_("_chan", tuple(zip(ch, first, self.Lambda.tolist(), self.Kv.tolist(),
                                    (self.eps_N + self.b_d).tolist(), self.Gamma.tolist(),
                                    (-em).tolist(), em.tolist(), strict=True)))
            set_("_tau_max", None if self.tau_max is None else
                 ((-self.tau_max).tolist(), self.tau_max.tolist()))

    @property
    def n_channels(self) -> int:
        return len(self.channels)

    @property
    def n_nodes(self) -> int:
        return self._layer.n_nodes

    def replace(self, **kw) -> RbfSmc:
        """A copy with some fields changed (re-validated). Changing the centres keeps a
        uniform W0 (e.g. the default 0) and uniform widths as scalars for the new number
        of nodes."""
        if "centres" in kw and "widths" not in kw:
            b = self.widths
            if not np.all(b == b[0]):
                raise ValueError("replace(centres=...): give widths too, the current widths "
                                 "are not uniform and do not fit a new number of nodes")
            kw["widths"] = float(b[0])
        if "centres" in kw and "W0" not in kw:
            W0 = self.W0
            if W0.size and not np.all(W0 == W0.flat[0]):
                raise ValueError("replace(centres=...): give W0 too, the current W0 is not "
                                 "uniform and does not fit a new number of nodes")
            kw["W0"] = float(W0.flat[0]) if W0.size else 0.0
        return replace(self, **kw)

    def initial_state(self) -> ControllerState:
        n = self.n_channels
        return ControllerState(W=self.W0.copy(), z=np.zeros(n), filt=np.zeros(n), k=0)

    # -- pieces of the law, public so tests and users can check them ----------------
    def sliding(self, sig: ChannelSignals) -> np.ndarray:
        """s = de + Lambda e (s = e for first-order channels: surge speed); with e_max,
        s = de + Lambda clip(e, +/-e_max), so far from the set-point the law asks for
        the rate Lambda e_max, not more (keeps authority to damp on small fins)."""
        # np.minimum(np.maximum(...)) is what np.clip computes, without its dispatch
        e = sig.e if self.e_max is None else np.minimum(np.maximum(sig.e, -self.e_max),
                                                        self.e_max)
        return np.where(sig.first_order, e, sig.de + self.Lambda * e)

    def activations(self, sig: ChannelSignals) -> np.ndarray:
        """h_i for every channel, shape (n_ch, m)."""
        if self.rbf_input == "e_de" and self.rbf_input_scale is None:
            # activations_batch on X = [e, de] written out for its 2 inputs: the same
            # operations in the same order (the axis-1 sum of 2 terms is a + b),
            # without building X and the (n_ch, 2, m) difference array
            C = self._layer.centres
            d2 = (sig.e[:, None] - C[0]) ** 2 + (sig.de[:, None] - C[1]) ** 2
            return np.exp(-d2 / (2.0 * self._layer.widths**2))
        if self.rbf_input == "e_de":
            X = np.column_stack([sig.e, sig.de])
            if self.rbf_input_scale is not None:
                X = np.array([channel_input("e_de", a, b, scale=self.rbf_input_scale)
                              for a, b in X])
        else:
            X = np.array([channel_input("full", sig.e[i], sig.de[i], sig.x_d[i], sig.x_d_dot[i],
                                        sig.x_d_ddot[i], self.rbf_input_scale)
                          for i in range(self.n_channels)])
        return self._layer.activations_batch(X)

    def bounds(self, meas: Measurement, u: float | None = None):
        """Output limits (lo, hi) per channel: tau_max and, in auv_6dof, what the actuators
        reach at the surge speed u (default: nu[0] or u_water per ``surge_speed``)."""
        lo = hi = None
        if self.tau_max is not None:
            lo, hi = -self.tau_max, self.tau_max.copy()
        if self.mode == "auv_6dof":
            if u is None:
                u = surge_u(meas, self.surge_speed)
            alo, ahi = self.alloc.limits(u)  # (X, M, N), channel order (0, 4, 5)
            lo = alo if lo is None else np.maximum(lo, alo)
            hi = ahi if hi is None else np.minimum(hi, ahi)
        return lo, hi

    def advance_weights(self, W: np.ndarray, H: np.ndarray, s: np.ndarray, h: float,
                        active: np.ndarray) -> np.ndarray:
        """Exact ZOH integration of the adaptive law over h (module docstring)."""
        g = self.Gamma[:, None]
        if self.leakage == "none":
            W_new = W + h * g * H * s[:, None]
        else:
            kappa = self.sigma * (np.abs(s) if self.leakage == "e" else np.ones_like(s))
            a = g * kappa[:, None]
            W_new = W + g * (H * s[:, None] - kappa[:, None] * W) * h * _phi1(a * h)
        if not active.all():  # all active: np.where would only copy W_new
            W_new = np.where(active[:, None], W_new, W)
        if self.W_max is not None:
            nrm = _frobenius(W_new)
            if nrm > self.W_max:
                W_new = W_new * (self.W_max / nrm)
        return W_new

    def step(self, state: ControllerState, meas: Measurement, ref: Reference, t: float,
             h: float) -> tuple[ControllerState, ControllerOutputs]:
        """Outputs at t from W_k; advance the state to t + h. Does not mutate ``state``."""
        if not (math.isfinite(h) and h >= 0):
            raise ValueError(f"{self.name}.step: h must be finite and >= 0, got {h}")
        W = state.W
        if getattr(self, "_fast", False) and type(W) is np.ndarray and W.dtype == _F64 \
                and W.shape == self._shape_W:
            return self._step_scalar(state, meas, ref, h)
        return self._step_arrays(state, meas, ref, h)

    def _step_scalar(self, state: ControllerState, meas: Measurement, ref: Reference,
                     h: float) -> tuple[ControllerState, ControllerOutputs]:
        """``_step_arrays`` for rbf_input "e_de" without scale and no leakage, per channel
        on Python floats: the same operations in the same order on the same values
        (checked bit for bit, tests/controller/test_rbf_smc_fast.py). What stays in numpy:
        exp of the activation batch (numpy's SIMD exp and libm's may differ in the last
        bit), the norm of W (BLAS dot). The max/min
        below are written as numpy's np.maximum/np.minimum pick (the second operand on a
        tie, so 0.0 vs -0.0 as numpy; NaN propagated); a clip to +/-inf is the identity."""
        mode = self.mode
        theta_d = 0.0
        eta_d, eta = ref.eta_d.tolist(), meas.eta.tolist()
        eta_d_dot, eta_dot = ref.eta_d_dot.tolist(), meas.eta_dot.tolist()
        if mode != "auv_6dof":
            ch = self.channels
            E = [eta_d[i] - eta[i] for i in ch]
            DE = [eta_d_dot[i] - eta_dot[i] for i in ch]
        else:
            loop = self.depth_loop if self.depth_loop is not None else DepthToPitch()
            filt = state.filt
            z_int = 0.0 if filt is None else float(filt[1])
            u = meas.nu.item(0) if self.surge_speed == "ground" \
                else surge_u(meas, self.surge_speed)
            theta_d, theta_d_dot, clipped = loop.pitch_command(eta_d[2], eta_d_dot[2],
                                                               eta[2], eta_dot[2], z_int)
            E = [ref.u_d - u, theta_d - eta[4], wrap_angle(eta_d[5] - eta[5])]
            DE = [0.0, theta_d_dot - eta_dot[4], eta_d_dot[5] - eta_dot[5]]
            e_z = eta_d[2] - eta[2]
        # per channel: s = de + Lambda clip(e, +/-e_max) (s = clip(e) if first order) and
        # the activations' exponents -((e - c0)^2 + (de - c1)^2) / (2 b^2), one np.exp on
        # the (n_ch, m) batch
        chan = self._chan
        nodes = self._nodes
        S = []
        D = []
        for e, de, c in zip(E, DE, chan, strict=True):
            lo, hi = c[6], c[7]
            ec = e if (e > lo or e != e) else lo
            ec = ec if (ec < hi or ec != ec) else hi
            S.append(ec if c[1] else de + c[2] * ec)
            D.append([-((a := e - c0) * a + (b := de - c1) * b) / dn for c0, c1, dn in nodes])
        Hl = np.exp(np.array(D)).tolist()
        robust = self.robust
        if robust == "sign":
            R = [1.0 if s > 0.0 else (-1.0 if s < 0.0 else (0.0 if s == 0.0 else s))
                 for s in S]
        elif robust == "tanh":
            phi = self.phi
            R = [math.tanh(s / phi) for s in S]  # libm, as robust_shape
        elif robust == "sat":
            phi = self.phi
            R = []
            for s in S:
                x = s / phi
                x = x if (x >= -1.0 or x != x) else -1.0  # np.clip: ties keep x
                R.append(x if (x <= 1.0 or x != x) else 1.0)
        else:  # "none" (validated in __post_init__)
            R = [0.0] * len(S)
        # output limits (as ``bounds``: tau_max, and in auv_6dof the actuators' reach)
        lo = hi = None
        if self._tau_max is not None:
            lo, hi = self._tau_max
        if mode == "auv_6dof":
            alo, ahi = self.alloc.limits_scalar(u)
            if lo is None:
                lo, hi = alo, ahi
            else:
                lo = [a if (a > b or a != a) else b for a, b in zip(lo, alo, strict=True)]
                hi = [a if (a < b or a != a) else b for a, b in zip(hi, ahi, strict=True)]
        freeze = self.freeze_when_saturated
        # per channel: f_hat = sum_j W_ij H_ij (numpy's sum of a short row: sequential
        # from 0.0), tau = sat(f_hat + Kv s + (eps_N + b_d) shape), the weights' row
        # W_i + h Gamma_i H_i s_i (held if tau_i was clipped), the 6-DOF slots
        tau6 = [0.0] * 6
        s6 = [0.0] * 6
        f6 = [0.0] * 6
        rows = []
        for k, (row, hrow, s, r, c) in enumerate(zip(state.W.tolist(), Hl, S, R, chan,
                                                     strict=True)):
            f = 0.0
            for w, x in zip(row, hrow, strict=True):
                f += w * x
            tau = f + c[3] * s + c[4] * r
            held = False
            if lo is not None:
                a, b = lo[k], hi[k]
                y = tau if (tau > a or tau != tau) else a
                y = y if (y < b or y != y) else b
                held = freeze and y != tau
                tau = y
            i = c[0]
            tau6[i], s6[i], f6[i] = tau, s, f
            if held:
                rows.append(row)
            else:
                hg = h * c[5]
                rows.append([w + hg * x * s for w, x in zip(row, hrow, strict=True)])
        W_new = np.array(rows)
        if self.W_max is not None:
            nrm = _frobenius(W_new)
            if nrm > self.W_max:
                W_new = W_new * (self.W_max / nrm)
        filt_new = state.filt.copy()
        if mode == "auv_6dof" and not clipped:
            filt_new[1] += h * e_z
        new = ControllerState(W=W_new, z=state.z.copy(), filt=filt_new, k=state.k + 1)
        rudder = stern = rpm = 0.0
        if mode == "auv_6dof":
            if self.alloc is None:
                raise ValueError("mode 'auv_6dof' needs allocation parameters (config.alloc)")
            rudder, stern, rpm = allocate_scalar(self.alloc, tau6[0], tau6[4], tau6[5], u)
        out = ControllerOutputs(tau=np.array(tau6), rudder=rudder, stern_plane=stern,
                                propeller_rpm=rpm, s=np.array(s6), f_hat=np.array(f6),
                                W_norm=float(_frobenius(state.W)), theta_d=theta_d)
        return new, out

    def _step_arrays(self, state: ControllerState, meas: Measurement, ref: Reference,
                     h: float) -> tuple[ControllerState, ControllerOutputs]:
        """The law on numpy arrays, through the public pieces (any configuration)."""
        sig = channel_signals(self.mode, self.channels, meas, ref, self.depth_loop,
                              state.filt, self.surge_speed)
        s = self.sliding(sig)
        H = self.activations(sig)
        W = state.W
        f_hat = (W * H).sum(axis=1)  # np.sum's reduction, without its dispatch
        tau_raw = f_hat + self.Kv * s + (self.eps_N + self.b_d) * robust_shape(
            self.robust, s, self.phi)
        tau, sat = saturate(tau_raw, *self.bounds(meas, sig.u))
        active = ~sat if self.freeze_when_saturated else np.ones_like(sat)
        W_new = self.advance_weights(W, H, s, h, active)
        new = ControllerState(W=W_new, z=state.z.copy(),
                              filt=advance_filters(self.mode, state.filt, sig, h), k=state.k + 1)
        out = assemble_outputs(self.mode, self.channels, tau, s, f_hat, _frobenius(W),
                               meas, sig, self.alloc)
        return new, out


# -- presets: the paper's values (Sec. 5.1 and 5.2); Gamma = 15 and W(0) = 0 are ours -----

#: Steering, paper Sec. 5.1: 7 nodes, b = 1, Lambda = 2 I, Kv = 100 I, eps_N = 0.75,
#: b_d = 0.25, centres 0.05 [-1.5 .. 1.5] (two equal rows).
PAPER_STEERING = RbfSmc(
    mode="paper_steering", Lambda=2.0, Kv=100.0, eps_N=0.75, b_d=0.25, Gamma=15.0,
    centres=paper_centres(0.05 * np.array([-1.5, -1.0, -0.5, 0.0, 0.5, 1.0, 1.5])),
    widths=1.0, robust="sign", name="PAPER_STEERING")

#: Diving, paper Sec. 5.2: 5 nodes, b = 3, Lambda = 2 I, Kv = 100 I, eps_N = 0.5,
#: b_d = 0.1, centres 0.05 [-1 .. 1] (two equal rows).
PAPER_DIVING = RbfSmc(
    mode="paper_diving", Lambda=2.0, Kv=100.0, eps_N=0.5, b_d=0.1, Gamma=15.0,
    centres=paper_centres(0.05 * np.array([-1.0, -0.5, 0.0, 0.5, 1.0])),
    widths=3.0, robust="sign", name="PAPER_DIVING")

#: Real vehicle (ours, not the paper's): channels surge speed, pitch, heading, on Prestero's
#: 6-DOF REMUS (open-loop unstable in sway-yaw and heave-pitch). Pitch and heading need
#: Kv >= 20 for a stable linearisation about trimmed flight at 1.5 m/s (eigenvalues of the
#: closed loop, docs/controller.md); e_max = 0.2 rad caps the commanded pitch and turn rates
#: at 0.2 rad/s, without which a saturated rudder ends in a spin. tanh boundary layer
#: against chattering fins; the diving network layout.
AUV_6DOF = RbfSmc(
    mode="auv_6dof", Lambda=[1.0, 1.0, 1.0], Kv=[20.0, 30.0, 30.0], eps_N=[0.2, 0.1, 0.1],
    b_d=0.0, Gamma=[2.0, 2.0, 2.0], e_max=[np.inf, 0.2, 0.2],
    centres=paper_centres(0.05 * np.array([-1.0, -0.5, 0.0, 0.5, 1.0])),
    widths=3.0, robust="tanh", phi=0.05, name="AUV_6DOF")

#: auv_6dof retuned for the missions over the survey campaign (issue 14,
#: scenarios/campaigns/survey_rbf_smc_mc.toml): pitch Kv 100 and heading Kv 60 (both 30
#: in the preset), heading e_max 0.1 rad (0.2: the commanded turn rate is capped at
#: Lambda e_max = 0.1 rad/s, a 15 m radius at 1.5 m/s). With the preset, hydrodynamic
#: coefficients 10 % off put the pitch loop of Prestero's unstable hull, behind the sensors'
#: delays, into a growing oscillation against the stern-plane stops (Kv 100 damps it), and
#: full-rate turns at the lawnmower's corners snap the hull into the slow spin (0.3 m/s
#: through the water, ~1 m radius) its fins cannot stop. As FMU parameters:
#: Kv = [-1, -1, -1, -1, 100, 60], e_max = [-1, -1, -1, -1, -1, 0.1] (docs/controller.md).
AUV_6DOF_MISSION = AUV_6DOF.replace(Kv=[20.0, 100.0, 60.0], e_max=[np.inf, 0.2, 0.1],
                                    name="AUV_6DOF_MISSION")

PRESETS = {"paper_steering": PAPER_STEERING, "paper_diving": PAPER_DIVING,
           "auv_6dof": AUV_6DOF}


def preset(mode: str, **overrides) -> RbfSmc:
    """The mode's preset, with overrides (e.g. preset("paper_steering", Gamma=100))."""
    if mode not in PRESETS:
        raise ValueError(f"no RBF-SMC preset for mode {mode!r}; presets: {sorted(PRESETS)}")
    return PRESETS[mode].replace(**overrides) if overrides else PRESETS[mode]
