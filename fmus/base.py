"""The base slave: all the FMI work, so each FMU slave only reads inputs, steps, writes outputs.

A concrete slave declares ``PORTS`` (see ``fmus.ports``), a one-line
``MODEL_DESCRIPTION``, an HTML fragment ``DOC_EQUATIONS`` and implements

- ``setup()``: build the library objects from the parameters (``self.v``),
  set the initial state and the initial outputs from the parameters and the
  inputs; raise ``ParameterProblem`` for an impossible parameter. Called at
  fmi2ExitInitializationMode and, in Initialization Mode, whenever an output
  is read after a value was set (so it must rebuild everything, and touch
  nothing else); ``INITIAL_INPUTS`` declares which inputs the initial outputs
  read;
- ``step(t, h)``: one communication step; raise ``Diverged`` instead of
  committing a non-finite state;
- ``internal_state()`` / ``restore_internal_state(d)``: the complete state
  that is not an FMI variable (integrator state, weights, random generator),
  through ``encode`` / ``decode_like``.

The base handles registration and storage (``self.v``: FMI name -> value),
parameter checks (NaN, min/max, the items of a choice) with a log message naming the
variable and value, NaN inputs (the step is refused: fmi2Discard with a
message), divergence (fmi2Discard with a message), FMU state get/set and
serialisation (JSON, so numpy arrays and generators are encoded), the error
paths of other hosts (unknown value references, wrong types, outputs given
values, calls in the wrong FMI phase, garbage state blobs: logged at
fmi2Error, no effect, never an exception into pythonfmu's runtime), and the
modelDescription.xml (``to_xml``, called by the builder).

Port access for slaves: ``vec(base)`` / ``read_ports(bases)`` read vector
ports (and scalars) as one float array; ``write_ports(bases, floats)`` writes
a flat list in one update (the per-step path); ``set_outputs(**by_name)`` is
the convenient form for set-up and rarely stepped slaves.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from operator import itemgetter
from typing import Any
from xml.etree.ElementTree import Element, SubElement, tostring

import numpy as np
from pythonfmu import Fmi2Slave
from pythonfmu._version import __version__ as PYTHONFMU_VERSION
from pythonfmu.enums import Fmi2Causality, Fmi2Initial, Fmi2Status, Fmi2Variability
from pythonfmu.variables import Boolean, Integer, Real

from . import __version__
from .ports import ITEMS_TOOL, UNITS, Port, base_name, check_table

_VAR_CLASSES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}
_CONVERT = {"Real": float, "Integer": int, "Boolean": bool}
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def grid_time(t: float) -> float:
    """t rounded to whole nanoseconds.

    Importers form communication times differently (libcosim from integer ns,
    Ecos and many masters by adding h, fmpy-based masters from t0 + k h), so
    the same grid point arrives as 10.0 or 9.99999999999998. Time-dependent
    outputs (a step at 10 s, a schedule row) are evaluated at the snapped
    time, so every importer switches at the same step.
    """
    return round(t * 1e9) / 1e9


def all_finite(*arrays: np.ndarray) -> bool:
    """Every entry of every array finite (a per-step check of outputs and states).

    One Python sum over the entries first (no numpy dispatch, no overflow
    warning): it is finite only if every entry is. A non-finite sum (NaN, inf,
    or an overflow of huge finite entries) is decided by the exact check.
    """
    total = 0.0
    for a in arrays:
        total += sum(a.ravel().tolist())
    if math.isfinite(total):
        return True
    return all(bool(np.isfinite(a).all()) for a in arrays)


class ParameterProblem(ValueError):
    """An impossible parameter; the message names the variable and its value."""


class Diverged(ArithmeticError):
    """The state became non-finite or left its admissible range during a step."""


# ---------------------------------------------------------------- state codec
def encode(obj: Any) -> Any:
    """A JSON-safe copy of nested dicts/lists/tuples/dataclasses/ndarrays/generators.

    Floats survive JSON exactly (repr round-trips); NaN and inf are written as
    Python's json does. Generators keep their whole bit-generator state.
    """
    if isinstance(obj, np.ndarray):
        return {"__ndarray__": obj.tolist(), "dtype": str(obj.dtype), "shape": list(obj.shape)}
    if isinstance(obj, np.random.Generator):
        return {"__generator__": type(obj.bit_generator).__name__,
                "state": encode(obj.bit_generator.state)}
    if isinstance(obj, np.generic):
        return obj.item()
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {"__dataclass__": {f.name: encode(getattr(obj, f.name))
                                  for f in dataclasses.fields(obj)}}
    if isinstance(obj, dict):
        return {str(k): encode(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [encode(v) for v in obj]
    if obj is None or isinstance(obj, bool | int | float | str):
        return obj
    raise TypeError(f"cannot encode {type(obj).__name__} in the FMU state")


def decode_like(template: Any, enc: Any) -> Any:
    """Rebuild an object of the same shape and types as ``template`` from ``encode`` output."""
    if isinstance(enc, dict) and "__ndarray__" in enc:
        return np.array(enc["__ndarray__"], dtype=enc["dtype"]).reshape(enc["shape"])
    if isinstance(enc, dict) and "__generator__" in enc:
        bitgen = getattr(np.random, enc["__generator__"])()
        bitgen.state = decode_like(None, enc["state"])
        return np.random.Generator(bitgen)
    if isinstance(enc, dict) and "__dataclass__" in enc:
        fields = enc["__dataclass__"]
        kwargs = {k: decode_like(getattr(template, k, None), v) for k, v in fields.items()}
        return dataclasses.replace(template, **kwargs)
    if isinstance(enc, dict):
        t = template if isinstance(template, dict) else {}
        return {k: decode_like(t.get(k), v) for k, v in enc.items()}
    if isinstance(enc, list):
        if isinstance(template, tuple):
            return tuple(decode_like(a, b) for a, b in zip(template, enc, strict=True))
        t = template if isinstance(template, list) else [None] * len(enc)
        return [decode_like(a, b) for a, b in zip(t, enc, strict=False)]
    return enc


def _reader(names: list[str]):
    """dict -> [value, ...] of ``names``, in order (what fmi2GetReal hands back).

    Real values are stored as Python floats (the setters, write_ports and set_outputs
    convert), and pythonfmu reads each entry with PyFloat_AsDouble anyway.
    """
    if len(names) == 1:
        (name,) = names
        return lambda v: [v[name]]
    get = itemgetter(*names)
    return lambda v: list(get(v))


# ---------------------------------------------------------------- the slave
# pythonfmu 0.7.0's runtime turns any Python exception into fmi2Fatal and, on
# the way (handle_py_exception in PySlaveInstance.cpp), calls cleanPyObject:
# it flushes the log queue through the importer's logger while the exception
# is still set, then releases its references to the class, the instance and
# the log queue without forgetting them; fmi2FreeInstance releases them a
# second time. The freed objects are still referenced elsewhere (by other
# instances, by the module), so the process dies later, in the garbage
# collector (measured: a segfault within a few invalid calls on two FMUs).
# The cure is on this side: no method the runtime calls lets an exception out
# (_never_raises). Every problem is logged at fmi2Error (or fmi2Discard for a
# refused step) with the call, the variable and the value, and the call has
# no effect. The runtime then answers fmi2OK for everything but doStep (it can
# only map an exception to a status, docs/fmus.md).
_PHASE_AFTER = {"instantiated": "fmi2Instantiate", "initialization": "fmi2EnterInitializationMode",
                "initialized": "fmi2ExitInitializationMode", "terminated": "fmi2Terminate"}
_PLACEHOLDER = {"Real": math.nan, "Integer": 0, "Boolean": False, "String": ""}
_CONVERT_IN = {"Real": float, "Integer": int, "Boolean": bool, "String": str}


def _never_raises(call: str, fallback):
    """Wrap a method the runtime calls: an exception is logged, ``fallback(*args)`` returned."""

    def wrap(fn):
        def method(self, *args):
            try:
                return fn(self, *args)
            except BaseException as exc:  # noqa: BLE001 - nothing may reach the C++ runtime
                try:
                    self._fail(f"{call}: unexpected {exc!r}; the call had no effect")
                    return fallback(*args)
                except BaseException:  # noqa: BLE001
                    return None
        method.__name__ = fn.__name__
        method.__doc__ = fn.__doc__
        return method

    return wrap


def _nothing(*_args):
    return None


def _settable_when_initialized(p: Port) -> bool:
    return p.causality == "input" or (p.causality == "parameter"
                                      and p.fmi_variability == "tunable")


def _placeholders(ftype: str):
    return lambda vrs, *_: [_PLACEHOLDER[ftype]] * len(vrs)


def _invalid_state(*_args):
    return {"__invalid__": "the FMU state could not be saved"}


class PortSlave(Fmi2Slave):
    """Base of every FMU slave here; see the module docstring for the contract."""

    PORTS: tuple[Port, ...] = ()
    MODEL_DESCRIPTION = ""
    DOC_EQUATIONS = ""  # HTML fragment for documentation/index.html
    DEFAULT_EXPERIMENT = (0.0, 100.0, 0.01)  # start, stop, step size [s]
    # Initialization Mode: output base name -> the input base names it depends on
    # there (besides the parameters); outputs not named depend on parameters only.
    # Written to ModelStructure/InitialUnknowns.
    INITIAL_INPUTS: dict[str, tuple[str, ...]] = {}

    AUTHOR = "remus-cosim contributors"
    LICENSE = "MIT"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        check_table(self.PORTS)
        self.modelName = type(self).__name__
        self.description = self.MODEL_DESCRIPTION
        self.version = __version__
        self.v: dict[str, Any] = {p.name: p.default for p in self.PORTS}
        self._by_name = {p.name: p for p in self.PORTS}
        self._vectors: dict[str, list[str]] = {}
        for p in self.PORTS:
            base, idx = base_name(p.name)
            if idx is not None:
                self._vectors.setdefault(base, []).append(p.name)
            self._register(p)
        self._real_inputs = [p.name for p in self.PORTS
                             if p.causality == "input" and p.type == "Real"]
        # value reference -> name, for the fast get_real / set_real below (the
        # value reference is the port's index, see register_variable and to_xml)
        self._real_vr = {i: p.name for i, p in enumerate(self.PORTS) if p.type == "Real"}
        self._real_settable_vr = {i: p.name for i, p in enumerate(self.PORTS)
                                  if p.type == "Real" and p.causality != "output"}
        # after initialisation only inputs and tunable parameters may change (FMI 2.0:
        # a fixed parameter is fixed once fmi2ExitInitializationMode has run)
        self._real_settable_run_vr = {i: n for i, n in self._real_settable_vr.items()
                                      if _settable_when_initialized(self.PORTS[i])}
        self._flat_name_cache: dict[tuple[str, ...], tuple[str, ...]] = {}
        self._real_readers: dict[tuple, Any] = {}  # value references -> reader (get_real)
        self._real_writers: dict[tuple, tuple[str, ...]] = {}  # -> names (set_real)
        self._real_run_writers: dict[tuple, tuple[str, ...]] = {}  # the same, initialised
        self._outputs_on_demand(False)  # in case fmi2Reset re-runs __init__ in that mode
        self.initialized = False
        # FMI 2.0 phase: instantiated, initialization, initialized, terminated
        self.phase = "instantiated"
        self.failed: str | None = None  # why initialisation failed
        self.start_time = 0.0
        # where the next step must start at the earliest: the end of the last one
        self.t_next: float | None = None

    def _register(self, p: Port) -> None:
        conv = _CONVERT[p.type]

        def getter(n=p.name):
            return self.v[n]

        def setter(value, n=p.name):
            self.v[n] = conv(value)

        var = _VAR_CLASSES[p.type](
            p.name, causality=getattr(Fmi2Causality, p.causality),
            variability=getattr(Fmi2Variability, p.fmi_variability),
            initial=None if p.fmi_initial is None else getattr(Fmi2Initial, p.fmi_initial),
            description=p.description, getter=getter,
            setter=None if p.causality == "output" else setter)
        self.register_variable(var, nested=False)

    # ------------------------------------------------------------ access helpers
    def vec(self, base: str) -> np.ndarray:
        """The vector port ``base[1..n]`` as a float array (a copy)."""
        return self.read_ports((base,))

    def read_ports(self, bases: tuple[str, ...]) -> np.ndarray:
        """The ports ``bases`` (vectors expanded to their elements), flat, as one float array."""
        names = self._flat_names(bases)
        # fromiter: no intermediate list (a per-step hot path, docs/speed.md)
        return np.fromiter(map(self.v.__getitem__, names), float, len(names))

    def set_vec(self, base: str, values: Any) -> None:
        names = self._vectors[base]
        if type(values) is np.ndarray and values.dtype == np.float64 and values.ndim == 1:
            xs = values.tolist()  # already Python floats: no float() per entry
            if len(xs) != len(names):
                raise ValueError(f"{base}: {len(xs)} values for {len(names)} ports")
            self.v.update(zip(names, xs, strict=True))
            return
        xs = values.tolist() if isinstance(values, np.ndarray) else list(values)
        if len(xs) != len(names):
            raise ValueError(f"{base}: {len(xs)} values for {len(names)} ports")
        v = self.v
        for n, x in zip(names, xs, strict=True):
            v[n] = float(x)

    def _flat_names(self, bases: tuple[str, ...]) -> tuple[str, ...]:
        """FMI names of the ports ``bases`` in order, a vector expanded (cached per tuple)."""
        names = self._flat_name_cache.get(bases)
        if names is None:
            names = tuple(n for b in bases for n in self._vectors.get(b, (b,)))
            self._flat_name_cache[bases] = names
        return names

    def write_ports(self, bases: tuple[str, ...], values: list[float]) -> None:
        """Write Python floats to the ports ``bases`` (vectors expanded), flat and in order.

        The per-step output path: one dict update instead of ``set_outputs``'s
        per-port dispatch (4 us of the plant's step, docs/speed.md). The caller
        builds ``values`` from float64 arrays by ``tolist()`` and from scalars
        by ``float()``.
        """
        names = self._flat_names(bases)
        if len(values) != len(names):
            raise ValueError(f"{len(values)} output values for {len(names)} ports "
                             f"({names[0]} ... {names[-1]})")
        self.v.update(zip(names, values, strict=False))  # lengths checked above

    def item(self, name: str) -> str:
        """The item name of choice parameter ``name`` (checked at initialisation)."""
        p = self._by_name[name]
        item = p.item_name(self.v[name])
        if item is None:  # check_parameters refuses this before setup() runs
            raise ParameterProblem(f"parameter {name} = {self.v[name]!r} is not one of "
                                   f"its items {p.items_text()}")
        return item

    def set_outputs(self, **values: Any) -> None:
        """Write outputs by name: vectors by their base name, scalars directly."""
        for k, x in values.items():
            if k in self._vectors:
                self.set_vec(k, x)
            else:
                self.v[k] = float(x)

    # ------------------------------------------------------------ hooks to override
    def setup(self) -> None:
        raise NotImplementedError

    def step(self, t: float, h: float) -> None:
        raise NotImplementedError

    def internal_state(self) -> dict[str, Any]:
        return {}

    def restore_internal_state(self, state: dict[str, Any]) -> None:
        return None

    # ------------------------------------------------------------ FMI life cycle
    def _fail(self, message: str, status: Fmi2Status = Fmi2Status.error) -> None:
        self.log(f"{self.instance_name}: {message}", status)

    def check_parameters(self) -> list[str]:
        """Every parameter problem at once: non-finite, outside min/max, not a choice."""
        problems = []
        for p in self.PORTS:
            if p.causality != "parameter":
                continue
            x = self.v[p.name]
            if p.type == "Real" and not math.isfinite(x):
                problems.append(f"parameter {p.name} = {x!r} is not finite")
                continue
            if p.min is not None and x < p.min:
                problems.append(f"parameter {p.name} = {x!r} is below its minimum {p.min!r}")
            if p.max is not None and x > p.max:
                problems.append(f"parameter {p.name} = {x!r} is above its maximum {p.max!r}")
            if p.choices is not None and p.item_name(x) is None:
                problems.append(f"parameter {p.name} = {x!r} is not one of its items "
                                f"{p.items_text()}")
        return problems

    @_never_raises("fmi2SetupExperiment", _nothing)
    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        if self._wrong_phase("fmi2SetupExperiment", "instantiated"):
            return
        if not math.isfinite(start_time):
            self._fail(f"fmi2SetupExperiment: startTime = {start_time!r} is not finite; "
                       "the start time stays 0")
            return
        self.start_time = grid_time(float(start_time))

    # ------------------------------------------------------------ error paths
    def _wrong_phase(self, call: str, *allowed: str) -> bool:
        """True (after logging at fmi2Error) if ``call`` is not allowed in the current phase."""
        if self.phase in allowed:
            return False
        self._fail(f"{call} is not allowed after {_PHASE_AFTER[self.phase]}; the call had "
                   "no effect")
        return True

    def _names(self, call: str, vrs, ftype: str, setting: bool) -> list[str] | None:
        """Port names of ``vrs``; None (after logging what is wrong) for an unknown value
        reference, a variable of another type, or an output given a value."""
        ports = self.PORTS
        names = []
        for vr in vrs:
            if not 0 <= vr < len(ports):
                self._fail(f"{call}: unknown value reference {vr} ({self.modelName} has "
                           f"0..{len(ports) - 1}); the call had no effect")
                return None
            p = ports[vr]
            if p.type != ftype:
                self._fail(f"{call}: {p.name} (value reference {vr}) is of type {p.type}, "
                           f"not {ftype}; the call had no effect")
                return None
            if setting and p.causality == "output":
                self._fail(f"{call}: {p.name} (value reference {vr}) is an output; only "
                           "parameters and inputs can be set; the call had no effect")
                return None
            if setting and self.phase == "initialized" and not _settable_when_initialized(p):
                self._fail(f"{call}: {p.name} (value reference {vr}) is a parameter of "
                           f"variability {p.fmi_variability}: it cannot change after "
                           "fmi2ExitInitializationMode; the call had no effect")
                return None
            names.append(p.name)
        return names

    def _get(self, call: str, vrs, ftype: str) -> list:
        names = self._names(call, vrs, ftype, setting=False)
        if names is None:
            return [_PLACEHOLDER[ftype]] * len(vrs)
        return [self.v[n] for n in names]

    def _set(self, call: str, vrs, values, ftype: str) -> None:
        if self._wrong_phase(call, "instantiated", "initialization", "initialized"):
            return
        names = self._names(call, vrs, ftype, setting=True)
        if names is None:
            return
        conv = _CONVERT_IN[ftype]
        self.v.update(zip(names, [conv(x) for x in values], strict=True))

    @_never_raises("fmi2GetInteger", _placeholders("Integer"))
    def get_integer(self, vrs):
        return self._get("fmi2GetInteger", vrs, "Integer")

    @_never_raises("fmi2GetBoolean", _placeholders("Boolean"))
    def get_boolean(self, vrs):
        return self._get("fmi2GetBoolean", vrs, "Boolean")

    @_never_raises("fmi2GetString", _placeholders("String"))
    def get_string(self, vrs):
        return self._get("fmi2GetString", vrs, "String")

    @_never_raises("fmi2SetInteger", _nothing)
    def set_integer(self, vrs, values):
        self._set("fmi2SetInteger", vrs, values, "Integer")

    @_never_raises("fmi2SetBoolean", _nothing)
    def set_boolean(self, vrs, values):
        self._set("fmi2SetBoolean", vrs, values, "Boolean")

    @_never_raises("fmi2SetString", _nothing)
    def set_string(self, vrs, values):
        self._set("fmi2SetString", vrs, values, "String")

    # get_real / set_real run once per component per step: pythonfmu's versions
    # make one isinstance check and one closure call per value (~35 us per step
    # here, docs/speed.md). These map the value references to names once per
    # distinct request (an importer asks for the same list every step) and then
    # read or write the names in one call. A request with a bad value reference
    # is never cached: it goes to the checked path, which logs what is wrong.
    # (the guard is written out in these two, not _never_raises: no extra frame per call)
    def get_real(self, vrs):
        try:
            key = tuple(vrs)
            if not key:  # nvr = 0: a valid call that reads nothing
                return []
            read = self._real_readers.get(key)
            if read is None:
                names = self._real_vr
                if not all(vr in names for vr in key):
                    return self._get("fmi2GetReal", vrs, "Real")
                read = self._real_readers[key] = _reader([names[vr] for vr in key])
            return read(self.v)
        except BaseException as exc:  # noqa: BLE001 - nothing may reach the C++ runtime
            return self._unexpected("fmi2GetReal", exc, [math.nan] * len(vrs))

    def set_real(self, vrs, values):
        try:
            key = tuple(vrs)
            if self.phase == "initialized":
                writers, settable = self._real_run_writers, self._real_settable_run_vr
            else:
                writers, settable = self._real_writers, self._real_settable_vr
            names = writers.get(key)
            if names is None or self.phase == "terminated":
                if self.phase == "terminated" or not all(vr in settable for vr in key):
                    return self._set("fmi2SetReal", vrs, values, "Real")
                names = writers[key] = tuple(settable[vr] for vr in key)
            # pythonfmu hands over Python floats; other callers may not
            self.v.update(zip(names, map(float, values), strict=False))  # as pythonfmu
        except BaseException as exc:  # noqa: BLE001
            return self._unexpected("fmi2SetReal", exc, None)

    def _unexpected(self, call: str, exc: BaseException, fallback):
        try:
            self._fail(f"{call}: unexpected {exc!r}; the call had no effect")
        except BaseException:  # noqa: BLE001, S110 - logging itself failed: stay silent
            pass
        return fallback

    # ------------------------------------------------------------ Initialization Mode
    # FMI 2.0 lets an importer set inputs and read outputs between
    # fmi2EnterInitializationMode and fmi2ExitInitializationMode (libcosim, Ecos
    # and the runner's master all propagate connections there); what it reads
    # must follow what it set, as the InitialUnknowns dependencies declare. So
    # in that mode the instance carries its own get_* / set_* (instance
    # attributes shadow the class's methods): a set marks the outputs stale, a
    # get first recomputes them with setup(). exitInitializationMode drops the
    # shadows, so Step Mode runs the class's methods and pays nothing.
    _SETTERS = ("set_real", "set_integer", "set_boolean", "set_string")
    _GETTERS = ("get_real", "get_integer", "get_boolean", "get_string")

    @_never_raises("fmi2EnterInitializationMode", _nothing)
    def enter_initialization_mode(self) -> None:
        if not self._wrong_phase("fmi2EnterInitializationMode", "instantiated"):
            self.phase = "initialization"
            self._outputs_on_demand(True)

    def _outputs_on_demand(self, on: bool) -> None:
        """Install (on) or remove the Initialization Mode get_* / set_* shadows."""
        d = self.__dict__
        for name in (*self._SETTERS, *self._GETTERS):
            d.pop(name, None)
        if not on:
            return
        self._outputs_stale = True
        cls = type(self)
        for name in self._SETTERS:
            d[name] = self._marking_stale(getattr(cls, name))
        for name in self._GETTERS:
            d[name] = self._refreshing(getattr(cls, name))

    def _marking_stale(self, setter):
        def set_and_mark(vrs, values):
            setter(self, vrs, values)
            self._outputs_stale = True
        return set_and_mark

    def _refreshing(self, getter):
        def refresh_and_get(vrs):
            if self._outputs_stale:
                self._refresh_initial_outputs()
            return getter(self, vrs)
        return refresh_and_get

    def _refresh_initial_outputs(self) -> None:
        """Outputs from the parameters and inputs set so far (Initialization Mode).

        A problem leaves the outputs as they are and is not logged here:
        exitInitializationMode checks and sets up again and reports it once.
        """
        self._outputs_stale = False
        try:
            if not self.check_parameters():
                self.setup()
        except Exception:  # reported by exitInitializationMode
            return

    @_never_raises("fmi2ExitInitializationMode", _nothing)
    def exit_initialization_mode(self) -> None:
        """Check the parameters and set up; on failure log at fmi2Error, never raise."""
        if self._wrong_phase("fmi2ExitInitializationMode", "initialization"):
            return
        self._outputs_on_demand(False)
        self.phase = "initialized"
        try:
            problems = self.check_parameters()
            if not problems:
                try:
                    self.setup()
                except (ParameterProblem, ValueError) as exc:
                    problems = [str(exc)]
        except Exception as exc:  # a bug: report it the same way
            problems = [f"unexpected {exc!r}"]
        if problems:
            self.failed = "initialization failed: " + "; ".join(problems)
            self._fail(self.failed)
            # NaN outputs: a tool that ignores the log and fmi2Discard (Ecos) shows the
            # failure in its results, and connected FMUs refuse their steps
            for p in self.PORTS:
                if p.causality == "output" and p.type == "Real":
                    self.v[p.name] = math.nan
            return
        self.initialized = True

    @_never_raises("fmi2Terminate", _nothing)
    def terminate(self) -> None:
        self.phase = "terminated"

    def do_step(self, current_time: float, step_size: float) -> bool:
        """One step; False (fmi2Discard) with a logged message on any problem."""
        try:
            return self._do_step(current_time, step_size)
        except BaseException as exc:  # noqa: BLE001 - nothing may reach the C++ runtime
            return self._unexpected("fmi2DoStep", exc, False)

    def _do_step(self, current_time: float, step_size: float) -> bool:
        if not self.initialized or self.phase == "terminated":
            why = ("the instance is terminated" if self.phase == "terminated" else
                   self.failed or "fmi2ExitInitializationMode was not called")
            self._fail(f"step at t = {current_time!r} refused: {why}", Fmi2Status.discard)
            return False
        if not (step_size > 0 and math.isfinite(step_size) and math.isfinite(current_time)):
            self._fail(f"step at t = {current_time!r} refused: the step size {step_size!r} "
                       "must be positive and finite", Fmi2Status.discard)
            return False
        t_next = self.t_next
        if t_next is not None and current_time < t_next - 1e-9 * max(1.0, abs(t_next)):
            # going back needs fmi2SetFMUstate (which restores the time) or fmi2Reset
            self._fail(f"step at t = {current_time!r} refused: the last step ended at "
                       f"t = {t_next!r}; the communication point cannot go back in time")
            return False
        v = self.v
        # one sum first: finite only if every input is; a non-finite sum (NaN, inf,
        # or an overflow of huge finite inputs) is decided by the per-input check
        if not math.isfinite(sum(map(v.__getitem__, self._real_inputs))):
            bad = [f"{n} = {v[n]!r}" for n in self._real_inputs if not math.isfinite(v[n])]
        else:
            bad = None
        if bad:
            self._fail(f"step at t = {current_time!r} refused: non-finite input "
                       + ", ".join(bad), Fmi2Status.discard)
            return False
        try:
            self.step(grid_time(current_time), step_size)
            self.t_next = current_time + step_size
        except Diverged as exc:
            self._fail(f"step at t = {current_time!r} discarded: {exc}", Fmi2Status.discard)
            return False
        except Exception as exc:  # a bug or a library error: the step did not happen
            self._fail(f"step at t = {current_time!r} failed: {exc!r}")
            return False
        return True

    # ------------------------------------------------------------ FMU state
    # A state the host cannot have meant (garbage bytes, another FMU's state,
    # one saved when the internal state could not be encoded) is carried as
    # {"__invalid__": why}: fmi2SetFMUstate then logs why and changes nothing.
    @_never_raises("fmi2GetFMUstate", _invalid_state)
    def _get_fmu_state(self) -> dict[str, Any]:
        # before initialisation the model has no internal state yet (setup makes it)
        return {"v": dict(self.v), "initialized": self.initialized, "phase": self.phase,
                "failed": self.failed, "t_next": self.t_next,
                "internal": encode(self.internal_state()) if self.initialized else None}

    @_never_raises("fmi2SetFMUstate", _nothing)
    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        why = self._state_problem(state)
        if why:
            self._fail(f"fmi2SetFMUstate: {why}; the state is unchanged")
            return
        saved = self._get_fmu_state()
        try:
            self._restore(state)
        except Exception as exc:
            self._restore(saved)
            self._fail(f"fmi2SetFMUstate: cannot restore the FMU state: {exc!r}; the state "
                       "is unchanged")

    def _state_problem(self, state: Any) -> str | None:
        """Why ``state`` is not a state of this FMU (None if it is one)."""
        if not isinstance(state, dict):
            return f"not an FMU state of {self.modelName} ({type(state).__name__})"
        if "__invalid__" in state:
            return str(state["__invalid__"])
        v = state.get("v")
        if not isinstance(v, dict) or set(v) != set(self.v):
            return f"not an FMU state of {self.modelName} (its variables differ)"
        if not isinstance(state.get("initialized"), bool) or "internal" not in state:
            return f"not an FMU state of {self.modelName} (fields missing)"
        wrong = [n for n, p in self._by_name.items()
                 if type(v[n]) is not _CONVERT[p.type] and not (p.type == "Real"
                                                              and type(v[n]) is int)]
        if wrong:
            return f"not an FMU state of {self.modelName} ({wrong[0]} = {v[wrong[0]]!r})"
        return None

    def _restore(self, state: dict[str, Any]) -> None:
        self.v = {n: _CONVERT[self._by_name[n].type](x) for n, x in state["v"].items()}
        self.initialized = state["initialized"]
        self.phase = state.get("phase", "initialized" if self.initialized else "instantiated")
        self.failed = state.get("failed")
        t_next = state.get("t_next")
        self.t_next = float(t_next) if isinstance(t_next, (int, float)) else None
        if self.initialized:
            self.restore_internal_state(decode_like(self.internal_state(), state["internal"]))

    # Serialisation is JSON of the dict above (JSON-safe by construction, encode).
    # Both run on the class, without an instance to log through: a failure gives
    # an invalid state, reported when it is set (fmi2SetFMUstate).
    @staticmethod
    def _fmu_state_to_bytes(state: dict[str, Any]) -> bytes:
        try:
            return json.dumps(state).encode("utf-8")
        except BaseException as exc:  # noqa: BLE001 - nothing may reach the C++ runtime
            return json.dumps({"__invalid__": f"the FMU state could not be serialised: "
                                              f"{exc!r}"}).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> dict[str, Any]:
        try:
            state = json.loads(bytes(data).decode("utf-8"))
        except BaseException as exc:  # noqa: BLE001
            return {"__invalid__": f"the bytes are not a serialised FMU state ({exc!r})"}
        return state if isinstance(state, dict) else {
            "__invalid__": f"the bytes are not a serialised FMU state ({type(state).__name__})"}

    # ------------------------------------------------------------ modelDescription
    def to_xml(self, model_options: dict[str, Any] | None = None) -> Element:
        """The whole modelDescription from the port table (replaces pythonfmu's).

        The GUID is a hash of the bundled package name (which carries the hash
        of the bundled sources, see fmus.build) and of the interface, so the
        same sources give the same GUID and the XML carries no build date.
        """
        root = Element("fmiModelDescription", {
            "fmiVersion": "2.0",
            "modelName": self.modelName,
            "guid": "GUID",
            "description": self.MODEL_DESCRIPTION,
            "author": self.AUTHOR,
            "version": __version__,
            "license": self.LICENSE,
            "generationTool": f"remus-cosim {__version__} (pythonfmu {PYTHONFMU_VERSION})",
            "variableNamingConvention": "structured",
            "numberOfEventIndicators": "0",
        })
        SubElement(root, "CoSimulation", {
            "modelIdentifier": self.modelName,
            "needsExecutionTool": "true",  # a Python interpreter with numpy
            "canHandleVariableCommunicationStepSize": "true",
            "canInterpolateInputs": "false",
            "maxOutputDerivativeOrder": "0",
            "canRunAsynchronuously": "false",
            "canBeInstantiatedOnlyOncePerProcess": "false",
            "canNotUseMemoryManagementFunctions": "true",
            "canGetAndSetFMUstate": "true",
            "canSerializeFMUstate": "true",
            "providesDirectionalDerivative": "false",
        })
        units = SubElement(root, "UnitDefinitions")
        for u in sorted({p.unit for p in self.PORTS if p.type == "Real"}):
            exps, factor = UNITS[u]
            el = SubElement(units, "Unit", {"name": u})
            attrs = {k: str(exps[k]) for k in BASE_UNITS if k in exps}
            if factor != 1.0:
                attrs["factor"] = repr(factor)
            SubElement(el, "BaseUnit", attrs)
        cats = SubElement(root, "LogCategories")
        for name, text in self.log_categories.items():
            SubElement(cats, "Category", {"name": name, "description": text})
        t0, t1, h = self.DEFAULT_EXPERIMENT
        SubElement(root, "DefaultExperiment",
                   {"startTime": repr(t0), "stopTime": repr(t1), "stepSize": repr(h)})
        choices = [p for p in self.PORTS if p.choices is not None]
        if choices:  # the item names of the choice parameters, for the master (fmus.ports)
            tool = SubElement(SubElement(root, "VendorAnnotations"), "Tool",
                              {"name": ITEMS_TOOL})
            tool = SubElement(tool, "Choices")  # FMI 2.0 allows one element in a Tool
            for p in choices:
                el = SubElement(tool, "Items", {"variable": p.name})
                for i, c in enumerate(p.choices, 1):
                    SubElement(el, "Item", {"name": c, "value": str(i)})
        mv = SubElement(root, "ModelVariables")
        for vr, p in enumerate(self.PORTS):
            attrs = {"name": p.name, "valueReference": str(vr), "description": p.fmi_description,
                     "causality": p.causality, "variability": p.fmi_variability}
            if p.fmi_initial is not None:
                attrs["initial"] = p.fmi_initial
            sv = SubElement(mv, "ScalarVariable", attrs)
            tattrs: dict[str, str] = {}
            if p.type == "Real":
                tattrs["unit"] = p.unit
            if p.start is not None:
                tattrs["start"] = _fmt(p.type, p.default)
            if p.fmi_min is not None:
                tattrs["min"] = _fmt(p.type, p.fmi_min)
            if p.fmi_max is not None:
                tattrs["max"] = _fmt(p.type, p.fmi_max)
            SubElement(sv, p.type, tattrs)
        ms = SubElement(root, "ModelStructure")
        index = {p.name: i + 1 for i, p in enumerate(self.PORTS)}
        outs = [p for p in self.PORTS if p.causality == "output"]
        params = [index[p.name] for p in self.PORTS if p.causality == "parameter"]
        if outs:
            el = SubElement(ms, "Outputs")
            for p in outs:  # no direct feedthrough: outputs change only in doStep
                SubElement(el, "Unknown", {"index": str(index[p.name]), "dependencies": ""})
            el = SubElement(ms, "InitialUnknowns")
            for p in outs:  # from the parameters and the inputs of INITIAL_INPUTS
                deps = params + [index[n] for b in self.INITIAL_INPUTS.get(base_name(p.name)[0], ())
                                 for n in self._vectors.get(b, (b,))]
                SubElement(el, "Unknown", {"index": str(index[p.name]),
                                           "dependencies": " ".join(map(str, sorted(deps)))})
        package = type(self).__module__.split(".")[0]
        digest = hashlib.sha256(package.encode() + b"\0" + tostring(root)).hexdigest()
        d = digest
        root.set("guid", f"{{{d[:8]}-{d[8:12]}-{d[12:16]}-{d[16:20]}-{d[20:32]}}}")
        return root


def _fmt(type_: str, x: Any) -> str:
    if type_ == "Real":
        return repr(float(x))
    if type_ == "Integer":
        return str(int(x))
    if type_ == "Boolean":
        return "true" if x else "false"
    return str(x)
