"""Fixtures of the interop tests: toy FMUs, the toy scenario, its export, both FMU kinds."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
TOY = HERE / "toy"
sys.path.insert(0, str(HERE))  # interop_hosts.py


@pytest.fixture(scope="session")
def toy_fmu_dir(tmp_path_factory) -> Path:
    """ToyPlant.fmu and ToyController.fmu, built with pythonfmu into a temp folder."""
    from pythonfmu.builder import FmuBuilder

    out = tmp_path_factory.mktemp("toy_fmus")
    for script in ("ToyPlant.py", "ToyController.py"):
        FmuBuilder.build_FMU(TOY / script, dest=out)
    return out


@pytest.fixture(scope="session")
def toy_scenario(toy_fmu_dir):
    from remus_cosim.scenarios.schema import load_scenario

    return load_scenario(TOY / "toy_loop.toml", fmu_dir=toy_fmu_dir)


@pytest.fixture(scope="session")
def toy_ssp(toy_scenario, tmp_path_factory) -> Path:
    from remus_cosim.runner.export import export_ssp

    return export_ssp(toy_scenario, tmp_path_factory.mktemp("toy_export") / "toy_loop.ssp")


from fmu_kinds import KINDS, kind_folder  # noqa: E402 (after the sys.path line)


@pytest.fixture(scope="session", params=KINDS)
def fmu_kind(request) -> str:
    """Each FMU kind in turn: a test that takes it (or ``real_fmu_dir``) runs once per kind."""
    return request.param


@pytest.fixture(scope="session")
def real_fmu_dir(fmu_kind, tmp_path_factory) -> Path:
    """Every project FMU of ``fmu_kind``, in a temp folder (one per kind and session)."""
    return kind_folder(fmu_kind, tmp_path_factory)



@pytest.fixture(scope="session")
def python_fmu_dir(tmp_path_factory) -> Path:
    """The python kind only: for the tests about pythonfmu itself."""
    return kind_folder("python", tmp_path_factory)
