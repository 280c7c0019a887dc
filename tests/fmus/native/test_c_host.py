"""The native FMUs in a C host, on every platform this machine can run: Linux x86-64 as is,
Windows under Wine, ARM Linux under QEMU's user mode.

host/fmi2_host.c couples the FMUs of a scenario with the fmpy master's algorithm and writes
CSV with 17 digits. It is built with the same compiler as the FMUs (``python -m ziglang cc``),
for each platform, and run on the scenario's FMUs for 2000 steps of 0.01 s:

- Linux x86-64: no Python, no preload; the CSV equals the fmpy master's run within 1e-12
  relative;
- Windows: the FMUs' win64 DLLs under Wine; its CSV equals the Linux host's within 1e-12
  relative;
- ARM Linux: FMI 2.0 has no ARM Linux folder (linux64 is x86-64), so the FMU's sources/ are
  compiled for aarch64-linux-gnu, as a tool on such a machine would, and run with the aarch64
  host under qemu-aarch64; its CSV equals the Linux host's within 1e-12 relative.

Where Wine or QEMU is missing the test skips and says which Debian package it needs.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from remus_cosim.fmus.native.build import (
    ALL_PLATFORMS,
    FMI2_HEADERS,
    FMI_HEADERS_DIR,
    build_native_fmu,
    native_models,
)
from remus_cosim.runner.master import master_for
from remus_cosim.scenarios import SHIPPED_DIR
from remus_cosim.scenarios.schema import load_scenario

from .host_plan import write_plan

pytestmark = [pytest.mark.fmu, pytest.mark.interop, pytest.mark.slow]

HOST_SOURCE = Path(__file__).with_name("host") / "fmi2_host.c"
SCENARIOS = ("paper_steering", "remus6dof_depth_heading")
STOP = 20.0  # 2000 steps of 0.01 s
RTOL = 1e-12
ZIG = [sys.executable, "-m", "ziglang", "cc"]
FLAGS = ["-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror"]


def _zig(target: str, out: Path, sources: list[Path], include: Path, *extra: str) -> Path:
    cmd = [*ZIG, "-target", target, *FLAGS, f"-I{include}", "-o", str(out),
           *map(str, sources), *extra]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=1800)
    assert r.returncode == 0, r.stderr[-3000:]
    return out


@pytest.fixture(scope="module")
def fmu_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("native_all")
    for m in native_models():
        build_native_fmu(m, out, platforms=ALL_PLATFORMS)
    return out


@pytest.fixture(scope="module")
def headers(tmp_path_factory):
    d = tmp_path_factory.mktemp("fmi_headers")
    for name in FMI2_HEADERS:
        shutil.copy(FMI_HEADERS_DIR / name, d)
    return d


def _scenario(name: str, fmu_dir: Path):
    return load_scenario(SHIPPED_DIR / f"{name}.toml", overrides=[f"simulation.stop={STOP}"],
                         fmu_dir=fmu_dir)


def _read(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path) as f:
        header = f.readline().strip().split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def _same(a: np.ndarray, b: np.ndarray) -> tuple[bool, float]:
    err = np.abs(a - b)
    tol = RTOL * np.abs(b) + RTOL * np.maximum(np.abs(b).max(axis=0), 1.0)
    worst = float(np.max(err / tol))
    return bool(np.all(err <= tol)), worst


def _run(cmd: list[str], env=None) -> None:
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=900, env=env)
    assert r.returncode == 0, f"{cmd[0]}: exit {r.returncode}\n{r.stderr[-3000:]}"


@pytest.fixture(scope="module")
def linux_runs(fmu_dir, headers, tmp_path_factory):
    work = tmp_path_factory.mktemp("linux_host")
    host = _zig("x86_64-linux-gnu.2.17", work / "fmi2_host", [HOST_SOURCE], headers, "-ldl")
    runs = {}
    for name in SCENARIOS:
        sc = _scenario(name, fmu_dir)
        plan = write_plan(sc, work / name, work / f"{name}.plan")
        csv = work / f"{name}.csv"
        _run([str(host), str(plan), str(csv)], env={"PATH": os.environ.get("PATH", "")})
        runs[name] = (sc, csv)
    return runs


@pytest.mark.parametrize("name", SCENARIOS)
def test_the_c_host_gives_the_fmpy_masters_numbers(linux_runs, name):
    sc, csv = linux_runs[name]
    header, rows = _read(csv)
    master, fmus = master_for(sc)
    try:
        res = master.run(catch_signals=False)
    finally:
        fmus.close()
    assert res.status == "completed" and header == ["time", *res.columns]
    assert rows.shape == (res.n_rows, len(res.columns) + 1) and rows.shape[0] > 200
    ok, worst = _same(rows[:, 1:], res.values)
    assert ok, f"{name}: worst error {worst:.3g} x the tolerance"
    np.testing.assert_allclose(rows[:, 0], res.times, rtol=0, atol=1e-12)


def _wine_path(p: Path) -> str:
    return "Z:" + str(p).replace("/", "\\")


@pytest.mark.parametrize("name", SCENARIOS)
def test_windows_dlls_under_wine_give_the_linux_numbers(linux_runs, fmu_dir, headers,
                                                       tmp_path, name):
    wine = shutil.which("wine") or shutil.which("wine64")
    if wine is None:
        pytest.skip("Wine is not installed (Debian: apt-get install wine64)")
    host = _zig("x86_64-windows-gnu", tmp_path / "fmi2_host.exe", [HOST_SOURCE], headers)
    sc, linux_csv = linux_runs[name]
    plan = write_plan(sc, tmp_path / "fmus", tmp_path / "plan.txt", platform="win64",
                      path_of=lambda p: _wine_path(Path(p)))
    env = dict(os.environ, WINEPREFIX=str(tmp_path / "wineprefix"), WINEDEBUG="-all",
               WINEDLLOVERRIDES="mscoree,mshtml=")
    out = tmp_path / "out.csv"
    _run([wine, str(host), _wine_path(plan), _wine_path(out)], env=env)
    h_lin, lin = _read(linux_csv)
    h_win, win = _read(out)
    assert h_win == h_lin and win.shape == lin.shape
    ok, worst = _same(win, lin)
    assert ok, f"{name}: Windows differs from Linux, worst {worst:.3g} x the tolerance"


@pytest.mark.parametrize("name", SCENARIOS)
def test_arm_linux_build_under_qemu_gives_the_linux_numbers(linux_runs, headers, tmp_path,
                                                           name):
    qemu = shutil.which("qemu-aarch64")
    sysroot = Path("/usr/aarch64-linux-gnu")
    if qemu is None or not (sysroot / "lib" / "ld-linux-aarch64.so.1").exists():
        pytest.skip("qemu-aarch64 or the aarch64 C library is missing (Debian: apt-get "
                    "install qemu-user libc6-arm64-cross)")
    host = _zig("aarch64-linux-gnu", tmp_path / "fmi2_host", [HOST_SOURCE], headers, "-ldl")
    sc, linux_csv = linux_runs[name]

    def arm_binary(unzipped: Path, ident: str) -> Path:
        src = unzipped / "sources"
        out = unzipped / "binaries" / "aarch64-linux" / f"{ident}.so"
        out.parent.mkdir(parents=True, exist_ok=True)
        if not out.exists():  # what a tool on ARM Linux builds from the FMU's sources
            _zig("aarch64-linux-gnu", out, sorted(src.glob("*.c")), src, "-shared", "-fPIC",
                 "-fvisibility=hidden", "-lm")
        return out

    plan = write_plan(sc, tmp_path / "fmus", tmp_path / "plan.txt", binary_of=arm_binary)
    out = tmp_path / "out.csv"
    _run([qemu, "-L", str(sysroot), str(host), str(plan), str(out)])
    h_lin, lin = _read(linux_csv)
    h_arm, arm = _read(out)
    assert h_arm == h_lin and arm.shape == lin.shape
    ok, worst = _same(arm, lin)
    assert ok, f"{name}: ARM differs from x86-64, worst {worst:.3g} x the tolerance"


def test_the_fmu_sources_are_complete(fmu_dir):
    """sources/ holds every file the SourceFiles list names, and their headers."""
    for m in native_models():
        with zipfile.ZipFile(fmu_dir / f"{m}.fmu") as z:
            names = {n[len("sources/"):] for n in z.namelist() if n.startswith("sources/")}
            md = z.read("modelDescription.xml").decode()
        listed = {ln.split('"')[1] for ln in md.splitlines() if "<File name=" in ln}
        assert listed and listed <= names and "fmi2Functions.h" in names
