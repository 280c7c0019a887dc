"""A fixed-step co-simulation master for FMI 2.0 co-simulation FMUs.

Algorithm (libcosim's call order, FMPy's start-up order):

1. for every component: instantiate (logging on, our logger),
   setupExperiment(t0, t_stop), start values (parameters and inputs);
2. enterInitializationMode; propagate outputs to connected inputs
   (``len(components)`` passes, so a chain of any order settles);
   exitInitializationMode; read all outputs: the row at ``t0``;
3. for k = 0 .. N-1, with ``t_k = t0 + k h`` from the integer counter:
   apply events of step k; then

   - Jacobi (default): every component due at k receives inputs taken
     from the outputs at ``t_k``, then every due component steps
     ``[t_k, t_k + m h]`` and its outputs are read. Each component sees
     the others one step late (the classic one-step delay).
   - Gauss-Seidel: components in the order of the connection graph
     (sources first); each one takes the freshest outputs, steps and
     publishes before the next.

   A component with ``step_multiple = m`` steps only when ``k % m == 0``,
   with a step of ``m h``; its outputs are published when the master's
   time reaches the end of that step (``(k + 1) % m == 0``) and hold in
   between, so no one sees a value from the future.
4. terminate and free every instance, on every path (also after an error
   or Ctrl-C; after an FMI error only free, after a fatal nothing).

Hot path: all Real outputs live in one preallocated vector ``Y``; each
component has a preallocated input vector ``U`` filled with ``np.take(Y,
idx, out=U)``; getReal/setReal are one batched ctypes call per component
per step on preallocated value-reference arrays; rows are recorded into a
preallocated matrix. Nothing is allocated or logged per step.
"""

from __future__ import annotations

import ctypes
import math
import shutil
import signal
import sys
import tempfile
import threading
import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from remus_cosim.scenarios.schema import ModelInterface, ScalarConnection, Scenario


class CosimError(RuntimeError):
    """A component failed; the message names the component, the call and the time."""

    def __init__(self, component: str, call: str, t: float, step: int, cause: BaseException | str):
        self.component, self.call, self.t, self.step = component, call, t, step
        self.cause = cause
        super().__init__(f"{component}: {call} failed at t = {t:.10g} s (step {step}): {cause}")


# --------------------------------------------------------------------------
# the component interface (an FMU, or a fake in the tests)


class Slave(Protocol):
    """What the master needs of a component (cf. libcosim's slave/mock slave).

    ``prepare`` hands over preallocated views: the component must read its
    inputs from ``u`` in :meth:`set_inputs` and write its outputs into
    ``y`` in :meth:`get_outputs`, without allocating.
    """

    name: str
    interface: ModelInterface

    def instantiate(self, logger: Callable[[str, int, str, str], None]) -> None: ...
    def setup_experiment(self, start: float, stop: float) -> None: ...
    def set_values(self, values: dict[str, Any]) -> None: ...
    def enter_initialization_mode(self) -> None: ...
    def exit_initialization_mode(self) -> None: ...
    def prepare(self, inputs: Sequence[str], u: np.ndarray,
                outputs: Sequence[str], y: np.ndarray) -> None: ...
    def set_inputs(self) -> None: ...
    def get_outputs(self) -> None: ...
    def do_step(self, t: float, h: float) -> None: ...
    def terminate(self) -> None: ...
    def free(self) -> None: ...


# --------------------------------------------------------------------------
# the fmpy-backed component

_LOG_LABELS = ["OK", "WARNING", "DISCARD", "ERROR", "FATAL", "PENDING"]
_FMI_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]


class FmiStatusError(RuntimeError):
    def __init__(self, call: str, status: int):
        self.status = status
        label = _FMI_STATUS[status] if 0 <= status < 6 else str(status)
        super().__init__(f"{call} returned fmi2Status {status} ({label})")


_CURRENT_LOGGER: list[Callable[[str, int, str, str], None]] = [lambda *a: None]


class FmuSlave:
    """One FMU instance on fmpy's low-level :class:`fmpy.fmi2.FMU2Slave`."""

    def __init__(self, name: str, fmu_path: str | Path, interface: ModelInterface,
                 unzip_dir: str | Path, reuse: bool = False):
        from fmpy.fmi2 import FMU2Slave

        self.name = name
        # reuse: free() keeps the instance and the next instantiate() is an fmi2Reset
        # (campaigns run many runs on one instance; release() frees it for good)
        self.reuse = reuse
        self.interface = interface
        self.fmu_path = Path(fmu_path)
        self._fmu = FMU2Slave(guid=interface.guid, unzipDirectory=str(unzip_dir),
                              modelIdentifier=interface.model_identifier, instanceName=name)
        f = self._fmu._functions
        self._get_real = f["fmi2GetReal"]
        self._set_real = f["fmi2SetReal"]
        self._do_step = f["fmi2DoStep"]
        # loaded, instantiated, initialized, terminated, error, fatal, freed
        self.state = "loaded"
        self._n_in = self._n_out = 0
        # FMI 2.0 calls take no arguments beyond these (cf. Fmu3Slave)
        self._in_args = self._out_args = self._step_args = ()

    # start-up ---------------------------------------------------------------

    def instantiate(self, logger) -> None:
        # fmpy's native proxy calls one Python logger for the whole process (the last one
        # registered), so every instance logs to the run being set up now, whichever
        # instance registered last (with reuse, that may be one of an earlier run)
        _CURRENT_LOGGER[0] = logger
        if self.reuse and self.state in ("instantiated", "initialized", "terminated"):
            self._wrap("fmi2Reset", self._fmu.reset)
            self.state = "instantiated"
            return
        from fmpy import calloc, free
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )
        from fmpy.logging import addLoggerProxy

        # fmpy's native proxy keeps ONE Python logger for the process (the last
        # registered), so the component is named from the instanceName argument
        # (the scenario's component name), not from this closure.
        def _log(component, instance_name, status, category, message):
            name = (instance_name or b"").decode("utf-8", "replace") or self.name
            _CURRENT_LOGGER[0](name, int(status), (category or b"").decode("utf-8", "replace"),
                               (message or b"").decode("utf-8", "replace"))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(_log)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(ctypes.byref(cb))  # formats the variadic message in C
        self._callbacks = cb  # keep alive for the FMU's lifetime
        self._fmu.instantiate(visible=False, callbacks=cb, loggingOn=True)
        self.state = "instantiated"

    def _check(self, call: str, status: int) -> None:
        if status > 1:  # discard or worse
            if status == 3:
                self.state = "error"
            elif status == 4:
                self.state = "fatal"
            raise FmiStatusError(call, status)

    def _wrap(self, call: str, fn, *args):
        from fmpy.fmi1 import FMICallException

        try:
            return fn(*args)
        except FMICallException as e:
            if e.status == 3:
                self.state = "error"
            elif e.status == 4:
                self.state = "fatal"
            raise FmiStatusError(call, e.status) from None

    def setup_experiment(self, start: float, stop: float) -> None:
        self._wrap("fmi2SetupExperiment", self._fmu.setupExperiment, None, start, stop)

    def set_values(self, values: dict[str, Any]) -> None:
        by_type: dict[str, tuple[list[int], list[Any]]] = {}
        for name, v in values.items():
            var = self.interface.variables[name]
            vrs, vals = by_type.setdefault(var.type, ([], []))
            vrs.append(var.vr)
            vals.append(v)
        for typ, (vrs, vals) in by_type.items():
            if typ == "Real":
                self._wrap("fmi2SetReal", self._fmu.setReal, vrs, [float(v) for v in vals])
            elif typ in ("Integer", "Enumeration"):
                self._wrap("fmi2SetInteger", self._fmu.setInteger, vrs, [int(v) for v in vals])
            elif typ == "Boolean":
                self._wrap("fmi2SetBoolean", self._fmu.setBoolean, vrs, [bool(v) for v in vals])
            elif typ == "String":
                self._wrap("fmi2SetString", self._fmu.setString, vrs, [str(v) for v in vals])

    def enter_initialization_mode(self) -> None:
        self._wrap("fmi2EnterInitializationMode", self._fmu.enterInitializationMode)

    def exit_initialization_mode(self) -> None:
        self._wrap("fmi2ExitInitializationMode", self._fmu.exitInitializationMode)
        self.state = "initialized"

    def prepare(self, inputs, u, outputs, y) -> None:
        v = self.interface.variables
        dptr = ctypes.POINTER(ctypes.c_double)
        self._n_in, self._n_out = len(inputs), len(outputs)
        self._vr_in = (ctypes.c_uint * max(1, len(inputs)))(*[v[n].vr for n in inputs])
        self._vr_out = (ctypes.c_uint * max(1, len(outputs)))(*[v[n].vr for n in outputs])
        # the views must be contiguous: the FMU writes straight into them
        assert u.flags.c_contiguous and y.flags.c_contiguous
        self._u, self._y = u, y  # keep the buffers alive
        self._p_in = u.ctypes.data_as(dptr)
        self._p_out = y.ctypes.data_as(dptr)
        self._c = self._fmu.component

    # hot path -------------------------------------------------------------

    def set_inputs(self) -> None:
        if self._n_in:
            s = self._set_real(self._c, self._vr_in, self._n_in, self._p_in)
            if s > 1:
                self._check("fmi2SetReal", s)

    def get_outputs(self) -> None:
        if self._n_out:
            s = self._get_real(self._c, self._vr_out, self._n_out, self._p_out)
            if s > 1:
                self._check("fmi2GetReal", s)

    def do_step(self, t: float, h: float) -> None:
        s = self._do_step(self._c, t, h, 1)
        if s > 1:
            self._check("fmi2DoStep", s)

    # shut-down --------------------------------------------------------------

    def terminate(self) -> None:
        # FMI 2.0 allows fmi2Terminate only once initialised (and not after an error)
        if self.state == "initialized":
            self._wrap("fmi2Terminate", self._fmu.terminate)
            self.state = "terminated"

    def free(self) -> None:
        # fmi2FreeInstance only: the shared library stays loaded. Unloading a
        # pythonfmu library (fmpy's freeInstance does dlclose) while the
        # interpreter still holds objects made through it corrupted the heap at
        # process exit in 4 of 6 CLI runs here ("corrupted double-linked list").
        if self.reuse and self.state in ("instantiated", "initialized", "terminated"):
            return  # kept for the next run (release() frees it)
        self.release()

    def release(self) -> None:
        """fmi2FreeInstance, whatever ``reuse`` says."""
        if self.state in ("instantiated", "initialized", "terminated", "error"):
            self._fmu.fmi2FreeInstance(self._fmu.component)
        self.state = "freed"


class Fmu3Slave(FmuSlave):
    """One FMI 3.0 co-simulation instance on fmpy's :class:`fmpy.fmi3.FMU3Slave`.

    The same hot path as :class:`FmuSlave`: fmpy's bound C functions called with
    preallocated arrays. FMI 3.0's get and set take the number of values after the array
    (``_value_args``) and doStep four out-arguments (``_step_args``, preallocated here), so the
    master's direct loop passes those extra arguments; no Event Mode (eventModeUsed false)
    and no early return, so a step's out-arguments need no reading.
    """

    FMI = 3

    def __init__(self, name: str, fmu_path: str | Path, interface: ModelInterface,
                 unzip_dir: str | Path, reuse: bool = False):
        from fmpy.fmi3 import FMU3Slave

        self.name = name
        self.reuse = reuse
        self.interface = interface
        self.fmu_path = Path(fmu_path)
        self._fmu = FMU3Slave(guid=interface.guid, unzipDirectory=str(unzip_dir),
                              modelIdentifier=interface.model_identifier, instanceName=name)
        f = self._fmu._functions
        self._get_real = f["fmi3GetFloat64"]
        self._set_real = f["fmi3SetFloat64"]
        self._do_step = f["fmi3DoStep"]
        self._event = ctypes.c_bool(False)
        self._terminate = ctypes.c_bool(False)
        self._early = ctypes.c_bool(False)
        self._last_time = ctypes.c_double(0.0)
        self._step_args = (ctypes.byref(self._event), ctypes.byref(self._terminate),
                           ctypes.byref(self._early), ctypes.byref(self._last_time))
        self.state = "loaded"
        self._n_in = self._n_out = 0
        self._in_args = self._out_args = (0,)

    def instantiate(self, logger) -> None:
        _CURRENT_LOGGER[0] = logger
        if self.reuse and self.state in ("instantiated", "initialized", "terminated"):
            self._wrap("fmi3Reset", self._fmu.reset)
            self.state = "instantiated"
            return
        name = self.name

        # FMI 3.0's logger is plain (no format, no instance name): the FMU names itself in
        # its messages; the component is this slave's
        def _log(env, status, category, message):
            _CURRENT_LOGGER[0](name, int(status), (category or b"").decode("utf-8", "replace"),
                               (message or b"").decode("utf-8", "replace"))

        self._fmu.instantiate(visible=False, loggingOn=True, eventModeUsed=False,
                              earlyReturnAllowed=False, logMessage=_log)
        self.state = "instantiated"

    def setup_experiment(self, start: float, stop: float) -> None:
        # FMI 3.0 gives the experiment to fmi3EnterInitializationMode
        self._start, self._stop = start, stop

    def set_values(self, values: dict[str, Any]) -> None:
        by_type: dict[str, tuple[list[int], list[Any]]] = {}
        for name, v in values.items():
            var = self.interface.variables[name]
            vrs, vals = by_type.setdefault(var.type, ([], []))
            vrs.append(var.vr)
            vals.append(v)
        for typ, (vrs, vals) in by_type.items():
            if typ == "Real":
                self._wrap("fmi3SetFloat64", self._fmu.setFloat64, vrs, [float(v) for v in vals])
            elif typ in ("Integer", "Enumeration"):
                self._wrap("fmi3SetInt32", self._fmu.setInt32, vrs, [int(v) for v in vals])
            elif typ == "Boolean":
                self._wrap("fmi3SetBoolean", self._fmu.setBoolean, vrs, [bool(v) for v in vals])
            elif typ == "String":
                self._wrap("fmi3SetString", self._fmu.setString, vrs, [str(v) for v in vals])

    def enter_initialization_mode(self) -> None:
        self._wrap("fmi3EnterInitializationMode", self._fmu.enterInitializationMode, None,
                   self._start, self._stop)

    def exit_initialization_mode(self) -> None:
        self._wrap("fmi3ExitInitializationMode", self._fmu.exitInitializationMode)
        self.state = "initialized"

    def prepare(self, inputs, u, outputs, y) -> None:
        super().prepare(inputs, u, outputs, y)
        self._in_args = (self._n_in,)
        self._out_args = (self._n_out,)

    def set_inputs(self) -> None:
        if self._n_in:
            s = self._set_real(self._c, self._vr_in, self._n_in, self._p_in, self._n_in)
            if s > 1:
                self._check("fmi3SetFloat64", s)

    def get_outputs(self) -> None:
        if self._n_out:
            s = self._get_real(self._c, self._vr_out, self._n_out, self._p_out, self._n_out)
            if s > 1:
                self._check("fmi3GetFloat64", s)

    def do_step(self, t: float, h: float) -> None:
        s = self._do_step(self._c, t, h, True, *self._step_args)
        if s > 1:
            self._check("fmi3DoStep", s)

    def terminate(self) -> None:
        if self.state == "initialized":
            self._wrap("fmi3Terminate", self._fmu.terminate)
            self.state = "terminated"

    def release(self) -> None:
        """fmi3FreeInstance, whatever ``reuse`` says (the library stays loaded)."""
        if self.state in ("instantiated", "initialized", "terminated", "error"):
            self._fmu.fmi3FreeInstance(self._fmu.component)
        self.state = "freed"


def fmu_slave(name: str, fmu_path: str | Path, interface: ModelInterface,
              unzip_dir: str | Path, reuse: bool = False) -> FmuSlave:
    """The slave of the FMU's FMI version: :class:`FmuSlave` (2.0) or :class:`Fmu3Slave`."""
    cls = Fmu3Slave if str(interface.fmi_version).startswith("3") else FmuSlave
    return cls(name, fmu_path, interface, unzip_dir, reuse=reuse)


# the slaves whose C functions the master's direct loop calls itself
_DIRECT_SLAVES = (FmuSlave, Fmu3Slave)


# --------------------------------------------------------------------------
# observers


class Observer:
    """Watches a run. Override what you need; ``every`` sets the call rate."""

    every: int = 1

    def started(self, master: Master) -> None: ...
    def stepped(self, master: Master, k: int, t: float) -> None: ...
    def finished(self, master: Master, result: Result) -> None: ...


class Callback(Observer):
    """A user callback ``fn(master, k, t)`` called every ``every`` steps."""

    def __init__(self, fn: Callable[[Master, int, float], None], every: int = 1):
        self.fn, self.every = fn, every

    def stepped(self, master, k, t):
        self.fn(master, k, t)


class ProgressBar(Observer):
    """Progress in simulated seconds: a tqdm bar on a terminal (~200 updates
    per run), else (logs, CI, pipes) a plain line every 10 %."""

    def __init__(self, total_steps: int, desc: str = "simulating", stream=None):
        self._stream = stream if stream is not None else sys.stderr
        self._tty = bool(getattr(self._stream, "isatty", lambda: False)())
        self.every = max(1, total_steps // (200 if self._tty else 10))
        self._desc = desc
        self._bar = None
        self._last = 0

    def started(self, master):
        if self._tty:
            from tqdm import tqdm

            self._bar = tqdm(total=master.n_steps, desc=self._desc, unit="step",
                             file=self._stream, leave=False, dynamic_ncols=True)

    def stepped(self, master, k, t):
        if self._bar is not None:
            self._bar.update(k - self._last)
            self._bar.set_postfix_str(f"t={t:.2f} s", refresh=False)
        else:
            print(f"{self._desc}: {100 * k // master.n_steps:3d} % (t={t:.6g} s)",
                  file=self._stream, flush=True)
        self._last = k

    def finished(self, master, result):
        if self._bar is not None:
            self._bar.close()


# --------------------------------------------------------------------------
# results


@dataclass
class Result:
    """Recorded rows (``data[:n_rows]``), column names, and how the run ended."""

    columns: list[str]
    time: np.ndarray
    data: np.ndarray
    n_rows: int
    status: str  # "completed", "failed", "interrupted"
    steps_done: int
    t_end: float
    wall_time: float
    message: str = ""
    log: list[str] = field(default_factory=list)
    rows_written: int | None = None  # rows in results.csv, when written (run_scenario)

    @property
    def values(self) -> np.ndarray:
        return self.data[: self.n_rows]

    @property
    def times(self) -> np.ndarray:
        return self.time[: self.n_rows]

    def column(self, name: str) -> np.ndarray:
        return self.values[:, self.columns.index(name)]

    def write_csv(self, path: str | Path) -> None:
        """CSV: ``time`` first, then ``component.variable`` columns, through the run's own
        writer (results_io.CsvStream), so :func:`read_csv` reads every float back exactly."""
        from .results_io import CsvStream

        stream = CsvStream(path, self.columns)
        stream.write(self.times, self.values)
        stream.close()
        if stream.error is not None:
            raise OSError(stream.error)


def read_csv(path: str | Path) -> tuple[list[str], np.ndarray]:
    """Read a results CSV: (column names without ``time``, array with time first).

    Also reads the ``results.csv.part`` of a killed run (a cut last row is dropped).
    """
    from .results_io import read_rows

    return read_rows(path)


# --------------------------------------------------------------------------
# the master


def gauss_seidel_order(names: Sequence[str], connections: Sequence[ScalarConnection]) -> list[str]:
    """Order components so each runs after the components feeding it.

    Kahn's algorithm on the component graph, ties broken by scenario
    order. In a loop (plant <-> controller) the component that comes first
    in the scenario among those left is taken, which breaks the cycle.
    """
    deps: dict[str, set[str]] = {n: set() for n in names}
    for c in connections:
        if c.src != c.dst:
            deps[c.dst].add(c.src)
    order: list[str] = []
    left = list(names)
    while left:
        ready = [n for n in left if not (deps[n] - set(order))]
        pick = ready[0] if ready else left[0]
        order.append(pick)
        left.remove(pick)
    return order


class Master:
    """Runs connected slaves on a fixed grid; see the module docstring."""

    def __init__(self, slaves: Sequence[Slave], connections: Sequence[ScalarConnection], *,
                 start: float, stop: float, step: float, algorithm: str = "jacobi",
                 step_multiples: dict[str, int] | None = None,
                 starts: dict[str, dict[str, Any]] | None = None,
                 events: Sequence[tuple[int, str, str, Any]] = (),
                 outputs: Sequence[tuple[str, str]] | None = None, record_every: int = 1,
                 observers: Sequence[Observer] = (), verbose_log: bool = False,
                 log_stream=None):
        if algorithm not in ("jacobi", "gauss-seidel"):
            raise ValueError(f"algorithm {algorithm!r}: allowed 'jacobi', 'gauss-seidel'")
        if not step > 0:
            raise ValueError(f"step must be positive, got {step!r}")
        self.slaves = {s.name: s for s in slaves}
        self.connections = list(connections)
        self.t0, self.h, self.algorithm = float(start), float(step), algorithm
        self.n_steps = int(round((stop - start) / step))
        self.t_stop = self.t0 + self.n_steps * self.h
        self.mult = {n: 1 for n in self.slaves} | (step_multiples or {})
        self.starts = starts or {}
        self.events: dict[int, list[tuple[str, str, Any]]] = {}
        for k, comp, var, v in events:
            self.events.setdefault(k, []).append((comp, var, v))
        self.record_every = int(record_every)
        self.observers = list(observers)
        self.verbose_log = verbose_log
        self.log_stream = log_stream if log_stream is not None else sys.stderr
        self.log: list[str] = []
        self.k = 0  # current step (the logger reads it for the time stamp)
        self._interrupted = False  # checked once per step
        self._stop: tuple[str, str] | None = None  # (status, message) of a requested stop

        # the signal vector Y: every Real output that is connected or recorded
        used: dict[str, list[str]] = {n: [] for n in self.slaves}
        if outputs is None:
            outputs = [(n, v) for n, s in self.slaves.items()
                       for v in s.interface.names("output")
                       if s.interface.variables[v].type == "Real"]
        self.outputs = list(outputs)
        for c in self.connections:
            if c.src_var not in used[c.src]:
                used[c.src].append(c.src_var)
        for comp, var in self.outputs:
            if var not in used[comp]:
                used[comp].append(var)
        self._y_index: dict[tuple[str, str], int] = {}
        for n in self.slaves:
            for v in used[n]:
                self._y_index[(n, v)] = len(self._y_index)
        self.Y = np.zeros(len(self._y_index))
        self._y_slices = {}
        pos = 0
        for n in self.slaves:
            self._y_slices[n] = (pos, pos + len(used[n]))
            pos += len(used[n])
        self._used_out = used

        self._inputs: dict[str, list[str]] = {n: [] for n in self.slaves}
        self._src_idx: dict[str, list[int]] = {n: [] for n in self.slaves}
        for c in self.connections:
            self._inputs[c.dst].append(c.dst_var)
            self._src_idx[c.dst].append(self._y_index[(c.src, c.src_var)])
        self.U = {n: np.zeros(len(self._inputs[n])) for n in self.slaves}
        self._src = {n: np.asarray(self._src_idx[n], dtype=np.intp) for n in self.slaves}

        self.columns = [f"{c}.{v}" for c, v in self.outputs]
        self._rec_idx = np.asarray([self._y_index[o] for o in self.outputs], dtype=np.intp)
        n_rows = self.n_steps // self.record_every + 1
        self._time = self.t0 + np.arange(n_rows) * self.record_every * self.h
        self._data = np.full((n_rows, len(self.outputs)), np.nan)
        self._row = 0

        names = list(self.slaves)
        self.order = (gauss_seidel_order(names, self.connections)
                      if algorithm == "gauss-seidel" else names)

    # ------------------------------------------------------------------

    @property
    def time(self) -> float:
        return self.t0 + self.k * self.h

    def value(self, comp: str, var: str) -> float:
        """The current value of a connected or recorded output."""
        return float(self.Y[self._y_index[(comp, var)]])

    def recorded(self, start: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """(times, values) of the rows recorded from row ``start`` on (views, no copy)."""
        return self._time[start:self._row], self._data[start:self._row]

    def request_stop(self, status: str, message: str) -> None:
        """Stop at the next step boundary; the run ends with ``status`` ("interrupted" or
        "failed") and ``message`` (a signal handler, a results writer that hit a full disk)."""
        if self._stop is None:
            self._stop = (status, message)
        self._interrupted = True

    def _logger(self, comp: str, status: int, category: str, message: str) -> None:
        label = _LOG_LABELS[status] if 0 <= status < 6 else str(status)
        line = f"[{label}] {comp} t={self.time:.6g} s: {message}"
        if status >= 1 or self.verbose_log:
            self.log.append(line)
            print(line, file=self.log_stream)

    def _call(self, slave: Slave, call: str, fn, *args):
        try:
            return fn(*args)
        except (KeyboardInterrupt, CosimError):
            raise
        except Exception as e:
            raise CosimError(slave.name, call, self.time, self.k, e) from e

    def _record(self) -> None:
        np.take(self.Y, self._rec_idx, out=self._data[self._row])
        self._row += 1

    def _propagate(self) -> None:
        for n in self.order:
            s = self.slaves[n]
            if len(self._src[n]):
                np.take(self.Y, self._src[n], out=self.U[n])
                self._call(s, "fmi2SetReal", s.set_inputs)

    def _read_all(self) -> None:
        for n in self.order:
            s = self.slaves[n]
            self._call(s, "fmi2GetReal", s.get_outputs)

    def _apply_events(self, k: int) -> None:
        by_comp: dict[str, dict[str, Any]] = {}
        for comp, var, v in self.events[k]:
            by_comp.setdefault(comp, {})[var] = v
        for comp, values in by_comp.items():
            s = self.slaves[comp]
            self._call(s, "event (fmi2Set*)", s.set_values, values)

    def initialize(self) -> None:
        """Instantiate, set start values, initialise, propagate; record t0."""
        for n, s in self.slaves.items():
            self._call(s, "fmi2Instantiate", s.instantiate, self._logger)
            self._call(s, "fmi2SetupExperiment", s.setup_experiment, self.t0, self.t_stop)
            a, b = self._y_slices[n]
            s.prepare(self._inputs[n], self.U[n], self._used_out[n], self.Y[a:b])
            if self.starts.get(n):
                self._call(s, "start values (fmi2Set*)", s.set_values, self.starts[n])
        for s in self.slaves.values():
            self._call(s, "fmi2EnterInitializationMode", s.enter_initialization_mode)
        # enough passes for any chain of connections to settle
        for _ in range(len(self.slaves)):
            self._read_all()
            self._propagate()
        for s in self.slaves.values():
            self._call(s, "fmi2ExitInitializationMode", s.exit_initialization_mode)
        self._read_all()
        self._check_initial_outputs()
        self._record()

    def _check_initial_outputs(self) -> None:
        """Every output finite after initialisation; else name the FMU that produced it.

        Components are checked in the scenario's order, outputs in their port
        order, so the first non-finite value named is the one that came first
        (an FMU that failed to initialise sets all its outputs to NaN; the
        components it feeds are only read here, not stepped).
        """
        for (comp, var), i in self._y_index.items():
            if not math.isfinite(self.Y[i]):
                bad = [f"{c}.{v}" for (c, v), j in self._y_index.items()
                       if c == comp and not math.isfinite(self.Y[j])]
                more = f" (and {len(bad) - 1} more of {comp})" if len(bad) > 1 else ""
                raise CosimError(comp, "fmi2ExitInitializationMode", self.t0, 0,
                                 f"{comp}.{var} = {self.Y[i]} after initialisation{more}; "
                                 f"see {comp}'s log above")

    def _loop(self) -> None:
        Y, U, src, h, t0 = self.Y, self.U, self._src, self.h, self.t0
        every = self.record_every
        due = [(self.slaves[n], U[n], src[n], len(src[n]) > 0, self.mult[n]) for n in self.order]
        observers = [o for o in self.observers if type(o).stepped is not Observer.stepped]
        events = self.events
        jacobi = self.algorithm == "jacobi"
        take = np.take
        # Jacobi, every component at every step, all real FMUs (the common case): call
        # fmpy's bound C functions straight from here, no Python frame per FMI call
        # and no step-multiple arithmetic (docs/speed.md); the same calls in the same order
        direct = (jacobi and all(m == 1 for *_, m in due)
                  and all(type(s) in _DIRECT_SLAVES for s, *_ in due))
        if direct:
            # FMI 3.0 calls take more arguments (Fmu3Slave): empty tuples for FMI 2.0
            sets = [(s, s._set_real, s._c, s._vr_in, s._n_in, s._p_in, s._in_args, u, idx)
                    for s, u, idx, has_in, _m in due if has_in and s._n_in]
            steps = [(s, s._do_step, s._step_args, s._c, s._get_real, s._vr_out, s._n_out,
                      s._p_out, s._out_args) for s, *_ in due]
        for k in range(self.n_steps):
            self.k = k
            if self._interrupted:
                raise KeyboardInterrupt
            t = t0 + k * h
            if k in events:
                self._apply_events(k)
            try:
                if direct:
                    for s, set_real, c, vr, n, p, more, u, idx in sets:
                        take(Y, idx, out=u)
                        status = set_real(c, vr, n, p, *more)
                        if status > 1:
                            s._check("fmi2SetReal" if not more else "fmi3SetFloat64", status)
                    for s, do_step, step_more, c, get_real, vr, n, p, more in steps:
                        status = do_step(c, t, h, 1, *step_more)
                        if status > 1:
                            s._check("fmi2DoStep" if not step_more else "fmi3DoStep", status)
                        if n:
                            status = get_real(c, vr, n, p, *more)
                            if status > 1:
                                s._check("fmi2GetReal" if not more else "fmi3GetFloat64",
                                         status)
                elif jacobi:
                    for s, u, idx, has_in, m in due:
                        if has_in and k % m == 0:
                            take(Y, idx, out=u)
                            s.set_inputs()
                    for s, _u, _idx, _has_in, m in due:
                        if k % m == 0:
                            s.do_step(t, m * h)
                        if (k + 1) % m == 0:
                            s.get_outputs()
                else:
                    for s, u, idx, has_in, m in due:
                        if k % m == 0:
                            if has_in:
                                take(Y, idx, out=u)
                                s.set_inputs()
                            s.do_step(t, m * h)
                        if (k + 1) % m == 0:
                            s.get_outputs()
            except KeyboardInterrupt:
                raise
            except Exception as e:
                raise CosimError(s.name, _failed_call(e), t, k, e) from e
            total = Y.sum()  # one reduction: NaN or inf anywhere makes it non-finite
            if total != total or total in (np.inf, -np.inf):
                self._non_finite(k, t)
            self.k = k + 1
            if (k + 1) % every == 0:
                self._record()
            for o in observers:
                if (k + 1) % o.every == 0:
                    o.stepped(self, k + 1, t0 + (k + 1) * h)

    def _non_finite(self, k: int, t: float) -> None:
        bad = [key for key, i in self._y_index.items() if not np.isfinite(self.Y[i])]
        if not bad:
            return  # finite values whose sum overflowed
        comp, var = bad[0]
        more = f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""
        raise CosimError(comp, "output check", t, k,
                         f"{comp}.{var} = {self.Y[self._y_index[bad[0]]]} after the step "
                         f"to t = {t + self.h:.10g} s{more}")

    def run(self, catch_signals: bool = True) -> Result:
        """Run to the end; never raises for a failing FMU or Ctrl-C.

        The returned :class:`Result` says ``completed``, ``failed`` or
        ``interrupted``, holds every row recorded so far and where it stopped.
        ``catch_signals=False``: the caller handles signals (``results_io.SignalGuard``)
        and stops the run through :meth:`request_stop`.
        """
        wall0 = _time.perf_counter()
        status, message = "completed", ""
        restore = self._catch_ctrl_c() if catch_signals else (lambda: None)
        try:
            for o in self.observers:
                o.started(self)
            self.initialize()
            self._loop()
        except KeyboardInterrupt:
            # the status says "interrupted"; the message says by what and where
            status, why = self._stop or ("interrupted", "Ctrl-C")
            message = f"{why} at t = {self.time:.10g} s (step {self.k})"
        except CosimError as e:
            status, message = "failed", str(e)
        finally:
            restore()
            shutdown = self._shutdown()
        if shutdown and status == "completed":
            status, message = "failed", "; ".join(shutdown)
        elif shutdown:
            message += " (then: " + "; ".join(shutdown) + ")"
        wall = _time.perf_counter() - wall0
        result = Result(columns=self.columns, time=self._time, data=self._data,
                        n_rows=self._row, status=status, steps_done=self.k,
                        t_end=self.time, wall_time=wall, message=message, log=self.log)
        for o in self.observers:
            o.finished(self, result)
        return result

    def _catch_ctrl_c(self):
        """Turn the first Ctrl-C into a stop at the next step boundary.

        A KeyboardInterrupt raised inside an FMU's own Python code would make
        that FMU fatal (pythonfmu turns exceptions into fmi2Fatal) and then it
        could not even be freed; a flag checked once per step avoids that. A
        second Ctrl-C interrupts at once.
        """
        self._interrupted = False
        if threading.current_thread() is not threading.main_thread():
            return lambda: None
        previous = signal.getsignal(signal.SIGINT)
        if previous is signal.SIG_IGN:
            # the process was told to ignore Ctrl-C (a campaign's pool worker: the
            # client owns it and stops the campaign); a run here must not undo that
            return lambda: None

        def handler(signum, frame):
            if self._interrupted:
                signal.signal(signal.SIGINT, previous)
                raise KeyboardInterrupt
            self.request_stop("interrupted", "Ctrl-C")

        signal.signal(signal.SIGINT, handler)
        return lambda: signal.signal(signal.SIGINT, previous)

    def _shutdown(self) -> list[str]:
        problems = []
        for s in self.slaves.values():
            try:
                s.terminate()
            except Exception as e:
                problems.append(f"{s.name}: fmi2Terminate failed: {e}")
            try:
                s.free()
            except Exception as e:
                problems.append(f"{s.name}: fmi2FreeInstance failed: {e}")
        return problems


def _failed_call(e: BaseException) -> str:
    if isinstance(e, FmiStatusError):
        return str(e).split(" ", 1)[0]
    return "step"


# --------------------------------------------------------------------------
# from a scenario


class FmuSet:
    """Where the FMUs are unzipped for a run.

    By default each FMU is extracted once into a cache folder keyed by the
    hash of the .fmu file (``$REMUS_COSIM_CACHE``, else
    ``$XDG_CACHE_HOME/remus-cosim/fmus``, else ``~/.cache/remus-cosim/fmus``),
    so Python's bytecode cache of the bundled sources survives between runs
    (it saves ~0.7 s of compiling per run here). A rebuilt FMU has another
    hash, hence a fresh folder. ``cache=False`` uses a temporary folder
    removed by :meth:`close`.
    """

    def __init__(self, cache: bool = True):
        import os

        self._dirs: dict[Path, Path] = {}
        self._tmp = Path(tempfile.mkdtemp(prefix="remus-cosim-"))
        if cache:
            base = os.environ.get("REMUS_COSIM_CACHE") or Path(
                os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "remus-cosim" / "fmus"
            self._cache: Path | None = Path(base)
        else:
            self._cache = None

    def unzip(self, fmu: Path) -> Path:
        import hashlib

        from fmpy import extract

        fmu = Path(fmu).resolve()
        if fmu.is_dir():
            return fmu
        if fmu in self._dirs:
            return self._dirs[fmu]
        if self._cache is None:
            d = self._tmp / f"{len(self._dirs)}_{fmu.stem}"
            extract(str(fmu), str(d))
        else:
            digest = hashlib.sha256(fmu.read_bytes()).hexdigest()[:16]
            d = self._cache / f"{fmu.stem}-{digest}"
            if not (d / "modelDescription.xml").exists():
                self._cache.mkdir(parents=True, exist_ok=True)
                staging = Path(tempfile.mkdtemp(prefix=f".{fmu.stem}-", dir=self._cache))
                extract(str(fmu), str(staging))
                try:
                    staging.rename(d)  # atomic: a concurrent run may have won
                except OSError:
                    shutil.rmtree(staging, ignore_errors=True)
                self._prune(fmu.stem, keep=d)
        self._dirs[fmu] = d
        return d

    KEEP_PER_MODEL = 8

    def _prune(self, stem: str, keep: Path) -> None:
        """Keep the newest few extractions of one model (every rebuild adds one)."""
        old = sorted((p for p in self._cache.glob(f"{stem}-*") if p.is_dir() and p != keep),
                     key=lambda p: p.stat().st_mtime, reverse=True)
        for p in old[self.KEEP_PER_MODEL - 1:]:
            shutil.rmtree(p, ignore_errors=True)

    def close(self) -> None:
        shutil.rmtree(self._tmp, ignore_errors=True)


class NullSlave:
    """A component that does nothing, with a real FMU's interface.

    For measuring the master's own cost: the same signal vector, inputs,
    recording and loop as the real run, with every FMI call a no-op.
    """

    def __init__(self, name: str, interface: ModelInterface):
        self.name, self.interface = name, interface

    def instantiate(self, logger): ...
    def setup_experiment(self, start, stop): ...
    def set_values(self, values): ...
    def enter_initialization_mode(self): ...
    def exit_initialization_mode(self): ...
    def prepare(self, inputs, u, outputs, y): ...
    def set_inputs(self): ...
    def get_outputs(self): ...
    def do_step(self, t, h): ...
    def terminate(self): ...
    def free(self): ...


def measure_overhead(scenario: Scenario, repeats: int = 3) -> dict[str, float]:
    """The master's own cost for a bound scenario, with :class:`NullSlave` components.

    Returns the best of ``repeats`` loop wall times (initialisation excluded)
    and that time per component per step in microseconds (the figure that
    ``remus-cosim bench`` compares with its 15 us target).
    """
    b = scenario.binding
    sim = scenario.simulation
    best = math.inf
    for _ in range(repeats):
        slaves = [NullSlave(n, b.interfaces[n]) for n in scenario.components]
        m = Master(slaves, b.connections, start=sim.start, stop=sim.stop, step=sim.step,
                   algorithm=sim.algorithm,
                   step_multiples={n: c.step_multiple for n, c in scenario.components.items()},
                   starts=b.starts, events=b.events, outputs=b.outputs,
                   record_every=scenario.outputs.every)
        m.initialize()
        t0 = _time.perf_counter()
        m._loop()
        best = min(best, _time.perf_counter() - t0)
        m._shutdown()
    n = len(scenario.components) * sim.n_steps
    return {"loop_wall_s": best, "us_per_component_step": best / n * 1e6,
            "components": len(scenario.components), "steps": sim.n_steps}


def master_for(scenario: Scenario, observers: Sequence[Observer] = (),
               fmus: FmuSet | None = None, **kw) -> tuple[Master, FmuSet]:
    """A :class:`Master` for a bound scenario (see ``schema.load_scenario``)."""
    b = scenario.binding
    fmus = fmus or FmuSet()
    slaves = [fmu_slave(n, b.fmus[n], b.interfaces[n], fmus.unzip(b.fmus[n]))
              for n in scenario.components]
    sim = scenario.simulation
    m = Master(slaves, b.connections, start=sim.start, stop=sim.stop, step=sim.step,
               algorithm=sim.algorithm,
               step_multiples={n: c.step_multiple for n, c in scenario.components.items()},
               starts=b.starts, events=b.events, outputs=b.outputs,
               record_every=scenario.outputs.every, observers=observers, **kw)
    return m, fmus
