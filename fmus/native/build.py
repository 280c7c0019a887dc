"""Build native FMUs: generate the interface, compile the C for each platform, pack the FMU.

An FMU holds its modelDescription.xml (the python kind's, from the same port table, with
``needsExecutionTool="false"`` and the ``<SourceFiles>`` a tool compiles), ``sources/`` (every
C file and header, so a tool can build it for a platform not shipped), ``binaries/linux64``
and ``documentation/index.html``.

The compiler is ``python -m ziglang cc`` (the ``ziglang`` package: a C compiler and
cross-compiler from PyPI, so no system compiler is needed) unless ``cc`` names one (``gcc``,
``clang``). Linux binaries target glibc 2.17 with zig (a 2012 baseline: RHEL/CentOS 7, Debian
8, Ubuntu 14.04 and later load them). ``-ffp-contract=off``: no fused multiply-add that the
source does not spell out, so every platform rounds as the source says; where numpy's
OpenBLAS kernels fuse (small matrix products, the inverse), the C calls ``fma()`` itself
(docs/native.md).

    python -m remus_cosim.fmus.native.build --out DIR [MODEL ...] [--cc gcc]
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.dom.minidom import parseString
from xml.etree.ElementTree import Element, SubElement, tostring

import fmpy

from .. import __version__
from ..build import ZIP_DATE, BuildError, documentation_html
from .description3 import build_description, fmi3_model_description
from .interface import config_header, slave_class, vars_source
from .macho import universal_macho
from .registry import FRAMEWORK_HEADERS, FRAMEWORK_SOURCES, FRONT_ENDS, NATIVE_MODELS

HERE = Path(__file__).resolve().parent
SRC, MODELS_DIR = HERE / "src", HERE / "models"
FMI_HEADERS_DIR = Path(fmpy.__file__).resolve().parent / "c-code"
FMI_HEADERS = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
               3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
FMI2_HEADERS = FMI_HEADERS[2]
FMI_VERSIONS = (2, 3)

WARNINGS = ("-Wall", "-Wextra", "-Wpedantic", "-Werror", "-Wshadow", "-Wstrict-prototypes",
            "-Wmissing-prototypes")
FLAGS = ("-std=c99", "-O2", "-fPIC", "-fvisibility=hidden", "-ffp-contract=off",
         "-fno-fast-math")


@dataclass(frozen=True)
class Platform:
    """One FMI 2.0 platform folder and how to compile for it (one zig target per slice)."""

    folder: str
    zig_targets: tuple[str, ...]  # more than one: a universal (fat) Mach-O of the slices
    suffix: str
    link: tuple[str, ...]


PLATFORMS = {
    "linux64": Platform("linux64", ("x86_64-linux-gnu.2.17",), ".so", ("-shared", "-lm")),
    "win64": Platform("win64", ("x86_64-windows-gnu",), ".dll", ("-shared",)),
    # one universal binary: Intel and Apple-silicon Macs both load darwin64 (FMI 2.0 names
    # no arm64 platform; fmpy maps Apple silicon to darwin64)
    "darwin64": Platform("darwin64", ("x86_64-macos", "aarch64-macos"), ".dylib",
                         ("-shared", "-lm")),
}
ALL_PLATFORMS = tuple(PLATFORMS)
HOST_PLATFORMS = ("linux64",)  # what this machine runs: the FMU cache builds only these

# FMI 3.0: one folder per architecture-OS tuple, so a Mac gets one thin binary per CPU
PLATFORMS3 = {
    "x86_64-linux": Platform("x86_64-linux", ("x86_64-linux-gnu.2.17",), ".so",
                             ("-shared", "-lm")),
    "aarch64-linux": Platform("aarch64-linux", ("aarch64-linux-gnu.2.17",), ".so",
                              ("-shared", "-lm")),
    "x86_64-windows": Platform("x86_64-windows", ("x86_64-windows-gnu",), ".dll", ("-shared",)),
    "x86_64-darwin": Platform("x86_64-darwin", ("x86_64-macos",), ".dylib", ("-shared", "-lm")),
    "aarch64-darwin": Platform("aarch64-darwin", ("aarch64-macos",), ".dylib",
                               ("-shared", "-lm")),
}
ALL_PLATFORMS3 = tuple(PLATFORMS3)
HOST_PLATFORMS3 = ("x86_64-linux",)
# the FMI 3.0 folders of each FMI 2.0 platform name (--platforms takes either)
PLATFORMS3_OF = {"linux64": ("x86_64-linux", "aarch64-linux"), "win64": ("x86_64-windows",),
                 "darwin64": ("x86_64-darwin", "aarch64-darwin")}


def platforms_for(fmi: int, platforms: tuple[str, ...]) -> tuple[str, ...]:
    """The platform folders of FMI version ``fmi`` for names of either version."""
    table = PLATFORMS if fmi == 2 else PLATFORMS3
    out: list[str] = []
    for p in platforms:
        if p in table:
            out.append(p)
        elif fmi == 3 and p in PLATFORMS3_OF:
            out += PLATFORMS3_OF[p]
        elif fmi == 2 and p in PLATFORMS3:
            out += [k for k, v in PLATFORMS3_OF.items() if p in v]
        else:
            raise BuildError(f"unknown platform {p!r}; FMI 2.0: {', '.join(PLATFORMS)}; "
                             f"FMI 3.0: {', '.join(PLATFORMS3)}")
    return tuple(dict.fromkeys(out))


def native_models() -> list[str]:
    """Models that have a native kind in this source tree."""
    return [m for m, spec in NATIVE_MODELS.items() if (MODELS_DIR / f"{spec.stem}.c").is_file()]


def source_files(model: str, fmi: int = 2) -> dict[str, bytes]:
    """Every file of the model's sources/ folder except the generated interface."""
    spec = NATIVE_MODELS[model]
    files: dict[str, bytes] = {}
    for name in (*FRAMEWORK_SOURCES, FRONT_ENDS[fmi], *FRAMEWORK_HEADERS, *spec.shared):
        files[name] = (SRC / name).read_bytes()
    for ext in (".c", ".h"):
        files[spec.stem + ext] = (MODELS_DIR / f"{spec.stem}{ext}").read_bytes()
    for name, make in spec.generate.items():
        files[name] = make().encode()
    for name in FMI_HEADERS[fmi]:
        files[name] = (FMI_HEADERS_DIR / name).read_bytes()
    return files


def model_description(model: str, c_files: list[str], guid: str | None) -> Element:
    """The python kind's modelDescription, turned into the native FMU's."""
    cls = slave_class(model)
    with tempfile.TemporaryDirectory(prefix="remus_native_md_") as tmp:
        root = cls(instance_name="build", resources=tmp).to_xml()
    root.set("generationTool", f"remus-cosim {__version__} (native C)")
    root.set("guid", guid or "GUID")
    cs = root.find("CoSimulation")
    cs.set("needsExecutionTool", "false")  # C99 and libm only
    files = SubElement(cs, "SourceFiles")
    for name in c_files:
        SubElement(files, "File", {"name": name})
    return root


def compile_binary(files: dict[str, bytes], model: str, platform: Platform, out: Path,
                   cc: str | None = None, extra_flags: tuple[str, ...] = ()) -> None:
    """Compile the model's C files in ``files`` into the shared library ``out``.

    ``extra_flags`` go after the project's (the tests add AddressSanitizer's with ``cc``).
    Several zig targets (darwin64) are compiled one by one and joined into one universal
    Mach-O (fmus.native.macho).
    """
    with tempfile.TemporaryDirectory(prefix="remus_native_cc_") as tmp:
        d = Path(tmp)
        for name, data in files.items():
            (d / name).write_bytes(data)
        c_files = sorted(n for n in files if n.endswith(".c"))
        if cc is not None and platform.folder not in ("linux64", "x86_64-linux"):
            raise BuildError(f"{model}: --cc {cc} builds for this machine only; "
                             f"{platform.folder} needs zig")
        slices = []
        for k, target in enumerate(platform.zig_targets):
            dest = out if len(platform.zig_targets) == 1 else d / f"slice{k}{platform.suffix}"
            cmd = [cc] if cc is not None else [sys.executable, "-m", "ziglang", "cc",
                                                "-target", target]
            cmd += [*FLAGS, *WARNINGS, *extra_flags, f"-I{d}", "-o", str(dest),
                    *[str(d / c) for c in c_files], *platform.link]
            try:
                r = subprocess.run(cmd, capture_output=True, text=True, timeout=1800)
            except FileNotFoundError as exc:
                raise BuildError(f"{model}: the C compiler is not there ({exc})") from None
            if r.returncode != 0:
                raise BuildError(f"{model}: compiling for {platform.folder} ({target}) failed "
                                 f"({' '.join(cmd[:6])} ...):\n{r.stderr.strip()[-4000:]}")
            slices.append(dest.read_bytes())
        if len(slices) > 1:
            out.write_bytes(universal_macho(slices))


def build_native_fmu(model: str, out_dir: Path | str, cc: str | None = None,
                     platforms: tuple[str, ...] | None = None,
                     extra_flags: tuple[str, ...] = (), fmi: int = 2) -> Path:
    """Build ``out_dir/<model>.fmu``, the native kind of ``model`` as an FMI ``fmi`` FMU.

    ``platforms``: folders of that FMI version, or of the other (mapped by
    ``platforms_for``); default: this machine's.
    """
    if model not in NATIVE_MODELS:
        raise BuildError(f"no native kind of {model!r}; native: {', '.join(native_models())}")
    if fmi not in FMI_VERSIONS:
        raise BuildError(f"FMI version {fmi!r}: the native FMUs are FMI 2.0 or 3.0")
    table = PLATFORMS if fmi == 2 else PLATFORMS3
    if platforms is None:
        platforms = HOST_PLATFORMS if fmi == 2 else HOST_PLATFORMS3
    platforms = platforms_for(fmi, tuple(platforms))
    spec = NATIVE_MODELS[model]
    cls = slave_class(model)
    files = source_files(model, fmi)
    files["model_config.h"] = config_header(model, spec.stem, cls.PORTS).encode()
    c_files = sorted([n for n in files if n.endswith(".c")] + ["model_vars.c"])
    # the GUID: the interface and every source byte, so another build is another GUID
    h = hashlib.sha256((b"FMI 3.0\0" if fmi == 3 else b"")
                       + tostring(model_description(model, c_files, None)))
    for name in sorted(files):
        h.update(name.encode() + b"\0" + files[name] + b"\0")
    d = h.hexdigest()
    guid = f"{{{d[:8]}-{d[8:12]}-{d[12:16]}-{d[16:20]}-{d[20:32]}}}"
    files["model_vars.c"] = vars_source(model, cls.PORTS, guid).encode()
    xml = model_description(model, c_files, guid)
    if fmi == 3:
        xml = fmi3_model_description(xml, guid)

    archive: dict[str, bytes] = {f"sources/{n}": data for n, data in files.items()}
    if fmi == 3:
        archive["sources/buildDescription.xml"] = parseString(
            tostring(build_description(model, c_files), "utf-8")).toprettyxml(
                indent="  ", encoding="UTF-8")
    with tempfile.TemporaryDirectory(prefix="remus_native_bin_") as tmp:
        for name in platforms:
            plat = table[name]
            lib = Path(tmp) / f"{model}{plat.suffix}"
            compile_binary(files, model, plat, lib, cc, extra_flags)
            archive[f"binaries/{plat.folder}/{model}{plat.suffix}"] = lib.read_bytes()
    archive["documentation/index.html"] = documentation_html(cls, kind="native").encode()
    archive["modelDescription.xml"] = parseString(tostring(xml, "utf-8")).toprettyxml(
        indent="  ", encoding="UTF-8")

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / f"{model}.fmu"
    part = target.with_suffix(f".fmu.{os.getpid()}.part")
    with zipfile.ZipFile(part, "w", zipfile.ZIP_DEFLATED) as z:
        for arc in sorted(archive):
            info = zipfile.ZipInfo(arc, ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            z.writestr(info, archive[arc])
    part.replace(target)
    return target


def native_digest() -> str:
    """One hash over what goes into the native FMUs (C sources and the Python port tables)."""
    from ..build import sources_digest

    h = hashlib.sha256(sources_digest().encode())
    for folder in (SRC, MODELS_DIR, HERE):
        for f in sorted(folder.glob("*")):
            if f.is_file() and f.suffix in (".c", ".h", ".py"):
                h.update(f.name.encode() + b"\0" + f.read_bytes())
    return h.hexdigest()[:12]


def compiler_available(cc: str | None = None) -> str | None:
    """None if the compiler runs; else why not (one line)."""
    if cc is not None:
        return None if shutil.which(cc) else f"the C compiler {cc!r} is not on PATH"
    try:
        import ziglang  # noqa: F401
    except ImportError:
        return "the ziglang package (pip install ziglang) is not installed"
    return None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m remus_cosim.fmus.native.build",
                                 description="Build native (C) FMUs.")
    ap.add_argument("models", nargs="*", help="model names (default: every native model)")
    ap.add_argument("--out", required=True, help="folder for the .fmu files")
    ap.add_argument("--cc", default=None, help="C compiler (default: python -m ziglang cc)")
    ap.add_argument("--platforms", default="all",
                    help=f"comma-separated platforms (FMI 2.0: {', '.join(PLATFORMS)}; FMI 3.0: "
                    f"{', '.join(PLATFORMS3)}) or all")
    ap.add_argument("--fmi", type=int, choices=FMI_VERSIONS, default=2, help="FMI version")
    args = ap.parse_args(argv)
    if args.platforms == "all":
        platforms = ALL_PLATFORMS if args.fmi == 2 else ALL_PLATFORMS3
    else:
        platforms = tuple(args.platforms.split(","))
    try:
        for m in args.models or native_models():
            print(build_native_fmu(m, args.out, cc=args.cc, platforms=platforms, fmi=args.fmi))
    except BuildError as exc:
        print(f"build: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
