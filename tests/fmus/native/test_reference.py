"""The native Reference FMU gives the python kind's numbers, for every trajectory and option.

Both kinds are built once per session and driven side by side through fmpy with the same
parameters and the same inputs: the measured positions of real closed-loop runs of the
shipped scenarios remus6dof_circle (los_circle), mission_helix (los_helix, integral LOS) and
mission_survey (los_waypoints over 12 waypoints, integral LOS with its zone), recorded from
the python kind's results at 5 Hz and replayed linearly interpolated at 0.01 to 0.1 s steps;
and off-nominal paths of a kinematic vehicle that turns towards the reference heading in a
cross current. The outputs agree within RTOL relative (FLOOR absolute, for values at or
near 0) after every step, and bit for bit where both kinds call glibc's libm. Also: the
parameter problems refused at fmi2ExitInitializationMode with the same message, a step
whose reference is not finite discarded with nothing changed, a leg that cannot be flown
discarded at the step that reaches it, an FMU state restored, and every case run under
AddressSanitizer and UBSan.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from remus_cosim.fmus.build import build_fmu
from remus_cosim.fmus.native.build import build_native_fmu, compiler_available
from remus_cosim.fmus.testing import Instance

pytestmark = pytest.mark.fmu

RTOL = 1e-9
FLOOR = 1e-12  # absolute: an output at 0 in one kind may be a rounding residue in the other
# <scenario>_xy: plant.eta[1], plant.eta[2] of `remus-cosim run <scenario> --fmu-kind python`
# (results.csv, the full run), every RECORDED_DT, as float32
DATA = Path(__file__).parent / "data" / "reference_eta.npz"
RECORDED_DT = 0.2  # s


@pytest.fixture(scope="session")
def reference_kinds(tmp_path_factory):
    """{"python": path, "native": path}: the two kinds of the Reference FMU."""
    out = tmp_path_factory.mktemp("reference_kinds")
    cc = None
    if compiler_available() is not None:  # no zig here: the system compiler
        cc = shutil.which("gcc") or shutil.which("cc")
        if cc is None:
            pytest.skip(f"no C compiler for the native kind ({compiler_available()})")
    return {"python": build_fmu("Reference", out / "python"),
            "native": build_native_fmu("Reference", out / "native", cc=cc)}


class Pair:
    """The two kinds of one Reference instance, stepped together; their outputs after each
    step (row 0: the initial outputs) in ``rows``."""

    def __init__(self, paths, start_time=0.0, **start):
        self.kinds = {k: Instance(paths[k], name=f"ref_{k}", start_values=start,
                                  start_time=start_time) for k in ("python", "native")}
        py = self.kinds["python"]
        self.out_names = [n for n, v in py.vars.items() if v.causality == "output"]
        self.out_vrs = [py.vars[n].valueReference for n in self.out_names]
        self.eta_vrs = [py.vars[n].valueReference for n in py.names("eta")]
        self.rows = {k: [self.outputs(k)] for k in self.kinds}
        self.times = [start_time]

    def outputs(self, kind):
        return self.kinds[kind].slave.getReal(self.out_vrs)

    def step(self, h, eta=None):
        for k, inst in self.kinds.items():
            if eta is not None:
                inst.slave.setReal(self.eta_vrs, eta)
            inst.step(h)
            self.rows[k].append(self.outputs(k))
        self.times.append(self.kinds["python"].t)

    def last(self, name):
        return self.rows["python"][-1][self.out_names.index(name)]

    def assert_agree(self):
        py, nat = np.array(self.rows["python"]), np.array(self.rows["native"])
        bad = ~(np.abs(nat - py) <= RTOL * np.abs(py) + FLOOR)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            pytest.fail(f"{self.out_names[j]} after step {i} (t = {self.times[i]!r}): python "
                        f"{py[i, j]!r}, native {nat[i, j]!r}; {bad.sum()} values differ")
        return py

    def free(self):
        for inst in self.kinds.values():
            inst.free()


@pytest.fixture
def pair(reference_kinds):
    made = []

    def _pair(start_time=0.0, **start):
        p = Pair(reference_kinds, start_time, **start)
        made.append(p)
        return p

    yield _pair
    for p in made:
        p.free()


# ------------------------------------------------------------------ time-only shapes
LAWNMOWER_3D = {"wp_count": 16, "wp_x": [0, 30, 30, 0, 0, 30, 30, 0, 0, 30, 30, 0, 0, 30, 30, 30],
                "wp_y": [0, 0, 10, 10, 20, 20, 30, 30, 40, 40, 50, 50, 60, 60, 70, 70],
                "wp_z": [2, 2, 3, 4, 4, 4, 6, 6, 5, 5, 5, 5, 8, 8, 8, 12]}

TIME_SHAPES = {
    "circle_paper": (0.0, 0.02, 1500, {"trajectory": "circle", "radius": 10.0, "omega": 0.2,
                                       "centre": [1.0, 0.0], "phase": 0.0}),
    "circle_reversed_late_start": (3.3, 0.05, 600, {
        "trajectory": "circle", "radius": 7.5, "omega": -0.13, "centre": [-4.0, 2.5],
        "phase": 2.5, "z_d": 3.0, "u_d_set": 0.7}),
    "circle_still": (0.0, 0.1, 50, {"trajectory": "circle", "omega": 0.0, "phase": 1.0}),
    "helix": (0.0, 0.05, 800, {"trajectory": "helix", "radius": 12.0, "omega": 0.11,
                               "z_d": 2.0, "climb_rate": 0.05, "u_d_set": 0.0}),
    "constant": (0.0, 0.1, 20, {"trajectory": "constant",
                                "const_eta_d": [1.0, -2.0, 5.0, 0.1, -0.05, 0.8],
                                "u_d_set": 1.2}),
    "constant_auto_speed": (0.0, 0.1, 20, {"trajectory": "constant"}),
    # the depth/heading benchmark's steps
    "step_depth_heading": (0.0, 0.02, 1000, {
        "trajectory": "step", "step_count": 2, "step_time": [0, 10, 0, 0],
        "step1_eta_d": [0, 0, 5, 0, 0, 0], "step2_eta_d": [0, 0, 15, 0, 0, 0.8726646259971648],
        "u_d_set": 1.5}),
    # t + h from a snapped 0.7 is 0.7999999999999999: the step at 0.8 switches on the
    # nanosecond grid (grid_time), one step later on the raw sum
    "step_on_the_grid": (0.0, 0.1, 40, {
        "trajectory": "step", "step_count": 4, "step_time": [0, 0.8, 1.7, 2.9],
        "step1_eta_d": [0, 0, 1, 0, 0, 0], "step2_eta_d": [1, 0, 2, 0, 0, 0.5],
        "step3_eta_d": [1, 3, 2, 0.1, 0, 0.5], "step4_eta_d": [0, 0, 0, 0, 0, -3.0]}),
    "step_one_set_point": (0.0, 0.5, 10, {"trajectory": "step", "step_count": 1,
                                          "step1_eta_d": [4, 3, 2, 1, 0, -1]}),
    "step_blended": (0.0, 0.05, 600, {
        "trajectory": "step", "step_count": 4, "step_time": [0, 5, 7.5, 20], "rise_time": 3.7,
        "step1_eta_d": [0, 0, 1, 0, 0, 0], "step2_eta_d": [2, -1, 6, 0, 0.1, 1.2],
        "step3_eta_d": [2, 4, 6, 0.05, 0.1, -0.7], "step4_eta_d": [0, 0, 3, 0, 0, 0],
        "u_d_set": 1.1}),
    "waypoints_16_late_start": (5.0, 0.1, 2600, {"trajectory": "waypoints", "wp_speed": 1.3,
                                                 **LAWNMOWER_3D}),
    "waypoints_vertical_leg_set_speed": (0.0, 0.05, 700, {
        "trajectory": "waypoints", "wp_count": 3, "wp_x": [0, 0, 10] + [0] * 13,
        "wp_y": [0, 0, 5] + [0] * 13, "wp_z": [0, 8, 8] + [0] * 13, "wp_speed": 0.5,
        "u_d_set": 1.5}),
}


@pytest.mark.parametrize("case", TIME_SHAPES)
def test_time_shapes_agree(reference_runs, case):
    reference_runs("time", case).assert_agree()


def test_the_grid_case_switches_at_the_snapped_time(pair):
    # the case above can tell the two times apart: the set-point at 0.8 s is out after
    # the eighth step from 0 (t + h = 0.7999999999999999 before snapping)
    t0, h, _, start = TIME_SHAPES["step_on_the_grid"]
    p = pair(t0, **start)
    for _ in range(8):
        p.step(h)
    p.assert_agree()
    assert p.last("eta_d[1]") == 1.0


# ------------------------------------------------------------------ line of sight
def _recorded(name):
    with np.load(DATA) as d:
        return d[name].astype(float)


def _replay(p, xy, h, n=None):
    """Step p at h on the recorded positions xy (RECORDED_DT apart), linearly
    interpolated; n steps (all of the recording by default)."""
    t_rec = np.arange(len(xy)) * RECORDED_DT
    n = n or int(round(t_rec[-1] / h))
    t = (np.arange(n) + 1) * h
    xs, ys = np.interp(t, t_rec, xy[:, 0]), np.interp(t, t_rec, xy[:, 1])
    for x, y in zip(xs.tolist(), ys.tolist(), strict=True):
        p.step(h, [x, y, 0.0, 0.0, 0.0, 0.0])


RECORDED = {
    "remus6dof_circle": (0.01, 4000, {
        "trajectory": "los_circle", "radius": 10.0, "centre": [1.0, 0.0], "direction": 1,
        "lookahead": 10.0, "z_d": 10.0, "u_d_set": 1.5}),
    "mission_helix": (0.05, None, {
        "trajectory": "los_helix", "radius": 40.0, "centre": [0.0, 40.0], "direction": 1,
        "z_d": 5.0, "z_end": 30.0, "climb_rate": 0.25, "descent_start": 10.0, "u_d_set": 1.5,
        "lookahead": 10.0, "los_integral_gain": 0.8, "los_integral_zone": 5.0}),
    "mission_survey": (0.1, None, {
        "trajectory": "los_waypoints", "wp_count": 12,
        "wp_x": [0, 100, 100, 0, 0, 100, 100, 0, 0, 100, 100, 0, 0, 0, 0, 0],
        "wp_y": [0, 0, 50, 50, 100, 100, 150, 150, 200, 200, 250, 250, 0, 0, 0, 0],
        "z_d": 10.0, "u_d_set": 1.5, "lookahead": 10.0, "accept_radius": 15.0,
        "los_integral_gain": 0.8, "los_integral_zone": 5.0}),
}


@pytest.mark.parametrize("scenario", RECORDED)
def test_line_of_sight_agrees_on_a_recorded_closed_loop_run(reference_runs, scenario):
    p = reference_runs("recorded", scenario)
    p.assert_agree()
    if scenario == "mission_survey":  # the run flew to the last leg, (100, 250) -> (0, 250)
        assert abs(_wrap(p.last("eta_d[6]") - math.pi)) < 0.5


def _wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def _fly(p, h, n, x, y, psi, speed=1.5, current=(0.0, 0.3), turn_rate=0.25):
    """A kinematic vehicle: it turns towards the python kind's psi_d at most turn_rate,
    moves at speed along its heading and drifts with the current."""
    for _ in range(n):
        p.step(h, [x, y, 0.0, 0.0, 0.0, psi])
        psi_d = p.last("eta_d[6]")
        psi += max(-turn_rate * h, min(turn_rate * h, _wrap(psi_d - psi)))
        x += h * (speed * math.cos(psi) + current[0])
        y += h * (speed * math.sin(psi) + current[1])


MOWER_16 = {"wp_count": 16, "wp_x": [0, 60, 60, 0, 0, 60, 60, 0, 0, 60, 60, 0, 0, 60, 60, 0],
            "wp_y": [0, 0, 20, 20, 40, 40, 60, 60, 80, 80, 100, 100, 120, 120, 140, 140]}

FLOWN = {
    # x, y, psi at the start, h, n, start values
    "los_circle_reversed_integral": ((30.0, -10.0, 2.0), 0.05, 2000, {
        "trajectory": "los_circle", "radius": 15.0, "centre": [5.0, -3.0], "direction": -1,
        "lookahead": 6.0, "los_integral_gain": 0.4, "los_integral_zone": 2.5, "z_d": 4.0}),
    "los_circle_integral_no_zone": ((0.0, 0.0, 0.0), 0.1, 1000, {
        "trajectory": "los_circle", "radius": 20.0, "lookahead": 8.0,
        "los_integral_gain": 0.3}),
    "los_line_plain": ((-10.0, 12.0, -1.0), 0.05, 2000, {
        "trajectory": "los_line", "wp_x": [0, 100] + [0] * 14, "wp_y": [0, 30] + [0] * 14,
        "lookahead": 5.0, "z_d": 7.0}),
    "los_line_integral": ((-10.0, 12.0, -1.0), 0.05, 2000, {
        "trajectory": "los_line", "wp_count": 5, "wp_x": [0, 100, 5, 5, 5] + [0] * 11,
        "wp_y": [0, 30, 5, 5, 5] + [0] * 11, "lookahead": 5.0, "los_integral_gain": 0.375,
        "u_d_set": 1.0}),
    "los_waypoints_16_plain": ((-5.0, -5.0, 0.0), 0.1, 6000, {
        "trajectory": "los_waypoints", "lookahead": 6.0, "accept_radius": 4.0, **MOWER_16}),
    "los_waypoints_16_integral_zone": ((-5.0, -5.0, 0.0), 0.1, 6000, {
        "trajectory": "los_waypoints", "lookahead": 6.0, "accept_radius": 4.0,
        "los_integral_gain": 0.5, "los_integral_zone": 3.0, **MOWER_16}),
    "los_helix_climb_reversed": ((12.0, 0.0, 1.5), 0.05, 2000, {
        "trajectory": "los_helix", "radius": 10.0, "direction": -1, "z_d": 30.0,
        "z_end": 5.0, "climb_rate": 0.5, "descent_start": 4.0, "los_integral_gain": 0.2}),
    "los_helix_level": ((0.0, 3.0, 0.0), 0.1, 300, {
        "trajectory": "los_helix", "radius": 10.0, "z_d": 12.0, "z_end": 12.0,
        "u_d_set": 0.8}),
}


@pytest.mark.parametrize("case", FLOWN)
def test_line_of_sight_agrees_on_a_flown_path(reference_runs, case):
    reference_runs("flown", case).assert_agree()


def test_the_16_waypoint_lawnmower_reaches_its_last_leg(reference_runs):
    # the flown path above switches through every leg (so every switch is compared)
    p = reference_runs("flown", "los_waypoints_16_plain")
    assert abs(_wrap(p.last("eta_d[6]") - math.pi)) < 0.3  # the last leg: x = 60 -> 0


CASES = ([("time", c) for c in TIME_SHAPES] + [("recorded", c) for c in RECORDED]
         + [("flown", c) for c in FLOWN])


@pytest.mark.skipif(sys.platform != "linux", reason="glibc's libm on both sides")
@pytest.mark.parametrize(("group", "case"), CASES, ids=[c for _, c in CASES])
def test_every_case_agrees_bit_for_bit_on_glibc(reference_runs, group, case):
    # the same operations in the same order on the same libm give the same floats; this
    # also tells apart what RTOL cannot (Python's x ** 2 is pow(x, 2), not always x * x)
    p = reference_runs(group, case)
    assert p.rows["native"] == p.rows["python"]


def _run(paths, group, case):
    """One case of TIME_SHAPES, RECORDED or FLOWN run on both kinds (then freed)."""
    if group == "time":
        t0, h, n, start = TIME_SHAPES[case]
        p = Pair(paths, t0, **start)
    elif group == "recorded":
        h, n, start = RECORDED[case]
        p = Pair(paths, **start)
    else:
        (x, y, psi), h, n, start = FLOWN[case]
        p = Pair(paths, **start)
    try:
        if group == "time":
            for _ in range(n):
                p.step(h)
        elif group == "recorded":
            _replay(p, _recorded(f"{case}_xy"), h, n)
        else:
            _fly(p, h, n, x, y, psi)
    finally:
        p.free()
    return p


@pytest.fixture(scope="session")
def reference_runs(reference_kinds):
    """run(group, case): the Pair of that case after its run, run once per session."""
    runs = {}

    def run(group, case):
        if (group, case) not in runs:
            runs[group, case] = _run(reference_kinds, group, case)
        return runs[group, case]

    return run


# ------------------------------------------------------------------ failures
PROBLEMS = [
    ({"trajectory": "circle", "radius": 0.0}, "Circle.radius must be positive, got 0.0"),
    ({"trajectory": "helix", "u_d_set": -0.5}, "parameter u_d_set = -0.5 is negative"),
    ({"trajectory": "step", "step_count": 3, "step_time": [0, 20.5, 10.25, 0]},
     "Step.times must increase, got (0.0, 20.5, 10.25)"),
    ({"trajectory": "waypoints", "wp_speed": 0.0}, "Waypoints.speed must be positive, got 0.0"),
    ({"trajectory": "waypoints", "wp_count": 3, "wp_x": [0, 10, 10] + [0] * 13},
     "Waypoints: two consecutive points coincide; give durations"),
    ({"trajectory": "los_circle", "radius": 0.0},
     "CircleLos.radius must be a positive number, got 0.0"),
    ({"trajectory": "los_helix", "lookahead": 0.0},
     "CircleLos.lookahead must be a positive number, got 0.0"),
    ({"trajectory": "los_circle", "direction": 0}, "CircleLos.direction must be +1 or -1, got 0"),
    ({"trajectory": "los_helix", "climb_rate": -0.25},
     "parameter climb_rate = -0.25 must be positive for trajectory 'los_helix'"),
    ({"trajectory": "los_line", "lookahead": 0.0},
     "LineLos.lookahead must be a positive number, got 0.0"),
    ({"trajectory": "los_line", "wp_x": [5, 5] + [0] * 14, "wp_y": [1, 1] + [0] * 14},
     "LineLos: p0 and p1 coincide (("),
    ({"trajectory": "los_waypoints", "accept_radius": 0.0},
     "WaypointLos.accept_radius must be a positive number, got 0.0"),
    ({"trajectory": "los_waypoints", "wp_count": 3, "wp_x": [0, 0, 9] + [0] * 13},
     "LineLos: p0 and p1 coincide (("),
]


@pytest.mark.parametrize(("start", "message"), PROBLEMS, ids=[m[:30] for _, m in PROBLEMS])
def test_parameter_problems_are_refused_at_exit_initialization_mode(reference_kinds, start,
                                                                     message):
    for kind, path in reference_kinds.items():
        inst = Instance(path, name=f"ref_{kind}", initialize=False)
        try:
            try:  # the python kind returns fmi2OK here (pythonfmu has nothing between OK
                inst.initialize(start)  # and Fatal), the native kind fmi2Error
            except FMICallException as exc:
                assert (kind, exc.status) == ("native", 3)
            errors = [m for status, _, m in inst.messages if status == 3]  # fmi2Error
            assert len(errors) == 1 and message in errors[0], (kind, inst.messages)
            assert all(math.isnan(y) for y in inst.outputs().values()), kind
            with pytest.raises(FMICallException) as exc:  # and every step after it
                inst.step(0.1)
            assert exc.value.status == 2, kind  # fmi2Discard
        finally:
            inst.free()


def test_a_non_finite_reference_is_discarded_and_nothing_changes(pair):
    # the helix reaches z = 1e308 + 1e308 = inf at t = 2
    p = pair(trajectory="helix", climb_rate=1e308)
    p.step(1.0)
    for k, inst in p.kinds.items():
        before = p.outputs(k)
        with pytest.raises(FMICallException) as exc:
            inst.slave.doStep(1.0, 1.0)
        # native: fmi2Discard; the python kind's guard reports the library's error as fmi2Error
        assert exc.value.status == {"native": 2, "python": 3}[k], k
        assert "Reference.eta_d has a non-finite entry" in inst.log_text(), k
        assert p.outputs(k) == before, k
        inst.slave.doStep(1.0, 0.5)  # a shorter step still works
    assert p.outputs("native") == p.outputs("python")


def test_a_leg_that_cannot_be_flown_is_discarded_when_it_is_reached(pair):
    p = pair(trajectory="los_waypoints", wp_count=4, wp_x=[0, 20.5, 20.5, 40] + [0] * 12,
             wp_y=[0] * 16, accept_radius=2.0)
    failed = {}
    for k, inst in p.kinds.items():
        for i in range(40):
            inst.slave.setReal(p.eta_vrs, [1.5 * i, 0.3, 0.0, 0.0, 0.0, 0.0])
            try:
                inst.step(1.0)
            except FMICallException as exc:
                failed[k] = (i, exc.status)
                break
        assert "LineLos: p0 and p1 coincide ((20.5, 0.0" in inst.log_text().replace(
            "np.float64(", "").replace(")", ""), k
    # the same step refused: fmi2Discard natively, fmi2Error from the python kind's guard
    assert failed["native"] == (failed["python"][0], 2) and failed["python"][1] == 3


def test_initialization_mode_outputs_follow_the_measured_position(reference_kinds):
    # the line-of-sight outputs depend on eta in Initialization Mode (INITIAL_INPUTS): each
    # read after a set is the reference at the start time from the eta set last
    seen = {}
    for kind, path in reference_kinds.items():
        inst = Instance(path, name=f"ref_{kind}", initialize=False)
        try:
            inst.slave.setupExperiment(startTime=2.5)
            inst.set(trajectory="los_waypoints", wp_count=3, wp_x=[0, 40, 40] + [0] * 13,
                     wp_y=[0, 0, 30] + [0] * 13, accept_radius=5.0, los_integral_gain=0.3)
            inst.slave.enterInitializationMode()
            reads = []
            for eta in ([3.0, 4.0], [38.0, 1.0], [10.0, -2.0]):  # the second is in leg 1
                inst.set(eta=[*eta, 0.0, 0.0, 0.0, 0.0])
                reads.append(inst.get("eta_d")[5])
            inst.slave.exitInitializationMode()
            reads.append(inst.get("eta_d")[5])
            seen[kind] = reads
        finally:
            inst.free()
    assert seen["native"] == seen["python"]
    assert seen["python"][1] != seen["python"][2] == seen["python"][3]  # leg 0 again


def test_a_restored_fmu_state_repeats_the_leg_and_the_integral(pair):
    (x, y, psi), h, _, start = FLOWN["los_waypoints_16_integral_zone"]
    p = pair(**start)
    _fly(p, h, 1500, x, y, psi)  # a few legs in, the integral running
    states = {k: inst.slave.getFMUstate() for k, inst in p.kinds.items()}
    mark = len(p.rows["python"])
    etas = [(60.0 - 0.15 * i, 19.0 + 0.01 * i) for i in range(200)]
    for e in etas:
        p.step(h, [*e, 0.0, 0.0, 0.0, 0.0])
    first = {k: p.rows[k][mark:] for k in p.kinds}
    for k, inst in p.kinds.items():
        inst.slave.setFMUstate(states[k])
        inst.t -= h * len(etas)
    for e in etas:
        p.step(h, [*e, 0.0, 0.0, 0.0, 0.0])
    for k in p.kinds:
        assert p.rows[k][mark + len(etas):] == first[k], k
    p.assert_agree()


# ------------------------------------------------------------------ memory and UB
SANITIZE = ("-fsanitize=address,undefined", "-fno-sanitize-recover=all",
            "-fno-omit-frame-pointer", "-g")

# Every case above on the native kind alone (the flown paths fed back from its own psi_d),
# and each parameter problem, in a child process with the sanitizer runtime preloaded.
SANITIZED_RUN = r"""
import importlib.util, sys
from fmpy.fmi1 import FMICallException
from remus_cosim.fmus.testing import Instance

spec = importlib.util.spec_from_file_location("cases", sys.argv[1])
cases = importlib.util.module_from_spec(spec)
spec.loader.exec_module(cases)


class Solo:
    def __init__(self, start_time=0.0, **start):
        self.inst = Instance(sys.argv[2], name="ref", start_values=start, start_time=start_time)
        self.names = [n for n, v in self.inst.vars.items() if v.causality == "output"]
        self.vrs = [self.inst.vars[n].valueReference for n in self.names]
        self.eta_vrs = [self.inst.vars[n].valueReference for n in self.inst.names("eta")]
        self.steps = 0

    def step(self, h, eta=None):
        if eta is not None:
            self.inst.slave.setReal(self.eta_vrs, eta)
        self.inst.step(h)
        self.out = self.inst.slave.getReal(self.vrs)
        self.steps += 1

    def last(self, name):
        return self.out[self.names.index(name)]


steps = 0
for t0, h, n, start in cases.TIME_SHAPES.values():
    s = Solo(t0, **start)
    for _ in range(n):
        s.step(h)
    steps += s.steps
    s.inst.free()
for name, (h, n, start) in cases.RECORDED.items():
    s = Solo(**start)
    cases._replay(s, cases._recorded(name + "_xy"), h, n)
    steps += s.steps
    s.inst.free()
for (x, y, psi), h, n, start in cases.FLOWN.values():
    s = Solo(**start)
    cases._fly(s, h, n, x, y, psi)
    state = s.inst.slave.getFMUstate()
    blob = s.inst.slave.serializeFMUstate(state)
    s.inst.slave.setFMUstate(s.inst.slave.deSerializeFMUstate(blob))
    s.step(h, [0.0] * 6)
    steps += s.steps
    s.inst.free()
refused = 0
for start, message in cases.PROBLEMS:
    inst = Instance(sys.argv[2], name="ref", initialize=False)
    try:
        inst.initialize(start)
    except FMICallException:
        pass
    refused += any(message in m for status, _, m in inst.messages if status == 3)
    inst.free()
print(steps, refused)
"""


def _gcc_runtime(name):
    gcc = shutil.which("gcc")
    if gcc is None:
        return None
    p = subprocess.run([gcc, f"-print-file-name={name}"], capture_output=True, text=True)
    path = p.stdout.strip()
    return path if os.path.isabs(path) and os.path.exists(path) else None


@pytest.mark.slow
def test_every_case_runs_clean_under_address_and_undefined_behaviour_sanitizers(tmp_path):
    asan = _gcc_runtime("libasan.so")
    if asan is None:
        pytest.skip("gcc with libasan is not on this machine (apt-get install gcc)")
    fmu = build_native_fmu("Reference", tmp_path, cc="gcc", extra_flags=SANITIZE)
    env = dict(os.environ, LD_PRELOAD=asan,
               ASAN_OPTIONS="detect_leaks=0:abort_on_error=1:halt_on_error=1",
               UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1")
    script = tmp_path / "sanitized_run.py"
    script.write_text(SANITIZED_RUN)
    p = subprocess.run([sys.executable, str(script), __file__, str(fmu)], capture_output=True,
                       text=True, timeout=600, env=env)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "AddressSanitizer" not in p.stderr and "runtime error:" not in p.stderr, p.stderr
    steps, refused = map(int, p.stdout.split()[-2:])
    assert steps > 40000 and refused == len(PROBLEMS)
