"""The C side of a native FMU's interface, generated from the port table the python kind uses.

``model_config.h`` (value references, choice items, the model's state header) and
``model_vars.c`` (the variable table with start, min, max and the texts the messages quote)
come from the slave class's ``PORTS`` (fmus/ports.py), the same table that writes the
modelDescription.xml: one description of each interface, never typed twice.
"""

from __future__ import annotations

import importlib
import math
import re

from ..build import MODELS
from ..ports import Port


def slave_class(model: str) -> type:
    """The python kind's slave class of ``model`` (its PORTS and descriptions)."""
    spec = MODELS[model]
    module = importlib.import_module(f"remus_cosim.fmus.models.{spec.module}")
    return getattr(module, model)


def c_name(name: str) -> str:
    """``eta[3]`` -> ``eta_3``; any other character outside [A-Za-z0-9_] -> ``_``."""
    return re.sub(r"[^A-Za-z0-9_]", "_", name.replace("[", "_").replace("]", ""))


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _c_double(x: float) -> str:
    if math.isnan(x):
        return "NAN"
    if math.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    return repr(float(x))


def config_header(model: str, stem: str, ports: tuple[Port, ...]) -> str:
    lines = [f"/* Generated from the port table of {model} (fmus/ports.py); do not edit. */",
             "#ifndef REMUS_MODEL_CONFIG_H", "#define REMUS_MODEL_CONFIG_H", "",
             f"#define MODEL_IDENTIFIER {model}", f"#define N_VARS {len(ports)}", "", "enum {"]
    lines += [f"    VR_{c_name(p.name)} = {vr}," for vr, p in enumerate(ports)]
    lines += ["};", ""]
    for p in ports:
        if p.choices is not None:
            lines += [f"#define ITEM_{c_name(p.name)}_{c_name(item)} {k}"
                      for k, item in enumerate(p.choices, 1)]
    lines += ["", f'#include "{stem}.h"', "", "#endif", ""]
    return "\n".join(lines)


def vars_source(model: str, ports: tuple[Port, ...], guid: str) -> str:
    rows = []
    for p in ports:
        lo, hi = p.min, p.max  # a choice's range is its items, checked as such
        rows.append("    {" + ", ".join([
            _c_string(p.name), f"'{p.type[0]}'", f"'{p.causality[0]}'",
            _c_double(float(p.default)),
            "1" if lo is not None else "0", "1" if hi is not None else "0",
            _c_double(float(lo)) if lo is not None else "0.0",
            _c_double(float(hi)) if hi is not None else "0.0",
            _c_string(repr(p.min) if p.min is not None else ""),
            _c_string(repr(p.max) if p.max is not None else ""),
            str(len(p.choices)) if p.choices is not None else "0",
            _c_string(p.items_text() if p.choices is not None else ""),
        ]) + "},")
    return "\n".join([
        f"/* Generated from the port table of {model} (fmus/ports.py); do not edit. */",
        "#include <math.h>", "", '#include "framework.h"', "",
        f"const char MODEL_GUID_TEXT[] = {_c_string(guid)};",
        f"const char MODEL_NAME_TEXT[] = {_c_string(model)};", "",
        "const VarInfo MODEL_VARS[N_VARS] = {", *rows, "};", ""])
