"""Plans for the C hosts (host/fmi2_host.c, host/fmi3_host.c): a bound scenario as a plan.

``write_plan`` writes the components (binary, unzipped folder, GUID), the start values with
their FMI types, the Real connections, the recorded outputs and the time grid, in the
master's component order, so the host runs what the fmpy master runs.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

PLATFORM_SUFFIX = {"linux64": ".so", "win64": ".dll", "darwin64": ".dylib",
                   # FMI 3.0 platform tuples
                   "x86_64-linux": ".so", "aarch64-linux": ".so", "x86_64-windows": ".dll"}


def unzip(fmu: Path, where: Path) -> Path:
    d = where / fmu.stem
    if not d.exists():
        with zipfile.ZipFile(fmu) as z:
            z.extractall(d)
    return d


def write_plan(scenario, where: Path, path: Path, platform: str = "linux64",
               path_of=str, binary_of=None) -> Path:
    """Write the plan of ``scenario`` (bound) to ``path``; FMUs are unzipped under ``where``.

    ``path_of`` turns a local path into the host's spelling of it (Wine: ``Z:\\...``);
    ``binary_of(unzipped_dir, model_identifier)`` overrides where the binary is.
    """
    b, sim = scenario.binding, scenario.simulation
    lines = []
    for name in scenario.components:
        iface = b.interfaces[name]
        d = unzip(Path(b.fmus[name]), where / name)
        ident = iface.model_identifier or iface.model_name
        binary = (binary_of(d, ident) if binary_of is not None else
                  d / "binaries" / platform / f"{ident}{PLATFORM_SUFFIX[platform]}")
        lines.append(f"fmu\t{name}\t{path_of(binary)}\t{path_of(d)}\t{iface.guid}")
        for var, value in b.starts.get(name, {}).items():
            v = iface.variables[var]
            code = {"Real": "R", "Integer": "I", "Boolean": "B"}[v.type]
            x = float(value) if code == "R" else float(int(value))
            lines.append(f"start\t{name}\t{code}\t{v.vr}\t{x!r}")
    for c in b.connections:
        lines.append(f"connect\t{c.src}\t{b.interfaces[c.src].variables[c.src_var].vr}\t"
                     f"{c.dst}\t{b.interfaces[c.dst].variables[c.dst_var].vr}")
    for comp, var in b.outputs:
        lines.append(f"record\t{comp}\t{b.interfaces[comp].variables[var].vr}\t{comp}.{var}")
    lines.append(f"time\t{sim.start!r}\t{sim.step!r}\t{sim.n_steps}\t{scenario.outputs.every}")
    path.write_text("\n".join(lines) + "\n")
    return path
