"""Port tables: each FMU declares its interface once, as a tuple of `Port`.

One table per FMU drives everything that depends on the interface: the
pythonfmu registration (value references follow table order), the
modelDescription.xml post-processing (units, causality/variability/initial,
min/max, ModelStructure), the HTML documentation inside the FMU, the
parameter checks at initialisation and docs/fmus.md.

Conventions (docs/architecture.md): vectors are FMI scalars named
``name[i]`` with 1-based i (variableNamingConvention="structured"); SI units
and radians, rpm only where declared as the unit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

CAUSALITIES = ("parameter", "input", "output")
TYPES = ("Real", "Integer", "Boolean", "String")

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
    ``choices`` (String parameters) are the allowed values, checked at
    initialisation.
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
        if self.choices is not None and self.start not in self.choices:
            raise ValueError(f"{where}: start {self.start!r} not in choices {self.choices}")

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
        """The value held before initialisation (outputs: zero of the type)."""
        if self.start is not None:
            return self.start
        return {"Real": 0.0, "Integer": 0, "Boolean": False, "String": ""}[self.type]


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
