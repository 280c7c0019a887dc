"""Export a scenario to the system-description formats of other FMI tools.

``export_ssp(scenario, out)`` writes one SSP 1.0 archive (``.ssp``, a zip)
holding

- ``SystemStructure.ssd``: the components (``resources/<Model>.fmu``),
  their connectors (named exactly as the FMU variables, ``eta[1]``), the
  connections, the scenario's start values as one inline parameter set
  named ``default`` (SSV), and a ``DefaultExperiment`` with start and stop
  time and, as an Open Simulation Platform annotation, the fixed base step;
  and, on the system, OMSimulator's own annotation (``org.openmodelica``:
  ``oms:SimulationInformation`` with an ``oms:FixedStepMaster`` at the base
  step), without which OMSimulator's command line aborts and its engine
  steps at 1e-3 s;
- ``OspSystemStructure.xml``: the same system in OSP-IS form (StartTime,
  BaseStepSize, Simulators with stepSize and InitialValues,
  VariableConnections), for libcosim's ``cosim`` tools;
- the FMUs under ``resources/``.

So one file runs in Ecos (``ecos simulate --path X.ssp --parameterSet
default``), in libcosim (from the ``.ssp``, or from the unzipped folder's
``OspSystemStructure.xml``) and in any SSP 1.0 importer. How to run each
one, and what matches to which tolerance, is in ``docs/interop.md``.

Choices where the formats are silent or the tools differ:

- Element prefixes are exactly ``ssd:``, ``ssc:``, ``ssv:``, ``osp:`` and
  ``oms:``: Ecos and OMSimulator (pugixml) and libcosim (boost
  property_tree) match element names with their prefix, not their namespace.
- The FMUs' named choices are Integer variables (fmus/ports.py says why), so
  a choice is an Integer connector with the item's value. An FMI Enumeration
  of an FMU from elsewhere is written the same way: libcosim's SSP reader
  stops at ``ssc:Enumeration`` and ``ssv:Enumeration`` ("Don't know how to
  handle Enumeration type") and OSP-IS has none; OMSimulator sets an
  Enumeration through its Integer path (``isTypeInteger`` includes it).
- Start values go into an *inline* parameter set (``ssd:ParameterValues``)
  named ``default``: libcosim applies the first set of each component when
  none is named; Ecos applies a set only when it is named.
- What the formats cannot say is reported by :func:`export_notes` and
  printed by ``remus-cosim export-ssp``: events (no SSP/OSP-IS element;
  the other tools get none), Gauss-Seidel (libcosim and Ecos step Jacobi
  only), per-component step multiples (OSP-IS ``stepSize`` and the SSP
  ``osp:StepSizeHint`` carry them for libcosim; Ecos' SSP loader ignores
  them).
"""

from __future__ import annotations

import math
import os
import site
import sys
import sysconfig
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

from remus_cosim.scenarios.schema import Scenario

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd",
}
OSP_IS_NS = "http://opensimulationplatform.com/MSMI/OSPSystemStructure"
OSP_ANNOTATION_TYPE = "com.opensimulationplatform"
OMS_ANNOTATION_TYPE = "org.openmodelica"
# OMSimulator's fixed-step master of a weakly coupled (co-simulation) system; the
# tolerances are required attributes it does not use for a fixed step
OMS_MASTER = "oms-ma"
OMS_TOLERANCE = "0.0001"
PARAMETER_SET = "default"
GENERATION_TOOL = "remus-cosim export-ssp"

# FMI 2.0 causality -> SSP 1.0 connector kind (SSD 5.3.4)
_KIND = {
    "input": "input",
    "output": "output",
    "parameter": "parameter",
    "calculatedParameter": "calculatedParameter",
}
_TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")
# the type an SSP connector, an SSV value and an OSP-IS InitialValue are written with
_AS = {"Enumeration": "Integer"}


class ExportError(Exception):
    """The scenario cannot be written in SSP/OSP-IS form (the message says why)."""


@dataclass(frozen=True)
class _Comp:
    name: str
    model: str  # model name, for resources/<model>.fmu
    fmu: Path
    step_multiple: int
    connectors: list[tuple[str, str, str]]  # (name, kind, FMI type)
    starts: list[tuple[str, str, Any]]  # (name, FMI type, value)


for _p, _u in NS.items():
    ET.register_namespace(_p, _u)


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


def _fmt(ftype: str, value: Any) -> str:
    """A value as the text of an XML ``value`` attribute (round-trips exactly)."""
    if ftype == "Real":
        x = float(value)
        if not math.isfinite(x):
            raise ExportError(f"a Real start value must be finite, got {value!r}")
        return repr(x)
    if ftype == "Integer":
        return str(int(value))
    if ftype == "Boolean":
        return "true" if value else "false"
    return str(value)


def _seconds(x: float) -> str:
    """A time in s as short decimal text: ``3 * 0.01`` is written ``0.03``.

    libcosim truncates seconds to integer nanoseconds, so a product like
    0.030000000000000002 must not come out a hair below a whole ns either.
    """
    return repr(round(float(x), 12))


def _components(scenario: Scenario) -> list[_Comp]:
    b = scenario.binding
    used: dict[str, set[str]] = {c: set() for c in scenario.components}
    for c in b.connections:
        used[c.src].add(c.src_var)
        used[c.dst].add(c.dst_var)
    comps = []
    for name, comp in scenario.components.items():
        iface = b.interfaces[name]
        starts = b.starts.get(name, {})
        connectors, start_list = [], []
        for vname, v in iface.variables.items():
            needed = vname in starts or vname in used[name]
            if not (needed or v.causality in ("input", "output")):
                continue
            if not needed and (v.type not in _TYPES or v.causality not in _KIND):
                continue  # an unused port no tool here could read: leave it out
            if v.type not in _TYPES:
                raise ExportError(f"{name}.{vname}: FMI type {v.type} has no SSP connector "
                                  f"that libcosim and Ecos read; allowed: {', '.join(_TYPES)}")
            kind = _KIND.get(v.causality)
            if kind is None:
                raise ExportError(f"{name}.{vname}: causality {v.causality!r} cannot be an SSP "
                                  f"connector; only {', '.join(_KIND)}")
            written = _AS.get(v.type, v.type)
            connectors.append((vname, kind, written))
            if vname in starts:
                start_list.append((vname, written, starts[vname]))
        comps.append(_Comp(name, iface.model_name, Path(b.fmus[name]), comp.step_multiple,
                           connectors, start_list))
    return comps


def _resource_names(comps: list[_Comp]) -> dict[str, str]:
    """Component -> path in the archive; one file per distinct FMU."""
    by_file: dict[Path, str] = {}
    taken: set[str] = set()
    out = {}
    for c in comps:
        key = c.fmu.resolve()
        if key not in by_file:
            stem, n = c.model, 1
            while f"resources/{stem}.fmu" in taken:
                n += 1
                stem = f"{c.model}_{n}"
            by_file[key] = f"resources/{stem}.fmu"
            taken.add(by_file[key])
        out[c.name] = by_file[key]
    return out


def _ssd(scenario: Scenario, comps: list[_Comp], sources: dict[str, str]) -> bytes:
    sim = scenario.simulation
    root = ET.Element(_q("ssd", "SystemStructureDescription"), {
        "version": "1.0", "name": scenario.name, "generationTool": GENERATION_TOOL,
    })
    if scenario.description:
        root.set("description", scenario.description)
    system = ET.SubElement(root, _q("ssd", "System"), {"name": scenario.name})
    elements = ET.SubElement(system, _q("ssd", "Elements"))
    for c in comps:
        el = ET.SubElement(elements, _q("ssd", "Component"), {
            "name": c.name, "source": sources[c.name], "type": "application/x-fmu-sharedlibrary",
        })
        conns = ET.SubElement(el, _q("ssd", "Connectors"))
        for vname, kind, ftype in c.connectors:
            con = ET.SubElement(conns, _q("ssd", "Connector"), {"name": vname, "kind": kind})
            ET.SubElement(con, _q("ssc", ftype))
        if c.starts:
            bindings = ET.SubElement(el, _q("ssd", "ParameterBindings"))
            binding = ET.SubElement(bindings, _q("ssd", "ParameterBinding"))
            values = ET.SubElement(binding, _q("ssd", "ParameterValues"))
            pset = ET.SubElement(values, _q("ssv", "ParameterSet"),
                                 {"version": "1.0", "name": PARAMETER_SET})
            params = ET.SubElement(pset, _q("ssv", "Parameters"))
            for vname, ftype, value in c.starts:
                p = ET.SubElement(params, _q("ssv", "Parameter"), {"name": vname})
                ET.SubElement(p, _q("ssv", ftype), {"value": _fmt(ftype, value)})
        if c.step_multiple != 1:
            ann = ET.SubElement(ET.SubElement(el, _q("ssd", "Annotations")),
                                _q("ssc", "Annotation"), {"type": OSP_ANNOTATION_TYPE})
            ET.SubElement(ann, _q("osp", "StepSizeHint"),
                          {"value": _seconds(c.step_multiple * sim.step)})
    connections = ET.SubElement(system, _q("ssd", "Connections"))
    for sc in scenario.binding.connections:
        ET.SubElement(connections, _q("ssd", "Connection"), {
            "startElement": sc.src, "startConnector": sc.src_var,
            "endElement": sc.dst, "endConnector": sc.dst_var,
        })
    if not len(connections):
        system.remove(connections)
    oms = ET.SubElement(ET.SubElement(ET.SubElement(system, _q("ssd", "Annotations")),
                                      _q("ssc", "Annotation"), {"type": OMS_ANNOTATION_TYPE}),
                        _q("oms", "Annotations"))
    ET.SubElement(ET.SubElement(oms, _q("oms", "SimulationInformation")),
                  _q("oms", "FixedStepMaster"),
                  {"description": OMS_MASTER, "stepSize": _seconds(sim.step),
                   "absoluteTolerance": OMS_TOLERANCE, "relativeTolerance": OMS_TOLERANCE})
    exp = ET.SubElement(root, _q("ssd", "DefaultExperiment"),
                        {"startTime": _seconds(sim.start), "stopTime": _seconds(sim.stop)})
    ann = ET.SubElement(ET.SubElement(exp, _q("ssd", "Annotations")), _q("ssc", "Annotation"),
                        {"type": OSP_ANNOTATION_TYPE})
    alg = ET.SubElement(ann, _q("osp", "Algorithm"))
    ET.SubElement(alg, _q("osp", "FixedStepAlgorithm"), {"baseStepSize": _seconds(sim.step)})
    return _to_bytes(root)


def _osp(scenario: Scenario, comps: list[_Comp], sources: dict[str, str]) -> bytes:
    sim = scenario.simulation

    def sub(parent, tag, attrib=None, text=None):
        e = ET.SubElement(parent, tag, attrib or {})
        if text is not None:
            e.text = text
        return e

    # plain tags under a literal default xmlns: ElementTree's default_namespace
    # option refuses the unqualified attributes OSP-IS uses
    root = ET.Element("OspSystemStructure", {"xmlns": OSP_IS_NS, "version": "0.1"})
    sub(root, "StartTime", text=_seconds(sim.start))
    sub(root, "BaseStepSize", text=_seconds(sim.step))
    sub(root, "Algorithm", text="fixedStep")
    sims = sub(root, "Simulators")
    for c in comps:
        s = sub(sims, "Simulator", {"name": c.name, "source": sources[c.name],
                                    "stepSize": _seconds(c.step_multiple * sim.step)})
        if c.starts:
            ivs = sub(s, "InitialValues")
            for vname, ftype, value in c.starts:
                iv = sub(ivs, "InitialValue", {"variable": vname})
                sub(iv, ftype, {"value": _fmt(ftype, value)})
    if scenario.binding.connections:
        conns = sub(root, "Connections")
        for sc in scenario.binding.connections:
            vc = sub(conns, "VariableConnection")
            sub(vc, "Variable", {"simulator": sc.src, "name": sc.src_var})
            sub(vc, "Variable", {"simulator": sc.dst, "name": sc.dst_var})
    return _to_bytes(root)


def _to_bytes(root: ET.Element) -> bytes:
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def export_notes(scenario: Scenario) -> list[str]:
    """What the exported files cannot carry, one sentence each (empty: nothing lost)."""
    notes = []
    if scenario.events:
        notes.append(f"{len(scenario.events)} event(s) are not exported (SSP 1.0 and OSP-IS "
                     "have no events); the other tools run without them")
    if scenario.simulation.algorithm != "jacobi":
        notes.append(f"algorithm {scenario.simulation.algorithm!r} is not exported: libcosim "
                     "and Ecos step Jacobi only, so their results differ from this master's")
    multiples = {n: c.step_multiple for n, c in scenario.components.items() if c.step_multiple != 1}
    if multiples:
        notes.append(f"step multiples {multiples} are carried for libcosim only (OSP-IS stepSize, "
                     "osp:StepSizeHint); Ecos' SSP loader ignores them and steps every component "
                     "with the base step (OMSimulator's too: one fixed step for the system)")
    # FMUs from elsewhere may still have what OMSimulator cannot take (docs/interop.md)
    strings, named_model = [], []
    for c in _components(scenario):
        strings += [f"{c.name}.{n}" for n, _k, t in c.connectors if t == "String"]
        named_model += [f"{c.name}.{n}" for n, _k, _t in c.connectors
                        if n.split("[")[0] == "model"]
    if strings:
        notes.append(f"String connectors {strings}: OMSimulator's command line refuses them and "
                     "its Python API ignores their start values; libcosim and Ecos read them")
    if named_model:
        notes.append(f"connectors named 'model' {named_model}: OMSimulator's path handling "
                     "breaks on them")
    return notes


def export_ssp(scenario: Scenario, out: str | Path) -> Path:
    """Write ``out`` (an ``.ssp``) for a bound scenario; return its path.

    The archive holds ``SystemStructure.ssd``, ``OspSystemStructure.xml``
    and the FMUs under ``resources/`` (see the module docstring).
    """
    out = Path(out)
    if out.suffix != ".ssp":
        raise ExportError(f"{out}: the output file must end in .ssp")
    comps = _components(scenario)
    sources = _resource_names(comps)
    for c in comps:
        if not c.fmu.is_file():
            raise ExportError(f"{c.name}: FMU {c.fmu} not found; run `remus-cosim build` first")
    ssd = _ssd(scenario, comps, sources)
    osp = _osp(scenario, comps, sources)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".part")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd)
        z.writestr("OspSystemStructure.xml", osp)
        written = set()
        for c in comps:
            if sources[c.name] not in written:
                # FMUs are zips already: store them, do not deflate twice
                z.write(c.fmu, sources[c.name], compress_type=zipfile.ZIP_STORED)
                written.add(sources[c.name])
    tmp.replace(out)
    return out


def embedded_python_env(env: dict[str, str] | None = None) -> dict[str, str]:
    """The environment a non-Python FMI host needs to run pythonfmu FMUs.

    pythonfmu's FMU binaries do not link libpython, so a C/C++ host (the
    ``ecos`` command line, libcosim's ``cosim``) must preload the
    interpreter this project runs on, and the embedded interpreter must find
    its standard library and the packages the FMUs import (numpy):

    - ``LD_PRELOAD``: ``<LIBDIR>/<INSTSONAME>`` of this interpreter, e.g.
      ``/usr/lib/x86_64-linux-gnu/libpython3.11.so.1.0``;
    - ``PYTHONHOME``: ``sys.base_prefix`` (the standard library);
    - ``PYTHONPATH``: this interpreter's site-packages (a venv's too);
    - ``PATH``: this interpreter's folder first.

    Everything is derived with ``sysconfig``, nothing is hard-coded. Raises
    :class:`ExportError` for a Python built without a shared libpython.
    """
    env = dict(os.environ if env is None else env)
    libdir, soname = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("INSTSONAME")
    lib = Path(libdir or "") / (soname or "")
    if not soname or not lib.is_file() or ".so" not in lib.name:
        raise ExportError(f"this Python ({sys.executable}) has no shared libpython "
                          f"(looked for {lib}); a non-Python host cannot run pythonfmu FMUs "
                          "with it")
    env["LD_PRELOAD"] = os.pathsep.join(p for p in (str(lib), env.get("LD_PRELOAD")) if p)
    env["PYTHONHOME"] = sys.base_prefix
    paths = [p for p in site.getsitepackages() if Path(p).is_dir()]
    env["PYTHONPATH"] = os.pathsep.join(paths + [p for p in [env.get("PYTHONPATH")] if p])
    env["PATH"] = os.pathsep.join(p for p in (str(Path(sys.executable).parent), env.get("PATH"))
                                  if p)
    return env


def cli_export_ssp(args) -> int:
    """``remus-cosim export-ssp SCENARIO --out FILE [--fmu-dir DIR]``."""
    from remus_cosim.scenarios.schema import ScenarioError, load_scenario

    from .run import default_fmu_dir

    try:
        if args.fmu_dir is None:
            args.fmu_dir = default_fmu_dir(args.scenario, kind=getattr(args, "fmu_kind", None))
        scenario = load_scenario(args.scenario, fmu_dir=args.fmu_dir)
    except ScenarioError as e:
        print(e, file=sys.stderr)
        return 2
    try:
        path = export_ssp(scenario, args.out)
    except ExportError as e:
        print(f"{args.scenario}: cannot export: {e}", file=sys.stderr)
        return 2
    for note in export_notes(scenario):
        print(f"note: {note}", file=sys.stderr)
    sim = scenario.simulation
    print(f"wrote {path} (SystemStructure.ssd, OspSystemStructure.xml, "
          f"{len(scenario.components)} components, {len(scenario.binding.connections)} "
          f"connections, step {sim.step} s, stop {sim.stop} s)")
    print(f"  Ecos:     ecos simulate --path {path} --stepSize {sim.step} "
          f"--startTime {sim.start} --stopTime {sim.stop + sim.step / 2} "
          f"--parameterSet {PARAMETER_SET} --noParallel   (see docs/interop.md for the "
          "libpython preload)")
    print(f"  libcosim: CosimExecution.from_ssp_file('{path}') or from the unzipped "
          "OspSystemStructure.xml")
    return 0
