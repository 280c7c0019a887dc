"""Which C files make each native FMU, and which are generated at build time.

A model is its file ``models/<stem>.c`` (with ``models/<stem>.h`` defining ``ModelState``)
over the framework in ``src/``; ``shared`` names further files of ``src/`` it uses, and
``generate`` maps a file name to a function returning its text, written next to the sources at
build time (code emitted from a Python generator, tables read from plant/data).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

# the framework, compiled into every native FMU
FRAMEWORK_SOURCES = ("framework.c", "fmi2_functions.c")
FRAMEWORK_HEADERS = ("model.h", "framework.h")


@dataclass(frozen=True)
class NativeModel:
    stem: str  # models/<stem>.c and models/<stem>.h
    shared: tuple[str, ...] = ()  # files of src/ beyond the framework (.c and .h)
    generate: dict[str, Callable[[], str]] = field(default_factory=dict)


NATIVE_MODELS: dict[str, NativeModel] = {
    "OceanCurrent": NativeModel("ocean_current", shared=("rng.c", "rng.h", "ziggurat_tables.h")),
    "Reference": NativeModel("reference"),
}
