"""The two kinds of every FMU, the FMU cache that holds them, and the `build` command.

- ``native`` (the default): the model in C99 (fmus/native), needing nothing from its host;
- ``python``: the pythonfmu FMU (fmus/build), needing CPython >= 3.11 with numpy in the host.

Both have the same model name, variables, value references and numbers (tests/fmus/native).
A model with no native build here (no native kind in this source tree, or no C compiler)
runs as the python kind; the cache says so in one line.
"""

from __future__ import annotations

import os
import shutil
import sys
import time
from pathlib import Path

from .build import MODELS, ROOT, BuildError, available_models, build_all, build_fmu, sources_digest

KINDS = ("native", "python")
DEFAULT_KIND = "native"


def fmu_cache_root() -> Path:
    """Where ``remus-cosim run`` keeps the FMUs it builds on demand.

    ``REMUS_COSIM_FMU_CACHE`` if set, else ``$XDG_CACHE_HOME/remus-cosim/fmus``
    (``~/.cache/remus-cosim/fmus``).
    """
    env = os.environ.get("REMUS_COSIM_FMU_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "remus-cosim" / "fmus"


def native_unavailable(model: str, cc: str | None = None) -> str | None:
    """None if ``model`` can be built as the native kind here; else why not (one line)."""
    from .native.build import compiler_available, native_models

    if model not in native_models():
        return f"{model} has no native kind in this source tree"
    return compiler_available(cc)


def cache_folder(kind: str = DEFAULT_KIND, src_root: Path | str = ROOT, fmi: int = 2) -> Path:
    """The cache folder of these sources, this kind and FMI version (named by the sources'
    hash; the native FMI 3.0 FMUs in ``native-fmi3-<hash>``)."""
    if kind == "python":
        return fmu_cache_root() / sources_digest(src_root)
    from .native.build import native_digest

    return fmu_cache_root() / (f"native-{native_digest()}" if fmi == 2
                               else f"native-fmi3-{native_digest()}")


def cached_fmus(models: list[str], say=None, src_root: Path | str = ROOT,
                kind: str | None = None, fmi: int = 2) -> Path:
    """The cache folder of these sources and ``kind``, with ``models`` built into it if missing.

    Keyed by the hash of the sources, so a cached FMU is never stale. ``say(line)`` is told
    what is built, and which models fall back to the python kind (a native folder then holds
    that model's python-kind FMU, so one folder serves the whole scenario). ``fmi`` 3: the
    native kind as FMI 3.0 FMUs (the python kind is FMI 2.0 only).
    """
    kind = kind or DEFAULT_KIND
    if kind not in KINDS:
        raise BuildError(f"unknown FMU kind {kind!r}; kinds: {', '.join(KINDS)}")
    unknown = [m for m in models if m not in MODELS]
    if unknown:
        raise BuildError(f"unknown FMU(s) {', '.join(unknown)}; known: {', '.join(MODELS)}")
    if fmi not in (2, 3) or (fmi == 3 and kind != "native"):
        raise BuildError(f"FMI {fmi}: the FMU cache holds FMI 2.0 FMUs of both kinds and FMI 3.0 "
                         "FMUs of the native kind")
    folder = cache_folder(kind, src_root, fmi)
    missing = [m for m in dict.fromkeys(models) if not (folder / f"{m}.fmu").is_file()]
    if missing and say is not None:
        say(f"building {', '.join(missing)} ({kind} kind) into the FMU cache {folder} (its name "
            "is the hash of the FMU sources: built once per source version)")
    for m in missing:  # each build writes <m>.fmu.<pid>.part, then renames: safe to share
        why = native_unavailable(m) if kind == "native" else None
        if kind == "python" or why is not None:
            if why is not None and say is not None:
                say(f"{m}: python kind, FMI 2.0 ({why})")
            build_fmu(m, folder, src_root)
        else:
            from .native.build import build_native_fmu

            build_native_fmu(m, folder, fmi=fmi)
    return folder


def fmu_kind_of(path: Path | str) -> str:
    """``native`` or ``python``: which kind the FMU file at ``path`` is (from its description)."""
    from .ports import model_description_bytes

    xml = model_description_bytes(path)
    return "native" if b"(native C)" in xml else "python"


def cli_build(args) -> int:
    """``remus-cosim build --out DIR [--kind K] [--fmi V] [--only NAMES]``: status 0, or 2.

    ``--kind both`` (the default) writes DIR/native and DIR/python; one kind writes DIR.
    The native kind's FMI 3.0 FMUs (``--fmi both``, the default, or ``--fmi 3``) always go to
    DIR/native-fmi3, so the FMI 2.0 layout is that of a build without them; the python kind
    is FMI 2.0 only.
    """
    t0 = time.perf_counter()
    kinds = KINDS if args.kind == "both" else (args.kind,)
    out = Path(args.out)
    names = list(args.only) if args.only else available_models()
    unknown = [n for n in names if n not in MODELS]
    if unknown:
        print(f"remus-cosim build: unknown FMU(s) {', '.join(unknown)}; known: "
              f"{', '.join(MODELS)}", file=sys.stderr)
        return 2
    paths = []
    from .native.build import (
        ALL_PLATFORMS,
        ALL_PLATFORMS3,
        HOST_PLATFORMS,
        HOST_PLATFORMS3,
        PLATFORMS,
        PLATFORMS3,
    )

    fmi_arg = str(getattr(args, "fmi", "2") or "2")
    versions = {"2": (2,), "3": (3,), "both": (2, 3)}.get(fmi_arg)
    if versions is None:
        print(f"remus-cosim build: --fmi {fmi_arg}: give 2, 3 or both", file=sys.stderr)
        return 2
    given = None if args.platforms == "all" else tuple(args.platforms.split(","))
    bad = [p for p in given or () if p not in PLATFORMS and p not in PLATFORMS3]
    if bad:
        print(f"remus-cosim build: unknown platform(s) {', '.join(bad)}; known: FMI 2.0 "
              f"{', '.join(PLATFORMS)}; FMI 3.0 {', '.join(PLATFORMS3)}", file=sys.stderr)
        return 2

    def platforms_of(fmi: int) -> tuple[str, ...]:
        if given is not None:
            return given
        if args.cc is not None:  # another compiler builds for this machine only
            return HOST_PLATFORMS if fmi == 2 else HOST_PLATFORMS3
        return ALL_PLATFORMS if fmi == 2 else ALL_PLATFORMS3

    # (kind, FMI version, folder): the python kind is FMI 2.0 only
    jobs = []
    for kind in kinds:
        for fmi in versions if kind == "native" else (2,):
            if kind == "python" and 2 not in versions and len(kinds) == 1:
                print("remus-cosim build: the python kind is FMI 2.0 only; --fmi 3 builds the "
                      "native kind", file=sys.stderr)
                return 2
            if fmi == 3:
                jobs.append((kind, fmi, out / "native-fmi3"))
            else:
                jobs.append((kind, fmi, out / kind if len(kinds) > 1 else out))
    try:
        for kind, fmi, folder in jobs:
            if kind == "python":
                paths += build_all(folder, names, win64=getattr(args, "win64", False))
                continue
            from .native.build import build_native_fmu

            for n in names:
                why = native_unavailable(n, args.cc)
                if why is not None:
                    print(f"{n}: python kind (FMI 2.0) in {folder} ({why})", file=sys.stderr)
                    paths.append(build_fmu(n, folder))
                else:
                    paths.append(build_native_fmu(n, folder, cc=args.cc,
                                                  platforms=platforms_of(fmi), fmi=fmi))
    except BuildError as exc:
        print(f"remus-cosim build: {exc}", file=sys.stderr)
        return 2
    for p in paths:
        print(p)
    missing = [n for n in MODELS if n not in names]
    note = f" (not built: {', '.join(missing)})" if missing and not args.only else ""
    print(f"built {len(paths)} FMUs in {time.perf_counter() - t0:.2f} s{note}", file=sys.stderr)
    return 0


def copy_kind(src: Path, dst: Path) -> None:
    """Copy one built FMU (the bench and the tests mix kinds by folder)."""
    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src, dst)
