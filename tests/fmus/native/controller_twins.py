"""Drive the python and the native kind of a controller FMU side by side (test helper).

- ``build_twins``: both kinds of a controller, and the python kinds a recording needs;
- ``record_inputs``: the controller's inputs at every step of a real closed-loop run of a
  shipped scenario (python kinds only), read from the outputs that feed them;
- ``drive``: one FMU instance through start values, Initialization Mode and a sequence of
  input rows, keeping every output row, step status and message;
- ``assert_twins``: outputs equal within ``REL`` relative plus ``ABS_FLOOR`` at every step;
- ``closed_loops``: a shipped scenario run twice, the controller of one kind and then of the
  other (every other FMU the python kind), for comparing the trajectories.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fmpy.fmi1 import FMICallException

from remus_cosim.fmus.build import build_fmu
from remus_cosim.fmus.native.build import build_native_fmu
from remus_cosim.fmus.testing import Instance
from remus_cosim.runner.master import master_for
from remus_cosim.scenarios.schema import load_scenario

SCENARIOS = Path(__file__).resolve().parents[3] / "scenarios"
INPUTS = ("eta", "eta_dot", "nu", "eta_d", "eta_d_dot", "eta_d_ddot", "u_d", "u_water")
WIDTH = {"u_d": 1, "u_water": 1}
REL = 1e-9  # the native kind's promise: the python kind's numbers within 1e-9 relative
ABS_FLOOR = 1e-12  # for values that are 0 up to round-off (e.g. a sum of cancelling terms)
H = 0.01


def input_names() -> list[str]:
    """The controller's input variables in the order of a row of ``record_inputs``."""
    return [n if WIDTH.get(n) == 1 else f"{n}[{i}]"
            for n in INPUTS for i in range(1, WIDTH.get(n, 6) + 1)]


def build_twins(model: str, out: Path, recording: tuple[str, ...] = ()) -> dict[str, Path]:
    """{"python": .fmu, "native": .fmu, "dir": folder of the python kinds} for ``model``."""
    py = out / "python"
    py.mkdir(parents=True, exist_ok=True)
    for m in (model, *recording):
        build_fmu(m, py)
    native = build_native_fmu(model, out / "native")
    return {"python": py / f"{model}.fmu", "native": Path(native), "dir": py}


def _run(scenario: Path, fmu_dir: Path, overrides: list[str]):
    sc = load_scenario(scenario, overrides=overrides, fmu_dir=fmu_dir)
    master, fmus = master_for(sc)
    try:
        res = master.run()
    finally:
        fmus.close()
    assert res.status == "completed", res.message
    return res


def closed_loops(scenario: str, twins: dict[str, Path], model: str, tmp: Path, stop: float,
                 overrides: tuple[str, ...] = ()) -> tuple:
    """(python-kind result, result with the native controller) of ``scenario`` to ``stop``."""
    mixed = tmp / "mixed_fmus"
    mixed.mkdir(exist_ok=True)
    for f in twins["dir"].glob("*.fmu"):
        shutil.copy(f, mixed / f.name)
    shutil.copy(twins["native"], mixed / f"{model}.fmu")
    ov = [*overrides, f"simulation.stop={stop!r}"]
    src = SCENARIOS / scenario
    return _run(src, twins["dir"], ov), _run(src, mixed, ov)


def record_inputs(scenario: str, fmu_dir: Path, tmp: Path, stop: float,
                  overrides: tuple[str, ...] = ()) -> tuple[np.ndarray, dict]:
    """(rows of the controller's inputs, the controller's start values) of a python-kind
    run of a shipped scenario up to ``stop``: the outputs connected to the controller's
    inputs, recorded at every step (Jacobi: what the controller was given); an input that
    is not connected holds its start value (default 0)."""
    src = SCENARIOS / scenario
    sc = load_scenario(src, overrides=list(overrides), fmu_dir=fmu_dir, bind=False)
    feeds = {c.to.split(".", 1)[1]: c.from_ for c in sc.connections
             if c.to.startswith("controller.")}
    start = dict(sc.components["controller"].start)
    f = tmp / f"record_{src.stem}.toml"
    f.write_text(f'schema_version = 1\nextends = "{src}"\n[outputs]\n'
                 f"variables = {json.dumps(sorted(set(feeds.values())))}\n")
    res = _run(f, fmu_dir, [*overrides, f"simulation.stop={stop!r}"])
    cols = []
    for name in INPUTS:
        n = WIDTH.get(name, 6)
        src_var = feeds.get(name)
        held = np.broadcast_to(np.ravel(np.asarray(start.get(name, 0.0), dtype=float)), (n,))
        for i in range(1, n + 1):
            if src_var is None:
                cols.append(np.full(res.n_rows, held[i - 1]))
            else:
                cols.append(res.column(src_var if n == 1 else f"{src_var}[{i}]"))
    return np.column_stack(cols), start


@dataclass
class Drive:
    outputs: np.ndarray  # one row per step (row 0: after fmi2ExitInitializationMode)
    status: list[str] = field(default_factory=list)  # per step: ok, discard, error
    init_ok: bool = True
    messages: list[str] = field(default_factory=list)
    output_names: list[str] = field(default_factory=list)


def drive(path: Path, start: dict, rows: np.ndarray, h: float = H,
          name: str = "controller") -> Drive:
    """Start values, the inputs of row 0 in Initialization Mode, then per step k >= 1:
    doStep(t_{k-1}, h) with the inputs of row k-1 (the outputs answer them) and row k set
    after it. A refused step is recorded and the run goes on with the next row."""
    inst = Instance(path, name=name, initialize=False)
    try:
        md_vars = inst.vars
        in_vrs = [md_vars[n].valueReference for n in input_names()]
        out_names = [n for n, v in md_vars.items() if v.causality == "output"]
        out_vrs = [md_vars[n].valueReference for n in out_names]
        s = inst.slave
        s.setupExperiment(startTime=0.0)
        inst.set(**start)
        s.setReal(in_vrs, [float(x) for x in rows[0]])
        s.enterInitializationMode()
        d = Drive(outputs=np.full((len(rows), len(out_vrs)), np.nan), output_names=out_names)
        try:
            s.exitInitializationMode()
        except FMICallException:
            d.init_ok = False
            d.messages = [m for _, _, m in inst.messages]
            return d
        d.outputs[0] = s.getReal(out_vrs)
        t = 0.0
        for k in range(1, len(rows)):
            try:
                s.doStep(currentCommunicationPoint=t, communicationStepSize=h)
                d.status.append("ok")
            except FMICallException as exc:
                d.status.append("discard" if "discard" in str(exc) else "error")
            t = (k) * h
            d.outputs[k] = s.getReal(out_vrs)
            s.setReal(in_vrs, [float(x) for x in rows[k]])
        d.messages = [m for _, _, m in inst.messages]
        return d
    finally:
        inst.free()


def outputs_in_initialization_mode(path: Path, start: dict, rows: np.ndarray) -> np.ndarray:
    """The outputs read in Initialization Mode after setting each row's inputs in turn (the
    law at those inputs, the state untouched), one row per input row."""
    inst = Instance(path, name="controller", initialize=False)
    try:
        md_vars = inst.vars
        in_vrs = [md_vars[n].valueReference for n in input_names()]
        out_vrs = [v.valueReference for v in md_vars.values() if v.causality == "output"]
        s = inst.slave
        s.setupExperiment(startTime=0.0)
        inst.set(**start)
        s.enterInitializationMode()
        out = []
        for row in rows:
            s.setReal(in_vrs, [float(x) for x in row])
            out.append(s.getReal(out_vrs))
        s.exitInitializationMode()
        return np.array(out)
    finally:
        inst.free()


def state_replay(path: Path, start: dict, rows: np.ndarray, k: int,
                 h: float = H) -> tuple[np.ndarray, np.ndarray]:
    """Outputs of steps k+1.. twice: straight on, and again after restoring the FMU state
    saved after step k through fmi2SerializeFMUstate / fmi2DeSerializeFMUstate."""
    inst = Instance(path, name="controller", initialize=False)
    try:
        md_vars = inst.vars
        in_vrs = [md_vars[n].valueReference for n in input_names()]
        out_vrs = [v.valueReference for v in md_vars.values() if v.causality == "output"]
        s = inst.slave
        s.setupExperiment(startTime=0.0)
        inst.set(**start)
        s.setReal(in_vrs, [float(x) for x in rows[0]])
        s.enterInitializationMode()
        s.exitInitializationMode()

        def steps(first: int) -> np.ndarray:
            out = []
            for j in range(first, len(rows)):
                s.setReal(in_vrs, [float(x) for x in rows[j - 1]])
                s.doStep(currentCommunicationPoint=(j - 1) * h, communicationStepSize=h)
                out.append(s.getReal(out_vrs))
            return np.array(out)

        for j in range(1, k + 1):
            s.setReal(in_vrs, [float(x) for x in rows[j - 1]])
            s.doStep(currentCommunicationPoint=(j - 1) * h, communicationStepSize=h)
        blob = s.serializeFMUstate(s.getFMUstate())
        first = steps(k + 1)
        state = s.deSerializeFMUstate(blob)
        s.setFMUstate(state)
        s.freeFMUstate(state)
        again = steps(k + 1)
        return first, again
    finally:
        inst.free()


def assert_twins(py: Drive, nat: Drive, what: str = "") -> float:
    """Every output of every step equal within REL relative + ABS_FLOOR; returns the largest
    relative difference seen (0.0: bit for bit)."""
    assert py.init_ok and nat.init_ok, (what, py.messages, nat.messages)
    assert py.status == nat.status, what
    assert py.output_names == nat.output_names
    a, b = py.outputs, nat.outputs
    assert a.shape == b.shape
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    close = np.abs(b - a) <= REL * np.abs(a) + ABS_FLOOR
    bad = ~(same | close)
    if bad.any():
        k, j = np.argwhere(bad)[0]
        raise AssertionError(f"{what}: step {k}, {py.output_names[j]}: python {a[k, j]!r}, "
                             f"native {b[k, j]!r} ({int(bad.sum())} values differ)")
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(same, 0.0, np.abs(b - a) / np.abs(a))
    return float(np.nanmax(rel)) if rel.size else 0.0


def assert_same_trajectories(py, nat, what: str = "") -> float:
    """Every recorded column of two runs equal within REL + ABS_FLOOR; the largest relative
    difference."""
    assert py.columns == nat.columns and py.n_rows == nat.n_rows
    a, b = py.values, nat.values
    same = a == b
    close = np.abs(b - a) <= REL * np.abs(a) + ABS_FLOOR
    bad = ~(same | close)
    if bad.any():
        k, j = np.argwhere(bad)[0]
        raise AssertionError(f"{what}: t = {py.times[k]!r}, {py.columns[j]}: python "
                             f"{a[k, j]!r}, native {b[k, j]!r}")
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.where(same, 0.0, np.abs(b - a) / np.abs(a))
    return float(np.nanmax(rel))
