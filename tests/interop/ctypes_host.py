"""A host without numpy: drive one native FMU through its C API with ctypes and the stdlib.

Run by a bare venv's Python (``python -m venv``, no packages) in
``test_native_bare_host.py``: it unzips the FMU, reads the value references from
modelDescription.xml, loads ``binaries/linux64/<id>.so``, instantiates a co-simulation
slave, sets Real start values, initialises, steps and prints the requested Real outputs
as JSON. Imports nothing outside the standard library (the test checks numpy is not
importable there)::

    python ctypes_host.py FMU.fmu SPEC.json   # SPEC: {"start": {...}, "n": N, "h": H,
                                              #        "outputs": [...]}
"""

from __future__ import annotations

import ctypes
import json
import sys
import tempfile
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

OK = 0
COSIMULATION = 1

LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int,
                          ctypes.c_char_p, ctypes.c_char_p)
ALLOCATE = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_size_t, ctypes.c_size_t)
FREE = ctypes.CFUNCTYPE(None, ctypes.c_void_p)
STEP_FINISHED = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int)


class Callbacks(ctypes.Structure):
    _fields_ = [("logger", LOGGER), ("allocateMemory", ALLOCATE), ("freeMemory", FREE),
                ("stepFinished", STEP_FINISHED), ("componentEnvironment", ctypes.c_void_p)]


def _log(env, instance, status, category, message):
    print(f"FMU log [{status}] {(message or b'').decode()}", file=sys.stderr)


def run(fmu: str, start: dict[str, float], n: int, h: float, outputs: list[str]) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        with zipfile.ZipFile(fmu) as z:
            z.extractall(tmp)
        root = ET.parse(Path(tmp) / "modelDescription.xml").getroot()
        ident = root.find("CoSimulation").get("modelIdentifier")
        vrs = {v.get("name"): int(v.get("valueReference")) for v in root.iter("ScalarVariable")}
        lib = ctypes.CDLL(str(Path(tmp) / "binaries" / "linux64" / f"{ident}.so"))
        libc = ctypes.CDLL(None)
        libc.calloc.restype, libc.calloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t] * 2
        libc.free.argtypes = [ctypes.c_void_p]
        cb = Callbacks(LOGGER(_log), ALLOCATE(libc.calloc), FREE(libc.free),
                       STEP_FINISHED(0), None)
        lib.fmi2Instantiate.restype = ctypes.c_void_p
        lib.fmi2Instantiate.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                                        ctypes.c_char_p, ctypes.POINTER(Callbacks),
                                        ctypes.c_int, ctypes.c_int]
        c = lib.fmi2Instantiate(b"bare", COSIMULATION, root.get("guid").encode(),
                                (Path(tmp) / "resources").as_uri().encode(),
                                ctypes.byref(cb), 0, 0)
        if not c:
            raise SystemExit("fmi2Instantiate returned NULL")
        comp = ctypes.c_void_p(c)

        def check(status, what):
            if status != OK:
                raise SystemExit(f"{what} returned status {status}")

        def reals(names):
            return (ctypes.c_uint * len(names))(*[vrs[x] for x in names])

        lib.fmi2SetupExperiment.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_double,
                                            ctypes.c_double, ctypes.c_int, ctypes.c_double]
        lib.fmi2DoStep.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                                   ctypes.c_int]
        check(lib.fmi2SetupExperiment(comp, 0, 0.0, 0.0, 0, 0.0), "fmi2SetupExperiment")
        names = list(start)
        values = (ctypes.c_double * len(names))(*[float(start[x]) for x in names])
        check(lib.fmi2SetReal(comp, reals(names), ctypes.c_size_t(len(names)), values),
              "fmi2SetReal")
        check(lib.fmi2EnterInitializationMode(comp), "fmi2EnterInitializationMode")
        check(lib.fmi2ExitInitializationMode(comp), "fmi2ExitInitializationMode")
        for k in range(n):
            check(lib.fmi2DoStep(comp, k * h, h, 1), "fmi2DoStep")
        out = (ctypes.c_double * len(outputs))()
        check(lib.fmi2GetReal(comp, reals(outputs), ctypes.c_size_t(len(outputs)), out),
              "fmi2GetReal")
        check(lib.fmi2Terminate(comp), "fmi2Terminate")
        lib.fmi2FreeInstance.restype = None
        lib.fmi2FreeInstance(comp)
        return dict(zip(outputs, list(out), strict=True))


if __name__ == "__main__":
    spec = json.loads(Path(sys.argv[2]).read_text())
    result = run(sys.argv[1], spec["start"], spec["n"], spec["h"], spec["outputs"])
    print(json.dumps({"outputs": result, "modules": sorted(sys.modules)}))
