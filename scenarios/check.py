"""Checks of a schema-valid scenario against its FMUs' modelDescriptions.

Every name in a scenario (start values, connections, events, outputs,
metrics) is checked against the FMU interfaces, and every problem is
collected before anything is raised, so a user fixes a file in one pass.
"""

from __future__ import annotations

import difflib
import math
import re
from pathlib import Path
from typing import Any

from .schema import (
    Binding,
    ModelInterface,
    Problem,
    ScalarConnection,
    Scenario,
    ScenarioError,
    path_exists,
    read_interface,
    resolve_fmu,
)

_SETTABLE = ("parameter", "input")
_PY_TYPES = {
    "Real": (int, float),
    "Integer": (int,),
    "Enumeration": (int,),
    "Boolean": (bool,),
    "String": (str,),
}


def _item_value(fv, value: Any) -> int | None:
    """The FMI value of the item named ``value`` of choice ``fv`` (None: no such item).

    Scenarios name items (``dynamics = "paper_steering"``); the integer behind
    a name is the FMU's business, so a bare integer is refused too.
    """
    if not isinstance(value, str) or not fv.items:
        return None
    return fv.items.get(value)


def _list(names: list[str], limit: int = 40) -> str:
    if len(names) > limit:
        return ", ".join(names[:limit]) + f", ... ({len(names)} in all)"
    return ", ".join(names) if names else "(none)"


def _type_ok(ftype: str, value: Any) -> bool:
    if ftype == "Real":
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if ftype in ("Integer", "Enumeration"):
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, _PY_TYPES.get(ftype, (object,)))


_INT32 = (-(2**31), 2**31 - 1)


def _out_of_range(fv, value: Any) -> str | None:
    """Why ``value`` is not allowed for ``fv`` by its modelDescription (None if it is)."""
    if fv.type == "Real" and not math.isfinite(value):
        return "is not finite"
    if fv.type in ("Integer", "Enumeration") and not _INT32[0] <= value <= _INT32[1]:
        return "does not fit FMI's 32-bit Integer"
    if fv.min is not None and value < fv.min:
        return f"is below its minimum {fv.min:g}"
    if fv.max is not None and value > fv.max:
        return f"is above its maximum {fv.max:g}"
    return None


class _Checker:
    def __init__(self, scenario: Scenario, file: str, fmu_dir, broken=frozenset()):
        self.sc = scenario
        self.broken = set(broken)
        self.file = file
        self.fmu_dir = fmu_dir
        self.problems: list[Problem] = []
        self.interfaces: dict[str, ModelInterface] = {}
        self.fmus: dict[str, Path] = {}

    def add(self, path: str, msg: str) -> None:
        self.problems.append(Problem(self.file, path, msg))

    # -- references -------------------------------------------------------

    def ref(self, path: str, text: str, causalities: tuple[str, ...], role: str):
        """Resolve ``comp.var`` to (comp, [scalar names]) or None (problem added)."""
        if "." not in text:
            self.add(path, f"{text!r} is not of the form component.variable")
            return None
        comp, var = text.split(".", 1)
        if comp in self.broken:
            return None  # its own problem is already reported
        if comp not in self.sc.components:
            self.add(path, f"unknown component {comp!r} in {text!r}"
                           f"{_hint(comp, list(self.sc.components))}; components are: "
                           f"{_list(sorted(self.sc.components))}")
            return None
        iface = self.interfaces.get(comp)
        if iface is None:  # FMU missing: already reported
            return None
        names = iface.expand(var)
        allowed = iface.vector_names(*causalities)
        if not names:
            self.add(path, f"unknown {role} {text!r}{_hint(var, allowed)}; {comp} "
                           f"({iface.model_name}) {role}s are: {_list(allowed)}")
            return None
        wrong = [n for n in names if iface.variables[n].causality not in causalities]
        if wrong:
            c = iface.variables[wrong[0]].causality
            self.add(path, f"{text!r} has causality {c!r} but {_a(role)} {role} is needed; "
                           f"{comp} {role}s are: {_list(allowed)}")
            return None
        return comp, names

    # -- the checks --------------------------------------------------------

    def load_fmus(self) -> None:
        scenario_dir = self.sc.source.parent if self.sc.source else Path(".")
        for name, c in self.sc.components.items():
            p = resolve_fmu(c.fmu, scenario_dir, self.fmu_dir)
            path = f"components.{name}.fmu"
            if not path_exists(p):
                folder = p.parent
                avail = sorted(q.stem for q in folder.glob("*.fmu")) if folder.is_dir() else []
                hint = (f"FMUs in {folder}: {_list(avail)}" if avail else
                        f"no FMUs in {folder}; build them with `remus-cosim build --out {folder}`"
                        " or pass --fmu-dir")
                self.add(path, f"FMU {c.fmu!r} not found at {p}; {hint}")
                continue
            try:
                iface = read_interface(p)
            except Exception as e:  # fmpy raises plain Exceptions for bad files
                self.add(path, f"cannot read the modelDescription of {p}: {e}")
                continue
            if iface.fmi_version not in ("2.0", "3.0"):  # the fmpy master runs both
                self.add(path, f"{p} is FMI {iface.fmi_version}; only FMI 2.0 and 3.0 are "
                         "supported")
                continue
            if iface.model_identifier is None:
                self.add(path, f"{p} has no co-simulation interface; only co-simulation FMUs "
                         "are supported")
                continue
            self.fmus[name] = p
            self.interfaces[name] = iface

    def starts(self) -> dict[str, dict[str, Any]]:
        out: dict[str, dict[str, Any]] = {}
        for name, c in self.sc.components.items():
            out[name] = {}
            iface = self.interfaces.get(name)
            if iface is None:
                continue
            if c.parameter_file is not None:
                out[name].update(self._parameter_file(name, c, iface))
            for var, value in c.start.items():
                path = f"components.{name}.start.{var}"
                scal = self._scalars(path, name, iface, var, value, "start value")
                if scal:
                    out[name].update(scal)
        return out

    def _parameter_file(self, name: str, c, iface: ModelInterface) -> dict[str, Any]:
        """The coefficients of ``parameter_file`` as start values (replaces the FMU's old
        String ``parameter_set`` path: the FMU only knows its shipped sets)."""
        from remus_cosim.plant.params import COEFFICIENTS, ParameterError, load_parameter_set

        path = f"components.{name}.parameter_file"
        missing = [k for k in COEFFICIENTS if k not in iface.variables
                   or iface.variables[k].causality != "parameter"]
        if missing:
            self.add(path, f"{name} ({iface.model_name}) has no coefficient parameters "
                           f"{_list(missing, 5)}; parameter_file is for FMUs with Prestero's "
                           "coefficients as parameters (RemusPlant)")
            return {}
        if "parameter_set" in c.start:
            # a coefficient equal to the default set's value would take parameter_set's
            self.add(path, "give either parameter_file or start.parameter_set, not both")
            return {}
        base = self.sc.source.parent if self.sc.source else Path(".")
        file = base / c.parameter_file
        if file.suffix != ".toml":
            self.add(path, f"{c.parameter_file!r} is not a .toml file")
            return {}
        try:
            params = load_parameter_set(file)
        except ParameterError as e:
            self.add(path, str(e))
            return {}
        return {k: float(getattr(params, k)) for k in COEFFICIENTS}

    def _scalars(self, path, comp, iface, var, value, what) -> dict[str, Any] | None:
        names = iface.expand(var)
        if not names:
            allowed = iface.vector_names(*_SETTABLE)
            hint = _renamed(var, iface) or _hint(var, allowed)
            self.add(path, f"unknown variable {var!r} of {comp} ({iface.model_name})"
                           f"{hint}; parameters and inputs are: {_list(allowed)}")
            return None
        # a scalar for a vector sets every element (``Gamma = 15``)
        vals = value if isinstance(value, list) else [value] * len(names)
        if isinstance(value, list) and names == [var]:
            self.add(path, f"{var!r} is a scalar; got a list {value!r}")
            return None
        if len(vals) != len(names):
            self.add(path, f"{var!r} has {len(names)} elements; got {len(vals)} values {value!r}")
            return None
        out = {}
        for n, v in zip(names, vals, strict=True):
            fv = iface.variables[n]
            if fv.causality not in _SETTABLE:
                self.add(path, f"{comp}.{n} has causality {fv.causality!r}; a {what} can be "
                               f"set only on parameters and inputs: "
                               f"{_list(iface.vector_names(*_SETTABLE))}")
                return None
            if fv.items is not None:
                value_of = _item_value(fv, v)
                if value_of is None:
                    self.add(path, f"{comp}.{n} is a choice; got {v!r}, expected one of "
                                   f"its item names: {_list([repr(i) for i in fv.items])}")
                    return None
                out[n] = value_of
                continue
            if not _type_ok(fv.type, v):
                self.add(path, f"{comp}.{n} is of type {fv.type}; got {v!r} "
                               f"({type(v).__name__})")
                return None
            why = _out_of_range(fv, v)
            if why:
                self.add(path, f"{comp}.{n} = {v!r} {why} ({iface.model_name}'s "
                               "modelDescription)")
                return None
            out[n] = float(v) if fv.type == "Real" else v
        return out

    def connections(self) -> list[ScalarConnection]:
        scalar: list[ScalarConnection] = []
        fed: dict[tuple[str, str], int] = {}
        index = self.sc._orig_index.get("connections") or range(len(self.sc.connections))
        for i, conn in zip(index, self.sc.connections, strict=True):
            base = f"connections[{i}]"
            src = self.ref(f"{base}.from", conn.from_, ("output",), "output")
            dst = self.ref(f"{base}.to", conn.to, ("input",), "input")
            if src is None or dst is None:
                continue
            (sc, snames), (dc, dnames) = src, dst
            if len(snames) != len(dnames):
                self.add(base, f"{conn.from_!r} has {len(snames)} elements but {conn.to!r} has "
                               f"{len(dnames)}")
                continue
            for sn, dn in zip(snames, dnames, strict=True):
                sv = self.interfaces[sc].variables[sn]
                dv = self.interfaces[dc].variables[dn]
                if sv.type != "Real" or dv.type != "Real":
                    self.add(base, f"{sc}.{sn} ({sv.type}) -> {dc}.{dn} ({dv.type}): only Real "
                                   "connections are supported")
                    break
                if sv.unit and dv.unit and sv.unit != dv.unit:
                    self.add(base, f"unit mismatch: {sc}.{sn} is in {sv.unit!r} but {dc}.{dn} "
                                   f"expects {dv.unit!r}")
                    break
                if (dc, dn) in fed:
                    self.add(f"{base}.to", f"input {dc}.{dn} is fed twice: also by "
                                           f"connections[{fed[(dc, dn)]}]")
                    break
                if sc == dc:
                    self.add(base, f"{sc}.{sn} -> {dc}.{dn} connects a component to itself")
                    break
                fed[(dc, dn)] = i
                scalar.append(ScalarConnection(sc, sn, dc, dn))
        self.fed = fed
        return scalar

    def unfed_inputs(self, starts: dict[str, dict[str, Any]]) -> None:
        if "connections" in self.broken:
            return  # a dropped connection would show as an unfed input
        for name, iface in self.interfaces.items():
            missing = [n for n in iface.names("input")
                       if (name, n) not in self.fed and n not in starts.get(name, {})
                       and iface.variables[n].start is None]
            if missing:
                self.add(f"components.{name}", f"inputs {missing!r} have neither a connection "
                                               "nor a start value (here or in the FMU)")

    def events(self) -> list[tuple[int, str, str, Any]]:
        sim = self.sc.simulation
        out = []
        index = self.sc._orig_index.get("events") or range(len(self.sc.events))
        for i, ev in zip(index, self.sc.events, strict=True):
            base = f"events[{i}]"
            k = (ev.time - sim.start) / sim.step
            if "simulation" in self.broken:
                pass  # no valid step grid to check the time against
            elif not (sim.start <= ev.time < sim.stop):
                self.add(f"{base}.time", f"time {ev.time!r} is outside [start, stop) = "
                                         f"[{sim.start!r}, {sim.stop!r})")
            elif abs(k - round(k)) > 1e-6 * max(1.0, k):
                self.add(f"{base}.time", f"time {ev.time!r} is not on the step grid "
                                         f"start + k * {sim.step!r}")
            for key, value in ev.set.items():
                path = f"{base}.set.{key}"
                if "." in key and key.split(".", 1)[0] in self.broken:
                    continue
                if "." not in key or key.split(".", 1)[0] not in self.sc.components:
                    self.add(path, f"unknown component in {key!r}; components are: "
                                   f"{_list(sorted(self.sc.components))}")
                    continue
                comp, var = key.split(".", 1)
                iface = self.interfaces.get(comp)
                if iface is None:
                    continue
                scal = self._scalars(path, comp, iface, var, value, "event value")
                if not scal:
                    continue
                for n, v in scal.items():
                    fv = iface.variables[n]
                    if (comp, n) in self.fed:
                        self.add(path, f"{comp}.{n} is fed by connections[{self.fed[(comp, n)]}];"
                                       " an event would be overwritten at the next step")
                    elif fv.causality == "parameter" and fv.variability != "tunable":
                        self.add(path, f"{comp}.{n} is a {fv.variability} parameter; events can "
                                       "set inputs and tunable parameters only")
                    else:
                        out.append((int(round(k)), comp, n, v))
        return out

    def outputs(self) -> list[tuple[str, str]]:
        rec: list[tuple[str, str]] = []
        if self.sc.outputs.variables is None:
            for name, iface in self.interfaces.items():
                rec += [(name, n) for n in iface.names("output")
                        if iface.variables[n].type == "Real"]
        else:
            for i, text in enumerate(self.sc.outputs.variables):
                r = self.ref(f"outputs.variables[{i}]", text, ("output",), "output")
                if r:
                    rec += [(r[0], n) for n in r[1]]
        # metric signals are always recorded
        m = self.sc.metrics
        sigs = [(f"metrics.errors[{i}].actual[{j}]", a) for i, e in enumerate(m.errors)
                for j, a in enumerate(e.actual)]
        sigs += [(f"metrics.errors[{i}].desired[{j}]", d) for i, e in enumerate(m.errors)
                 for j, d in enumerate(e.desired) if isinstance(d, str)]
        sigs += [(f"metrics.settling[{i}].signal", s.signal) for i, s in enumerate(m.settling)]
        sigs += [(f"metrics.circles[{i}].{k}", getattr(c, k)) for i, c in enumerate(m.circles)
                 for k in ("x", "y")]
        sigs += [(f"metrics.paths[{i}].{k}", getattr(p, k)) for i, p in enumerate(m.paths)
                 for k in ("x", "y")]
        sigs += [(f"metrics.controls[{i}]", c) for i, c in enumerate(m.controls)]
        sigs += [(f"metrics.weights[{i}]", w) for i, w in enumerate(m.weights)]
        if m.propulsion is not None:
            sigs.append(("metrics.propulsion", m.propulsion))
        self.paths()
        for key in m.limits:
            if key not in m.controls:
                self.add(f"metrics.limits.{key}", f"{key!r} is not in metrics.controls: "
                                                  f"{_list(m.controls)}")
        for path, text in sigs:
            r = self.ref(path, text, ("output",), "output")
            if r:
                for n in r[1]:
                    if (r[0], n) not in rec:
                        rec.append((r[0], n))
        return rec

    def paths(self) -> None:
        """Path metrics: their waypoints exist, their legs are legs, names are unique."""
        m = self.sc.metrics
        names = [c.name for c in m.circles]
        for i, pm in enumerate(m.paths):
            base = f"metrics.paths[{i}]"
            if pm.name in names:
                self.add(f"{base}.name", f"{pm.name!r} is already the name of a circle or path "
                                         "metric (their traces share the cross_track. prefix)")
            names.append(pm.name)
            n = len(pm.waypoints) if pm.waypoints is not None else self._path_points(base, pm)
            if n is None:
                continue
            for j, leg in enumerate(pm.legs or []):
                if not 1 <= leg <= n - 1:
                    self.add(f"{base}.legs[{j}]", f"leg {leg} does not exist: {n} waypoints "
                                                  f"make legs 1..{n - 1}")

    def _path_points(self, base: str, pm) -> int | None:
        comp = pm.waypoints_from
        if comp not in self.sc.components:
            self.add(f"{base}.waypoints_from", f"unknown component {comp!r}"
                     f"{_hint(comp, list(self.sc.components))}; components are: "
                     f"{_list(sorted(self.sc.components))}")
            return None
        start = self.sc.components[comp].start
        missing = [k for k in ("wp_count", "wp_x", "wp_y") if k not in start]
        if missing:
            self.add(f"{base}.waypoints_from", f"component {comp!r} must set "
                     f"{', '.join(missing)} in its start values (the metric reads the path "
                     "from them)")
            return None
        n = start["wp_count"]
        if not isinstance(n, int) or isinstance(n, bool) or n < 2:
            self.add(f"{base}.waypoints_from", f"{comp}.wp_count must be an integer >= 2, "
                                               f"got {n!r}")
            return None
        for k in ("wp_x", "wp_y"):
            v = start[k]
            if not isinstance(v, list) or len(v) < n:
                self.add(f"{base}.waypoints_from", f"{comp}.{k} must list at least wp_count = "
                                                   f"{n} values, got {v!r}")
                return None
        return n

    def misc(self) -> None:
        sc = self.sc
        n = sc.simulation.n_steps if "simulation" not in self.broken else 0
        for name, c in sc.components.items():
            if n and n % c.step_multiple:
                self.add(f"components.{name}.step_multiple",
                         f"{c.step_multiple} does not divide the {n} base steps")
        if sc.reference_result is not None and sc.source is not None:
            p = sc.source.parent / sc.reference_result.file
            if not path_exists(p):
                self.add("reference_result.file", f"{sc.reference_result.file!r} not found "
                                                  f"(looked for {p})")
        if sc.plots.kind != "none":
            for role in ("plant", "controller", "reference"):
                comp = getattr(sc.plots, role)
                if role == "reference" and comp == "":
                    continue
                if comp not in sc.components and comp not in self.broken:
                    self.add(f"plots.{role}", f"unknown component {comp!r}; components are: "
                                              f"{_list(sorted(sc.components))}")
        if sc.sweep is not None:
            key = sc.sweep.variable
            comp, _, var = key.partition(".")
            if comp in self.broken:
                pass
            elif comp not in sc.components or not var:
                self.add("sweep.variable", f"{key!r} is not component.variable; components are: "
                                           f"{_list(sorted(sc.components))}")
            elif comp in self.interfaces:
                iface = self.interfaces[comp]
                if not iface.expand(var):  # one message, not one per value
                    self._scalars("sweep.variable", comp, iface, var, None, "sweep value")
                    return
                before, shown = len(self.problems), 10
                for j, v in enumerate(sc.sweep.values):
                    self._scalars(f"sweep.values[{j}]", comp, iface, var, v, "sweep value")
                bad = len(self.problems) - before
                if bad > shown:  # a long sweep: the first few, and how many in all
                    del self.problems[before + shown:]
                    self.add("sweep.values", f"... and {bad - shown} more bad values "
                                             f"({bad} of {len(sc.sweep.values)})")


def bind_scenario(scenario: Scenario, file: str, fmu_dir, broken=frozenset()) -> Binding:
    """Check ``scenario`` against its FMUs; return the scalar :class:`Binding`.

    ``broken`` names components and sections the schema check rejected:
    references to them are not reported a second time.
    """
    ch = _Checker(scenario, file, fmu_dir, broken)
    ch.load_fmus()
    starts = ch.starts()
    conns = ch.connections()
    ch.unfed_inputs(starts)
    events = ch.events()
    outputs = ch.outputs()
    ch.misc()
    if ch.problems:
        raise ScenarioError(ch.problems)
    return Binding(fmus=ch.fmus, interfaces=ch.interfaces, connections=conns, starts=starts,
                   events=events, outputs=outputs)


def vector_base(name: str) -> str:
    """``eta[3]`` -> ``eta``."""
    return re.sub(r"\[\d+\]$", "", name)


# variables renamed for OMSimulator (issue 13): old scenarios get the new name
_RENAMED = {"model": ("dynamics", "current_model")}


def _renamed(name: str, iface: ModelInterface) -> str:
    new = [n for n in _RENAMED.get(name, ()) if n in iface.variables]
    return f" (renamed to {new[0]!r})" if new else ""


def _a(word: str) -> str:
    return "an" if word[:1] in "aeiou" else "a"


def _hint(name: str, allowed: list[str]) -> str:
    """`` (did you mean 'eta'?)`` for a near miss, else ''."""
    bases = {a.split("[")[0]: a for a in allowed}
    close = difflib.get_close_matches(name.split("[")[0], list(bases), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def sweep_variant(scenario: Scenario, value: Any) -> Scenario:
    """``scenario`` with its sweep variable set to ``value`` (already checked by
    :func:`bind_scenario`), without reading the file or the FMUs again."""

    sw = scenario.sweep
    comp, _, var = sw.variable.partition(".")
    ch = _Checker(scenario, str(scenario.source), None)
    scal = ch._scalars("sweep.values", comp, scenario.binding.interfaces[comp], var, value,
                       "sweep value")
    if not scal:
        raise ScenarioError(ch.problems)
    sc = scenario.model_copy(deep=True)
    sc.components[comp].start[var] = value
    sc.sweep = None
    b = scenario.binding
    starts = {n: dict(v) for n, v in b.starts.items()}
    starts[comp].update(scal)
    sc._binding = Binding(fmus=b.fmus, interfaces=b.interfaces, connections=b.connections,
                          starts=starts, events=b.events, outputs=b.outputs)
    sc._source, sc._orig_index = scenario._source, scenario._orig_index
    sc._notes = list(scenario._notes)
    if sc.reference_result is not None:  # the reference is the file's run, not a variant's
        sc.reference_result = None
        sc._notes.append(f"reference result not compared: {sw.variable} = {value!r} is a "
                         "sweep variant")
    return sc
