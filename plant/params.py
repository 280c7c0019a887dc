"""REMUS parameter sets: TOML data files loaded into a frozen, validated dataclass.

A parameter file (``plant/data/*.toml``) holds, per coefficient, an inline
table ``{ value = ..., unit = "...", source = "..." }`` grouped in tables for
reading. The loader flattens the groups and rejects, naming the file and the
key: unknown keys, missing keys, duplicated keys, entries without value, unit
or source, non-numeric or non-finite values, and impossible ones (mass,
weight, buoyancy, inertia, gravity, density <= 0, negative time constants,
...). Shipped sets (see ``shared/notes/remus-models.md``):

- ``prestero2001`` (default): Prestero (2001), symmetric version of the five
  disputed coefficients (Y_v|v| = Z_w|w|, M_q|q| = N_r|r|).
- ``prestero2001_printed``: the five as printed in most simulators.

Coefficient names follow Prestero: ``Y_vabsv`` is Y_{v|v|}, ``Y_uudr`` is
Y_{uu delta_r}, ``M_qdot`` is M_{q dot}.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from types import MappingProxyType
from typing import Any

DATA_DIR = Path(__file__).resolve().parent / "data"
DEFAULT_SET = "prestero2001"


class ParameterError(ValueError):
    """A parameter file or override is invalid; the message names the file and key."""


@dataclass(frozen=True)
class RemusParams:
    """Prestero's REMUS coefficients (SI units, body origin at the centre of buoyancy).

    Signs are Prestero's (see the parameter files): positive stern plane gives
    nose down and a dive, positive rudder a turn to port.
    """

    # rigid body
    m: float  # kg
    W: float  # N
    B: float  # N
    g: float  # m/s^2
    rho: float  # kg/m^3
    x_g: float  # m, centre of gravity in body axes
    y_g: float
    z_g: float
    x_b: float  # m, centre of buoyancy in body axes
    y_b: float
    z_b: float
    I_xx: float  # kg m^2
    I_yy: float
    I_zz: float
    # added mass
    X_udot: float
    Y_vdot: float
    Y_rdot: float
    Z_wdot: float
    Z_qdot: float
    M_wdot: float
    M_qdot: float
    N_vdot: float
    N_rdot: float
    K_pdot: float
    # quadratic drag
    X_uabsu: float
    Y_vabsv: float
    Y_rabsr: float
    Z_wabsw: float
    Z_qabsq: float
    M_wabsw: float
    M_qabsq: float
    N_vabsv: float
    N_rabsr: float
    K_pabsp: float
    # body lift, Munk moment and fin lift (cross terms with u)
    Y_uv: float
    Z_uw: float
    M_uw: float
    N_uv: float
    Y_ur: float
    Z_uq: float
    M_uq: float
    N_ur: float
    # added-mass cross terms
    X_wq: float
    X_qq: float
    X_vr: float
    X_rr: float
    Y_wp: float
    Y_pq: float
    Z_vp: float
    Z_rp: float
    M_vp: float
    M_rp: float
    N_wp: float
    N_pq: float
    # fins
    Y_uudr: float
    Z_uuds: float
    M_uuds: float
    N_uudr: float
    fin_limit: float  # rad
    x_fin: float  # m
    # propulsion
    X_prop_nominal: float  # N at rpm_nominal
    rpm_nominal: float  # rpm
    K_prop: float  # N m at rpm_nominal
    # actuators (project defaults; Prestero models none)
    fin_time_constant: float  # s, 0 = no lag
    prop_time_constant: float  # s, 0 = no lag
    thrust_limit: float  # N, |thrust| <= this

    # bookkeeping, not physics
    name: str = field(default="custom", compare=False)
    units: Mapping[str, str] = field(default_factory=dict, compare=False, repr=False)
    sources: Mapping[str, str] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        problems = _check_values({k: getattr(self, k) for k in COEFFICIENTS})
        if problems:
            raise ParameterError(f"parameter set '{self.name}': " + "; ".join(problems))

    def replace(self, name: str | None = None, **overrides: float) -> RemusParams:
        """A copy with some coefficients changed, validated like a file (unknown names rejected).

        ``name`` optionally renames the copy (it otherwise keeps this set's name).
        """
        unknown = sorted(set(overrides) - set(COEFFICIENTS))
        if unknown:
            raise ParameterError(
                f"parameter set '{self.name}': unknown coefficient(s) {', '.join(unknown)} "
                f"in replace(); known: {', '.join(COEFFICIENTS)}")
        values = {}
        for k, v in overrides.items():
            values[k] = _as_float(v, f"parameter set '{self.name}': replace({k}=...)")
        if name is not None:
            values["name"] = str(name)
        return dataclasses.replace(self, **values)

    def as_dict(self) -> dict[str, float]:
        return {k: getattr(self, k) for k in COEFFICIENTS}


COEFFICIENTS: tuple[str, ...] = tuple(
    f.name for f in fields(RemusParams) if f.name not in ("name", "units", "sources"))

# Physical impossibility checks (value must be > 0, or >= 0).
_POSITIVE = ("m", "W", "B", "g", "rho", "I_xx", "I_yy", "I_zz", "fin_limit",
             "X_prop_nominal", "rpm_nominal", "thrust_limit")
_NON_NEGATIVE = ("fin_time_constant", "prop_time_constant")


def _as_float(v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ParameterError(f"{where}: value must be a number, got {v!r}")
    return float(v)


def _check_values(values: Mapping[str, float]) -> list[str]:
    problems = []
    for k, v in values.items():
        if not math.isfinite(v):
            problems.append(f"{k}: value must be finite, got {v!r}")
    for k in _POSITIVE:
        if k in values and math.isfinite(values[k]) and values[k] <= 0.0:
            problems.append(f"{k}: must be > 0, got {values[k]!r}")
    for k in _NON_NEGATIVE:
        if k in values and math.isfinite(values[k]) and values[k] < 0.0:
            problems.append(f"{k}: must be >= 0 (0 means no lag), got {values[k]!r}")
    return problems


def available_sets() -> list[str]:
    return sorted(p.stem for p in DATA_DIR.glob("*.toml"))


def _resolve(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.parent != Path("."):
        if not p.is_file():
            raise ParameterError(f"parameter file not found: {p}")
        return p
    candidate = DATA_DIR / f"{name_or_path}.toml"
    if not candidate.is_file():
        raise ParameterError(
            f"unknown parameter set '{name_or_path}'; shipped sets: {', '.join(available_sets())}"
            " (or give a path to a .toml file)")
    return candidate


def load_parameter_set(name_or_path: str | Path = DEFAULT_SET) -> RemusParams:
    """Load a shipped set by name (``"prestero2001"``) or any TOML file by path.

    Raises ParameterError listing every problem, each with the file and key.
    """
    path = _resolve(name_or_path)
    where = path.name
    try:
        doc = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{where}: not valid TOML: {exc}") from None

    problems: list[str] = []
    values: dict[str, float] = {}
    units: dict[str, str] = {}
    sources: dict[str, str] = {}
    seen: set[str] = set()
    set_name = doc.get("name", path.stem)
    if not isinstance(set_name, str):
        problems.append(f"name: must be a string, got {set_name!r}")
        set_name = path.stem
    for group, table in doc.items():
        if group in ("name", "description"):
            continue
        if not isinstance(table, dict):
            problems.append(f"{group}: unknown top-level key (coefficients go in [group] tables)")
            continue
        for key, entry in table.items():
            loc = f"[{group}] {key}"
            if key not in COEFFICIENTS:
                problems.append(f"{loc}: unknown coefficient")
                continue
            if key in seen:
                problems.append(f"{loc}: given twice")
                continue
            seen.add(key)
            if not isinstance(entry, dict):
                problems.append(f"{loc}: must be an inline table {{ value, unit, source }}")
                continue
            extra = sorted(set(entry) - {"value", "unit", "source"})
            if extra:
                problems.append(f"{loc}: unknown field(s) {', '.join(extra)}")
            missing = [f for f in ("value", "unit", "source") if f not in entry]
            if missing:
                problems.append(f"{loc}: missing {', '.join(missing)}")
                if "value" in missing:
                    continue
            try:
                values[key] = _as_float(entry["value"], loc)
            except ParameterError as exc:
                problems.append(str(exc))
                continue
            units[key] = str(entry.get("unit", ""))
            sources[key] = str(entry.get("source", ""))
    problems += [f"{k}: missing" for k in COEFFICIENTS if k not in seen]
    problems += _check_values(values)
    if problems:
        raise ParameterError(f"{where}: " + "; ".join(problems))
    return RemusParams(**values, name=set_name, units=MappingProxyType(units),
                       sources=MappingProxyType(sources))
