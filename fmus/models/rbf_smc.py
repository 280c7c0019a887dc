"""RbfSmcController: the paper's adaptive RBF-network sliding-mode controller.

Thin slave over ``controller.rbf_smc``. Every parameter of the law is an FMU
parameter; the value -1 (or "preset", or 0 nodes) means "the mode preset's
value", so a scenario swaps controllers by changing only the FMU, and a user
overrides exactly what they name. Presets: controller.rbf_smc.PRESETS.
"""

from __future__ import annotations

import numpy as np

from remus_cosim.controller.rbf import RBF_INPUTS, paper_centres
from remus_cosim.controller.rbf_smc import LEAKAGES, PRESETS, ROBUST_TERMS, RbfSmc

from ..base import ParameterProblem
from ..ports import ETA_LABELS, Port, vector
from .controller_base import (
    CONTROLLER_COMMON_PARAMETERS,
    CONTROLLER_IO,
    E_MAX_PORTS,
    MODE_TEXT,
    MODES,
    ControllerSlave,
    per_dof,
)

PRESET = -1.0


def _preset_text(attr: str) -> str:
    parts = []
    for mode, p in PRESETS.items():
        v = np.atleast_1d(getattr(p, attr))
        shown = f"{v[0]:g}" if np.all(v == v[0]) else "[" + ", ".join(f"{x:g}" for x in v) + "]"
        parts.append(f"{mode} {shown}")
    return "; ".join(parts)


def _gain(base: str, unit: str, what: str) -> tuple[Port, ...]:
    return vector(base, "parameter", ETA_LABELS, unit,
                  f"{what}; -1: the mode preset ({_preset_text(base)})", start=PRESET, min=PRESET)


def _spans() -> str:
    return "; ".join(f"{m} {np.max(np.abs(p.centres)):g}" for m, p in PRESETS.items())


class RbfSmcController(ControllerSlave):
    MODEL_DESCRIPTION = ("Adaptive RBF neural-network sliding-mode controller (the paper's "
                         "law): tau = f_hat + Kv s - v, dW/dt = Gamma h s^T")
    DOC_EQUATIONS = """
<p>Per channel i (paper Sec. 4, sign of s as in eq. 17):
<code>e = eta_d - eta</code>, <code>s = de + Lambda e</code> (with e_max:
<code>s = de + Lambda clip(e, +/-e_max)</code>),
<code>h_j = exp(-||x - c_j||^2 / (2 b_j^2))</code> with <code>x = [e_i, de_i]</code>,
<code>f_hat = W^T h</code>, <code>tau = f_hat + Kv s - v</code>,
<code>v = -(eps_N + b_d) sgn(s)</code> (or sat(s/phi), tanh(s/phi)),
<code>dW/dt = Gamma h s</code> (optionally with sigma- or e-modification leakage and
the projection ||W|| &lt;= W_max). Sampled data: outputs at t from W_k and the inputs at t,
then W integrated exactly over the step with h and s held.</p>
<p>Centres: both rows <code>linspace(-centre_span, centre_span, n_nodes)</code>
(the paper's layout). auv_6dof: surge speed (first order, s = u_d - u), pitch from the
depth outer loop, heading; tau allocated to propeller rpm, stern plane and rudder.</p>
"""
    PORTS = (
        *CONTROLLER_IO,
        Port("mode", "parameter", f"Channels and preset: {MODE_TEXT}", type="Integer",
             start="paper_steering", choices=MODES),
        *_gain("Lambda", "1/s", "Sliding-surface slope Lambda of the channel in this slot"),
        *_gain("Kv", "1", "Gain Kv on s (N s/m or N m s/rad)"),
        *_gain("eps_N", "1", "Bound eps_N of the network approximation error (N or N m)"),
        *_gain("b_d", "1", "Bound b_d of the disturbance (N or N m)"),
        *_gain("Gamma", "1", "Adaptation gain Gamma"),
        Port("n_nodes", "parameter", "Hidden nodes per channel network; 0: the mode preset "
             f"({'; '.join(f'{m} {p.n_nodes}' for m, p in PRESETS.items())})",
             type="Integer", start=0, min=0, max=1000),
        Port("centre_span", "parameter", "Centres at linspace(-span, span, n_nodes) in both "
             f"rows; -1: the mode preset ({_spans()})", unit="1", start=PRESET, min=PRESET),
        Port("widths", "parameter", "Gaussian width b of every node; -1: the mode preset "
             f"({_preset_text('widths')})", unit="1", start=PRESET, min=PRESET),
        Port("rbf_input", "parameter", 'Network input per channel: "e_de" = [e_i, de_i] '
             '(paper Sec. 3.2, the presets), "full" = [e_i, de_i, eta_d_i, deta_d_i, '
             'ddeta_d_i] / rbf_input_scale (paper Sec. 4); centres then get 5 equal rows',
             type="Integer", start="e_de", choices=RBF_INPUTS),
        *vector("rbf_input_scale", "parameter",
                ("e", "de", "eta_d", "eta_d_dot", "eta_d_ddot"), "1",
                'Divisor of each network input with rbf_input = "full" (e.g. the reference '
                "amplitudes)", start=1.0, min=0.0),
        Port("robust", "parameter", "Robust term shape (preset: the mode preset's)",
             type="Integer", start="preset", choices=("preset", *ROBUST_TERMS)),
        Port("phi", "parameter", "Boundary-layer width of sat/tanh (units of s); -1: preset",
             unit="1", start=PRESET, min=PRESET),
        Port("leakage", "parameter", "Weight leakage (preset: the mode preset's)",
             type="Integer", start="preset", choices=("preset", *LEAKAGES)),
        Port("sigma", "parameter", "Leakage rate sigma (with leakage sigma or e)", unit="1",
             start=0.0, min=0.0),
        Port("W_max", "parameter", "Projection bound on ||W||_F; 0: none", unit="1", start=0.0,
             min=0.0),
        Port("W0", "parameter", "Initial value of every weight", unit="1", start=0.0),
        *E_MAX_PORTS,
        *CONTROLLER_COMMON_PARAMETERS,
    )

    def make_controller(self) -> RbfSmc:
        v = self.v
        mode = self.item("mode")
        base = PRESETS[mode]
        ch = self.channels()
        kw = {k: per_dof(self.vec(k), ch, getattr(base, k), k)
              for k in ("Lambda", "Kv", "eps_N", "b_d", "Gamma")}
        n = v["n_nodes"] or base.n_nodes
        span = float(np.max(np.abs(base.centres))) if v["centre_span"] == PRESET \
            else v["centre_span"]
        if v["centre_span"] < 0 and v["centre_span"] != PRESET:
            raise ParameterProblem(f"parameter centre_span = {v['centre_span']!r} is negative")
        full = self.item("rbf_input") == "full"
        rows = 5 if full else 2
        if v["n_nodes"] == 0 and v["centre_span"] == PRESET and not full:
            kw["centres"] = base.centres  # exactly the preset's
        elif n > 1:
            kw["centres"] = paper_centres(np.linspace(-span, span, n), rows)
        else:
            kw["centres"] = paper_centres(np.zeros(1), rows)
        kw["rbf_input"] = self.item("rbf_input")
        if full:
            scale = self.vec("rbf_input_scale")
            if np.any(scale <= 0):
                raise ParameterProblem(f"parameter rbf_input_scale = {scale.tolist()} must be "
                                       "positive")
            kw["rbf_input_scale"] = scale
        if v["widths"] != PRESET:
            kw["widths"] = v["widths"]
        elif n == base.n_nodes:
            kw["widths"] = base.widths
        else:  # the presets use one width for every node
            kw["widths"] = float(np.atleast_1d(base.widths)[0])
        robust, leakage = self.item("robust"), self.item("leakage")
        kw["robust"] = base.robust if robust == "preset" else robust
        kw["phi"] = base.phi if v["phi"] == PRESET else v["phi"]
        kw["leakage"] = base.leakage if leakage == "preset" else leakage
        kw["sigma"] = v["sigma"]
        kw["W_max"] = v["W_max"] or None
        kw["W0"] = v["W0"]
        kw["e_max"] = self.e_max(base.e_max)
        kw.update(self.common_options())
        if kw["tau_max"] is None:
            kw["tau_max"] = base.tau_max
        return base.replace(**kw)
