"""Which C files make each native FMU, and which are generated at build time.

A model is its file ``models/<stem>.c`` (with ``models/<stem>.h`` defining ``ModelState``)
over the framework in ``src/``; ``shared`` names further files of ``src/`` it uses, and
``generate`` maps a file name to a function returning its text, written next to the sources at
build time (code emitted from a Python generator, tables read from plant/data).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

# the framework, compiled into every native FMU, and the front end of each FMI version
FRAMEWORK_SOURCES = ("framework.c",)
FRONT_ENDS = {2: "fmi2_functions.c", 3: "fmi3_functions.c"}
FRAMEWORK_HEADERS = ("model.h", "framework.h")


@dataclass(frozen=True)
class NativeModel:
    stem: str  # models/<stem>.c and models/<stem>.h
    shared: tuple[str, ...] = ()  # files of src/ beyond the framework (.c and .h)
    generate: dict[str, Callable[[], str]] = field(default_factory=dict)


def _remus6dof_rhs_c() -> str:
    from remus_cosim.plant.remus6dof import c_rhs_source
    return c_rhs_source()


def _remus6dof_rhs_h() -> str:
    from remus_cosim.plant.remus6dof import c_rhs_header
    return c_rhs_header()


def _remus_params_c() -> str:
    from .remus_params_c import params_source
    return params_source()


def _remus_params_h() -> str:
    from .remus_params_c import params_header
    return params_header()


def _ct_nominal_models() -> str:
    from .computed_torque_c import nominal_models_header

    return nominal_models_header()


# the controllers' shared front end (controller/api.py, allocation.py, the depth loop)
CONTROLLER_SHARED = ("controller_common.c", "controller_common.h", "controller_types.h")

NATIVE_MODELS: dict[str, NativeModel] = {
    "OceanCurrent": NativeModel("ocean_current", shared=("rng.c", "rng.h", "ziggurat_tables.h")),
    "NavigationSensors": NativeModel("navigation_sensors",
                                     shared=("rng.c", "rng.h", "ziggurat_tables.h")),
    "RemusPlant": NativeModel(
        "remus_plant",
        shared=("plant_common.c", "plant_common.h", "small_inverse.c", "small_inverse.h"),
        generate={"remus6dof_rhs.c": _remus6dof_rhs_c, "remus6dof_rhs.h": _remus6dof_rhs_h,
                  "remus_params.c": _remus_params_c, "remus_params.h": _remus_params_h}),
    "RemusFossenPlant": NativeModel("remus_fossen_plant",
                                    shared=("plant_common.c", "plant_common.h")),
    "PidController": NativeModel("pid_controller", shared=CONTROLLER_SHARED),
    "ComputedTorqueController": NativeModel(
        "computed_torque_controller", shared=CONTROLLER_SHARED,
        generate={"ct_nominal_models.h": _ct_nominal_models}),
    "RbfSmcController": NativeModel("rbf_smc_controller", shared=CONTROLLER_SHARED),
    "Reference": NativeModel("reference"),
}
