"""Scenario files: the TOML schema, loading, overrides and validation.

A scenario file describes one co-simulation: which FMUs, their start
values, the connections between them, events, what to record, which
metrics to compute and, optionally, a reference result to compare with.
The format is documented in ``docs/scenarios.md``.

Public API (used by the master, the exporters and the cross-tool tests):

- :func:`load_scenario` ``(path, overrides=(), fmu_dir=None) -> Scenario``:
  read, merge ``extends``, apply ``--set`` overrides, validate the schema
  and, when ``fmu_dir`` is given (or the FMUs are paths), check every name
  against the FMUs' modelDescription. Raises :class:`ScenarioError`
  listing *every* problem at once.
- :class:`Scenario` (pydantic v2 model) with, after binding,
  ``scenario.binding`` (:class:`Binding`): resolved FMU paths, the FMU
  interfaces, the connections expanded to scalar variables and the start
  values expanded to scalar variables.

Validation style follows FMPy's validator: collect all problems, each with
file, key path, bad value and what is allowed; never a warning for a typo.
"""

from __future__ import annotations

import copy
import difflib
import functools
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    AllowInfNan,
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
    model_validator,
)

SCHEMA_VERSION = 1

# A start value or event value: FMI Real/Integer/Boolean/String, or a list
# of numbers for a whole vector (``eta0 = [1, 0, 0, 0, 0, 0]``). NaN and inf
# pass the schema here and are refused by the check against the FMU, which
# names the variable; every other number in a scenario must be finite.
_AnyFloat = Annotated[float, AllowInfNan(True)]
Value = bool | int | _AnyFloat | str | list[_AnyFloat]

# The most base steps one run may take: the master preallocates the recorded
# rows, and a run this long (e.g. 5e5 s at 0.01 s) already takes hours here.
MAX_STEPS = 50_000_000

_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_REF_RE = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\.([A-Za-z_][A-Za-z0-9_.]*(\[[0-9]+\])?)$")


# --------------------------------------------------------------------------
# problems


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a scenario: where, and what."""

    file: str
    path: str
    message: str

    def __str__(self) -> str:
        where = f"{self.file}: {self.path}" if self.path else self.file
        return f"{where}: {self.message}"


class ScenarioError(Exception):
    """A scenario file is unusable; ``problems`` lists every reason."""

    def __init__(self, problems: list[Problem]):
        self.problems = list(problems)
        super().__init__("\n".join(str(p) for p in self.problems))


# --------------------------------------------------------------------------
# schema


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", populate_by_name=True, allow_inf_nan=False)


class Simulation(_Strict):
    """``[simulation]``: fixed-step master settings (times in s)."""

    start: float = 0.0
    stop: float
    step: float
    algorithm: Literal["jacobi", "gauss-seidel"] = "jacobi"

    def problems(self) -> list[tuple[str, str]]:
        """(key, message) for every timing problem; checked by :func:`load_scenario`.

        Kept out of pydantic validators so that all of them are reported
        together, with the rest of the file's problems.
        """
        out = []
        ok_step = self.step > 0 and math.isfinite(self.step)
        if not ok_step:
            out.append(("simulation.step",
                        f"step must be a positive number of seconds, got {self.step!r}"))
        if not self.stop > self.start:
            out.append(("simulation.stop",
                        f"stop ({self.stop!r}) must be after start ({self.start!r})"))
        elif ok_step:
            n = (self.stop - self.start) / self.step
            if not n <= MAX_STEPS:  # also catches an overflow to inf
                out.append(("simulation",
                            f"(stop - start) / step = {n:.6g} steps is more than the "
                            f"{MAX_STEPS:.0e} one run may take; use a larger step or a "
                            "shorter run"))
            elif abs(n - round(n)) > 1e-6 * max(1.0, n):
                out.append(("simulation.stop",
                            f"stop - start = {self.stop - self.start!r} s is not a whole number "
                            f"of steps of {self.step!r} s ({n:.6g} steps); "
                            "choose stop = start + N * step"))
        return out

    @property
    def n_steps(self) -> int:
        """Number of base communication steps from start to stop."""
        return int(round((self.stop - self.start) / self.step))


class Component(_Strict):
    """``[components.NAME]``: one FMU instance."""

    fmu: str = Field(description="model name looked up in --fmu-dir, or a path to an .fmu")
    step_multiple: int = Field(1, ge=1, description="steps every N base steps, with N*step")
    start: dict[str, Value] = Field(default_factory=dict,
                                    description="parameters and start values by variable")
    parameter_file: str | None = Field(
        None, description="a REMUS coefficient file (plant/data format), relative to the "
                          "scenario file: its coefficients become start values ('start' wins)")
    description: str = ""


class Connection(_Strict):
    """``[[connections]]``: ``from = "comp.output"``, ``to = "comp.input"``.

    A whole vector (``plant.eta``) expands to ``eta[1]..eta[n]``.
    """

    from_: str = Field(alias="from")
    to: str


class Event(_Strict):
    """``[[events]]``: at ``time`` (on the step grid) set ``comp.var`` values."""

    time: float
    set: dict[str, Value]


class Outputs(_Strict):
    """``[outputs]``: what to record (default: every Real output)."""

    variables: list[str] | None = None
    every: int = Field(1, ge=1, description="record every N base steps")


class ErrorMetric(_Strict):
    """An error signal: the norm of ``desired - actual`` (vectors pairwise)."""

    name: str
    actual: list[str]
    desired: list[str | float]
    angle: bool = Field(False, description="wrap differences to (-pi, pi]")

    @model_validator(mode="after")
    def _same_length(self) -> ErrorMetric:
        if len(self.actual) != len(self.desired):
            raise ValueError(
                f"actual has {len(self.actual)} entries, desired {len(self.desired)}; "
                "they must pair up"
            )
        return self


class SettlingMetric(_Strict):
    """2 % settling time (and overshoot) of one signal towards ``target``."""

    name: str
    signal: str
    target: float
    band: float = Field(0.02, gt=0, description="fraction of |target - initial|")


class CircleMetric(_Strict):
    """Cross-track error to a circle: ``| ||(x, y) - centre|| - radius |``."""

    name: str
    x: str
    y: str
    centre: tuple[float, float]
    radius: float = Field(gt=0)


class PathMetric(_Strict):
    """Cross-track error on the legs of a waypoint path, turns excluded, and the time to
    complete the path (analysis.metrics.path_figures)."""

    name: str
    x: str
    y: str
    waypoints: list[tuple[float, float]] | None = Field(
        None, description="the path's (x, y) points, m; or waypoints_from")
    waypoints_from: str | None = Field(
        None, description="a component whose start values wp_count, wp_x, wp_y give them")
    legs: list[int] | None = Field(
        None, description="legs judged, 1-based (leg k from point k to k + 1); default all")
    turn_in: float = Field(0.0, ge=0, description="m after each leg's start not judged")
    turn_out: float = Field(0.0, ge=0, description="m before each leg's end not judged")
    accept_radius: float | None = Field(
        None, gt=0, description="leg switching as the guidance does it, m; default the "
                                "waypoints component's accept_radius start value, else 2 m")

    @model_validator(mode="after")
    def _one_source(self) -> PathMetric:
        if (self.waypoints is None) == (self.waypoints_from is None):
            raise ValueError("give exactly one of waypoints and waypoints_from")
        if self.waypoints is not None and len(self.waypoints) < 2:
            raise ValueError(f"waypoints needs at least 2 points, got {len(self.waypoints)}")
        return self


class Metrics(_Strict):
    """``[metrics]``: which numbers ``run`` computes into metrics.json."""

    transient: float = Field(0.0, ge=0, description="errors are judged after this time, s")
    errors: list[ErrorMetric] = Field(default_factory=list)
    settling: list[SettlingMetric] = Field(default_factory=list)
    circles: list[CircleMetric] = Field(default_factory=list)
    paths: list[PathMetric] = Field(default_factory=list)
    controls: list[str] = Field(default_factory=list,
                                description="actuator signals: integrals, variation, peak")
    limits: dict[str, float] = Field(default_factory=dict,
                                     description="actuator limit per control signal")
    weights: list[str] = Field(default_factory=list, description="weight norms: max")
    propulsion: str | None = Field(None, description="propeller speed signal (rpm): the "
                                                     "energy proxy, integral of |n/1000|^3")


class ReferenceResult(_Strict):
    """``[reference_result]``: a committed result to compare with."""

    file: str
    atol: float = Field(1e-6, ge=0)
    rtol: float = Field(1e-6, ge=0)
    variables: list[str] | None = None


class Plots(_Strict):
    """``[plots]``: which figure set and which components play which role."""

    kind: Literal["steering", "diving", "6dof", "none"] = "none"
    plant: str = "plant"
    controller: str = "controller"
    reference: str = Field("reference", description='"" when the set-point is constant')


class Sweep(_Strict):
    """``[sweep]``: run once per value of one start value (``comp.var``)."""

    variable: str
    values: list[Value] = Field(min_length=1)


class Scenario(_Strict):
    """One scenario file, validated. See the module docstring and docs/scenarios.md."""

    schema_version: int
    description: str = ""
    simulation: Simulation
    components: dict[str, Component] = Field(min_length=1)
    connections: list[Connection] = Field(default_factory=list)
    events: list[Event] = Field(default_factory=list)
    outputs: Outputs = Field(default_factory=Outputs)
    metrics: Metrics = Field(default_factory=Metrics)
    reference_result: ReferenceResult | None = None
    plots: Plots = Field(default_factory=Plots)
    sweep: Sweep | None = None

    _source: Path | None = PrivateAttr(default=None)
    _binding: Binding | None = PrivateAttr(default=None)
    _notes: list[str] = PrivateAttr(default_factory=list)  # what --set overrides implied
    # original positions of [[connections]] / [[events]] kept after salvage
    _orig_index: dict[str, list[int]] = PrivateAttr(default_factory=dict)

    @field_validator("schema_version")
    @classmethod
    def _version(cls, v: int) -> int:
        if v != SCHEMA_VERSION:
            raise ValueError(f"schema_version {v!r} is not supported; allowed: {SCHEMA_VERSION}")
        return v

    @field_validator("components")
    @classmethod
    def _names(cls, v: dict[str, Component]) -> dict[str, Component]:
        bad = [n for n in v if not _NAME_RE.match(n)]
        if bad:
            raise ValueError(
                f"component names {bad!r} are not identifiers (letters, digits, _)"
            )
        return v

    @property
    def source(self) -> Path | None:
        """The file this scenario was read from."""
        return self._source

    @property
    def binding(self) -> Binding:
        """FMU paths, interfaces, scalar connections and start values.

        Filled by :func:`load_scenario` when the FMUs could be found.
        """
        if self._binding is None:
            raise RuntimeError("scenario not bound to FMUs; call load_scenario(..., fmu_dir=...)")
        return self._binding

    @property
    def name(self) -> str:
        return self._source.stem if self._source else "scenario"

    @property
    def notes(self) -> list[str]:
        """What the ``--set`` overrides implied beyond their values (e.g. a skipped reference)."""
        return list(self._notes)


# --------------------------------------------------------------------------
# FMU interfaces


@dataclass(frozen=True)
class Variable:
    """One FMI scalar variable, as the validator and master need it."""

    name: str
    vr: int
    type: str  # "Real", "Integer", "Boolean", "String", "Enumeration"
    causality: str
    variability: str
    unit: str | None
    start: Any
    min: float | None = None  # declared bounds (Real, Integer)
    max: float | None = None
    # a named choice (an Integer with items, or an FMI Enumeration): item name -> value;
    # scenarios write the names, the FMU gets the values
    items: dict[str, int] | None = None
    description: str = ""

    def item_name(self, value: int) -> str | None:
        """The item name of a choice's value (None: not an item, or not a choice)."""
        for name, v in (self.items or {}).items():
            if v == value:
                return name
        return None


@dataclass
class ModelInterface:
    """The variables of one FMU (from its modelDescription.xml)."""

    model_name: str
    guid: str
    fmi_version: str
    generation_tool: str | None
    variables: dict[str, Variable]
    model_identifier: str | None = None

    def names(self, *causalities: str) -> list[str]:
        return [n for n, v in self.variables.items()
                if not causalities or v.causality in causalities]

    def expand(self, name: str) -> list[str]:
        """``name`` itself if it is a scalar variable, else its elements ``name[i]``."""
        if name in self.variables:
            return [name]
        elems = []
        i = 1
        while f"{name}[{i}]" in self.variables:
            elems.append(f"{name}[{i}]")
            i += 1
        return elems

    def vector_names(self, *causalities: str) -> list[str]:
        """Variable names with vectors shown once as ``eta[1..6]`` (for messages)."""
        out: list[str] = []
        seen: dict[str, int] = {}
        for n in self.names(*causalities):
            m = re.match(r"^(.*)\[(\d+)\]$", n)
            if m:
                base = m.group(1)
                if base not in seen:
                    seen[base] = len(out)
                    out.append(base)
                out[seen[base]] = f"{base}[1..{m.group(2)}]"
            else:
                out.append(n)
        return out




def read_interface(fmu_path: str | Path) -> ModelInterface:
    """Read an FMU's (or an extracted FMU folder's) modelDescription via fmpy.

    Cached per file (path, size, modification time): validating a scenario,
    a sweep or a campaign reads each FMU once.
    """
    p = Path(fmu_path).resolve()
    st = p.stat() if p.is_file() else (p / "modelDescription.xml").stat()
    return _read_interface(p, st.st_size, st.st_mtime_ns)


# FMI 3.0 scalar types under their FMI 2.0 names, which the binding and the master use (an
# FMI 3.0 FMU's Float64 is set with fmi3SetFloat64 where an FMI 2.0 Real is set with
# fmi2SetReal); the other FMI 3.0 types keep their names and are refused where unsupported
FMI3_TYPES = {"Float64": "Real", "Int32": "Integer"}


@functools.lru_cache(maxsize=64)
def _read_interface(p: Path, _size: int, _mtime: int) -> ModelInterface:
    from fmpy import read_model_description

    from remus_cosim.fmus.ports import model_description_bytes, read_items

    # validate=False: pythonfmu output lacks InitialUnknowns; `fmpy validate` is the FMU tests job
    md = read_model_description(str(p), validate=False)
    choices = read_items(model_description_bytes(p))
    variables = {}
    for v in md.modelVariables:
        if v.causality == "independent":  # FMI 3.0's time: the master's, never connected
            continue
        dt = getattr(v, "declaredType", None)
        unit = getattr(v, "unit", None)
        if unit is None and dt is not None:
            unit = getattr(dt, "unit", None)
        lo = _number(getattr(v, "min", None) if getattr(v, "min", None) is not None
                     else getattr(dt, "min", None))
        hi = _number(getattr(v, "max", None) if getattr(v, "max", None) is not None
                     else getattr(dt, "max", None))
        variables[v.name] = Variable(
            name=v.name, vr=int(v.valueReference), type=FMI3_TYPES.get(v.type, v.type),
            causality=v.causality,
            variability=v.variability, unit=unit or None, start=v.start,
            min=lo, max=hi, items=choices.get(v.name), description=v.description or "",
        )
    ident = md.coSimulation.modelIdentifier if md.coSimulation is not None else None
    return ModelInterface(
        model_name=md.modelName, guid=md.guid, fmi_version=md.fmiVersion,
        generation_tool=md.generationTool, variables=variables, model_identifier=ident,
    )


def _number(x: Any) -> float | None:
    if x is None:
        return None
    try:
        return float(x)
    except (TypeError, ValueError):
        return None


@dataclass(frozen=True)
class ScalarConnection:
    """One scalar connection ``src.src_var -> dst.dst_var`` (Real)."""

    src: str
    src_var: str
    dst: str
    dst_var: str


@dataclass
class Binding:
    """A scenario resolved against its FMUs."""

    fmus: dict[str, Path]
    interfaces: dict[str, ModelInterface]
    connections: list[ScalarConnection]
    starts: dict[str, dict[str, Any]]  # component -> scalar variable -> value
    events: list[tuple[int, str, str, Any]] = field(default_factory=list)  # (step, comp, var, v)
    outputs: list[tuple[str, str]] = field(default_factory=list)  # recorded (comp, var)


# --------------------------------------------------------------------------
# loading


def _fmt_path(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out


# A scenario or campaign file is a few kB written by hand (a generated sweep of
# 100 000 values is about 1 MB); anything far bigger, or not a regular file (a
# device, a FIFO, a socket), is refused before it is read: /dev/zero would be
# read until memory runs out, a FIFO would block for ever.
MAX_FILE_BYTES = 16_000_000
# tables and arrays inside one another; deeper is refused before anything walks it
# (tomllib, the merge of extends and the schema all recurse)
MAX_NESTING = 32
MAX_EXTENDS = 16  # files in one extends chain


def read_file_bytes(path: Path) -> bytes:
    """The bytes of a scenario or campaign file; ScenarioError if it is not a regular
    file of at most MAX_FILE_BYTES."""
    import os
    import stat

    try:
        st = os.stat(path)
    except RuntimeError:  # a symbolic link loop (Path methods in some versions)
        raise ScenarioError([Problem(str(path), "", "cannot read the file: symbolic link "
                                                    "loop")]) from None
    except OSError as e:
        raise ScenarioError([Problem(str(path), "", f"cannot read the file: {e.strerror}")]) \
            from None
    if not stat.S_ISREG(st.st_mode):
        kind = ("a folder" if stat.S_ISDIR(st.st_mode) else "a FIFO" if stat.S_ISFIFO(
            st.st_mode) else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(
            st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode) else "not a regular file")
        raise ScenarioError([Problem(str(path), "", f"not a regular file ({kind}); give a "
                                                    "TOML file")])
    if st.st_size > MAX_FILE_BYTES:
        raise ScenarioError([Problem(str(path), "", f"{st.st_size} bytes: larger than the "
                                                    f"{MAX_FILE_BYTES} bytes a scenario or "
                                                    "campaign file may have")])
    try:
        # O_NONBLOCK: should the file have been swapped for a FIFO since, no wait
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        with os.fdopen(fd, "rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
    except OSError as e:
        raise ScenarioError([Problem(str(path), "", f"cannot read the file: {e.strerror}")]) \
            from None
    if len(raw) > MAX_FILE_BYTES:
        raise ScenarioError([Problem(str(path), "", f"larger than the {MAX_FILE_BYTES} bytes "
                                                    "a scenario or campaign file may have")])
    return raw


def nesting_depth(data: Any) -> int:
    """How deep tables and arrays nest in ``data`` (iterative: no recursion limit)."""
    deepest, todo = 0, [(data, 1)]
    while todo:
        x, d = todo.pop()
        if isinstance(x, dict | list):
            deepest = max(deepest, d)
            if d <= MAX_NESTING:
                todo.extend((v, d + 1) for v in (x.values() if isinstance(x, dict) else x))
    return deepest


def parse_toml_file(path: Path) -> dict:
    """Read and parse one TOML file; every problem as a ScenarioError naming the file."""
    raw = read_file_bytes(path)
    if raw.startswith(b"\xef\xbb\xbf"):
        raise ScenarioError([Problem(str(path), "", "starts with a UTF-8 byte order mark "
                                                    "(BOM), which TOML does not allow; save "
                                                    "it as UTF-8 without BOM")])
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        line = raw[: e.start].count(b"\n") + 1
        problem = Problem(str(path), "", f"not UTF-8 text: byte 0x{e.object[e.start]:02x} at "
                                         f"line {line} (offset {e.start}); TOML files are "
                                         "UTF-8, save it as UTF-8")
        raise ScenarioError([problem]) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError([Problem(str(path), "", f"not valid TOML: {e}")]) from None
    except RecursionError:
        data = None
    if data is None or nesting_depth(data) > MAX_NESTING:
        raise ScenarioError([Problem(str(path), "", f"tables or arrays nested more than "
                                                    f"{MAX_NESTING} deep")])
    return data


def _read_toml(path: Path, seen: tuple[Path, ...] = ()) -> dict:
    """Read TOML and resolve ``extends`` (tables merge, arrays replace)."""
    data = parse_toml_file(path)
    base = data.pop("extends", None)
    if base is None:
        return data
    if not isinstance(base, str):
        raise ScenarioError([Problem(str(path), "extends",
                                     f"must be a file name (string), got {base!r}")])
    if "\0" in base:
        raise ScenarioError([Problem(str(path), "extends",
                                     f"{base!r} is not a file name (it holds a NUL character)")])
    try:
        base_path = (path.parent / base).resolve()
        here = path.resolve()
    except (RuntimeError, OSError) as e:  # a symbolic link loop
        raise ScenarioError([Problem(str(path), "extends", f"{base!r} cannot be resolved: "
                                                           f"{e}")]) from None
    if base_path in seen or base_path == here:
        raise ScenarioError([Problem(str(path), "extends", f"circular extends of {base!r}")])
    if len(seen) + 1 >= MAX_EXTENDS:
        raise ScenarioError([Problem(str(path), "extends", f"more than {MAX_EXTENDS} files "
                                                           "in one extends chain")])
    if not path_exists(base_path):
        raise ScenarioError([Problem(str(path), "extends", f"file {base!r} not found "
                                                           f"(looked in {path.parent})")])
    parent = _read_toml(base_path, seen + (here,))
    # a variant differs from its base by definition: never inherit its reference result
    parent.pop("reference_result", None)
    return _merge(parent, data)


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out


def parse_override(text: str) -> tuple[str, str, Any]:
    """``comp.var=value`` -> (comp, var, value); the value is read as TOML, else a string."""
    if "=" not in text:
        raise ValueError(f"--set {text!r}: expected COMP.VAR=VALUE")
    key, raw = text.split("=", 1)
    key = key.strip()
    m = _REF_RE.match(key)
    if not m:
        raise ValueError(f"--set {text!r}: {key!r} is not of the form component.variable")
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return m.group(1), m.group(2), value


_MISSING = object()


def _apply_overrides(data: dict, overrides, file: str, notes: list[str] | None = None,
                     origins: dict[str, str] | None = None) -> list[Problem]:
    """Apply ``--set`` strings to the raw scenario; what they imply goes to ``notes``.

    ``origins`` receives key path -> ``--set`` text for every value set, so a
    problem with that value is reported against the command line, not the file.
    """
    problems = []
    changed: list[str] = []
    for text in overrides:
        try:
            comp, var, value = parse_override(text)
        except ValueError as e:
            problems.append(Problem(file, "--set", str(e)))
            continue
        if comp == "simulation":
            table = data.setdefault("simulation", {})
            if not isinstance(table, dict):
                problems.append(Problem(f"--set {text}", "simulation",
                                        "the file's simulation is not a table"))
                continue
            path = f"simulation.{var}"
        else:
            comps = data.get("components")
            if (not isinstance(comps, dict) or comp not in comps
                    or not isinstance(comps[comp], dict)):
                known = sorted(comps) if isinstance(comps, dict) else []
                problems.append(Problem(file, "--set",
                                        f"unknown component {comp!r} in {text!r}; components "
                                        f"are: {', '.join(known)}; or use "
                                        "simulation.start/stop/step/algorithm"))
                continue
            if var in ("fmu", "step_multiple", "parameter_file"):  # the component's own keys
                table, path = comps[comp], f"components.{comp}.{var}"
                if (var == "fmu" and value != comps[comp].get("fmu")
                        and data.pop("reference_result", None) is not None
                        and notes is not None):
                    # the committed reference is the composition before the swap
                    notes.append(f"reference result not compared: --set {text} swaps an FMU")
            else:
                table = comps[comp].setdefault("start", {})
                if not isinstance(table, dict):
                    problems.append(Problem(f"--set {text}", f"components.{comp}.start",
                                            "the file's start is not a table"))
                    continue
                path = f"components.{comp}.start.{var}"
        if table.get(var, _MISSING) != value:
            changed.append(text)
        table[var] = value
        if origins is not None:
            origins[path] = text
    if changed and data.pop("reference_result", None) is not None and notes is not None:
        # the committed reference is a run of the file as it is
        notes.append(f"reference result not compared: --set {', '.join(changed)} "
                     f"change{'s' if len(changed) == 1 else ''} the run the reference was "
                     "made with")
    return problems


def _attribute(problems: list[Problem], origins: dict[str, str]) -> list[Problem]:
    """Report a problem with a value that came from ``--set`` against that ``--set``."""
    if not origins:
        return problems
    out = []
    for p in problems:
        text = next((t for k, t in origins.items()
                     if p.path == k or p.path.startswith((k + ".", k + "["))
                     or (p.path == "simulation" and k.startswith("simulation."))), None)
        out.append(Problem(f"--set {text}", p.path, p.message) if text else p)
    return out


def _schema_problems(e: ValidationError, file: str, root: type[BaseModel] | None = None
                     ) -> list[Problem]:
    """Pydantic's errors as Problem lines (``root``: the file's model; default Scenario)."""
    problems = []
    for err in e.errors(include_url=False):
        value = err.get("input")
        loc = _user_loc(tuple(err["loc"]), value)
        if loc is None:
            continue  # the error of a union's other branch: not what the file meant
        typ = err["type"]
        scalar_union = len(loc) > 1 and loc[-1] in _TYPE_TAGS and isinstance(loc[-2], int)
        if scalar_union:  # one error per type the item could have been: say it once
            loc = loc[:-1]
        path = _fmt_path(loc)
        if typ == "extra_forbidden":
            allowed = _allowed_keys(loc[:-1], root or Scenario)
            msg = f"unknown key {loc[-1]!r}"
            close = difflib.get_close_matches(str(loc[-1]), allowed, n=1)
            if close:
                msg += f" (did you mean {close[0]!r}?)"
            if allowed:
                msg += f"; allowed keys here: {', '.join(allowed)}"
        elif scalar_union:
            msg = f"{value!r} is not a number (or true / false)"
        elif typ == "union_tag_not_found":
            msg = (f"a distribution table needs dist = \"uniform\", \"normal\", \"truncnormal\", "
                   f"\"lognormal\", \"choice\" or \"seed\" (got {value!r})")
        elif typ == "missing":
            msg = "required key is missing"
        elif typ == "literal_error":
            msg = f"{value!r} is not allowed; {err['msg'].lower()}"
        elif typ == "value_error":
            msg = err["msg"].removeprefix("Value error, ")
        else:
            msg = f"{err['msg']} (got {value!r})"
        problem = Problem(file, path, msg)
        if problem not in problems:
            problems.append(problem)
    return problems


# pydantic names of union branches and validators: tagged-union[...], list[...], ...
_PYDANTIC_LABEL = re.compile(r"^[a-z-]+\[.*\]$")
_TYPE_TAGS = {"float", "int", "bool", "str"}


def _user_loc(loc: tuple, value: Any) -> tuple | None:
    """``loc`` without pydantic's names of union branches and validators (the key path
    as the file spells it); None if the error is that of a branch the value is not
    of (a table checked as a list, a list as a table)."""
    out: list = []
    skip_next: set[str] | None = None
    for i, part in enumerate(loc):
        if skip_next is not None:
            drop = part in skip_next if skip_next else True
            skip_next = None
            if drop:
                continue
        if isinstance(part, str) and _PYDANTIC_LABEL.match(part):
            # the value given for the whole union: is this the branch it meant?
            whole = len(loc) - i <= (2 if part.startswith("tagged-union[") else 1)
            if whole and part.startswith("list[") and isinstance(value, dict):
                return None
            if whole and part.startswith("tagged-union[") and not isinstance(value, dict):
                return None
            if part.startswith("tagged-union["):
                skip_next = set()  # the tag itself (the dist name) follows
            elif part.startswith("union["):
                skip_next = _TYPE_TAGS
            continue
        out.append(part)
    return tuple(out)


def _allowed_keys(loc: tuple, root: type[BaseModel]) -> list[str]:
    """The keys allowed at ``loc`` (walking the pydantic models from ``root``)."""
    model: Any = root
    i = 0
    while i < len(loc):
        part = loc[i]
        if not (isinstance(model, type) and issubclass(model, BaseModel)):
            return []
        f = model.model_fields.get(part) or next(
            (fi for fi in model.model_fields.values() if fi.alias == part), None)
        if f is None:
            return []
        ann = f.annotation
        model = _inner_model(ann)
        origin = getattr(ann, "__origin__", None)
        if origin in (dict, list) and i + 1 < len(loc):
            i += 1  # skip the dict key or list index
        i += 1
    if isinstance(model, type) and issubclass(model, BaseModel):
        return [fi.alias or n for n, fi in model.model_fields.items()]
    return []


def _inner_model(ann: Any) -> Any:
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    for a in getattr(ann, "__args__", ()) or ():
        m = _inner_model(a)
        if m is not None:
            return m
    return None


def load_scenario(path: str | Path, overrides: list[str] | tuple[str, ...] = (),
                  fmu_dir: str | Path | None = None, bind: bool = True) -> Scenario:
    """Read, merge, override and validate a scenario; bind it to its FMUs.

    ``overrides`` are ``"comp.var=value"`` strings (``--set``); a value is
    parsed as TOML (``1.5``, ``"text"``, ``[1, 2]``) and falls back to a
    string. ``simulation.stop=50`` changes the simulation table;
    ``controller.fmu=PidController`` and ``comp.step_multiple=2`` change the
    component's own keys.
    FMUs named by model name are looked up as ``fmu_dir/<name>.fmu``
    (default ``build/fmus``); a value with a ``/`` or ending in ``.fmu`` is
    a path relative to the scenario file. With ``bind=False`` only the
    schema is checked (no FMU needed).

    Raises :class:`ScenarioError` with every problem found.
    """
    path = Path(path)
    file = str(path)
    data = _read_toml(path)
    notes: list[str] = []
    origins: dict[str, str] = {}
    problems = _apply_overrides(data, overrides, file, notes, origins)
    broken: set[str] = set()
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as e:
        problems += _schema_problems(e, file)
        scenario, broken = _salvage(data, e)
    if scenario is None:
        raise ScenarioError(_attribute(problems, origins))
    scenario._source = path
    scenario._notes = notes
    if "simulation" not in broken:
        sim_problems = scenario.simulation.problems()
        problems += [Problem(file, k, m) for k, m in sim_problems]
        if sim_problems:
            broken.add("simulation")  # no step grid: skip the checks that need one
    if bind:
        from .check import bind_scenario

        try:
            scenario._binding = bind_scenario(scenario, file, fmu_dir, broken)
        except ScenarioError as e:
            problems += e.problems
    if problems:
        raise ScenarioError(_attribute(problems, origins))
    return scenario


def _delete(data: Any, loc: tuple) -> None:
    for part in loc[:-1]:
        try:
            data = data[part]
        except (KeyError, IndexError, TypeError):
            return
    if isinstance(data, dict):
        data.pop(loc[-1], None)


def _salvage(data: dict, e: ValidationError) -> tuple[Scenario | None, set[str]]:
    """Drop the parts pydantic rejected, so the other checks can still run.

    Returns the reduced scenario (None if nothing sensible is left) and the
    names of what was dropped: component names and section names; checks
    that refer to them stay silent, so no problem is reported twice.
    """
    data = copy.deepcopy(data)
    broken: set[str] = set()
    drop: dict[str, set[int]] = {"connections": set(), "events": set()}
    errors = e.errors()
    # unknown keys: just forget them, the rest of their table is still checked
    for err in errors:
        if err["type"] == "extra_forbidden":
            _delete(data, err["loc"])
    for err in errors:
        loc = err["loc"]
        if not loc:
            return None, broken
        if err["type"] == "extra_forbidden":
            continue
        top = loc[0]
        if top == "components" and len(loc) > 1 and isinstance(data.get("components"), dict):
            broken.add(str(loc[1]))
        elif top in drop and len(loc) > 1 and isinstance(loc[1], int):
            drop[top].add(loc[1])
        else:
            broken.add(str(top))
    comps = data.get("components")
    if isinstance(comps, dict):
        data["components"] = {k: v for k, v in comps.items() if k not in broken}
    kept: dict[str, list[int]] = {}
    for key, idx in drop.items():
        if isinstance(data.get(key), list):
            kept[key] = [i for i in range(len(data[key])) if i not in idx]
            data[key] = [data[key][i] for i in kept[key]]
            if idx:
                broken.add(key)
    for key in ("outputs", "metrics", "reference_result", "plots", "sweep"):
        if key in broken:
            data.pop(key, None)
    if "schema_version" in broken:
        data["schema_version"] = SCHEMA_VERSION
    if "simulation" in broken:
        data["simulation"] = {"start": 0.0, "stop": 1.0, "step": 1.0}
    if "components" in broken or not data.get("components"):
        return None, broken
    try:
        sc = Scenario.model_validate(data)
    except ValidationError:
        return None, broken
    sc._orig_index = kept
    return sc, broken


def path_exists(p: Path) -> bool:
    """``p.exists()`` that is False for a name no file can have (NUL, too long)."""
    try:
        return p.exists()
    except (OSError, ValueError):
        return False


def resolve_fmu(fmu: str, scenario_dir: Path, fmu_dir: str | Path | None) -> Path:
    """Where the FMU named in a scenario lives (it may not exist)."""
    if "/" in fmu or fmu.endswith(".fmu"):
        p = Path(fmu)
        return p if p.is_absolute() else (scenario_dir / p)
    return Path(fmu_dir if fmu_dir is not None else "build/fmus") / f"{fmu}.fmu"
