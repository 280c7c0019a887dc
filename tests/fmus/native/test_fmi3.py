"""The native FMUs as FMI 3.0 co-simulation FMUs: the same model code and numbers as FMI 2.0.

fmi3_functions.c is a second front end over the same framework and model files; the FMI 3.0
modelDescription is written from the same port table (fmus/native/description3.py). Here:
`fmpy validate` is clean, the two descriptions name the same variables, the fmpy master
runs the shipped scenarios on FMI 3.0 FMUs, and on a mix of both versions, with the FMI 2.0
numbers bit for bit, and the FMI 3.0 calls check their state and arguments.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import struct
import subprocess
import sys
import zipfile
from argparse import Namespace
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from remus_cosim.fmus.build import BuildError
from remus_cosim.fmus.native.build import (
    ALL_PLATFORMS3,
    FMI_HEADERS,
    FMI_HEADERS_DIR,
    build_native_fmu,
    native_models,
)
from remus_cosim.runner.master import Fmu3Slave, FmuSlave, master_for
from remus_cosim.scenarios import SHIPPED_DIR
from remus_cosim.scenarios.schema import load_scenario, read_interface

from .host_plan import write_plan

pytestmark = [pytest.mark.fmu, pytest.mark.slow]

LOOP = ("RemusPlant", "RbfSmcController", "Reference")  # the two scenarios' components


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """FMI 2.0 and FMI 3.0 builds of every native model (this machine's binaries)."""
    out = tmp_path_factory.mktemp("fmi")
    for m in native_models():
        build_native_fmu(m, out / "fmi2", fmi=2)
        build_native_fmu(m, out / "fmi3", fmi=3)
    return {2: out / "fmi2", 3: out / "fmi3"}


def _md(fmu: Path) -> ET.Element:
    with zipfile.ZipFile(fmu) as z:
        return ET.fromstring(z.read("modelDescription.xml"))


@pytest.mark.parametrize("model", native_models())
def test_fmpy_validates_the_fmi3_fmu(fmus, model):
    from fmpy.validation import validate_fmu

    fmu = fmus[3] / f"{model}.fmu"
    assert _md(fmu).get("fmiVersion") == "3.0"
    assert validate_fmu(str(fmu)) == []


@pytest.mark.parametrize("model", native_models())
def test_the_fmi3_description_names_what_the_fmi2_one_does(fmus, model):
    a, b = read_interface(fmus[2] / f"{model}.fmu"), read_interface(fmus[3] / f"{model}.fmu")
    assert (a.fmi_version, b.fmi_version) == ("2.0", "3.0")
    assert b.model_name == a.model_name and b.model_identifier == a.model_identifier
    assert b.guid != a.guid  # another binary: the token tells the builds apart
    assert b.variables == a.variables  # names, value references, types, units, ranges, items
    # ModelStructure: FMI 3.0 names value references where FMI 2.0 names 1-based indices
    md2, md3 = _md(fmus[2] / f"{model}.fmu"), _md(fmus[3] / f"{model}.fmu")
    for tag2, tag3 in (("Outputs", "Output"), ("InitialUnknowns", "InitialUnknown")):
        s2 = [(int(u.get("index")) - 1, sorted(int(d) - 1 for d in u.get("dependencies").split()))
              for u in md2.iterfind(f"ModelStructure/{tag2}/Unknown")]
        s3 = [(int(u.get("valueReference")), sorted(int(d) for d in u.get("dependencies").split()))
              for u in md3.iterfind(f"ModelStructure/{tag3}")]
        assert s3 == s2 and s2, tag3
    cs = md3.find("CoSimulation")
    assert (cs.get("hasEventMode"), cs.get("needsExecutionTool")) == ("false", "false")


def _run(name: str, fmu_dirs: dict[str, Path]):
    """Run a shipped scenario with each component's FMU from the folder it names."""
    sc = load_scenario(SHIPPED_DIR / f"{name}.toml", bind=False)
    overrides = [f"{comp}.fmu={fmu_dirs[comp] / (c.fmu + '.fmu')}"
                 for comp, c in sc.components.items()]
    sc = load_scenario(SHIPPED_DIR / f"{name}.toml", overrides=overrides)
    master, f = master_for(sc)
    try:
        result = master.run(catch_signals=False)
        kinds = {n: type(s) for n, s in master.slaves.items()}
    finally:
        f.close()
    assert result.status == "completed", result.message
    return result, kinds


@pytest.mark.parametrize("name", ["paper_steering", "remus6dof_depth_heading"])
def test_fmi3_fmus_give_the_fmi2_numbers(fmus, name):
    comps = load_scenario(SHIPPED_DIR / f"{name}.toml", bind=False).components
    v2, k2 = _run(name, dict.fromkeys(comps, fmus[2]))
    v3, k3 = _run(name, dict.fromkeys(comps, fmus[3]))
    assert set(k2.values()) == {FmuSlave} and set(k3.values()) == {Fmu3Slave}
    assert v3.columns == v2.columns and v3.n_rows == v2.n_rows > 1000
    np.testing.assert_array_equal(v3.times, v2.times)
    np.testing.assert_allclose(v3.values, v2.values, rtol=1e-12, atol=0)
    np.testing.assert_array_equal(v3.values, v2.values)  # on this machine: bit for bit


def test_a_scenario_of_both_versions_gives_the_same_numbers(fmus):
    name = "remus6dof_depth_heading"
    comps = list(load_scenario(SHIPPED_DIR / f"{name}.toml", bind=False).components)
    mixed = {c: fmus[3 if i % 2 == 0 else 2] for i, c in enumerate(comps)}
    v2, _ = _run(name, dict.fromkeys(comps, fmus[2]))
    vm, km = _run(name, mixed)
    assert set(km.values()) == {FmuSlave, Fmu3Slave}
    np.testing.assert_array_equal(vm.values, v2.values)


# ------------------------------------------------------------------ the FMI 3.0 calls


class _Fmu:
    """Reference's FMI 3.0 binary through fmpy's low-level calls, its messages collected."""

    def __init__(self, fmu: Path, work: Path, **instantiate):
        from fmpy import extract
        from fmpy.fmi3 import FMU3Slave

        d = extract(str(fmu), str(work / "unzipped"))
        md = read_interface(fmu)
        self.vars = md.variables
        self.messages: list[tuple[int, str]] = []
        self.fmu = FMU3Slave(guid=instantiate.pop("guid", md.guid), unzipDirectory=d,
                             modelIdentifier=md.model_identifier, instanceName="ref")
        self.fmu.instantiate(logMessage=lambda env, status, cat, msg:
                             self.messages.append((status, msg.decode())), **instantiate)
        self.f = self.fmu._functions

    def vr(self, name: str):
        return (ctypes.c_uint32 * 1)(self.vars[name].vr)

    def last(self) -> str:
        return self.messages[-1][1] if self.messages else ""


def test_instantiation_refuses_event_mode_and_a_foreign_token(fmus, tmp_path):
    with pytest.raises(Exception, match="instantiate"):
        _Fmu(fmus[3] / "Reference.fmu", tmp_path / "a", eventModeUsed=True)
    with pytest.raises(Exception, match="instantiate"):
        _Fmu(fmus[3] / "Reference.fmu", tmp_path / "b", guid="{not-this-build}")


def test_fmi3_calls_check_state_and_arguments(fmus, tmp_path):
    from fmpy.fmi1 import FMICallException

    r = _Fmu(fmus[3] / "Reference.fmu", tmp_path)
    c, f = r.fmu.component, r.f
    real_out = next(n for n, v in r.vars.items() if v.causality == "output" and v.type == "Real")
    param_real = next(n for n, v in r.vars.items()
                      if v.causality == "parameter" and v.type == "Real")
    choice = next(n for n, v in r.vars.items() if v.items)
    x = (ctypes.c_double * 1)(1.0)
    i = (ctypes.c_int32 * 1)(0)
    ev, term, early = ctypes.c_bool(True), ctypes.c_bool(True), ctypes.c_bool(True)
    last = ctypes.c_double(-1.0)
    outs = (ctypes.byref(ev), ctypes.byref(term), ctypes.byref(early), ctypes.byref(last))

    # a Float64 call on an Int32 variable, and nValues not the number of scalars
    assert f["fmi3SetFloat64"](c, r.vr(choice), 1, x, 1) == 3
    assert f"{choice} (value reference {r.vars[choice].vr}) is of type Int32, not Float64" \
        in r.last()
    assert f["fmi3SetFloat64"](c, r.vr(param_real), 1, x, 2) == 3
    assert "nValues = 2" in r.last()
    # a step before initialisation is refused with the reason; the out-arguments still set
    assert f["fmi3DoStep"](c, 0.0, 0.01, True, *outs) == 2
    assert "fmi3ExitInitializationMode was not called" in r.last()
    assert (ev.value, term.value, early.value, last.value) == (False, False, False, 0.0)
    assert f["fmi3GetInt32"](c, r.vr(choice), 1, i, 1) == 0
    assert i[0] == int(r.vars[choice].start) and i[0] in r.vars[choice].items.values()

    r.fmu.enterInitializationMode(startTime=0.0)
    r.fmu.exitInitializationMode()
    # a fixed parameter cannot be set in Step Mode
    assert f["fmi3SetFloat64"](c, r.vr(param_real), 1, x, 1) == 3
    assert "only before fmi3ExitInitializationMode" in r.last()
    assert f["fmi3DoStep"](c, 0.0, 0.01, True, *outs) == 0
    assert (ev.value, term.value, early.value, last.value) == (False, False, False, 0.01)
    # FMU state: saved, serialised, read back and restored gives the same next step
    state = r.fmu.getFMUState()
    blob = r.fmu.serializeFMUState(state)
    assert f["fmi3DoStep"](c, 0.01, 0.01, True, *outs) == 0
    y = r.fmu.getFloat64([r.vars[real_out].vr])
    r.fmu.setFMUState(r.fmu.deserializeFMUState(blob))
    assert f["fmi3DoStep"](c, 0.01, 0.01, True, *outs) == 0
    assert r.fmu.getFloat64([r.vars[real_out].vr]) == y and last.value == 0.02
    with pytest.raises(FMICallException):
        r.fmu.deserializeFMUState(bytes(blob)[:-1])
    assert "bytes" in r.last()
    # Reset: back to Instantiated, the start values again
    r.fmu.reset()
    assert f["fmi3DoStep"](c, 0.0, 0.01, True, *outs) == 2
    r.fmu.fmi3FreeInstance(c)


# ------------------------------------------------------------------ build, cache, platforms


def test_build_writes_both_versions_side_by_side(tmp_path):
    from remus_cosim.fmus.kinds import cli_build

    # one kind: FMI 2.0 in DIR as before, FMI 3.0 beside it in DIR/native-fmi3
    args = Namespace(out=str(tmp_path), only=["Reference"], kind="native", cc=None,
                     platforms="x86_64-linux", fmi="both", win64=False)
    assert cli_build(args) == 0
    md2, md3 = _md(tmp_path / "Reference.fmu"), _md(tmp_path / "native-fmi3" / "Reference.fmu")
    assert (md2.get("fmiVersion"), md3.get("fmiVersion")) == ("2.0", "3.0")
    with zipfile.ZipFile(tmp_path / "Reference.fmu") as z:
        assert "binaries/linux64/Reference.so" in z.namelist()  # x86_64-linux, FMI 2.0 name
    with zipfile.ZipFile(tmp_path / "native-fmi3" / "Reference.fmu") as z:
        names = z.namelist()
        assert "binaries/x86_64-linux/Reference.so" in names
        assert "sources/buildDescription.xml" in names and "sources/fmi3_functions.c" in names
        assert "sources/fmi2_functions.c" not in names
    assert cli_build(Namespace(**{**vars(args), "out": str(tmp_path / "only3"), "fmi": "3"})) == 0
    assert sorted(p.relative_to(tmp_path / "only3").as_posix()
                  for p in (tmp_path / "only3").rglob("*.fmu")) == ["native-fmi3/Reference.fmu"]


def test_the_fmu_cache_holds_fmi3_fmus(tmp_path, monkeypatch):
    from remus_cosim.fmus.kinds import cached_fmus

    monkeypatch.setenv("REMUS_COSIM_FMU_CACHE", str(tmp_path))
    folder = cached_fmus(["Reference"], kind="native", fmi=3)
    assert folder.name.startswith("native-fmi3-")
    assert read_interface(folder / "Reference.fmu").fmi_version == "3.0"
    with pytest.raises(BuildError, match="FMI 2.0"):
        cached_fmus(["Reference"], kind="python", fmi=3)


# (e_machine of ELF, Machine of PE, cputype of thin Mach-O) per FMI 3.0 platform tuple
ARCH = {"x86_64-linux": ("elf", 62), "aarch64-linux": ("elf", 183),
        "x86_64-windows": ("pe", 0x8664), "x86_64-darwin": ("macho", 0x01000007),
        "aarch64-darwin": ("macho", 0x0100000C)}


def test_binaries_for_every_fmi3_platform(tmp_path):
    fmu = build_native_fmu("Reference", tmp_path, platforms=ALL_PLATFORMS3, fmi=3)
    with zipfile.ZipFile(fmu) as z:
        bins = {n.split("/")[1]: z.read(n) for n in z.namelist()
                if n.startswith("binaries/") and not n.endswith("/")}
    assert sorted(bins) == sorted(ARCH)
    for plat, (fmt, machine) in ARCH.items():
        b = bins[plat]
        if fmt == "elf":
            assert b[:4] == b"\x7fELF" and struct.unpack_from("<H", b, 18)[0] == machine, plat
        elif fmt == "pe":
            pe = struct.unpack_from("<I", b, 0x3C)[0]
            assert b[pe:pe + 4] == b"PE\0\0" and struct.unpack_from("<H", b, pe + 4)[0] == machine
        else:  # one thin 64-bit Mach-O per tuple (FMI 3.0 needs no universal binary)
            assert struct.unpack_from("<II", b, 0) == (0xFEEDFACF, machine), plat


def test_fmpy_builds_the_fmi3_fmu_from_its_sources(fmus, tmp_path):
    if shutil.which("cmake") is None or shutil.which("cc") is None:
        pytest.skip("fmpy's source build needs cmake and a C compiler (apt-get install cmake gcc)")
    from fmpy.build import build_platform_binary

    unzipped = tmp_path / "Reference"
    with zipfile.ZipFile(fmus[3] / "Reference.fmu") as z:
        z.extractall(unzipped)
    shutil.rmtree(unzipped / "binaries")
    (tmp_path / "build").mkdir()
    build_platform_binary(unzipped, build_dir=tmp_path / "build")
    assert (unzipped / "binaries" / "x86_64-linux" / "Reference.so").is_file()
    out = tmp_path / "fmus" / "Reference.fmu"
    out.parent.mkdir()
    with zipfile.ZipFile(out, "w") as z:
        for p in sorted(unzipped.rglob("*")):
            if p.is_file():
                z.write(p, p.relative_to(unzipped).as_posix())
    name = "paper_steering"
    comps = load_scenario(SHIPPED_DIR / f"{name}.toml", bind=False).components
    ref = next(c for c, spec in comps.items() if spec.fmu == "Reference")
    a, _ = _run(name, dict.fromkeys(comps, fmus[3]))
    b, _ = _run(name, {**dict.fromkeys(comps, fmus[3]), ref: out.parent})
    np.testing.assert_array_equal(b.values, a.values)


# ------------------------------------------------------------------ the FMI 3.0 C host

HOST3 = Path(__file__).with_name("host") / "fmi3_host.c"
HOST_PLATFORMS = ("x86_64-linux", "aarch64-linux", "x86_64-windows")
HOST_STOP = 20.0  # 2000 steps of 0.01 s


def _zig(target: str, out: Path, include: Path, *extra: str) -> Path:
    cmd = [sys.executable, "-m", "ziglang", "cc", "-target", target, "-std=c99", "-O2",
           "-ffp-contract=off", "-Wall", "-Wextra", "-Werror", f"-I{include}", "-o", str(out),
           str(HOST3), *extra]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=1800)
    assert r.returncode == 0, r.stderr[-3000:]
    return out


def _host_run(cmd: list[str], env=None) -> None:
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=900, env=env)
    assert r.returncode == 0, f"{cmd[0]}: exit {r.returncode}\n{r.stderr[-3000:]}"


def _agree(a: np.ndarray, b: np.ndarray) -> None:
    """Within 1e-12 relative, with a floor of 1e-12 times the column's scale (test_c_host's
    rule: another platform's libm may differ in the last bits of a value near zero)."""
    tol = 1e-12 * np.abs(b) + 1e-12 * np.maximum(np.abs(b).max(axis=0), 1.0)
    err = np.abs(a - b)
    assert np.all(err <= tol), f"worst error {float(np.max(err / tol)):.3g} x the tolerance"


def _csv(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path) as f:
        header = f.readline().strip().split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


@pytest.fixture(scope="module")
def host_setup(tmp_path_factory):
    """The loop's FMI 3.0 FMUs with the three binaries a C host here can load, the headers,
    the Linux host's CSV and the fmpy master's result of the same run."""
    work = tmp_path_factory.mktemp("fmi3_host")
    for m in LOOP:
        build_native_fmu(m, work / "fmus", platforms=HOST_PLATFORMS, fmi=3)
    inc = work / "include"
    inc.mkdir()
    for name in FMI_HEADERS[3]:
        shutil.copy(FMI_HEADERS_DIR / name, inc)
    sc = load_scenario(SHIPPED_DIR / "remus6dof_depth_heading.toml",
                       overrides=[f"simulation.stop={HOST_STOP}"], fmu_dir=work / "fmus")
    host = _zig("x86_64-linux-gnu.2.17", work / "fmi3_host", inc, "-ldl")
    plan = write_plan(sc, work / "unzipped", work / "plan.txt", platform="x86_64-linux")
    _host_run([str(host), str(plan), str(work / "linux.csv")],
              env={"PATH": os.environ.get("PATH", "")})
    master, f = master_for(sc)
    try:
        res = master.run(catch_signals=False)
    finally:
        f.close()
    return sc, inc, work / "linux.csv", res


def test_the_fmi3_c_host_gives_the_fmpy_masters_numbers(host_setup):
    _sc, _inc, csv, res = host_setup
    header, rows = _csv(csv)
    assert res.status == "completed" and header == ["time", *res.columns]
    assert rows.shape == (res.n_rows, len(res.columns) + 1) and rows.shape[0] > 200
    _agree(rows[:, 1:], res.values)


def test_the_aarch64_linux_binaries_under_qemu_give_the_x86_numbers(host_setup, tmp_path):
    qemu = shutil.which("qemu-aarch64")
    sysroot = Path("/usr/aarch64-linux-gnu")
    if qemu is None or not (sysroot / "lib" / "ld-linux-aarch64.so.1").exists():
        pytest.skip("qemu-aarch64 or the aarch64 C library is missing (Debian: apt-get "
                    "install qemu-user libc6-arm64-cross)")
    sc, inc, linux_csv, _res = host_setup
    host = _zig("aarch64-linux-gnu", tmp_path / "fmi3_host", inc, "-ldl")
    plan = write_plan(sc, tmp_path / "fmus", tmp_path / "plan.txt", platform="aarch64-linux")
    _host_run([qemu, "-L", str(sysroot), str(host), str(plan), str(tmp_path / "arm.csv")])
    h_lin, lin = _csv(linux_csv)
    h_arm, arm = _csv(tmp_path / "arm.csv")
    assert h_arm == h_lin and arm.shape == lin.shape
    _agree(arm, lin)


def test_the_windows_binaries_under_wine_give_the_linux_numbers(host_setup, tmp_path):
    wine = shutil.which("wine") or shutil.which("wine64")
    if wine is None:
        pytest.skip("Wine is not installed (Debian: apt-get install wine64)")
    sc, inc, linux_csv, _res = host_setup

    def wine_path(p) -> str:
        return "Z:" + str(p).replace("/", "\\")

    host = _zig("x86_64-windows-gnu", tmp_path / "fmi3_host.exe", inc)
    plan = write_plan(sc, tmp_path / "fmus", tmp_path / "plan.txt", platform="x86_64-windows",
                      path_of=wine_path)
    env = dict(os.environ, WINEPREFIX=str(tmp_path / "wineprefix"), WINEDEBUG="-all",
               WINEDLLOVERRIDES="mscoree,mshtml=")
    _host_run([wine, str(host), wine_path(plan), wine_path(tmp_path / "win.csv")], env=env)
    h_lin, lin = _csv(linux_csv)
    h_win, win = _csv(tmp_path / "win.csv")
    assert h_win == h_lin and win.shape == lin.shape
    _agree(win, lin)
