"""Port tables: each FMU declares its interface once, as a tuple of `Port`.

One table per FMU drives everything that depends on the interface: the
pythonfmu registration (value references follow table order), the
modelDescription.xml post-processing (units, causality/variability/initial,
min/max, the items of choices, ModelStructure), the HTML documentation
inside the FMU, the parameter checks at initialisation and docs/fmus.md; the
scenario binding reads the items back (``read_items``) to map item names.

Conventions (docs/architecture.md): vectors are FMI scalars named
``name[i]`` with 1-based i (variableNamingConvention="structured"); SI units
and radians, rpm only where declared as the unit.
"""

from __future__ import annotations

import math
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from xml.etree import ElementTree as ET

CAUSALITIES = ("parameter", "input", "output")
# No String: OMSimulator ignores String start values set before instantiation and its
# command-line host refuses String connectors. No FMI Enumeration either: libcosim
# ("FMI 2.0 Enumeration variable type not supported, variable ... will be ignored") and
# Ecos ("No variable named 'mode' of type int") drop Enumeration variables, so a scenario
# could no longer set them there (measured, docs/interop.md). A choice among names is an
# Integer with ``choices``: values 1..n in table order, min 1, max n, the items listed in
# its description and, machine-readably, in the modelDescription's VendorAnnotations
# (tool "remus-cosim"), from which the master maps the names scenarios write.
TYPES = ("Real", "Integer", "Boolean")
ITEMS_TOOL = "remus-cosim"  # VendorAnnotations/Tool name that carries the item names

# FMI 2.0 UnitDefinitions: unit name -> (base-unit exponents, factor).
# Exponents are over kg, m, s, A, K, mol, cd, rad (FMI 2.0 spec, 2.2.2).
UNITS: dict[str, tuple[dict[str, int], float]] = {
    "1": ({}, 1.0),
    "m": ({"m": 1}, 1.0),
    "rad": ({"rad": 1}, 1.0),
    "s": ({"s": 1}, 1.0),
    "1/s": ({"s": -1}, 1.0),
    "m/s": ({"m": 1, "s": -1}, 1.0),
    "m/s2": ({"m": 1, "s": -2}, 1.0),
    "1/s2": ({"s": -2}, 1.0),
    "rad/s": ({"rad": 1, "s": -1}, 1.0),
    "rad/s2": ({"rad": 1, "s": -2}, 1.0),
    # 1 rpm = 2 pi / 60 rad/s
    "rpm": ({"rad": 1, "s": -1}, 2.0 * math.pi / 60.0),
    "kg": ({"kg": 1}, 1.0),
    "kg/m": ({"kg": 1, "m": -1}, 1.0),
    "kg.m": ({"kg": 1, "m": 1}, 1.0),
    "kg.m2": ({"kg": 1, "m": 2}, 1.0),
    "kg/m3": ({"kg": 1, "m": -3}, 1.0),
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0),
    "N.m": ({"kg": 1, "m": 2, "s": -2}, 1.0),
    "N.s/m": ({"kg": 1, "s": -1}, 1.0),
    "N.s": ({"kg": 1, "m": 1, "s": -1}, 1.0),
    "N.m.s": ({"kg": 1, "m": 2, "s": -1}, 1.0),
    "kg/rad": ({"kg": 1, "rad": -1}, 1.0),
    "m2": ({"m": 2}, 1.0),
    "s/m": ({"s": 1, "m": -1}, 1.0),
    "1/rad": ({"rad": -1}, 1.0),
    "deg": ({"rad": 1}, math.pi / 180.0),
    "kg.m/rad": ({"kg": 1, "m": 1, "rad": -1}, 1.0),
    "kg.m/rad2": ({"kg": 1, "m": 1, "rad": -2}, 1.0),
    "kg.m2/rad2": ({"kg": 1, "m": 2, "rad": -2}, 1.0),
    "kg/(m.rad)": ({"kg": 1, "m": -1, "rad": -1}, 1.0),
    "N/rad": ({"kg": 1, "m": 1, "s": -2, "rad": -1}, 1.0),
    "N.m/rad": ({"kg": 1, "m": 2, "s": -2, "rad": -1}, 1.0),
}

# plant/data TOML unit spellings -> FMI unit names above
TOML_UNITS = {
    "N m": "N.m", "kg m": "kg.m", "kg m/rad": "kg.m/rad", "kg m/rad^2": "kg.m/rad2",
    "kg m^2": "kg.m2", "kg m^2/rad^2": "kg.m2/rad2", "kg/(m rad)": "kg/(m.rad)",
    "kg/m^3": "kg/m3", "m/s^2": "m/s2", "m^2": "m2", "": "1", "-": "1",
}


def fmi_unit(toml_unit: str) -> str:
    """The FMI unit name of a parameter-file unit ("kg m^2" -> "kg.m2")."""
    u = TOML_UNITS.get(toml_unit, toml_unit)
    if u not in UNITS:
        raise ValueError(f"unit {toml_unit!r} has no FMI unit definition in fmus.ports.UNITS")
    return u


@dataclass(frozen=True)
class Port:
    """One FMI scalar variable.

    In Step Mode the FMUs here compute outputs only in doStep (no direct
    feedthrough: an input set at time t shows in the outputs after the next
    doStep). In Initialization Mode the outputs follow the inputs the slave's
    ``INITIAL_INPUTS`` names (fmus.base).
    ``choices`` (Integer parameters only) are item names, in the order of
    their values 1, 2, ...; ``start`` is then an item name. The FMU holds and
    exchanges the integer; scenarios and the master use the names.
    """

    name: str
    causality: str
    description: str
    type: str = "Real"
    unit: str | None = None
    start: Any = None
    min: float | None = None
    max: float | None = None
    variability: str | None = None
    choices: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        where = f"port {self.name!r}"
        if self.causality not in CAUSALITIES:
            raise ValueError(f"{where}: causality {self.causality!r} not in {CAUSALITIES}")
        if self.type not in TYPES:
            raise ValueError(f"{where}: type {self.type!r} not in {TYPES}")
        if not self.description:
            raise ValueError(f"{where}: empty description")
        if self.type == "Real" and self.unit not in UNITS:
            raise ValueError(f"{where}: unit {self.unit!r} is not one of {sorted(UNITS)}")
        if self.type != "Real" and self.unit is not None:
            raise ValueError(f"{where}: only Real variables carry a unit")
        if self.causality != "output" and self.start is None:
            raise ValueError(f"{where}: parameters and inputs need a start value")
        if self.causality == "output" and self.start is not None:
            raise ValueError(f"{where}: outputs are calculated and take no start value")
        if self.choices is not None:
            if self.type != "Integer" or self.causality != "parameter":
                raise ValueError(f"{where}: only Integer parameters have choices")
            if len(set(self.choices)) != len(self.choices) or not all(self.choices):
                raise ValueError(f"{where}: choices {self.choices} must be distinct names")
            if self.start not in self.choices:
                raise ValueError(f"{where}: start {self.start!r} not in choices {self.choices}")
            if self.min is not None or self.max is not None:
                raise ValueError(f"{where}: the range of a choice is its items; no min/max")
        if self.name == "model":
            # OMSimulator's path handling drops an element named "model" (docs/interop.md)
            raise ValueError(f"{where}: the name 'model' breaks OMSimulator; choose another")

    @property
    def fmi_variability(self) -> str:
        if self.variability is not None:
            return self.variability
        if self.causality == "parameter":
            return "fixed"
        return "continuous" if self.type == "Real" else "discrete"

    @property
    def fmi_initial(self) -> str | None:
        """FMI 2.0 table of causality/initial: inputs take none, parameters exact."""
        return {"parameter": "exact", "input": None, "output": "calculated"}[self.causality]

    @property
    def default(self) -> Any:
        """The FMI value held before initialisation (outputs: zero of the type)."""
        if self.choices is not None:
            return self.item_value(self.start)
        if self.start is not None:
            return self.start
        return {"Real": 0.0, "Integer": 0, "Boolean": False}[self.type]

    @property
    def fmi_min(self) -> float | int | None:
        return 1 if self.choices is not None else self.min

    @property
    def fmi_max(self) -> float | int | None:
        return len(self.choices) if self.choices is not None else self.max

    @property
    def fmi_description(self) -> str:
        """The description, with the items of a choice (what a user sees in any tool)."""
        if self.choices is None:
            return self.description
        return f"{self.description} ({self.items_text()})"

    def item_value(self, item: str) -> int:
        """The integer FMI value of item name ``item`` (1-based, table order)."""
        assert self.choices is not None
        return self.choices.index(item) + 1

    def item_name(self, value: int) -> str | None:
        """The item name of FMI value ``value``, or None if it is not an item."""
        assert self.choices is not None
        return self.choices[value - 1] if 1 <= value <= len(self.choices) else None

    def items_text(self) -> str:
        """``1 = "6dof", 2 = "paper_diving"`` (for descriptions and messages)."""
        assert self.choices is not None
        return ", ".join(f'{i} = "{c}"' for i, c in enumerate(self.choices, 1))


def vector(
    base: str,
    causality: str,
    labels: Sequence[str],
    units: str | Sequence[str],
    description: str,
    start: float | Sequence[float] | None = None,
    min: float | None = None,
    max: float | None = None,
) -> tuple[Port, ...]:
    """Ports ``base[1]..base[n]``; ``labels[i]`` names the component (e.g. "x, north")."""
    n = len(labels)
    units = [units] * n if isinstance(units, str) else list(units)
    if start is None or isinstance(start, int | float):
        starts = [None if start is None else float(start)] * n
    else:
        starts = [float(s) for s in start]
    if len(units) != n or len(starts) != n:
        raise ValueError(f"vector {base!r}: {n} labels, {len(units)} units, {len(starts)} starts")
    return tuple(
        Port(f"{base}[{i + 1}]", causality, f"{description}: {labels[i]}", unit=units[i],
             start=starts[i], min=min, max=max)
        for i in range(n)
    )


ETA_LABELS = ("x, north", "y, east", "z, down", "phi, roll", "theta, pitch", "psi, yaw")
ETA_UNITS = ("m", "m", "m", "rad", "rad", "rad")
NU_LABELS = ("u, surge", "v, sway", "w, heave", "p, roll rate", "q, pitch rate", "r, yaw rate")
NU_UNITS = ("m/s", "m/s", "m/s", "rad/s", "rad/s", "rad/s")
ETA_DOT_UNITS = NU_UNITS
ETA_DDOT_UNITS = ("m/s2", "m/s2", "m/s2", "rad/s2", "rad/s2", "rad/s2")
TAU_LABELS = ("X, surge force", "Y, sway force", "Z, heave force",
              "K, roll moment", "M, pitch moment", "N, yaw moment")
TAU_UNITS = ("N", "N", "N", "N.m", "N.m", "N.m")
NED_LABELS = ("north", "east", "down")
SIGN_RUDDER = ("positive gives a positive sway force at the stern and a negative yaw moment, "
               "i.e. a turn to port (Prestero's convention)")
SIGN_STERN = "positive gives a negative pitch moment: nose down and a dive (Prestero's convention)"


def check_table(ports: Sequence[Port]) -> None:
    """Names unique and structured-convention legal; raise naming the offender."""
    seen: set[str] = set()
    for p in ports:
        if p.name in seen:
            raise ValueError(f"port {p.name!r} declared twice")
        seen.add(p.name)


def base_name(name: str) -> tuple[str, int | None]:
    """``"eta[3]"`` -> ``("eta", 2)`` (0-based); ``"depth"`` -> ``("depth", None)``."""
    if name.endswith("]") and "[" in name:
        b, i = name[:-1].split("[")
        return b, int(i) - 1
    return name, None


def read_items(model_description: bytes) -> dict[str, dict[str, int]]:
    """Variable -> {item name: value} of every named-choice variable of a modelDescription.

    From this project's VendorAnnotations (``Tool name="remus-cosim"``, written by
    ``fmus.base``) and from FMI Enumeration types (FMUs from elsewhere), so the
    master maps item names to integers for both.
    """
    root = ET.fromstring(model_description)
    out: dict[str, dict[str, int]] = {}
    # FMI 2.0: VendorAnnotations/Tool name=...; FMI 3.0: Annotations/Annotation type=...
    tools = [t for t in root.iterfind("VendorAnnotations/Tool") if t.get("name") == ITEMS_TOOL]
    tools += [a for a in root.iterfind("Annotations/Annotation") if a.get("type") == ITEMS_TOOL]
    for tool in tools:
        for el in tool.iterfind("Choices/Items"):
            out[el.get("variable", "")] = {it.get("name", ""): int(it.get("value", "0"))
                                           for it in el.iterfind("Item")}
    types = {st.get("name"): {it.get("name", ""): int(it.get("value", "0"))
                              for it in st.iterfind("Enumeration/Item")}
             for st in root.iterfind("TypeDefinitions/SimpleType")}
    for sv in root.iterfind("ModelVariables/ScalarVariable"):
        enum = sv.find("Enumeration")
        if enum is not None and enum.get("declaredType") in types:
            out[sv.get("name", "")] = types[enum.get("declaredType")]
    # FMI 3.0: EnumerationType definitions, Enumeration variables
    types3 = {et.get("name"): {it.get("name", ""): int(it.get("value", "0"))
                               for it in et.iterfind("Item")}
              for et in root.iterfind("TypeDefinitions/EnumerationType")}
    for ev in root.iterfind("ModelVariables/Enumeration"):
        if ev.get("declaredType") in types3:
            out[ev.get("name", "")] = types3[ev.get("declaredType")]
    return out


def model_description_bytes(fmu: str | Path) -> bytes:
    """modelDescription.xml of an .fmu archive or an extracted FMU folder."""
    p = Path(fmu)
    if p.is_dir():
        return (p / "modelDescription.xml").read_bytes()
    with zipfile.ZipFile(p) as z:
        return z.read("modelDescription.xml")
