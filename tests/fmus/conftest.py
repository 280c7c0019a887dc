"""Fixtures of the FMU tests: every FMU built once per session into a temporary folder."""

from __future__ import annotations

import pytest

from remus_cosim.fmus.testing import Instance, built_fmus, cleanup_extracted, free_all


@pytest.fixture(scope="session")
def fmu_paths(tmp_path_factory):
    """Model name -> built .fmu (fmus.testing builds once per process)."""
    return built_fmus(tmp_path_factory.mktemp("fmus"))


@pytest.fixture(scope="session")
def native_fmu_paths():
    """Model name -> the native kind's .fmu, from the session's FMU cache (tests/conftest.py)."""
    from remus_cosim.fmus.build import available_models
    from remus_cosim.fmus.kinds import cached_fmus, fmu_kind_of

    folder = cached_fmus(available_models(), kind="native")
    paths = {m: folder / f"{m}.fmu" for m in available_models()}
    assert {m: fmu_kind_of(p) for m, p in paths.items()} == dict.fromkeys(paths, "native")
    return paths


@pytest.fixture(params=("native", "python"))
def kind_fmu_paths(request):
    """Model name -> .fmu of each kind in turn (a test that takes it runs once per kind)."""
    return request.getfixturevalue("native_fmu_paths" if request.param == "native"
                                   else "fmu_paths")


@pytest.fixture(scope="session", autouse=True)
def _cleanup():
    yield
    cleanup_extracted()


@pytest.fixture
def make(fmu_paths):
    """make(model, **start_values) -> an initialised Instance, freed after the test."""
    made = []

    def _make(fmu, /, instance="inst", initialize=True, start_time=0.0, **start_values):
        inst = Instance(fmu_paths[fmu], name=instance, start_values=start_values,
                        start_time=start_time, initialize=initialize)
        made.append(inst)
        return inst

    yield _make
    free_all(made)
