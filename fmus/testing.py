"""Test and debugging helpers: build the FMUs once per process, drive one FMU by variable names.

``Instance`` wraps ``fmpy.fmi2.FMU2Slave`` with the FMI 2.0 start-up order
(instantiate, setupExperiment, start values, enterInitializationMode,
exitInitializationMode), name-based get/set (vectors by their base name) and
a logger that keeps every message the FMU sends, so tests can check them.
Not bundled into the FMUs.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import calloc, free
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from .build import build_all
from .ports import model_description_bytes, read_items

_BUILT: dict[str, Path] = {}
_EXTRACTED: dict[str, str] = {}


def built_fmus(out_dir: Path | str | None = None) -> dict[str, Path]:
    """Every FMU built once per process (into ``out_dir`` the first time); name -> path."""
    if not _BUILT:
        out = Path(out_dir) if out_dir is not None else Path(tempfile.mkdtemp(prefix="fmus_"))
        for p in build_all(out):
            _BUILT[p.stem] = p
    return dict(_BUILT)


def _extracted(path: Path) -> str:
    key = str(Path(path).resolve())
    if key not in _EXTRACTED:
        _EXTRACTED[key] = extract(key)
    return _EXTRACTED[key]


def cleanup_extracted() -> None:
    for d in _EXTRACTED.values():
        shutil.rmtree(d, ignore_errors=True)
    _EXTRACTED.clear()


class Instance:
    """One FMU instance driven by names. ``messages`` holds (status, category, text)."""

    def __init__(self, path: Path | str, name: str = "inst",
                 start_values: dict[str, Any] | None = None, start_time: float = 0.0,
                 initialize: bool = True) -> None:
        self.path = Path(path)
        self.md = read_model_description(str(self.path))
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.items = read_items(model_description_bytes(self.path))  # named choices
        self.messages: list[tuple[int, str, str]] = []
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.slave = FMU2Slave(guid=self.md.guid, unzipDirectory=_extracted(self.path),
                               modelIdentifier=self.md.coSimulation.modelIdentifier,
                               instanceName=name)
        self.slave.instantiate(callbacks=self._callbacks, loggingOn=True)
        self.t = start_time
        self.freed = False
        if initialize:
            self.initialize(start_values or {}, start_time)

    def _log(self, env, instance, status, category, message) -> None:
        self.messages.append((int(status), (category or b"").decode(),
                              (message or b"").decode()))

    def log_text(self) -> str:
        return "\n".join(m for _, _, m in self.messages)

    # ---------------------------------------------------------------- names
    def names(self, base: str) -> list[str]:
        if base in self.vars:
            return [base]
        names, i = [], 1
        while f"{base}[{i}]" in self.vars:
            names.append(f"{base}[{i}]")
            i += 1
        if not names:
            raise KeyError(f"{self.path.name}: no variable {base!r}")
        return names

    def set(self, **values: Any) -> None:
        for k, x in values.items():
            names = self.names(k)
            xs = list(np.ravel(x)) if len(names) > 1 or np.ndim(x) > 0 else [x]
            if len(xs) != len(names):
                raise ValueError(f"{k}: {len(xs)} values for {len(names)} variables")
            for n, value in zip(names, xs, strict=True):
                self._set_one(n, value)

    def _set_one(self, name: str, value: Any) -> None:
        v = self.vars[name]
        vr = [v.valueReference]
        if v.type == "Real":
            self.slave.setReal(vr, [float(value)])
        elif v.type in ("Integer", "Enumeration"):
            if name in self.items and isinstance(value, str):  # a choice by its item name
                if value not in self.items[name]:
                    raise KeyError(f"{name} = {value!r}: not one of {sorted(self.items[name])}")
                value = self.items[name][value]
            self.slave.setInteger(vr, [int(value)])  # a raw integer tests bad values
        elif v.type == "Boolean":
            self.slave.setBoolean(vr, [bool(value)])
        else:
            self.slave.setString(vr, [str(value)])

    def get(self, base: str) -> Any:
        """A scalar, or a numpy array for a vector base name."""
        names = self.names(base)
        out = [self._get_one(n) for n in names]
        return out[0] if names == [base] else np.array(out)

    def _get_one(self, name: str) -> Any:
        v = self.vars[name]
        vr = [v.valueReference]
        if v.type == "Real":
            return self.slave.getReal(vr)[0]
        if v.type in ("Integer", "Enumeration"):
            value = self.slave.getInteger(vr)[0]
            if name in self.items:  # a choice: its item name
                return next(k for k, x in self.items[name].items() if x == value)
            return value
        if v.type == "Boolean":
            return self.slave.getBoolean(vr)[0]
        return self.slave.getString(vr)[0].decode()

    def outputs(self) -> dict[str, float]:
        names = [n for n, v in self.vars.items() if v.causality == "output"]
        vrs = [self.vars[n].valueReference for n in names]
        return dict(zip(names, self.slave.getReal(vrs), strict=True))

    # ---------------------------------------------------------------- life cycle
    def initialize(self, start_values: dict[str, Any], start_time: float = 0.0) -> None:
        self.t = start_time
        self.slave.setupExperiment(startTime=start_time)
        self.set(**start_values)
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()

    def step(self, h: float, inputs: dict[str, Any] | None = None) -> None:
        if inputs:
            self.set(**inputs)
        self.slave.doStep(currentCommunicationPoint=self.t, communicationStepSize=h)
        self.t += h

    def run(self, n: int, h: float, inputs: dict[str, Any] | None = None) -> None:
        for _ in range(n):
            self.step(h, inputs)

    def reset(self) -> None:
        self.slave.reset()

    def free(self) -> None:
        if not self.freed:
            self.slave.terminate()
            self.slave.freeInstance()
            self.freed = True


def free_all(instances: Iterable[Instance]) -> None:
    for i in instances:
        try:
            i.free()
        except Exception:  # an instance that failed is already unusable; free the rest
            i.freed = True
