"""Fixtures of the interop tests: toy FMUs, the toy scenario, its export."""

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


@pytest.fixture(scope="session")
def real_fmu_dir(tmp_path_factory) -> Path:
    """Every project FMU, built by the project's builder into a temp folder."""
    from remus_cosim.fmus.build import build_all

    out = tmp_path_factory.mktemp("fmus")
    build_all(out)
    return out
