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


KINDS = ("native", "python")
_BUILT_KINDS: dict[str, Path] = {}


def kind_folder(kind: str, tmp_path_factory) -> Path:
    """Every project FMU of ``kind``, built once per session into a temp folder.

    The python kind is the FMU area's build (``fmus.testing.built_fmus``, shared with
    tests/fmus); the native kind is the session's FMU cache (``fmus.kinds.cached_fmus``,
    under the temp folder tests/conftest.py gives it), built for this machine only.
    """
    if kind not in _BUILT_KINDS:
        if kind == "python":
            from remus_cosim.fmus.testing import built_fmus

            _BUILT_KINDS[kind] = next(iter(built_fmus(tmp_path_factory.mktemp("fmus"))
                                           .values())).parent
        else:
            from remus_cosim.fmus.build import available_models
            from remus_cosim.fmus.kinds import cached_fmus, fmu_kind_of

            folder = cached_fmus(available_models(), kind="native")
            # the cache falls back to the python kind where a model has no native build
            kinds = {p.stem: fmu_kind_of(p) for p in folder.glob("*.fmu")}
            assert set(kinds) == set(available_models()), kinds
            assert set(kinds.values()) == {"native"}, kinds
            _BUILT_KINDS[kind] = folder
    return _BUILT_KINDS[kind]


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
