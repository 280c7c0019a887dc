"""Build the FMUs: bundle the pure packages under a unique name, write a valid FMI 2.0 CS archive.

Why the renaming (docs/architecture.md, "Bundling"): every FMU in one
process shares ``sys.modules``, so two FMUs that bundle the same package
would silently both run whichever copy was imported first (and a host that
has remus-cosim installed would run its installed copy). Each FMU therefore
carries its code as ``resources/<bundle>/{plant,controller,fmus}`` with
``<bundle> = remus_<model>_<hash of the bundled sources>``; the absolute
imports ``remus_cosim.plant.`` etc. of the copied files are rewritten to
``<bundle>.plant.`` etc. (relative imports need nothing). The
slave script ``resources/<Model>_<hash>.py`` is unique in the same way.

The archive is laid out as pythonfmu 0.7.0 lays it out (its runtime library
under ``binaries/``, as ``<Model>_pythonfmu.so`` behind the guard
``<Model>.so`` compiled from ``fmus/guard/fmi2_guard.c``, docs/fmus.md), its
Python modules in ``resources/pythonfmu/``, the slave module name in
``resources/slavemodule.txt``), but written here, so the
modelDescription comes from the slave's own ``to_xml`` (the port table) and
the archive is reproducible: same sources, same bytes, same GUID.
"""

from __future__ import annotations

import ast
import hashlib
import html
import importlib
import importlib.util
import os
import re
import struct
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.dom.minidom import parseString
from xml.etree.ElementTree import tostring

import pythonfmu

ROOT = Path(__file__).resolve().parents[1]
PYTHONFMU_DIR = Path(pythonfmu.__file__).resolve().parent
NAMESPACE = "remus_cosim"  # the installed import namespace (pyproject.toml)
REWRITTEN = ("plant", "controller", "fmus")  # its subpackages an FMU bundles
# the fmus runtime every FMU needs besides its own model module
FMUS_RUNTIME = ("__init__.py", "ports.py", "base.py", "models/__init__.py")
ZIP_DATE = (2020, 1, 1, 0, 0, 0)  # fixed timestamps: reproducible archives


@dataclass(frozen=True)
class ModelSpec:
    name: str  # FMI model name = file name
    module: str  # module inside fmus/models/
    packages: tuple[str, ...]  # pure packages to bundle
    extra: tuple[str, ...] = ()  # shared modules of fmus/models/ it imports


MODELS: dict[str, ModelSpec] = {s.name: s for s in (
    ModelSpec("OceanCurrent", "ocean_current", ("plant",)),
    ModelSpec("NavigationSensors", "navigation_sensors", ("plant",)),
    ModelSpec("Reference", "reference", ("plant", "controller")),
    ModelSpec("RemusPlant", "remus_plant", ("plant",), ("plant_base",)),
    ModelSpec("RemusFossenPlant", "fossen_plant", ("plant",), ("plant_base",)),
    ModelSpec("RbfSmcController", "rbf_smc", ("plant", "controller"), ("controller_base",)),
    ModelSpec("PidController", "pid", ("plant", "controller"), ("controller_base",)),
    ModelSpec("ComputedTorqueController", "computed_torque", ("plant", "controller"),
              ("controller_base",)),
)}


class BuildError(RuntimeError):
    """The FMU cannot be built; the message says which model and why."""


def available_models(src_root: Path = ROOT) -> list[str]:
    """Models whose slave module exists in this source tree (others wait for their library)."""
    models = src_root / "fmus" / "models"
    return [n for n, s in MODELS.items() if (models / f"{s.module}.py").exists()]


# ------------------------------------------------------------------ sources
def _bundle_files(spec: ModelSpec, src_root: Path) -> dict[str, bytes]:
    """Relative path (under the bundle package) -> original bytes."""
    files: dict[str, bytes] = {}
    for pkg in spec.packages:
        base = src_root / pkg
        if not base.is_dir():
            raise BuildError(f"{spec.name}: package {pkg}/ not found under {src_root}")
        for f in sorted(base.rglob("*")):
            if f.is_file() and "__pycache__" not in f.parts and f.suffix not in (".pyc", ".pyo"):
                files[f"{pkg}/{f.relative_to(base).as_posix()}"] = f.read_bytes()
    for rel in (*FMUS_RUNTIME, *(f"models/{m}.py" for m in spec.extra),
                f"models/{spec.module}.py"):
        f = src_root / "fmus" / rel
        if not f.is_file():
            raise BuildError(f"{spec.name}: {f} not found")
        files[f"fmus/{rel}"] = f.read_bytes()
    return files


# pythonfmu 0.7.0's Linux runtime has a use after free at process exit (valgrind,
# docs/interop.md): the C++ static destructor of its global shared_ptr<PyState>
# runs first (from exit()'s handlers) and frees the control block; then the
# library's destructor function finalizePythonInterpreter() resets the same,
# already destroyed, shared_ptr and decrements the use count inside the freed
# block, at the offset where glibc keeps a free chunk's list link. A later
# free() then aborts: "corrupted double-linked list". The function has nothing
# left to do at that point (the static destructor has already destroyed the
# PyState, which is what finalizes an interpreter the runtime started), and
# at dlclose the two run in the other order, so the function is made to return
# at once. Its first instructions, checked before patching: endbr64; push %rbp.
EXIT_PATCH = "finalizePythonInterpreter returns at once (exit use-after-free, v1)"
_EXIT_SYMBOL = b"finalizePythonInterpreter"
_EXIT_PROLOGUE = bytes.fromhex("f30f1efa55")  # endbr64; push %rbp
_RET = 0xC3


def _elf_symbol_offset(elf: bytes, symbol: bytes) -> int | None:
    """File offset of a function in an x86-64 ELF shared library, from its .symtab."""
    if elf[:4] != b"\x7fELF" or elf[4] != 2 or elf[5] != 1:  # 64-bit, little endian
        return None
    (shoff,) = struct.unpack_from("<Q", elf, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", elf, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", elf, shoff + i * shentsize)
                for i in range(shnum)]
    for _name, sh_type, _f, _a, sym_off, sym_size, link, _i, _al, entsize in sections:
        if sh_type != 2:  # SHT_SYMTAB
            continue
        str_off = sections[link][4]
        for off in range(sym_off, sym_off + sym_size, entsize or 24):
            name, _info, _other, shndx, value, _size = struct.unpack_from("<IBBHQQ", elf, off)
            end = elf.index(b"\0", str_off + name)
            if elf[str_off + name:end] == symbol and 0 < shndx < shnum:
                sec = sections[shndx]
                return value - sec[3] + sec[4]
    return None


def elf_version_needs(elf: bytes) -> dict[str, str]:
    """The newest symbol version an ELF shared library needs per library family.

    From its ``.gnu.version_r`` (SHT_GNU_verneed) entries, e.g. ``{"GLIBC": "2.32",
    "GLIBCXX": "3.4.30", "CXXABI": "1.3.9"}``: what the host's C and C++ runtime
    must provide (``objdump -T`` shows the same).
    """
    if elf[:4] != b"\x7fELF" or elf[4] != 2 or elf[5] != 1:
        return {}
    (shoff,) = struct.unpack_from("<Q", elf, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", elf, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", elf, shoff + i * shentsize)
                for i in range(shnum)]
    newest: dict[str, tuple[int, ...]] = {}
    for _name, sh_type, _f, _a, off, _size, link, info, _al, _es in sections:
        if sh_type != 0x6FFFFFFE:  # SHT_GNU_verneed
            continue
        strtab = sections[link][4]
        for _ in range(info):  # info = number of Verneed entries
            _ver, cnt, _file, aux, nxt = struct.unpack_from("<HHIII", elf, off)
            a = off + aux
            for _ in range(cnt):
                _hash, _flags, _other, name, anext = struct.unpack_from("<IHHII", elf, a)
                end = elf.index(b"\0", strtab + name)
                family, _, version = elf[strtab + name:end].decode().partition("_")
                if version[:1].isdigit():
                    v = tuple(int(x) for x in version.split(".") if x.isdigit())
                    newest[family] = max(newest.get(family, v), v)
                a += anext
            off += nxt
    return {k: ".".join(map(str, v)) for k, v in sorted(newest.items())}


def patch_exit_use_after_free(elf: bytes) -> bytes:
    """pythonfmu's Linux runtime with finalizePythonInterpreter returning at once."""
    at = _elf_symbol_offset(elf, _EXIT_SYMBOL)
    if at is None or elf[at:at + len(_EXIT_PROLOGUE)] != _EXIT_PROLOGUE:
        raise BuildError(
            f"pythonfmu {pythonfmu.__version__}: {_EXIT_SYMBOL.decode()} not found with the "
            "expected first instructions in its Linux runtime; the exit patch of fmus/build.py "
            "(see docs/interop.md) was written for pythonfmu 0.7.0 and must be looked at again")
    out = bytearray(elf)
    out[at + 4] = _RET  # after endbr64 (a valid branch target stays valid)
    return bytes(out)


GUARD_SOURCE = Path(__file__).resolve().parent / "guard" / "fmi2_guard.c"
# fixed flags, no debug information (which would carry the build folder): the same
# compiler gives the same bytes
GUARD_FLAGS = ("-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-Wall")


def compile_guard(model: str, guid: str, slave_module: str) -> bytes:
    """The FMU's Linux binary: fmus/guard/fmi2_guard.c compiled for this model."""
    for name, value in (("model", model), ("guid", guid), ("slave module", slave_module)):
        if not re.fullmatch(r"[A-Za-z0-9_{}-]+", value or ""):
            raise BuildError(f"{model}: the {name} {value!r} cannot be compiled into the guard")
    cc = os.environ.get("CC")
    # without CC: the ziglang package's compiler (a dependency, so no system compiler is
    # needed), else the system's cc
    if cc is None and importlib.util.find_spec("ziglang") is not None:
        compiler = [sys.executable, "-m", "ziglang", "cc", "-target", "x86_64-linux-gnu.2.17"]
    else:
        compiler = [cc or "cc"]
    cc = " ".join(compiler[-4:]) if len(compiler) > 1 else compiler[0]
    with tempfile.TemporaryDirectory(prefix="remus_guard_") as tmp:
        out = Path(tmp) / "guard.so"
        cmd = [*compiler, *GUARD_FLAGS, f'-DMODEL_IDENTIFIER="{model}"', f'-DMODEL_GUID="{guid}"',
               f'-DSLAVE_MODULE="{slave_module}"', "-o", str(out), str(GUARD_SOURCE), "-ldl"]
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        except (OSError, subprocess.TimeoutExpired) as exc:
            raise BuildError(f"{model}: the FMU's binary needs a C compiler ({cc!r}, set CC "
                             f"to choose another): {exc}") from None
        if proc.returncode != 0:
            raise BuildError(f"{model}: compiling {GUARD_SOURCE.name} with {cc} failed:\n"
                             + proc.stderr[-2000:])
        return out.read_bytes()


def source_hash(spec: ModelSpec, files: dict[str, bytes], patched: bool = True) -> str:
    runtime = f"pythonfmu {pythonfmu.__version__}" + (f" + {EXIT_PATCH}" if patched else "")
    runtime += " + guard " + hashlib.sha256(GUARD_SOURCE.read_bytes()).hexdigest()
    h = hashlib.sha256(f"{spec.name}\0{runtime}\0".encode())
    for rel in sorted(files):
        h.update(rel.encode() + b"\0" + hashlib.sha256(files[rel]).digest())
    return h.hexdigest()[:12]


def rewrite_imports(source: str, bundle: str, where: str) -> str:
    """Map absolute imports of ``remus_cosim.{plant,controller,fmus}`` to ``bundle.``.

    Only ``from remus_cosim.X[.y] import z`` and ``import remus_cosim.X.y as z``
    are rewritten; a bare ``import remus_cosim.X.y`` binds the name
    ``remus_cosim`` and is refused, and so is any other ``remus_cosim`` module
    (the runner and analysis are not bundled).
    """
    tree = ast.parse(source, filename=where)
    lines = source.splitlines(keepends=True)
    edits: list[tuple[int, str, str]] = []

    def target(module: str, lineno: int) -> str | None:
        parts = module.split(".")
        if parts[0] != NAMESPACE:
            return None
        if len(parts) < 2 or parts[1] not in REWRITTEN:
            raise BuildError(f"{where}:{lineno}: imports {module}, which is not bundled into "
                             f"an FMU (only {', '.join(REWRITTEN)} are)")
        return f"{bundle}." + ".".join(parts[1:])

    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            new = target(node.module, node.lineno)
            if new is not None:
                edits.append((node.lineno - 1, f"from {node.module}", f"from {new}"))
        elif isinstance(node, ast.Import):
            for alias in node.names:
                new = target(alias.name, node.lineno)
                if new is None:
                    continue
                if alias.asname is None:
                    raise BuildError(f"{where}:{node.lineno}: 'import {alias.name}' without 'as'; "
                                     f"write 'from {alias.name} import ...' so it can be bundled")
                edits.append((node.lineno - 1, f"import {alias.name}", f"import {new}"))
    for lineno, old, new in edits:
        pattern = re.compile(r"\b" + re.escape(old) + r"\b")
        lines[lineno], n = pattern.subn(new, lines[lineno], count=1)
        if n != 1:
            raise BuildError(f"{where}:{lineno + 1}: cannot rewrite {old!r} (split over lines?)")
    return "".join(lines)


# What the FMUs need of the host's Python, checked by the slave script before the
# bundle imports numpy and tomllib (stated in documentation/index.html, docs/fmus.md)
MIN_PYTHON = (3, 11)  # tomllib (plant/params.py); 3.11, 3.12, 3.13 tested
TESTED_PYTHONS = "3.11, 3.12 and 3.13"


def _slave_script(spec: ModelSpec, bundle: str) -> str:
    # pythonfmu 0.7.0's runtime (findClass, PySlaveInstance.cpp) imports this
    # module, executes this file once more with the module's dict as globals
    # and a fresh dict as locals, takes the deepest Fmi2Slave subclass defined
    # there, and then releases one reference too many to the module's dict
    # (it Py_DECREFs the borrowed PyModule_GetDict result). After a few
    # instantiations in one process the dict is freed while the module still
    # uses it: "module has no attribute" on the next load, heap corruption
    # ("corrupted double-linked list") at exit. The re-execution is the only
    # time locals() is not globals(), so it parks one extra reference there
    # for each stolen one.
    #
    # This file is the first code of the FMU that runs, so it checks the host's
    # Python before anything imports numpy or tomllib (the bundle does both): on
    # an unsupported Python or without numpy, the class it defines fails its
    # instantiation with one line saying what is missing and what is needed.
    # pythonfmu 0.7.0 passes no message to the importer's logger unless it
    # instantiated with loggingOn (PyLogger::log drops them all otherwise), so the
    # line also goes to the process's stderr. Python 2-compatible syntax up to the
    # version check, so even a very old interpreter reaches the message.
    need = f"CPython {MIN_PYTHON[0]}.{MIN_PYTHON[1]} or newer with numpy (tested: {TESTED_PYTHONS})"
    return (
        f'"""FMU entry point of {spec.name}; generated by fmus.build, bundle {bundle}."""\n\n'
        "import importlib as _importlib\n"
        "import sys as _sys\n\n"
        "if locals() is not globals():  # pythonfmu's findClass: balance its extra Py_DECREF\n"
        '    globals().setdefault("_findclass_refs", []).append(globals())\n\n'
        f'_NEED = "{spec.name} FMU (remus-cosim): needs {need}; "\n\n\n'
        "def _host_problem():\n"
        '    """What the host\'s Python lacks for this FMU, or None."""\n'
        f"    if _sys.version_info[:2] < {MIN_PYTHON!r}:\n"
        '        return _NEED + "this host runs Python %s (%s)" % (_sys.version.split()[0], '
        "_sys.executable or _sys.prefix)\n"
        "    try:\n"
        "        import numpy  # noqa: F401\n"
        "    except ImportError as exc:\n"
        '        return _NEED + "numpy cannot be imported by this host\'s Python %s (%s): %s" % '
        "(_sys.version.split()[0], _sys.prefix, exc)\n"
        "    return None\n\n\n"
        "_PROBLEM = _host_problem()\n"
        "if _PROBLEM is None:\n"
        f"    class {spec.name}(_importlib.import_module(\n"
        f'            "{bundle}.fmus.models.{spec.module}").{spec.name}):\n'
        f'        """{spec.name} as bundled in {bundle}."""\n'
        "else:\n"
        "    from pythonfmu import Fmi2Slave as _Fmi2Slave\n\n"
        f"    class {spec.name}(_Fmi2Slave):\n"
        '        """Stands in for the model on a host that cannot run it."""\n\n'
        "        def __init__(self, **kwargs):\n"
        '            _sys.stderr.write("fmi2Fatal: " + _PROBLEM + "\\n")\n'
        "            _sys.stderr.flush()\n"
        "            raise RuntimeError(_PROBLEM)  # pythonfmu: fmi2Instantiate -> NULL\n"
        "\n"
        "        def do_step(self, current_time, step_size):  # never reached\n"
        "            return False\n"
    )


# ------------------------------------------------------------------ documentation
def host_requirements_html(name: str, needs: dict[str, str], win64: bool) -> str:
    """The FMU's own statement of what its host needs, with the commands that check it."""
    glibc, glibcxx = needs.get("GLIBC", "?"), needs.get("GLIBCXX", "?")
    win = ("<li><code>binaries/win64</code> is pythonfmu's Windows runtime, shipped "
           "<b>untested</b>: no Windows host was tried, and the fix of pythonfmu's exit "
           "use-after-free made to the Linux runtime is not made to it.</li>" if win64 else
           "<li>Linux x86-64 only: the Windows runtime of pythonfmu is not shipped, because "
           "it was never run (rebuild with <code>remus-cosim build --win64</code> to "
           "include it, untested).</li>")
    pre = ("python3 -c 'import os, sysconfig; print(os.path.join("
           "sysconfig.get_config_var(\"LIBDIR\"), sysconfig.get_config_var(\"INSTSONAME\")))'")
    return f"""<h2>What the host needs</h2>
<p>This FMU runs Python: its binary starts no interpreter of its own but uses the one
in the importing process, and the model code (inside <code>resources/</code>) needs
numpy from that interpreter.</p>
<ul>
<li><b>CPython {MIN_PYTHON[0]}.{MIN_PYTHON[1]} or newer</b>, tested with
{TESTED_PYTHONS} (identical results). Older versions fail instantiation with one
line naming the version found.</li>
<li><b>numpy</b> importable by that Python (scipy and the rest are not needed).
Without it, instantiation fails with one line saying so.</li>
<li>Python hosts (tested: fmpy, libcosimpy, ecospy) need nothing more: the FMU runs
in their interpreter.</li>
<li>C/C++ hosts (the <code>ecos</code> and <code>cosim</code> command lines,
OMSimulator, the FMU Compliance Checker) must load libpython before the FMU:
<code>LD_PRELOAD</code> = the shared libpython of the Python to use,
<code>PYTHONHOME</code> = its prefix, <code>PYTHONPATH</code> = the site-packages
that hold numpy. Without the preload the host crashes or reports
<code>undefined symbol: _Py_NoneStruct</code>.</li>
<li>The Linux binary (x86-64) needs <b>glibc {glibc}</b> and <b>libstdc++ with
GLIBCXX_{glibcxx}</b> or newer (Debian 12 has both).</li>
{win}
</ul>
<p>The failure messages go to the host's FMI logger at fmi2Fatal when it instantiates
with logging on or off (the FMU's binary passes warnings and errors on always) and to
the process's stderr.</p>
<p>Checks, in the shell the host runs in:</p>
<pre>{html.escape(_checks(glibc, glibcxx, pre))}</pre>
"""


def _checks(glibc: str, glibcxx: str, pre: str) -> str:
    """Shell lines that check a host against the FMU's needs (shown in index.html)."""
    libstdcxx = ('"$(g++ -print-file-name=libstdc++.so.6 2>/dev/null || '
                 'echo /usr/lib/x86_64-linux-gnu/libstdc++.so.6)"')
    py = f"{MIN_PYTHON[0]}.{MIN_PYTHON[1]}"
    return "\n".join([
        f"python3 -c 'import sys, numpy; print(sys.version, numpy.__version__)'  # >= {py}",
        f"ldd --version | head -1  # glibc >= {glibc}",
        f"strings {libstdcxx} | grep -x GLIBCXX_{glibcxx}",
        "# C/C++ hosts only:",
        f'export LD_PRELOAD="$({pre})"',
        "export PYTHONHOME=\"$(python3 -c 'import sys; print(sys.base_prefix)')\"",
        "export PYTHONPATH=\"$(python3 -c 'import site; print(\":\".join("
        "site.getsitepackages()))')\"",
        ""])


NATIVE_HOST_HTML = """<h2>What the host needs</h2>
<p>Nothing but the platform's C runtime and libm: the model is C99, compiled into
<code>binaries/</code>; Linux binaries need glibc 2.17 or later. <code>sources/</code> holds
every file a tool needs to build it for another platform (listed in the modelDescription's
SourceFiles).</p>"""


def documentation_html(cls: type, needs: dict[str, str] | None = None,
                       win64: bool = False, kind: str = "python") -> str:
    """documentation/index.html: description, what the host needs, equations, port table.

    ``kind`` "python" (pythonfmu) or "native" (C, fmus/native): what the text says of the
    build and of the host's needs.
    """
    rows = []
    for vr, p in enumerate(cls.PORTS):
        rng = ""
        if p.fmi_min is not None or p.fmi_max is not None:
            rng = f"[{'' if p.fmi_min is None else p.fmi_min}, " \
                  f"{'' if p.fmi_max is None else p.fmi_max}]"
        start = "" if p.start is None else p.start
        rows.append("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in (
            p.name, vr, p.causality, p.fmi_variability, p.type, p.unit or "", start, rng,
            p.fmi_description)) + "</tr>")
    header = "".join(f"<th>{h}</th>" for h in (
        "name", "value reference", "causality", "variability", "type", "unit", "start",
        "range", "description"))
    name = cls.__name__
    if kind == "native":
        built_by = ("FMI 2.0 co-simulation FMU built by remus-cosim from its C sources "
                    "(sources/, the native kind).")
        host_part = NATIVE_HOST_HTML
    else:
        built_by = (f"FMI 2.0 co-simulation FMU built by remus-cosim with pythonfmu "
                    f"{pythonfmu.__version__}.")
        host_part = host_requirements_html(name, needs or {}, win64)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{name}</title>
<style>body{{font-family:sans-serif;max-width:70em;margin:2em auto}}
table{{border-collapse:collapse}}td,th{{border:1px solid #999;padding:2px 6px;font-size:90%}}
code,pre{{background:#f4f4f4}}</style></head><body>
<h1>{name}</h1>
<p>{html.escape(cls.MODEL_DESCRIPTION)}</p>
<p>{built_by}
Conventions: SI units and radians;
NED earth frame; body axes x forward, y starboard, z down;
eta = [x, y, z, phi, theta, psi], nu = [u, v, w, p, q, r], tau = [X, Y, Z, K, M, N].
Positive rudder turns to port, positive stern plane pitches nose down (a dive).
Outputs are computed in doStep from the inputs held over the step (no direct
feedthrough); the initial outputs are available after fmi2ExitInitializationMode.
A parameter with named items (type Integer, range 1..n) takes the item's number;
the items are listed in its description.</p>
{host_part}
<h2>Equations</h2>
{cls.DOC_EQUATIONS}
<h2>Ports</h2>
<table><tr>{header}</tr>
{chr(10).join(rows)}
</table></body></html>
"""


# ------------------------------------------------------------------ build
def build_fmu(model: str, out_dir: Path | str, src_root: Path | str = ROOT,
              patch_runtime: bool = True, win64: bool = False) -> Path:
    """Build one FMU into ``out_dir/<model>.fmu`` from the sources under ``src_root``.

    ``patch_runtime=False`` ships pythonfmu's Linux runtime unpatched (for the
    test that shows the exit use-after-free the patch removes). ``win64=True``
    also ships pythonfmu's Windows runtime, untested (the FMU's documentation
    says so); by default the FMU is Linux x86-64 only.
    """
    if model not in MODELS:
        raise BuildError(f"unknown FMU {model!r}; known: {', '.join(MODELS)}")
    spec = MODELS[model]
    src_root = Path(src_root).resolve()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    originals = _bundle_files(spec, src_root)
    digest = source_hash(spec, originals, patched=patch_runtime)
    bundle = f"remus_{spec.name.lower()}_{digest}"
    slave_module = f"{spec.name}_{digest}"

    files: dict[str, bytes] = {}  # archive path -> bytes
    res = "resources"
    files[f"{res}/{bundle}/__init__.py"] = (
        f'"""Bundled sources of {spec.name} (remus-cosim); hash {digest}."""\n').encode()
    for rel, data in originals.items():
        if rel.endswith(".py"):
            data = rewrite_imports(data.decode(), bundle, f"{rel}").encode()
        files[f"{res}/{bundle}/{rel}"] = data
    files[f"{res}/{slave_module}.py"] = _slave_script(spec, bundle).encode()
    files[f"{res}/slavemodule.txt"] = slave_module.encode()
    for f in sorted(PYTHONFMU_DIR.glob("*.py")):
        files[f"{res}/pythonfmu/{f.name}"] = f.read_bytes()
    bins = PYTHONFMU_DIR / "resources" / "binaries"
    needs: dict[str, str] = {}
    runtimes: dict[str, bytes] = {}  # platform -> pythonfmu's Linux runtime
    for f in sorted(bins.rglob("*")):
        if f.suffix == ".so" or (f.suffix == ".dll" and win64):
            data = f.read_bytes()
            if f.suffix == ".so":
                needs = elf_version_needs(data)
                if patch_runtime:
                    data = patch_exit_use_after_free(data)
                runtimes[f.parent.name] = data
            else:
                files[f"binaries/{f.parent.name}/{spec.name}{f.suffix}"] = data

    with tempfile.TemporaryDirectory(prefix="remus_build_") as tmp:
        staged = Path(tmp)
        for arc, data in files.items():
            if arc.startswith(f"{res}/") and arc.endswith(".py"):
                p = staged / arc[len(res) + 1:]
                p.parent.mkdir(parents=True, exist_ok=True)
                p.write_bytes(data)
        for arc, data in files.items():  # data files (plant/data/*.toml) for setup code
            if arc.startswith(f"{res}/{bundle}/") and not arc.endswith(".py"):
                p = staged / arc[len(res) + 1:]
                p.parent.mkdir(parents=True, exist_ok=True)
                p.write_bytes(data)
        cls, xml = _describe(staged, slave_module, spec.name)
    files["documentation/index.html"] = documentation_html(cls, needs, win64).encode()
    files["modelDescription.xml"] = parseString(tostring(xml, "utf-8")).toprettyxml(
        indent="  ", encoding="UTF-8")
    # Linux: the guard (fmus/guard/fmi2_guard.c) is what the host loads; it checks the
    # host's arguments and forwards to pythonfmu's runtime shipped next to it
    for platform, data in runtimes.items():
        files[f"binaries/{platform}/{spec.name}_pythonfmu.so"] = data
        files[f"binaries/{platform}/{spec.name}.so"] = compile_guard(
            spec.name, xml.get("guid"), slave_module)

    target = out_dir / f"{spec.name}.fmu"
    tmp_target = target.with_suffix(".fmu.part")
    with zipfile.ZipFile(tmp_target, "w", zipfile.ZIP_DEFLATED) as z:
        for arc in sorted(files):
            info = zipfile.ZipInfo(arc, ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            z.writestr(info, files[arc])
    tmp_target.replace(target)
    return target


def _describe(staged: Path, slave_module: str, name: str):
    """Import the staged slave, ask it for its modelDescription, then forget the modules.

    Forgetting matters: an FMU later loaded in this process must import its
    own extracted copy, not the staged one (whose folder is deleted).
    """
    sys.path.insert(0, str(staged))
    bundle_top = None
    try:
        module = importlib.import_module(slave_module)
        cls = getattr(module, name)
        bundle_top = cls.__mro__[1].__module__.split(".")[0]
        instance = cls(instance_name="build", resources=str(staged))
        return cls, instance.to_xml()
    finally:
        sys.path.remove(str(staged))
        for m in list(sys.modules):
            in_bundle = bundle_top and (m == bundle_top or m.startswith(bundle_top + "."))
            if m == slave_module or in_bundle:
                del sys.modules[m]
        importlib.invalidate_caches()


def build_all(out_dir: Path | str, only: list[str] | None = None,
              src_root: Path | str = ROOT, win64: bool = False) -> list[Path]:
    names = list(only) if only else available_models(Path(src_root))
    unknown = [n for n in names if n not in MODELS]
    if unknown:
        raise BuildError(f"unknown FMU(s) {', '.join(unknown)}; known: {', '.join(MODELS)}")
    return [build_fmu(n, out_dir, src_root, win64=win64) for n in names]


def sources_digest(src_root: Path | str = ROOT) -> str:
    """One hash over what goes into every python-kind FMU (each model's source hash)."""
    h = hashlib.sha256()
    for name in available_models(Path(src_root)):
        spec = MODELS[name]
        h.update(f"{name}={source_hash(spec, _bundle_files(spec, Path(src_root)))}\0".encode())
    return h.hexdigest()[:12]


# ------------------------------------------------------------------ markdown port tables
FMUS_DOC = ROOT / "docs" / "fmus.md"
BEGIN, END = "<!-- ports:begin -->", "<!-- ports:end -->"


def ports_markdown(src_root: Path | str = ROOT) -> str:
    """The generated section of docs/fmus.md: every FMU's port table."""
    lines = [BEGIN, "",
             "Generated by `python -m remus_cosim.fmus.build --ports-doc` from the port tables in",
             "`fmus/models/`; do not edit by hand (a test checks it is current).", ""]
    for name in available_models(Path(src_root)):
        spec = MODELS[name]
        module = importlib.import_module(f"{NAMESPACE}.fmus.models.{spec.module}")
        cls = getattr(module, name)
        lines += [f"## {name}", "", cls.MODEL_DESCRIPTION + ".", "",
                  "| name | causality | type | unit | start | range | description |",
                  "|---|---|---|---|---|---|---|"]
        for p in cls.PORTS:
            rng = ""
            if p.min is not None or p.max is not None:
                rng = f"[{'' if p.min is None else p.min}, {'' if p.max is None else p.max}]"
            if p.choices is not None:  # a named choice: its items with their values
                rng = ", ".join(f"{i} `{c}`" for i, c in enumerate(p.choices, 1))
            start = "" if p.start is None else f"`{p.start}`" if p.choices is not None \
                else str(p.start)
            desc = p.description.replace("|", "\\|")
            lines.append(f"| `{p.name}` | {p.causality} | {p.type} | {p.unit or ''} | "
                         f"{start} | {rng} | {desc} |")
        lines.append("")
    return "\n".join([*lines, END])


def update_ports_doc(path: Path = FMUS_DOC) -> None:
    """Replace the generated section of docs/fmus.md (or append it)."""
    text = path.read_text() if path.exists() else ""
    section = ports_markdown()
    if BEGIN in text and END in text:
        head, rest = text.split(BEGIN, 1)
        text = head + section + rest.split(END, 1)[1]
    else:
        text = text.rstrip() + "\n\n" + section + "\n"
    path.write_text(text)


__all__ = ["MODELS", "BuildError", "build_fmu", "build_all", "ports_markdown",
           "rewrite_imports"]

if __name__ == "__main__":  # pragma: no cover
    if sys.argv[1:] == ["--ports-doc"]:
        update_ports_doc()
        print(FMUS_DOC)
        sys.exit(0)
    out = sys.argv[1] if len(sys.argv) > 1 else "build/fmus"
    for path in build_all(out, sys.argv[2:] or None):
        print(path)
