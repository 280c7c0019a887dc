"""FMI error paths that other hosts take: each one answered, logged, and the process carries on.

A set the FMU does not take and a step it does not make answer fmi2Error (the
FMU's binary, fmus/guard, sees the refusal logged at fmi2Error); the other
refusals answer fmi2OK with the message at fmi2Error (docs/fmus.md).

pythonfmu 0.7.0 turns a Python exception into fmi2Fatal and releases the
slave's objects twice (docs/fmus.md); before the fix, the random sequences
below crashed the process (segfault in the garbage collector) within the
first three sequences, every seed tried. Now no slave method lets an
exception out.
"""

from __future__ import annotations

import ctypes
import json
import subprocess
import sys
from pathlib import Path

import pytest

from remus_cosim.fmus.testing import Instance

CHAOS = Path(__file__).with_name("fmi_chaos.py")
ERROR = 3


def _errors(inst: Instance) -> list[str]:
    return [m for s, _, m in inst.messages if s == ERROR]


def _set(inst: Instance, typ: str, vr: int, value) -> int:
    """fmi2Set<typ> of one value, through the C function: the status as a number."""
    ctype = ctypes.c_double if typ == "Real" else ctypes.c_int
    return inst.slave._functions[f"fmi2Set{typ}"](
        inst.slave.component, (ctypes.c_uint * 1)(vr), 1, (ctype * 1)(value))


def _vr(inst: Instance, name: str) -> int:
    return inst.vars[name].valueReference


@pytest.fixture
def plant(make):
    return make("RemusPlant")


def test_unknown_value_reference_is_logged_and_ignored(plant):
    n = len(plant.md.modelVariables)
    assert plant.slave.getReal([n + 3]) == [pytest.approx(float("nan"), nan_ok=True)]
    assert _set(plant, "Real", n + 3, 1.0) == ERROR  # a value it did not take
    errs = _errors(plant)
    assert len(errs) == 2
    assert f"fmi2GetReal: unknown value reference {n + 3} (RemusPlant has 0..{n - 1})" in errs[0]
    assert "fmi2SetReal: unknown value reference" in errs[1]
    plant.step(0.01)  # carries on, with no further message
    assert len(plant.messages) == 2


def test_wrong_type_and_output_as_input(plant):
    vr = _vr(plant, "eta[1]")
    before = plant.get("eta")
    assert _set(plant, "Integer", vr, 3) == ERROR
    assert _set(plant, "Real", vr, 5.0) == ERROR
    assert plant.slave.getString([vr]) == [b""]
    errs = _errors(plant)
    assert "fmi2SetInteger: eta[1] (value reference" in errs[0] and "of type Real" in errs[0]
    assert "fmi2SetReal: eta[1] (value reference" in errs[1] and "is an output" in errs[1]
    assert "fmi2GetString: eta[1]" in errs[2]
    assert (plant.get("eta") == before).all()


def test_set_after_terminate_is_refused(plant):
    vr = _vr(plant, "rudder")
    plant.slave.terminate()
    assert _set(plant, "Real", vr, 0.1) == ERROR
    f = plant.slave._functions
    assert f["fmi2DoStep"](plant.slave.component, 0.0, 0.01, 1) == 2  # fmi2Discard
    plant.freed = True
    plant.slave.fmi2FreeInstance(plant.slave.component)
    assert "fmi2SetReal is not allowed after fmi2Terminate" in _errors(plant)[0]
    assert "refused: the instance is terminated" in plant.log_text()


def test_calls_in_the_wrong_order(make):
    inst = make("RemusPlant", initialize=False)
    inst.slave.exitInitializationMode()  # before enterInitializationMode
    assert inst.slave._functions["fmi2DoStep"](inst.slave.component, 0.0, 0.01, 1) == 2
    assert "fmi2ExitInitializationMode is not allowed after fmi2Instantiate" in _errors(inst)[0]
    assert "refused: fmi2ExitInitializationMode was not called" in inst.log_text()


def test_garbage_state_blob_changes_nothing(plant):
    plant.run(5, 0.01, {"propeller_rpm": 1500.0})
    before = plant.outputs()
    f = plant.slave._functions
    for blob in (b"not json", b"[1, 2]", b'{"v": {"x": 1}, "initialized": true, "internal": 0}'):
        st = ctypes.c_void_p()
        buf = ctypes.create_string_buffer(blob, len(blob))
        assert f["fmi2DeSerializeFMUstate"](plant.slave.component, buf, len(blob),
                                            ctypes.byref(st)) == 0
        assert f["fmi2SetFMUstate"](plant.slave.component, st) == 0
        f["fmi2FreeFMUstate"](plant.slave.component, ctypes.byref(st))
    errs = _errors(plant)
    assert len(errs) == 3
    assert "fmi2SetFMUstate: the bytes are not a serialised FMU state" in errs[0]
    assert "fmi2SetFMUstate: the bytes are not a serialised FMU state (list)" in errs[1]
    assert "fmi2SetFMUstate: not an FMU state of RemusPlant (its variables differ)" in errs[2]
    assert plant.outputs() == before
    plant.step(0.01, {"propeller_rpm": 1500.0})  # and it still steps
    assert plant.outputs() != before


def test_state_of_another_fmu_is_refused(make):
    plant, ctrl = make("RemusPlant"), make("PidController", instance="ctrl")
    st = plant.slave.getFMUstate()
    blob = plant.slave.serializeFMUstate(st)
    other = ctrl.slave.deSerializeFMUstate(blob)
    ctrl.slave.setFMUstate(other)
    assert "not an FMU state of PidController (its variables differ)" in _errors(ctrl)[0]
    for s, o in ((plant, st), (ctrl, other)):
        s.slave.freeFMUstate(o)


N_PROCESSES, SEQUENCES = 4, 550


@pytest.mark.parametrize("seed", range(N_PROCESSES))
def test_random_call_sequences_never_crash(fmu_paths, tmp_path, seed):
    """>= 2000 random sequences (4 processes x 550), 2-4 FMUs each: exit 0, no fmi2Fatal."""
    fmu_dir = Path(next(iter(fmu_paths.values()))).parent
    cmd = [sys.executable, str(CHAOS), str(fmu_dir), "--seed", str(seed),
           "--sequences", str(SEQUENCES), "--work", str(tmp_path)]
    # quiet: ~10 s per process here; generous for a loaded machine
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    except subprocess.TimeoutExpired as e:
        err = (e.stderr or b"").decode(errors="replace") if isinstance(e.stderr, bytes) else (
            e.stderr or "")
        pytest.fail(f"timed out after 600 s; last call: {err.strip().splitlines()[-1:]}")
    last = p.stderr.strip().splitlines()[-1:] if p.stderr.strip() else []
    assert p.returncode == 0, f"exit status {p.returncode} (crash); last call: {last}"
    report = json.loads(p.stdout.strip().splitlines()[-1])
    assert report["sequences"] == SEQUENCES
    assert report["fatals"] == []
    c = report["counts"]
    # the sequences really reached the interesting states
    assert c.get("fmi2DoStep:0", 0) > 100 and c.get("fmi2DoStep:2", 0) > 100
    assert c.get("fmi2SetFMUstate:0", 0) > 100 and c.get("fmi2DeSerializeFMUstate:0", 0) > 50


VALID_LOCATIONS = ("file:///abs", "file:/abs", "file://localhost/abs", "file:///abs/",
                   "plain absolute path", "percent-encoded space and UTF-8", "unencoded space")
MISSES = ("missing folder", "FMU root instead of resources/", "deleted resources/",
          "a file, not a folder", "another FMU's resources", "other host", "http URI",
          "relative path", "empty string", "NULL", "bad percent escape", "percent-encoded NUL",
          "wrong GUID", "another FMU's GUID", "NULL GUID", "model exchange")


def test_hostile_sequences_are_answered_without_a_crash(fmu_paths, tmp_path):
    """Resource locations, strings, nvr = 0, fixed parameters, time going back: every FMU."""
    fmu_dir = Path(next(iter(fmu_paths.values()))).parent
    p = subprocess.run([sys.executable, str(CHAOS), str(fmu_dir), "--hostile", "--work",
                        str(tmp_path)], capture_output=True, text=True, timeout=600)
    last = p.stderr.strip().splitlines()[-1:] if p.stderr.strip() else []
    assert p.returncode == 0, f"exit status {p.returncode} (crash); last: {last}"
    report = json.loads(p.stdout.strip().splitlines()[-1])["hostile"]
    assert sorted(report) == sorted(fmu_paths)
    for model, seen in report.items():
        assert {c: seen[c] for c in VALID_LOCATIONS} == dict.fromkeys(VALID_LOCATIONS,
                                                                      "instance"), model
        assert {c: seen[c] for c in MISSES} == dict.fromkeys(MISSES, "NULL"), model
        for case in ("invalid UTF-8", "truncated UTF-8", "UTF-16 surrogate", "overlong",
                     "NULL value"):
            assert seen[f"fmi2SetString {case}"] == ERROR, (model, case)
        for name in ("Real", "Integer", "Boolean", "String"):
            assert seen[f"fmi2Get{name} nvr = 0"] == 0 and seen[f"fmi2Set{name} nvr = 0"] == 0
        assert seen["fmi2GetFMUstate before initialisation"] == 0, model
        assert seen["fmi2SetFMUstate of it"] == 0, model
        if "fixed parameter unchanged" in seen:
            assert seen["fmi2SetReal fixed parameter after initialisation"] == ERROR, model
            assert seen["fixed parameter unchanged"] is True, model
        assert seen["fmi2DoStep back to 0"] == ERROR, model
        for case in ("fmi2DoStep 0 -> 0.1", "fmi2DoStep 0.1 -> 0.2", "fmi2DoStep on from 0.2",
                     "fmi2DoStep 0.3 again after the restore",
                     "fmi2DoStep from 0 after fmi2Reset"):
            assert seen[case] == 0, (model, case)


def test_state_before_initialisation_logs_nothing(make):
    inst = make("RemusPlant", initialize=False)
    st = inst.slave.getFMUstate()
    inst.slave.setFMUstate(st)
    inst.slave.freeFMUstate(st)
    assert inst.messages == []
