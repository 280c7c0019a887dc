"""Named groups of plant coefficients, for model-uncertainty studies (campaigns).

A campaign's ``[[uncertainty]]`` scales "all" or a named group of a plant's
coefficients by independent draws. The groups follow the tables of the
coefficient files (Prestero) and the roles of Fossen's parameters:

- ``hydrodynamic``: added mass, damping, lift and cross terms, fin lift
  (Prestero); hull drag and lift, linear damping constants, roll added
  inertia and fin lift coefficients (Fossen; his added mass follows from the
  spheroid's geometry and has no coefficient of its own). This is the usual
  meaning of "the hydrodynamic coefficients are 10-20 % off".
- one group per table of the Prestero files (``rigid_body``,
  ``added_mass``, ``damping``, ``lift_and_cross_terms``,
  ``added_mass_cross_terms``, ``fins``, ``propulsion``, ``actuators``).
- ``all``: every coefficient.

Keyed by the FMU model name, since the campaign sees the plant as an FMU.
"""

from __future__ import annotations

import tomllib
from dataclasses import fields

from .params import DATA_DIR, DEFAULT_SET

_FIN_LIFT = ("Y_uudr", "Z_uuds", "M_uuds", "N_uudr")
_PRESTERO_HYDRO_TABLES = ("added_mass", "damping", "lift_and_cross_terms",
                          "added_mass_cross_terms")
FOSSEN_HYDRODYNAMIC = ("hull_cd", "lift_area_ratio", "oswald", "roll_added_inertia_ratio",
                       "T_surge", "T_sway", "T_heave", "zeta_roll", "zeta_pitch", "T_yaw",
                       "damping_fade", "CL_rudder", "CL_stern_plane")


def _prestero_groups() -> dict[str, tuple[str, ...]]:
    with open(DATA_DIR / f"{DEFAULT_SET}.toml", "rb") as f:
        data = tomllib.load(f)
    tables = {k: tuple(v) for k, v in data.items() if isinstance(v, dict)}
    hydro = tuple(n for t in _PRESTERO_HYDRO_TABLES for n in tables[t]) + _FIN_LIFT
    return {"hydrodynamic": hydro, **tables,
            "all": tuple(n for names in tables.values() for n in names)}


def _fossen_groups() -> dict[str, tuple[str, ...]]:
    from .fossen import FossenRemus100Params

    names = tuple(f.name for f in fields(FossenRemus100Params))
    missing = [n for n in FOSSEN_HYDRODYNAMIC if n not in names]
    if missing:  # a renamed parameter must not silently leave the group
        raise RuntimeError(f"plant.groups: FossenRemus100Params has no {', '.join(missing)}")
    return {"hydrodynamic": FOSSEN_HYDRODYNAMIC, "all": names}


_GROUPS = {"RemusPlant": _prestero_groups, "RemusFossenPlant": _fossen_groups}


def coefficient_group(model_name: str, group: str) -> tuple[str, ...]:
    """The coefficient names of ``group`` for the plant FMU ``model_name``.

    Raises KeyError with a readable message for an unknown model or group.
    """
    if model_name not in _GROUPS:
        raise KeyError(f"no coefficient groups are known for {model_name!r} (known: "
                       f"{', '.join(_GROUPS)}); list the coefficients by name instead")
    groups = _GROUPS[model_name]()
    if group not in groups:
        raise KeyError(f"{model_name} has no coefficient group {group!r}; groups: "
                       f"{', '.join(groups)}")
    return groups[group]
