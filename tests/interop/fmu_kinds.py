"""The project's FMUs of each kind, built once per test session (the interop tests' folders)."""

from __future__ import annotations

from pathlib import Path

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
