"""RbfSmcController: the native kind (C) gives the python kind's numbers, option by option.

Both kinds are built once into a temporary folder and driven side by side through fmpy with
the same parameters and the same inputs: the controller inputs of real closed-loop runs of
shipped scenarios (the plant's and the reference's outputs, recorded by the python kind) and a
few off-nominal sequences. Every output must agree at every step within 1e-9 relative (an
absolute floor of 1e-12 for values near 0), for every mode preset, every item of every choice
parameter and every option of the law. On a machine where numpy's exp of an array is libm's
and its dot product is OpenBLAS's Haswell/Zen kernel (both checked here) the two kinds agree
bit for bit, which is what catches a summation done in another order.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from remus_cosim.fmus.build import build_fmu
from remus_cosim.fmus.native.build import build_native_fmu
from remus_cosim.fmus.testing import Instance, cleanup_extracted
from remus_cosim.runner.master import master_for
from remus_cosim.scenarios import SHIPPED_DIR
from remus_cosim.scenarios.schema import load_scenario

pytestmark = pytest.mark.fmu

MODEL = "RbfSmcController"
RTOL, FLOOR = 1e-9, 1e-12
H = 0.01
INPUTS = ("eta", "eta_dot", "nu", "eta_d", "eta_d_dot", "eta_d_ddot", "u_d", "u_water")
# controller input <- the output that feeds it in the recorded run (u_water: the plant's,
# used by surge_speed = water)
SOURCES = {"eta": "plant.eta", "eta_dot": "plant.eta_dot", "nu": "plant.nu",
           "eta_d": "reference.eta_d", "eta_d_dot": "reference.eta_d_dot",
           "eta_d_ddot": "reference.eta_d_ddot", "u_d": "reference.u_d",
           "u_water": "plant.u_water"}
# shipped scenario -> simulated seconds recorded: the paper runs' transients, the 6-DOF run
# past its depth and heading steps at 10 s
RECORDED = {"paper_steering": 8.0, "paper_diving": 8.0, "remus6dof_depth_heading": 13.0}


@pytest.fixture(scope="module")
def kinds(tmp_path_factory):
    py = tmp_path_factory.mktemp("rbf_python")
    for m in (MODEL, "RemusPlant", "Reference"):
        build_fmu(m, py)
    nat = tmp_path_factory.mktemp("rbf_native")
    build_native_fmu(MODEL, nat)
    yield {"python": py / f"{MODEL}.fmu", "native": nat / f"{MODEL}.fmu", "python_dir": py}
    cleanup_extracted()


def _record(name: str, stop: float, fmu_dir, tmp) -> np.ndarray:
    """The controller's inputs at every step of the python kind's run: (n_steps, 38)."""
    base = load_scenario(SHIPPED_DIR / f"{name}.toml", bind=False)
    present = set(base.components)
    wanted = [src for src in SOURCES.values() if src.split(".")[0] in present]
    ext = tmp / f"record_{name}.toml"
    ext.write_text(f'extends = "{(SHIPPED_DIR / f"{name}.toml").as_posix()}"\n'
                   f"[simulation]\nstop = {stop}\n[outputs]\nvariables = {wanted!r}\n"
                   .replace("'", '"'))
    master, fmus = master_for(load_scenario(ext, fmu_dir=fmu_dir))
    try:
        res = master.run(catch_signals=False)
    finally:
        fmus.close()
    assert res.status == "completed", res.message
    cols = []
    for port, src in SOURCES.items():
        n = 1 if port in ("u_d", "u_water") else 6
        for i in range(n):
            col = src if n == 1 else f"{src}[{i + 1}]"
            cols.append(res.column(col) if col in res.columns else np.zeros(res.n_rows))
    return np.column_stack(cols)[:-1]  # the last row is the state after the last step


@pytest.fixture(scope="module")
def recordings(kinds, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rbf_records")
    return {name: _record(name, stop, kinds["python_dir"], tmp)
            for name, stop in RECORDED.items()}


def _named(u: np.ndarray) -> dict:
    """One row of inputs (38 numbers, INPUTS order) by port name."""
    out, i = {}, 0
    for b in INPUTS:
        n = 1 if b in ("u_d", "u_water") else 6
        out[b] = float(u[i]) if n == 1 else u[i:i + n].tolist()
        i += n
    return out


class Pair:
    """The two kinds of the FMU with the same start values, stepped with the same inputs."""

    def __init__(self, kinds, params: dict, u0: np.ndarray | None = None):
        start = dict(params)
        if u0 is not None:  # the inputs of the initial outputs
            start.update(_named(u0))
        self.fmus = [Instance(kinds[k], name=k, initialize=False) for k in ("python", "native")]
        for f in self.fmus:
            f.initialize(start)
        v = self.fmus[0].vars
        self.in_vrs = [v[n].valueReference for b in INPUTS for n in self.fmus[0].names(b)]
        self.out_names = [n for n, x in v.items() if x.causality == "output"]
        self.out_vrs = [v[n].valueReference for n in self.out_names]

    def outputs(self) -> tuple[np.ndarray, np.ndarray]:
        py, nat = (np.array(f.slave.getReal(self.out_vrs)) for f in self.fmus)
        return py, nat

    def step(self, u: np.ndarray, t: float) -> tuple[int, int]:
        """Both kinds one step from t with inputs u; their statuses (0 ok, 2 discard)."""
        rc = []
        for f in self.fmus:
            f.slave.setReal(self.in_vrs, u.tolist())
            try:
                f.slave.doStep(t, H)
                rc.append(0)
            except FMICallException as e:
                rc.append(e.status)
        return rc[0], rc[1]

    def free(self):
        for f in self.fmus:
            f.free()


def _worst(py: np.ndarray, nat: np.ndarray) -> float:
    """The largest error relative to max(|python|, FLOOR / RTOL): <= RTOL passes."""
    err = np.abs(nat - py) / np.maximum(np.abs(py), FLOOR / RTOL)
    err[nat == py] = 0.0  # equal infinities too
    return float(np.max(err))


def drive(kinds, params: dict, inputs: np.ndarray, steps: int | None = None) -> float:
    """Set up both kinds with params, step them through inputs; the worst error of any
    output at any step (the initial outputs included). Both must accept every step."""
    pair = Pair(kinds, params, inputs[0])
    try:
        worst = _worst(*pair.outputs())  # the initial outputs
        t = 0.0
        for k, u in enumerate(inputs[:steps]):
            rc = pair.step(u, t)
            assert rc == (0, 0), (k, rc, pair.fmus[0].log_text(), pair.fmus[1].log_text())
            py, nat = pair.outputs()
            w = _worst(py, nat)
            if w > RTOL:
                j = int(np.argmax(np.abs(nat - py)))
                raise AssertionError(f"step {k} (t = {t:.2f}): {pair.out_names[j]} python "
                                     f"{py[j]!r} native {nat[j]!r} ({params})")
            worst = max(worst, w)
            t = round(t + H, 9)
        return worst
    finally:
        pair.free()


# (recording, parameters): each mode preset, each item of each choice parameter, each option
CASES = [
    ("paper_steering", {"mode": "paper_steering"}),
    ("paper_diving", {"mode": "paper_diving"}),
    ("remus6dof_depth_heading", {"mode": "auv_6dof"}),
    # the network: preset centres vs linspace, numpy's sums of 8 and more, the largest net
    ("paper_steering", {"mode": "paper_steering", "n_nodes": 7}),
    ("paper_steering", {"mode": "paper_steering", "n_nodes": 1}),
    ("paper_steering", {"mode": "paper_steering", "n_nodes": 20, "centre_span": 0.5}),
    ("paper_diving", {"mode": "paper_diving", "n_nodes": 300, "centre_span": 2.0}),
    ("remus6dof_depth_heading", {"mode": "auv_6dof", "n_nodes": 1000, "centre_span": 1.0}),
    ("paper_diving", {"mode": "paper_diving", "n_nodes": 3, "centre_span": 0.0}),
    ("paper_steering", {"mode": "paper_steering", "widths": 0.3}),
    ("paper_steering", {"mode": "paper_steering", "rbf_input": "e_de", "n_nodes": 9}),
    ("paper_steering", {"mode": "paper_steering", "rbf_input": "full"}),
    ("remus6dof_depth_heading", {"mode": "auv_6dof", "rbf_input": "full", "n_nodes": 11,
                                 "rbf_input_scale": [0.5, 2.0, 10.0, 0.3, 4.0]}),
    # the robust term
    ("paper_steering", {"mode": "paper_steering", "robust": "sign"}),
    ("paper_steering", {"mode": "paper_steering", "robust": "sat", "phi": 0.5}),
    ("paper_diving", {"mode": "paper_diving", "robust": "tanh"}),
    ("paper_steering", {"mode": "paper_steering", "robust": "none"}),
    ("remus6dof_depth_heading", {"mode": "auv_6dof", "robust": "preset", "phi": 0.2}),
    ("remus6dof_depth_heading", {"mode": "auv_6dof", "robust": "sat"}),
    # adaptation: leakage (e-modification, sigma-modification, a rate below the series
    # branch's 1e-8), projection onto ||W|| <= W_max over more than 16 weights, W0
    ("paper_steering", {"mode": "paper_steering", "leakage": "none", "W0": 0.3}),
    ("paper_steering", {"mode": "paper_steering", "leakage": "sigma", "sigma": 0.1}),
    ("paper_diving", {"mode": "paper_diving", "leakage": "e", "sigma": 0.5, "n_nodes": 12}),
    ("paper_steering", {"mode": "paper_steering", "leakage": "sigma", "sigma": 1e-9}),
    ("paper_steering", {"mode": "paper_steering", "leakage": "preset", "W_max": 0.5}),
    ("paper_diving", {"mode": "paper_diving", "W_max": 0.05, "n_nodes": 40}),
    # gains per DOF (-1 keeps the preset), e_max, tau_max with and without the freeze
    ("paper_steering", {"mode": "paper_steering", "Lambda": [0.5, 3.0, -1, -1, -1, -1],
                        "Kv": [10.0, -1, -1, -1, -1, -1], "Gamma": [-1, 100.0, -1, -1, -1, -1],
                        "eps_N": [0.0, -1, -1, -1, -1, -1], "b_d": [-1, 1.0, -1, -1, -1, -1]}),
    ("remus6dof_depth_heading", {"mode": "auv_6dof", "Lambda": [0.7, -1, -1, -1, 1.5, 0.3],
                                 "Kv": [-1, -1, -1, -1, 100.0, 60.0], "Gamma": [3, 0, 0, 0, 50, 0],
                                 "e_max": [-1, -1, -1, -1, 0.0, 0.1]}),
    ("paper_steering", {"mode": "paper_steering", "e_max": [0.5, 0.3, -1, -1, -1, -1]}),
    ("paper_steering", {"mode": "paper_steering", "tau_max": [50.0, 10.0, 0, 0, 0, 0]}),
    ("paper_steering", {"mode": "paper_steering", "tau_max": [0, 10.0, 0, 0, 0, 0],
                        "freeze_when_saturated": False}),
    ("remus6dof_depth_heading", {"mode": "auv_6dof", "tau_max": [2.0, 0, 0, 0, 0.5, 0]}),
    # the shared front end: surge speed, the depth loop, the allocation
    ("remus6dof_depth_heading", {"mode": "auv_6dof", "surge_speed": "ground"}),
    ("remus6dof_depth_heading", {"mode": "auv_6dof", "surge_speed": "water"}),
    ("remus6dof_depth_heading", {"mode": "auv_6dof", "depth_lookahead": 2.0,
                                 "depth_theta_max": 0.1, "depth_ki": 0.5}),
    ("remus6dof_depth_heading", {"mode": "auv_6dof", "alloc_fin_limit": 0.1,
                                 "alloc_u_min": 1.6, "alloc_rpm_max": 1200.0}),
]


def _id(case) -> str:
    rec, p = case
    rest = ",".join(f"{k}={v}" for k, v in p.items() if k != "mode")
    return f"{p['mode']}:{rest or 'preset'}"


@pytest.mark.parametrize("case", CASES, ids=[_id(c) for c in CASES])
def test_native_kind_gives_the_python_kinds_outputs(kinds, recordings, case):
    rec, params = case
    assert drive(kinds, params, recordings[rec]) <= RTOL


def test_off_nominal_inputs(kinds):
    """Inputs no closed loop gives: steps in every input, large errors that clip theta_d
    and saturate every actuator, the heading across +/-pi, a reversed surge speed."""
    rng = np.random.default_rng(7)
    n = 400
    u = np.zeros((n, 38))
    u[:, 0:6] = np.repeat(rng.normal(0, 20, (8, 6)), n // 8, axis=0)  # eta in steps
    u[:, 5] = np.linspace(-7.0, 7.0, n)  # psi through +/-pi twice
    u[:, 6:18] = rng.normal(0, 2, (n, 12))  # eta_dot, nu
    u[:, 12] = np.linspace(2.0, -1.0, n)  # u from 2 m/s to reversing
    u[:, 18:36] = np.repeat(rng.normal(0, 30, (4, 18)), n // 4, axis=0)
    u[:, 36] = 1.5
    u[:, 37] = np.linspace(-0.5, 2.5, n)  # u_water
    for params in ({"mode": "auv_6dof"}, {"mode": "auv_6dof", "surge_speed": "water",
                                          "robust": "sign", "W_max": 2.0},
                   {"mode": "paper_steering", "rbf_input": "full", "leakage": "e",
                    "sigma": 0.2}, {"mode": "paper_diving", "tau_max": [0, 0, 5.0, 0, 1.0, 0]}):
        assert drive(kinds, params, u) <= RTOL


def _probe_numpy_is_libm_and_haswell_dot() -> str | None:
    """None if numpy's exp of an array is libm's and its dot product sums in OpenBLAS's
    Haswell/Zen order here (what the native kind writes out); else why not."""
    rng = np.random.default_rng(1)
    x = -rng.exponential(5.0, 4096)
    if not all(a == math.exp(b) for a, b in zip(np.exp(x).tolist(), x.tolist(), strict=True)):
        return "numpy's exp of an array is not libm's on this machine (AVX-512 numpy)"
    libm = ctypes.CDLL(None)  # fma of the C library (Python 3.11 has no math.fma)
    libm.fma.restype = ctypes.c_double
    libm.fma.argtypes = [ctypes.c_double] * 3
    for n in (16, 48, 100):
        w = rng.normal(size=n)
        acc = [[0.0] * 4 for _ in range(4)]
        for i in range(0, n - n % 16, 16):
            for k in range(4):
                for m in range(4):
                    acc[k][m] = libm.fma(w[i + 4 * k + m], w[i + 4 * k + m], acc[k][m])
        t = [[a[0] + a[2], a[1] + a[3]] for a in acc]
        d = ((t[0][0] + t[1][0]) + (t[2][0] + t[3][0])) + ((t[0][1] + t[1][1])
                                                            + (t[2][1] + t[3][1]))
        for i in range(n - n % 16, n):
            d += w[i] * w[i]
        if d != w.dot(w):
            return "numpy's dot product is not OpenBLAS's Haswell/Zen kernel on this machine"
    return None


@pytest.mark.parametrize("case", [
    ("paper_steering", {"mode": "paper_steering", "n_nodes": 20, "centre_span": 0.5}),
    ("paper_diving", {"mode": "paper_diving", "n_nodes": 300, "centre_span": 2.0,
                      "W_max": 0.3}),
    ("remus6dof_depth_heading", {"mode": "auv_6dof", "n_nodes": 40, "W_max": 0.2}),
], ids=["pairwise_sum_of_20", "halves_of_300_and_projection", "auv_projection_of_120"])
def test_the_kinds_agree_bit_for_bit(kinds, recordings, case):
    """numpy sums a row of 8 or more entries in 8 partial sums (split in halves past 128) and
    OpenBLAS the squares of the weights in 16 fused lanes: a plain loop is off in the last
    bits, within the tolerance of the test above, but not equal."""
    why = _probe_numpy_is_libm_and_haswell_dot()
    if why:
        pytest.skip(why)
    rec, params = case
    assert drive(kinds, params, recordings[rec], steps=600) == 0.0


# (bad parameters, words of the native kind's message, None: the python kind's message is the
# same, else words of the python kind's)
BAD = [
    ({"Lambda": [-0.5, -1, -1, -1, -1, -1]}, "parameter Lambda[1] = -0.5 is negative", None),
    ({"Gamma": [-1, -0.25, -1, -1, -1, -1]}, "parameter Gamma[2] = -0.25 is negative", None),
    ({"centre_span": -0.5}, "parameter centre_span = -0.5 is negative", None),
    ({"rbf_input": "full", "rbf_input_scale": [1, 0, 1, 1, 1]},
     "parameter rbf_input_scale = [1.0, 0.0, 1.0, 1.0, 1.0] must be positive", None),
    ({"e_max": [-0.5, -1, -1, -1, -1, -1]}, "parameter e_max[1] = -0.5 is negative", None),
    ({"alloc_N_uudr": 1.0}, "N_uudr < 0", None),
    ({"depth_lookahead": 0.0}, "DepthToPitch.lookahead must be a positive number", None),
    ({"robust": "sat", "phi": 0.0}, "phi must be positive for robust='sat', got 0.0", None),
    ({"leakage": "e", "sigma": 0.0}, "sigma must be positive with leakage='e'", None),
    # the python kind words these with the library's arrays (numpy's formatting); the native
    # kind names the parameter and its value
    ({"Lambda": [-1, 0.0, -1, -1, -1, -1]}, "parameter Lambda[2] = 0.0: Lambda must be "
     "positive", "Lambda must be positive, got [2. 0.]"),
    ({"widths": 0.0}, "parameter widths = 0.0: widths must be positive",
     "widths must be positive"),
    ({"centre_span": 1e308, "n_nodes": 3}, "parameter centre_span = 1e+308: centres must be "
     "finite", "centres must be finite"),
    # the framework's check of the port table's max (both kinds)
    ({"n_nodes": 1001}, "parameter n_nodes = 1001", None),
]


def _failure(f: Instance) -> list[str]:
    return [m for _, _, m in f.messages if "initialization failed" in m]


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning",
                            "ignore:invalid value encountered:RuntimeWarning")
@pytest.mark.parametrize("bad,words,py_words", BAD, ids=[w[:40] for _, w, _ in BAD])
def test_parameter_problems_are_refused_at_exit_initialization(kinds, bad, words, py_words):
    """The native kind refuses with fmi2Error and its message; the python kind logs its own
    (pythonfmu returns fmi2OK from there); both show NaN outputs."""
    got = {}
    for kind in ("python", "native"):
        f = Instance(kinds[kind], name="controller", initialize=False)
        try:
            f.slave.setupExperiment(startTime=0.0)
            f.set(mode="paper_steering", **bad)
            f.slave.enterInitializationMode()
            try:
                f.slave.exitInitializationMode()
                refused = False
            except FMICallException:
                refused = True
            assert refused or kind == "python"
            assert np.isnan(f.get("tau")).all() and math.isnan(f.get("W_norm"))
            got[kind] = _failure(f)
            # the refusal holds: a step is refused too
            with pytest.raises(FMICallException):
                f.slave.doStep(0.0, H)
        finally:
            f.free()
    assert len(got["native"]) == 1 and words in got["native"][0], got
    assert len(got["python"]) == 1, got
    if py_words is None:
        assert got["native"] == got["python"]
    else:
        assert py_words in got["python"][0], got


def test_a_diverged_step_is_discarded_and_changes_nothing(kinds, recordings):
    """An error so large that s overflows: both kinds discard the step with the same
    message; the state is as before, so the next steps agree with an undisturbed run."""
    rec = recordings["paper_steering"]
    pair = Pair(kinds, {"mode": "paper_steering"})
    ref = Pair(kinds, {"mode": "paper_steering"})
    try:
        t = 0.0
        for k in range(50):
            assert pair.step(rec[k], t) == (0, 0) and ref.step(rec[k], t) == (0, 0)
            t = round(t + H, 9)
        huge = rec[50].copy()
        huge[18] = 1e308  # eta_d[1]
        huge[24] = 1e308  # eta_d_dot[1]: de + Lambda e overflows
        before = pair.outputs()
        assert pair.step(huge, t) == (2, 2)  # fmi2Discard
        for f in pair.fmus:
            assert "non-finite" in f.log_text() and "discarded" in f.log_text(), f.log_text()
        after = pair.outputs()
        np.testing.assert_array_equal(after[0], before[0])
        np.testing.assert_array_equal(after[1], before[1])
        for k in range(50, 150):
            assert pair.step(rec[k], t) == (0, 0) and ref.step(rec[k], t) == (0, 0)
            t = round(t + H, 9)
            py, nat = pair.outputs()
            assert _worst(py, nat) <= RTOL
            np.testing.assert_array_equal(nat, ref.outputs()[1])
    finally:
        pair.free()
        ref.free()


def test_fmu_state_holds_the_weights(kinds, recordings):
    """fmi2GetFMUstate / fmi2SetFMUstate of the native kind restore the weights and the depth
    integral: repeating steps from a saved state gives the same outputs."""
    rec = recordings["remus6dof_depth_heading"]
    f = Instance(kinds["native"], name="native", initialize=False)
    try:
        f.initialize({"mode": "auv_6dof", "n_nodes": 1000})
        vrs = [f.vars[n].valueReference for b in INPUTS for n in f.names(b)]
        outs = [v.valueReference for v in f.vars.values() if v.causality == "output"]
        t = 0.0
        for k in range(100):
            f.slave.setReal(vrs, rec[k].tolist())
            f.slave.doStep(t, H)
            t = round(t + H, 9)
        state = f.slave.getFMUstate()
        blob = f.slave.serializeFMUstate(state)
        first = []
        for k in range(100, 200):
            f.slave.setReal(vrs, rec[k].tolist())
            f.slave.doStep(round(t + (k - 100) * H, 9), H)
            first.append(f.slave.getReal(outs))
        f.slave.setFMUstate(f.slave.deSerializeFMUstate(blob))
        again = []
        for k in range(100, 200):
            f.slave.setReal(vrs, rec[k].tolist())
            f.slave.doStep(round(t + (k - 100) * H, 9), H)
            again.append(f.slave.getReal(outs))
        assert np.array_equal(np.array(first), np.array(again))
        assert np.array(first)[-1, 19] != 0.0  # W_norm: the weights did adapt
        f.slave.freeFMUstate(state)
    finally:
        f.free()
