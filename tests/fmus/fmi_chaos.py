"""Random FMI call sequences, valid and invalid, on several FMUs in one process.

Run as a script (the test runs it in subprocesses, so a crash is a failed
exit status, not a dead test session)::

    python fmi_chaos.py FMU_DIR --seed 3 --sequences 200

Each sequence instantiates two to four FMUs (a random pick of every built
FMU, some twice) and drives them with a random mix of FMI 2.0 calls:
start-up in and out of order, set/get with unknown value references, the
wrong type, outputs as inputs, NaN, steps before initialisation and after
terminate, FMU states saved, restored, serialised and replaced by garbage,
reset, and free. Every call goes through fmpy's ctypes functions so the
status comes back as a number. Progress goes to stderr (the current
sequence and call), so a subprocess that hangs or dies says where.

Prints one JSON line on stdout at the end: calls made, status counts and
every fmi2Fatal seen (an FMU here must never answer fmi2Fatal).

``--hostile`` runs fixed sequences instead, on every FMU: fmi2Instantiate
with each form of resource location (valid URI forms, misses, another FMU's
resources and GUID), fmi2SetString with invalid UTF-8, reads and writes of
nothing (nvr = 0), a fixed parameter set after initialisation, a step going
back in time; the JSON line maps each FMU and case to the status seen.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import random
import sys
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi1 import calloc, free
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

GARBAGE = [b"", b"\x00" * 7, b"not json", b'{"v": 1}', b"[1, 2, 3]",
           b'{"v": {}, "initialized": true, "internal": 5}', bytes(range(256))]


class Fmu:
    """One extracted FMU: its model description and a cached FMU2Slave loader."""

    def __init__(self, path: Path, where: Path):
        self.md = read_model_description(str(path))
        self.dir = extract(str(path), str(where / path.stem))
        self.vars = self.md.modelVariables
        self.by_type: dict[str, list[int]] = {}
        for v in self.vars:
            self.by_type.setdefault(v.type, []).append(v.valueReference)
        self.inputs = [v.valueReference for v in self.vars
                       if v.causality in ("input", "parameter") and v.type == "Real"]
        self.outputs = [v.valueReference for v in self.vars
                        if v.causality == "output" and v.type == "Real"]


class Live:
    """One instance and the calls made on it."""

    def __init__(self, fmu: Fmu, name: str, guid: str, log):
        self.fmu = fmu
        self.name = name
        self.slave = FMU2Slave(guid=guid, unzipDirectory=fmu.dir,
                               modelIdentifier=fmu.md.coSimulation.modelIdentifier,
                               instanceName=name)
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(log)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.cb = cb
        self.slave.instantiate(callbacks=cb, loggingOn=True)
        self.f = self.slave._functions
        self.c = self.slave.component
        self.t = 0.0
        self.states: list[ctypes.c_void_p] = []
        self.blobs: list[bytes] = []


def _vrs(rng: random.Random, fmu: Fmu, kind: str) -> list[int]:
    if kind == "unknown":
        return [rng.choice([len(fmu.vars), len(fmu.vars) + 7, 2**31 - 1, 4294967295])]
    if kind == "output":
        return rng.sample(fmu.outputs, min(len(fmu.outputs), rng.randint(1, 3)))
    if kind == "input":
        return rng.sample(fmu.inputs, min(len(fmu.inputs), rng.randint(1, 3))) or [0]
    return [rng.randrange(len(fmu.vars))]


def one_call(rng: random.Random, live: Live) -> tuple[str, int]:
    """Make one random call on ``live``; return (call name, fmi2Status)."""
    f, c, fmu = live.f, live.c, live.fmu
    u = ctypes.c_uint
    d = ctypes.c_double
    choice = rng.random()
    if choice < 0.08:
        return "fmi2SetupExperiment", f["fmi2SetupExperiment"](c, 0, 0.0, live.t, 0, 0.0)
    if choice < 0.16:
        return "fmi2EnterInitializationMode", f["fmi2EnterInitializationMode"](c)
    if choice < 0.24:
        return "fmi2ExitInitializationMode", f["fmi2ExitInitializationMode"](c)
    if choice < 0.40:
        h = rng.choice([0.01, 0.05, 0.1, -0.01, 0.0, float("nan")])
        s = f["fmi2DoStep"](c, live.t, h, 1)
        if s == 0 and h == h and h > 0:
            live.t += h
        return "fmi2DoStep", s
    if choice < 0.55:
        kind = rng.choice(["input", "output", "unknown", "any"])
        vrs = _vrs(rng, fmu, kind)
        vals = [rng.choice([0.0, 1.5, -2.0, float("nan"), float("inf"), 1e308]) for _ in vrs]
        return (f"fmi2SetReal({kind})",
                f["fmi2SetReal"](c, (u * len(vrs))(*vrs), len(vrs), (d * len(vrs))(*vals)))
    if choice < 0.65:
        kind = rng.choice(["output", "unknown", "any", "input"])
        vrs = _vrs(rng, fmu, kind)
        out = (d * len(vrs))()
        return f"fmi2GetReal({kind})", f["fmi2GetReal"](c, (u * len(vrs))(*vrs), len(vrs), out)
    if choice < 0.72:
        typ = rng.choice(["Integer", "Boolean", "String"])
        vrs = _vrs(rng, fmu, rng.choice(["unknown", "any"]))
        n = len(vrs)
        if rng.random() < 0.5:
            if typ == "Integer":
                vals = (ctypes.c_int * n)(*[rng.choice([0, -1, 7, 2**31 - 1]) for _ in vrs])
            elif typ == "Boolean":
                vals = (ctypes.c_int * n)(*[rng.choice([0, 1]) for _ in vrs])
            else:
                vals = (ctypes.c_char_p * n)(*[rng.choice([b"", b"bogus", b"6dof"]) for _ in vrs])
            return f"fmi2Set{typ}", f[f"fmi2Set{typ}"](c, (u * n)(*vrs), n, vals)
        out = ((ctypes.c_char_p if typ == "String" else ctypes.c_int) * n)()
        return f"fmi2Get{typ}", f[f"fmi2Get{typ}"](c, (u * n)(*vrs), n, out)
    if choice < 0.78:
        st = ctypes.c_void_p()
        s = f["fmi2GetFMUstate"](c, ctypes.byref(st))
        if s <= 1 and st.value:
            live.states.append(st)
        return "fmi2GetFMUstate", s
    if choice < 0.83 and live.states:
        return "fmi2SetFMUstate", f["fmi2SetFMUstate"](c, rng.choice(live.states))
    if choice < 0.87 and live.states:
        st = rng.choice(live.states)
        size = ctypes.c_size_t()
        s = f["fmi2SerializedFMUstateSize"](c, st, ctypes.byref(size))
        if s > 1:
            return "fmi2SerializedFMUstateSize", s
        buf = ctypes.create_string_buffer(size.value)
        s = f["fmi2SerializeFMUstate"](c, st, buf, size.value)
        if s <= 1:
            live.blobs.append(buf.raw)
        return "fmi2SerializeFMUstate", s
    if choice < 0.92:
        blob = rng.choice(live.blobs + GARBAGE) if live.blobs else rng.choice(GARBAGE)
        st = ctypes.c_void_p()
        buf = ctypes.create_string_buffer(blob, len(blob))
        s = f["fmi2DeSerializeFMUstate"](c, buf, len(blob), ctypes.byref(st))
        if s <= 1 and st.value:
            live.states.append(st)
            if rng.random() < 0.7:
                return "fmi2SetFMUstate(deserialised)", f["fmi2SetFMUstate"](c, st)
        return "fmi2DeSerializeFMUstate", s
    if choice < 0.94 and live.states:
        st = live.states.pop(rng.randrange(len(live.states)))
        return "fmi2FreeFMUstate", f["fmi2FreeFMUstate"](c, ctypes.byref(st))
    if choice < 0.96:
        live.t = 0.0
        return "fmi2Reset", f["fmi2Reset"](c)
    return "fmi2Terminate", f["fmi2Terminate"](c)


# ------------------------------------------------------------------ hostile sequences
# Each returns {case: outcome}; run by --hostile. An outcome is the status (or
# "NULL"/"instance" for fmi2Instantiate) and, where it matters, what was observed.
def _callbacks(log):
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(log)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    return cb


def resource_locations(fmu: Fmu, other: Fmu, scratch: Path, log) -> dict[str, str]:
    """fmi2Instantiate with every form of resource location a host may send."""
    import shutil
    from urllib.parse import quote

    f = FMU2Slave(guid=fmu.md.guid, unzipDirectory=fmu.dir,
                  modelIdentifier=fmu.md.coSimulation.modelIdentifier, instanceName="r")._functions
    res = (Path(fmu.dir) / "resources").resolve()
    spaced = scratch / "with space" / "résumé"
    shutil.copytree(res, spaced, dirs_exist_ok=True)
    deleted = scratch / "deleted"
    shutil.copytree(res, deleted, dirs_exist_ok=True)
    shutil.rmtree(deleted)
    cases = {
        "file:///abs": res.as_uri(), "file:/abs": "file:" + str(res),
        "file://localhost/abs": "file://localhost" + str(res), "file:///abs/": res.as_uri() + "/",
        "plain absolute path": str(res), "percent-encoded space and UTF-8": spaced.as_uri(),
        "unencoded space": "file://" + str(spaced),
        "missing folder": (scratch / "nowhere").as_uri(),
        "FMU root instead of resources/": res.parent.as_uri(),
        "deleted resources/": deleted.as_uri(), "a file, not a folder": (
            res / "slavemodule.txt").as_uri(),
        "another FMU's resources": (Path(other.dir) / "resources").resolve().as_uri(),
        "other host": "file://example.org" + quote(str(res)), "http URI": "http://x/resources",
        "relative path": "resources", "empty string": "", "NULL": None,
        "bad percent escape": res.as_uri() + "%G0", "percent-encoded NUL": res.as_uri() + "%00",
    }
    out = {}
    cb = _callbacks(log)
    for case, loc in cases.items():
        c = f["fmi2Instantiate"](b"r", 1, fmu.md.guid.encode(),
                                 None if loc is None else loc.encode(), ctypes.byref(cb), 0, 0)
        out[case] = "instance" if c else "NULL"
        if c:
            f["fmi2FreeInstance"](c)
    for case, guid in (("wrong GUID", b"{00000000-0000-0000-0000-000000000000}"),
                       ("another FMU's GUID", other.md.guid.encode()), ("NULL GUID", None)):
        c = f["fmi2Instantiate"](b"r", 1, guid, res.as_uri().encode(), ctypes.byref(cb), 0, 0)
        out[case] = "instance" if c else "NULL"
        if c:
            f["fmi2FreeInstance"](c)
    c = f["fmi2Instantiate"](b"r", 0, fmu.md.guid.encode(), res.as_uri().encode(),
                             ctypes.byref(cb), 0, 0)
    out["model exchange"] = "instance" if c else "NULL"
    if c:
        f["fmi2FreeInstance"](c)
    return out


def strings_and_variability(fmu: Fmu, log) -> dict[str, object]:
    """Strings that are not UTF-8, empty reads, fixed parameters, time going back."""
    u, d = ctypes.c_uint, ctypes.c_double
    live = Live(fmu, "s", fmu.md.guid, log)
    f, c = live.f, live.c
    out: dict[str, object] = {}
    st = ctypes.c_void_p()
    out["fmi2GetFMUstate before initialisation"] = f["fmi2GetFMUstate"](c, ctypes.byref(st))
    if st.value:
        out["fmi2SetFMUstate of it"] = f["fmi2SetFMUstate"](c, st)
        f["fmi2FreeFMUstate"](c, ctypes.byref(st))
    strings = [v.valueReference for v in fmu.vars if v.type == "String"] or [0]
    for case, raw in (("invalid UTF-8", b"\xff\xfe"), ("truncated UTF-8", b"caf\xc3"),
                      ("UTF-16 surrogate", b"\xed\xa0\x80"), ("overlong", b"\xc0\xaf")):
        vals = (ctypes.c_char_p * 1)(raw)
        out[f"fmi2SetString {case}"] = f["fmi2SetString"](c, (u * 1)(strings[0]), 1, vals)
    out["fmi2SetString NULL value"] = f["fmi2SetString"](
        c, (u * 1)(strings[0]), 1, (ctypes.c_char_p * 1)(None))
    for name in ("Real", "Integer", "Boolean", "String"):
        out[f"fmi2Get{name} nvr = 0"] = f[f"fmi2Get{name}"](c, None, 0, None)
        out[f"fmi2Set{name} nvr = 0"] = f[f"fmi2Set{name}"](c, None, 0, None)
    f["fmi2SetupExperiment"](c, 0, 0.0, 0.0, 0, 0.0)
    f["fmi2EnterInitializationMode"](c)
    f["fmi2ExitInitializationMode"](c)
    fixed = [v for v in fmu.vars if v.causality == "parameter" and v.type == "Real"
             and v.variability == "fixed"]
    if fixed:
        vr = (u * 1)(fixed[0].valueReference)
        before, after = (d * 1)(), (d * 1)()
        f["fmi2GetReal"](c, vr, 1, before)
        out["fmi2SetReal fixed parameter after initialisation"] = f["fmi2SetReal"](
            c, vr, 1, (d * 1)(before[0] + 1.0))
        f["fmi2GetReal"](c, vr, 1, after)
        out["fixed parameter unchanged"] = after[0] == before[0]
    out["fmi2DoStep 0 -> 0.1"] = f["fmi2DoStep"](c, 0.0, 0.1, 1)
    out["fmi2DoStep 0.1 -> 0.2"] = f["fmi2DoStep"](c, 0.1, 0.1, 1)
    out["fmi2DoStep back to 0"] = f["fmi2DoStep"](c, 0.0, 0.1, 1)
    out["fmi2DoStep on from 0.2"] = f["fmi2DoStep"](c, 0.2, 0.1, 1)
    saved = ctypes.c_void_p()
    f["fmi2GetFMUstate"](c, ctypes.byref(saved))
    out["fmi2DoStep 0.3 -> 0.4"] = f["fmi2DoStep"](c, 0.3, 0.1, 1)
    out["fmi2SetFMUstate at 0.3"] = f["fmi2SetFMUstate"](c, saved)
    out["fmi2DoStep 0.3 again after the restore"] = f["fmi2DoStep"](c, 0.3, 0.1, 1)
    f["fmi2FreeFMUstate"](c, ctypes.byref(saved))
    out["fmi2Reset"] = f["fmi2Reset"](c)
    f["fmi2SetupExperiment"](c, 0, 0.0, 0.0, 0, 0.0)
    f["fmi2EnterInitializationMode"](c)
    f["fmi2ExitInitializationMode"](c)
    out["fmi2DoStep from 0 after fmi2Reset"] = f["fmi2DoStep"](c, 0.0, 0.1, 1)
    f["fmi2FreeInstance"](c)
    return out


def hostile(fmus: list[Fmu], work: Path, log) -> dict[str, dict]:
    report = {}
    for i, fmu in enumerate(fmus):
        other = fmus[(i + 1) % len(fmus)]
        name = fmu.md.modelName
        print(f"hostile: {name} resource locations", file=sys.stderr, flush=True)
        report[name] = resource_locations(fmu, other, work / f"scratch_{name}", log)
        print(f"hostile: {name} strings and variability", file=sys.stderr, flush=True)
        report[name].update(strings_and_variability(fmu, log))
    return report


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("fmu_dir")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sequences", type=int, default=100)
    ap.add_argument("--calls", type=int, default=40, help="calls per sequence (at most)")
    ap.add_argument("--work", default=None, help="where to extract (default: a temp folder)")
    ap.add_argument("--hostile", action="store_true",
                    help="the fixed hostile sequences (resource locations, strings, "
                         "variability, time) on every FMU instead of random ones")
    args = ap.parse_args(argv)
    import tempfile

    work = Path(args.work or tempfile.mkdtemp(prefix="fmi_chaos_"))
    fmus = [Fmu(p, work) for p in sorted(Path(args.fmu_dir).glob("*.fmu"))]
    rng = random.Random(args.seed)
    counts: dict[str, int] = {}
    fatals: list[str] = []
    messages = [0]

    def log(env, instance, status, category, message):
        messages[0] += 1

    if args.hostile:
        report = hostile(fmus, work, log)
        print(json.dumps({"hostile": report, "log_messages": messages[0]}))
        return 0
    calls = 0
    counts["start-up:0"] = 0
    for seq in range(args.sequences):
        lives: list[Live] = []
        for j in range(rng.randint(2, 4)):
            fmu = rng.choice(fmus)
            guid = fmu.md.guid if rng.random() < 0.85 else "{00000000-0000-0000-0000-000000000000}"
            print(f"seq {seq}: instantiate {fmu.md.modelName}", file=sys.stderr, flush=True)
            try:
                live = Live(fmu, f"i{j}", guid, log)
            except Exception:  # fmpy raises on NULL: an FMU that checks the GUID refused it
                if guid == fmu.md.guid:
                    raise
                counts["fmi2Instantiate:wrong GUID refused"] = (
                    counts.get("fmi2Instantiate:wrong GUID refused", 0) + 1)
                continue
            lives.append(live)
            if rng.random() < 0.6:  # a proper start-up first, so steps and states get exercised
                f, c = live.f, live.c
                statuses = [f["fmi2SetupExperiment"](c, 0, 0.0, 0.0, 0, 0.0),
                            f["fmi2EnterInitializationMode"](c),
                            f["fmi2ExitInitializationMode"](c)]
                counts["start-up:" + str(max(statuses))] = (
                    counts.get("start-up:" + str(max(statuses)), 0) + 1)
        for _ in range(rng.randint(1, args.calls) if lives else 0):
            live = rng.choice(lives)
            name, status = one_call(rng, live)
            print(f"seq {seq}: {live.fmu.md.modelName}.{live.name} {name} -> {status}",
                  file=sys.stderr, flush=True)
            calls += 1
            key = f"{name.split('(')[0]}:{status}"
            counts[key] = counts.get(key, 0) + 1
            if status == 4:
                fatals.append(f"seq {seq}: {live.fmu.md.modelName} {name}")
        for live in lives:
            for st in live.states:
                live.f["fmi2FreeFMUstate"](live.c, ctypes.byref(st))
            live.f["fmi2FreeInstance"](live.c)
    print(json.dumps({"sequences": args.sequences, "calls": calls, "log_messages": messages[0],
                      "counts": counts, "fatals": fatals}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
