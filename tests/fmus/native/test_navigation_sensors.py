"""The native NavigationSensors FMU gives the python kind's numbers, step by step.

Both kinds are built once into a temporary folder and driven side by side through fmpy with
the same parameters and inputs: the true eta, nu of a closed-loop run of the shipped
remus6dof_depth_heading scenario (its committed reference result, 1 s rows, interpolated to
the communication steps) and off-nominal sequences. Every output must agree within 1e-9
relative (absolute floor 1e-12 for values near 0) at every step, for every channel's
enabled switch, dead reckoning with and without fixes, sample periods shorter and longer than
the step, zero and long latencies, dropout 0 and 1, uneven steps, a late start, every seed
range; parameter errors are refused by both at fmi2ExitInitializationMode naming the
parameter; a non-finite input step is discarded by both and changes nothing; a saved FMU
state continues identically.
"""

from __future__ import annotations

import csv
import math
import shutil

import numpy as np
import pytest
from fmpy import read_model_description

from remus_cosim.fmus.build import build_fmu
from remus_cosim.fmus.models.navigation_sensors import NavigationSensors as Slave
from remus_cosim.fmus.native.build import build_native_fmu, compiler_available
from remus_cosim.fmus.testing import Instance, cleanup_extracted, free_all
from remus_cosim.scenarios import SHIPPED_DIR

pytestmark = pytest.mark.fmu

MODEL = "NavigationSensors"
RTOL = 1e-9
ABS_FLOOR = 1e-12  # values near 0: noise on a zero true value
OK, DISCARD, ERROR = 0, 2, 3
CHANNELS = ("depth", "attitude", "heading", "gyro", "dvl", "fix", "water_speed")
REFERENCE = SHIPPED_DIR / "reference" / "remus6dof_depth_heading.csv"


@pytest.fixture(scope="module")
def nav_sensors_fmus(tmp_path_factory):
    """{"python": path, "native": path} of NavigationSensors, built once for this module."""
    if compiler_available() is None:
        cc = None
    elif shutil.which("gcc"):
        cc = "gcc"
    else:
        pytest.skip(f"no C compiler: {compiler_available()}, and no gcc")
    out = tmp_path_factory.mktemp("nav_sensors")
    paths = {"python": build_fmu(MODEL, out / "python"),
             "native": build_native_fmu(MODEL, out / "native", cc=cc)}
    yield paths
    cleanup_extracted()


class Pair:
    """One instance of each kind, stepped together; inputs and outputs by value reference."""

    def __init__(self, fmus, params, start_time=0.0, initialize=True, name="nav"):
        self.kinds = {k: Instance(p, name=f"{name}_{k}", start_values=params,
                                  start_time=start_time, initialize=initialize)
                      for k, p in fmus.items()}
        inst = self.kinds["native"]
        self.out_names = [v.name for v in inst.md.modelVariables if v.causality == "output"]
        self.out_vrs = [inst.vars[n].valueReference for n in self.out_names]
        self.in_vrs = [inst.vars[n].valueReference for n in
                       [*(f"eta_true[{i}]" for i in range(1, 7)),
                        *(f"nu_true[{i}]" for i in range(1, 7)), "u_water_true"]]
        self.t = start_time

    def outputs(self) -> dict[str, np.ndarray]:
        return {k: np.array(i.slave.getReal(self.out_vrs)) for k, i in self.kinds.items()}

    def step(self, truth, h) -> dict[str, int]:
        status = {}
        for k, inst in self.kinds.items():
            inst.slave.setReal(self.in_vrs, [float(x) for x in truth])
            status[k] = inst.slave._functions["fmi2DoStep"](inst.slave.component, self.t, h, 1)
        return status

    def check(self, where: str) -> np.ndarray:
        o = self.outputs()
        a, b = o["native"], o["python"]
        err = np.abs(a - b)
        bad = ~(err <= RTOL * np.abs(b) + ABS_FLOOR)
        if bad.any():
            j = int(np.flatnonzero(bad)[0])
            pytest.fail(f"{where}: {int(bad.sum())} outputs differ, first "
                        f"{self.out_names[j]}: native {a[j]!r}, python {b[j]!r}")
        return b

    def run(self, truths, steps) -> np.ndarray:
        """Step through (truth, h) pairs, comparing after each; the python kind's outputs."""
        rows = [self.check("initial outputs")]
        for k, (truth, h) in enumerate(zip(truths, steps, strict=True)):
            status = self.step(truth, h)
            assert status == {"python": OK, "native": OK}, (k, status, self.log())
            self.t += h
            rows.append(self.check(f"step {k} (t = {self.t:.3f})"))
        return np.array(rows)

    def log(self) -> dict[str, str]:
        return {k: i.log_text() for k, i in self.kinds.items()}

    def free(self):
        free_all(self.kinds.values())


def reference_truth(h: float, stop: float, start: float = 0.0) -> np.ndarray:
    """eta, nu and u_water (= u: no current in that scenario) at start + k h, k < stop / h."""
    with REFERENCE.open() as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r["time"]) for r in rows])
    cols = [f"plant.eta[{i}]" for i in range(1, 7)] + [f"plant.nu[{i}]" for i in range(1, 7)]
    data = np.array([[float(r[c]) for c in cols] for r in rows])
    tk = start + h * np.arange(int(round(stop / h)))
    out = np.column_stack([np.interp(tk, t, data[:, j]) for j in range(12)])
    return np.column_stack([out, out[:, 6]])


def drive(fmus, params, truths, steps, start_time=0.0):
    pair = Pair(fmus, params, start_time=start_time)
    try:
        return pair, pair.run(truths, steps)
    finally:
        pair.free()


def column(pair: Pair, name: str) -> int:
    return pair.out_names.index(name)


def test_remus100_defaults_on_a_closed_loop_run(nav_sensors_fmus):
    """The shipped scenario's sensors: REMUS-100 defaults, seed 1, 60 s at h = 0.01."""
    truth = reference_truth(0.01, 60.0)
    pair, out = drive(nav_sensors_fmus, {"seed": 1}, truth, [0.01] * len(truth))
    # the measurement is not the truth: noise, dropouts, latency and drift are in play
    depth = out[1:, column(pair, "eta[3]")]
    assert np.abs(depth - truth[:, 2]).max() > 0.01
    x_err = out[-1, column(pair, "eta[1]")] - truth[-1, 0]
    assert x_err != 0.0  # the dead-reckoned position drifts


CASES = {
    # dead reckoning reset by fixes, a fix lost now and then, half a second late
    "fixes_reset_dead_reckoning": ({"fix_enabled": True, "fix_period": 2.0, "fix_latency": 0.5,
                                    "fix_dropout": 0.3, "seed": 3}, 0.05, 60.0),
    # the position is the held fix
    "fix_without_dead_reckoning": ({"dead_reckoning": False, "fix_enabled": True,
                                    "fix_period": 1.0, "fix_latency": 0.25, "seed": 7},
                                   0.05, 40.0),
    # the position is the true one
    "true_position_without_dead_reckoning": ({"dead_reckoning": False, "seed": 0}, 0.05, 20.0),
    "every_channel_ideal": ({f"{c}_enabled": False for c in CHANNELS}, 0.05, 10.0),
    "depth_gyro_water_speed_ideal": ({"depth_enabled": False, "gyro_enabled": False,
                                      "water_speed_enabled": False, "seed": 11}, 0.05, 20.0),
    "attitude_heading_dvl_ideal": ({"attitude_enabled": False, "heading_enabled": False,
                                    "dvl_enabled": False, "fix_enabled": True, "seed": 12},
                                   0.05, 40.0),
    # every step sampled, latencies off the step grid, walks and biases large, lossy
    "every_step_sampling_late_lossy": (
        {**{f"{c}_period": 0.0 for c in CHANNELS},
         **{f"{c}_latency": 0.03 for c in CHANNELS},
         **{f"{c}_dropout": 0.5 for c in CHANNELS},
         **{f"{c}_bias_walk": 2.0 for c in CHANNELS},
         **{f"{c}_bias": -0.3 for c in CHANNELS},
         "fix_enabled": True, "seed": 2147483647}, 0.01, 10.0),
    # samples more often than steps; a channel that never delivers, one that always does
    "periods_shorter_than_the_step": ({**{f"{c}_period": 0.003 for c in CHANNELS},
                                       "depth_dropout": 1.0, "dvl_dropout": 0.0,
                                       "dvl_latency": 0.0, "fix_enabled": True,
                                       "seed": 5}, 0.05, 20.0),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_options_agree(nav_sensors_fmus, case):
    params, h, stop = CASES[case]
    truth = reference_truth(h, stop)
    drive(nav_sensors_fmus, params, truth, [h] * len(truth))


def test_uneven_steps_late_start_and_off_nominal_inputs(nav_sensors_fmus):
    """Step sizes that do not divide the periods, a start at 3.3 s, a pitch near 90 degrees
    (eta_dot's 1/cos(theta) large), large positions and a random walk of the truth."""
    rng = np.random.default_rng(4)
    steps = rng.choice([0.007, 0.013, 0.05, 0.2, 0.01], size=600).tolist()
    walk = np.cumsum(rng.normal(scale=0.05, size=(600, 13)), axis=0)
    walk[:, 0:2] += 1e6
    walk[300:, 4] = math.pi / 2 - 1e-7  # theta held near the singularity
    params = {"fix_enabled": True, "fix_period": 0.9, "fix_latency": 0.33,
              "heading_bias": 0.05, "gyro_bias_walk": 0.5, "dvl_period": 0.11, "seed": 9}
    pair = Pair(nav_sensors_fmus, params, start_time=3.3)
    try:
        out = pair.run(walk, steps)
    finally:
        pair.free()
    assert np.abs(out[310:, column(pair, "eta_dot[6]")]).max() > 1e3


def test_parameter_errors_refused_naming_the_parameter(nav_sensors_fmus):
    """The same message from both; the native kind returns fmi2Error, the python kind logs
    at fmi2Error and returns fmi2OK (pythonfmu turns an error status into fmi2Fatal,
    docs/fmus.md); both then refuse every step."""
    for name, value in [("dvl_dropout", 1.5), ("depth_noise", -0.1), ("gyro_period", -1.0),
                        ("heading_latency", float("nan")), ("seed", -1)]:
        pair = Pair(nav_sensors_fmus, {}, initialize=False, name=name)
        try:
            status, messages = {}, {}
            for k, inst in pair.kinds.items():
                inst.slave.setupExperiment(startTime=0.0)
                inst.set(**{name: value})
                inst.slave.enterInitializationMode()
                f = inst.slave._functions
                status[k] = f["fmi2ExitInitializationMode"](inst.slave.component)
                errors = [m for s, _, m in inst.messages if s == ERROR]
                assert len(errors) == 1, inst.messages
                messages[k] = errors[0].split(": ", 1)[1]  # without the instance name
                assert f["fmi2DoStep"](inst.slave.component, 0.0, 0.01, 1) == DISCARD
            assert status == {"python": OK, "native": ERROR}
            assert messages["native"] == messages["python"]
            assert messages["native"].startswith(f"initialization failed: parameter {name} = ")
        finally:
            pair.free()


def test_native_ring_limit_refused_with_the_parameters(nav_sensors_fmus):
    """The native kind holds at most 512 samples in flight per channel: a latency of more
    than 510 sample periods is refused at initialisation, and with period 0 (a sample every
    step) the step that would hold the 513th is refused naming the latency (the python kind,
    unbounded, carries on)."""
    inst = Instance(nav_sensors_fmus["native"], name="ring", initialize=False)
    try:
        inst.slave.setupExperiment(startTime=0.0)
        inst.set(fix_enabled=True, fix_period=1.0, fix_latency=600.5)
        inst.slave.enterInitializationMode()
        assert inst.slave._functions["fmi2ExitInitializationMode"](inst.slave.component) == ERROR
        assert "parameter fix_latency = 600.5 is too long for fix_period = 1.0" in \
            inst.log_text()
    finally:
        inst.free()
    pair = Pair(nav_sensors_fmus, {"depth_period": 0.0, "depth_latency": 10.5,
                                   "depth_dropout": 0.0}, name="ring")
    try:
        truth = reference_truth(0.01, 6.0)
        for k in range(512):
            assert pair.step(truth[k], 0.01) == {"python": OK, "native": OK}
            pair.t += 0.01
        before = pair.outputs()["native"]
        status = pair.step(truth[512], 0.01)
        assert status == {"python": OK, "native": ERROR}
        msg = pair.kinds["native"].log_text()
        assert "NavigationSensors.depth has 512 samples in flight (depth_latency = 10.5" in msg
        assert (pair.outputs()["native"] == before).all()
    finally:
        pair.free()


def test_non_finite_input_step_discarded_and_nothing_changed(nav_sensors_fmus):
    truth = reference_truth(0.05, 10.0)
    pair = Pair(nav_sensors_fmus, {"seed": 2, "fix_enabled": True})
    try:
        pair.run(truth[:100], [0.05] * 100)
        bad = truth[100].copy()
        bad[7] = float("nan")
        before = pair.outputs()
        assert pair.step(bad, 0.05) == {"python": DISCARD, "native": DISCARD}
        for k, inst in pair.kinds.items():
            assert "refused: non-finite input nu_true[2] = nan" in inst.log_text()
            assert (pair.outputs()[k] == before[k]).all()
        # the same step again with the finite inputs: both continue as if nothing happened
        pair.run(truth[100:], [0.05] * 100)
    finally:
        pair.free()


def test_restored_fmu_state_continues_identically(nav_sensors_fmus):
    """Get the FMU state mid-run (samples in flight), run on, restore it (also through
    serialisation), run the same steps again: the same outputs, and the kinds agree."""
    truth = reference_truth(0.05, 20.0)
    pair = Pair(nav_sensors_fmus, {"seed": 4, "fix_enabled": True, "fix_latency": 1.5,
                                   "fix_period": 0.5})
    try:
        pair.run(truth[:150], [0.05] * 150)
        saved = {k: i.slave.getFMUstate() for k, i in pair.kinds.items()}
        t_saved = pair.t
        first = pair.run(truth[150:250], [0.05] * 100)
        for k, inst in pair.kinds.items():
            s = inst.slave
            s.setFMUstate(s.deSerializeFMUstate(s.serializeFMUstate(saved[k])))
            s.freeFMUstate(saved[k])
        pair.t = t_saved
        again = pair.run(truth[150:250], [0.05] * 100)
        assert (first == again).all()
    finally:
        pair.free()


def test_value_references_and_defaults_match_the_python_table(nav_sensors_fmus):
    """The two modelDescriptions carry the same variables (name, value reference, start)."""
    def table(path):
        return [(v.name, v.valueReference, v.causality, v.type, v.start)
                for v in read_model_description(str(path)).modelVariables]

    py, nat = table(nav_sensors_fmus["python"]), table(nav_sensors_fmus["native"])
    assert nat == py
    assert [n for n, *_ in py] == [p.name for p in Slave.PORTS]


def test_initialization_mode_outputs_are_the_inputs_given(nav_sensors_fmus):
    """Outputs read in Initialization Mode follow the true inputs set there (eta_dot from
    them), and the first step aligns with the inputs of that step."""
    truth = reference_truth(0.05, 5.0, start=30.0)
    pair = Pair(nav_sensors_fmus, {}, initialize=False, name="init")
    try:
        for inst in pair.kinds.values():
            inst.slave.setupExperiment(startTime=30.0)
            inst.set(seed=6, fix_enabled=True)
            inst.slave.enterInitializationMode()
            inst.slave.setReal(pair.in_vrs, [float(x) for x in truth[0]])
        b = pair.check("Initialization Mode")
        assert b[column(pair, "eta[3]")] == truth[0, 2]
        assert b[column(pair, "eta_dot[1]")] != 0.0
        for inst in pair.kinds.values():
            inst.slave.exitInitializationMode()
        pair.t = 30.0
        pair.run(truth[1:], [0.05] * (len(truth) - 1))
    finally:
        pair.free()
