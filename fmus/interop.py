"""Run one FMU in another FMI importer (libcosim via libcosimpy, Ecos via ecospy).

Each host runs in its own process (``run_in_subprocess``): a C++ host that
crashes must not take the caller with it, and the result is judged by the
JSON file the child writes, never by its exit status alone.

Start values (parameters and the held inputs) are given by name; vectors
may be given as lists under their base name; a named choice by its item
name (``"paper_steering"``), which is handed to the host as its integer. The child steps ``n`` times
with step ``h`` from t = 0 and writes the requested outputs after the last
step. Used by tests/interop/test_fmu_*.py and as a command line::

    python -m remus_cosim.fmus.interop HOST FMU SPEC.json OUT.json   # HOST: libcosim | ecos
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from fmpy import read_model_description

from .ports import model_description_bytes, read_items

HOSTS = ("libcosim", "ecos")
TIMEOUT = 300  # s per host run


def _flatten(md, values: dict[str, Any]) -> dict[str, Any]:
    names = {v.name for v in md.modelVariables}
    out = {}
    for k, x in values.items():
        if k in names:
            out[k] = x
            continue
        xs = list(x)
        for i, xi in enumerate(xs, start=1):
            if f"{k}[{i}]" not in names:
                raise KeyError(f"{k}[{i}] is not a variable of {md.modelName}")
            out[f"{k}[{i}]"] = xi
    return out


def _typed(md, flat: dict[str, Any], fmu: str) -> list[tuple[Any, Any]]:
    by_name = {v.name: v for v in md.modelVariables}
    conv = {"Real": float, "Integer": int, "Boolean": bool, "String": str,
            "Enumeration": int}
    choices = read_items(model_description_bytes(fmu))
    out = []
    for k, x in flat.items():
        var = by_name[k]
        if k in choices and isinstance(x, str):
            values = choices[k]
            if x not in values:
                raise KeyError(f"{k} = {x!r} is not one of its items {sorted(values)}")
            x = values[x]
        out.append((var, conv[var.type](x)))
    return out


def run_libcosim(fmu: str, start: dict[str, Any], n: int, h: float,
                 outputs: list[str]) -> dict[str, float]:
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    md = read_model_description(fmu)
    step_ns = round(h * 1e9)
    ex = CosimExecution.from_step_size(step_size=step_ns)
    idx = ex.add_local_slave(local_slave=CosimLocalSlave(fmu_path=fmu, instance_name="fmu"))
    obs = CosimObserver.create_last_value()
    ex.add_observer(observer=obs)
    for var, x in _typed(md, _flatten(md, start), fmu):
        setter = {"Real": ex.real_initial_value, "Integer": ex.integer_initial_value,
                  "Enumeration": ex.integer_initial_value,
                  "Boolean": ex.boolean_initial_value, "String": ex.string_initial_value}
        setter[var.type](idx, var.valueReference, x)
    if not ex.simulate_until(target_time=n * step_ns):
        raise RuntimeError("libcosim: simulate_until failed")
    refs = {v.name: v.valueReference for v in md.modelVariables}
    values = obs.last_real_values(idx, [refs[o] for o in outputs])
    return dict(zip(outputs, values, strict=True))


def run_ecos(fmu: str, start: dict[str, Any], n: int, h: float,
             outputs: list[str]) -> dict[str, float]:
    from ecospy import EcosSimulation, EcosSimulationStructure

    md = read_model_description(fmu)
    ss = EcosSimulationStructure()
    ss.add_model("fmu", fmu)
    ss.add_parameter_set("start", {f"fmu::{var.name}": x
                                   for var, x in _typed(md, _flatten(md, start), fmu)})
    sim = EcosSimulation(structure=ss, step_size=h)
    sim.init(parameter_set="start")
    sim.step(n)
    out = {o: sim.get_real(f"fmu::{o}") for o in outputs}
    sim.terminate()
    sim.free()
    return out


def run_in_subprocess(host: str, fmu: str | Path, start: dict[str, Any], n: int, h: float,
                      outputs: list[str], workdir: Path) -> dict[str, float]:
    """Run ``host`` in a child process; return its outputs or raise with its output."""
    if host not in HOSTS:
        raise ValueError(f"unknown host {host!r}; known: {HOSTS}")
    workdir.mkdir(parents=True, exist_ok=True)
    spec = workdir / f"{host}_spec.json"
    out = workdir / f"{host}_out.json"
    spec.write_text(json.dumps({"start": start, "n": n, "h": h, "outputs": outputs}))
    r = subprocess.run([sys.executable, "-m", "remus_cosim.fmus.interop", host, str(fmu), str(spec),
                        str(out)], capture_output=True, text=True, timeout=TIMEOUT,
                       env=dict(os.environ))
    if not out.exists():
        raise RuntimeError(f"{host} wrote no result (exit status {r.returncode}):\n"
                           f"{r.stdout[-3000:]}\n{r.stderr[-3000:]}")
    return json.loads(out.read_text())


def main(argv: list[str]) -> int:
    host, fmu, spec_path, out_path = argv
    spec = json.loads(Path(spec_path).read_text())
    run = {"libcosim": run_libcosim, "ecos": run_ecos}[host]
    result = run(fmu, spec["start"], spec["n"], spec["h"], spec["outputs"])
    Path(out_path).write_text(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
