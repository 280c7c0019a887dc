"""The FMUs in fmpy hosts on every CPython the machine has (issue 13 §2).

Each CPython >= 3.11 runs every FMU (tests/fmus/host_python_probe.py, in a venv
of that interpreter with numpy and fmpy) and must give the same Real outputs,
bit for bit, as this interpreter. CPython 3.10 and a host without numpy must
fail instantiation with the one line that says what is missing and what is
needed, on stderr and, with logging on, at fmi2Fatal.

Interpreters: ``REMUS_HOST_PYTHONS`` (paths, separated by ``os.pathsep``), else
``~/.pyenv/versions/3.X.*/bin/python3`` and ``python3.X`` on PATH. A version
that is absent is skipped, saying so. Venvs are made once on demand under
``REMUS_HOST_VENVS`` (default: ``remus-host-venvs-<uid>`` in the temporary
folder, this user's only) with ``pip install numpy fmpy``, under a lock so two
test runs at once never make the same venv together; a failing pip fails the
test. Run just these with
``pytest -m hostpython``.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

pytestmark = [pytest.mark.fmu, pytest.mark.hostpython, pytest.mark.slow]

PROBE = Path(__file__).with_name("host_python_probe.py")
SUPPORTED = ("3.11", "3.12", "3.13")
NEED = "needs CPython 3.11 or newer with numpy (tested: 3.11, 3.12 and 3.13)"


def _version(python: str) -> str:
    r = subprocess.run([python, "-c", "import sys; print('%d.%d' % sys.version_info[:2])"],
                       capture_output=True, text=True, timeout=60)
    return r.stdout.strip()


def find_interpreter(version: str) -> str | None:
    """A CPython ``version`` ("3.12") on this machine, or None."""
    listed = [p for p in os.environ.get("REMUS_HOST_PYTHONS", "").split(os.pathsep) if p]
    pyenv = sorted(Path.home().glob(f".pyenv/versions/{version}.*/bin/python3"))
    candidates = listed + [str(p) for p in pyenv] + [shutil.which(f"python{version}") or ""]
    for c in candidates:
        if c and Path(c).exists() and _version(c) == version:
            return c
    return None


def host_python(version: str) -> str:
    """A Python ``version`` with numpy and fmpy: this one, or a cached venv (made here)."""
    if "{}.{}".format(*sys.version_info[:2]) == version:
        return sys.executable
    base = find_interpreter(version)
    if base is None:
        pytest.skip(f"no CPython {version} on this machine (looked in REMUS_HOST_PYTHONS, "
                    f"~/.pyenv/versions, python{version} on PATH)")
    root = venv_root()
    venv = root / version
    python = venv / "bin" / "python"
    ready = venv / "remus-ready"
    # two test runs on one machine share the venvs: one makes a venv while the other
    # waits for it, instead of both clearing and installing into the same folder
    with open(root / f"{version}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not ready.exists():
            for cmd in ([base, "-m", "venv", "--clear", str(venv)],
                        [str(python), "-m", "pip", "install", "-q", "numpy", "fmpy"]):
                r = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
                assert r.returncode == 0, f"{' '.join(cmd)} failed:\n{r.stdout}\n{r.stderr}"
            ready.write_text("numpy fmpy\n")
    return str(python)


def venv_root() -> Path:
    """REMUS_HOST_VENVS, else this user's own folder in the temporary folder (mode 0700).

    Per user: a venv whose Python the tests run must not be one another user could
    have made or changed.
    """
    given = os.environ.get("REMUS_HOST_VENVS")
    root = Path(given) if given else Path(tempfile.gettempdir()) / f"remus-host-venvs-{os.getuid()}"
    root.mkdir(mode=0o700, parents=True, exist_ok=True)
    if not given and (root.stat().st_uid != os.getuid() or root.stat().st_mode & 0o022):
        pytest.fail(f"{root} belongs to another user or others can write to it; remove it "
                    "or set REMUS_HOST_VENVS")
    return root


def probe(python: str, fmus: list[Path], logging_on: bool, *extra: str) -> tuple[dict, str]:
    r = subprocess.run([python, str(PROBE), "1" if logging_on else "0", *map(str, fmus),
                        *extra], capture_output=True, text=True, timeout=600, cwd="/")
    assert r.returncode == 0, f"{python} probe failed ({r.returncode}):\n{r.stderr[-3000:]}"
    return json.loads(r.stdout), r.stderr


@pytest.fixture(scope="module")
def ours(fmu_paths):
    """Every FMU in this interpreter: the numbers the other Pythons must give."""
    paths = [fmu_paths[m] for m in sorted(fmu_paths)]
    result, _ = probe(sys.executable, paths, False)
    return paths, result


@pytest.mark.parametrize("version", SUPPORTED)
def test_every_fmu_gives_the_same_numbers_on_every_supported_python(ours, version):
    paths, expected = ours
    got, err = probe(host_python(version), paths, False)
    assert got["python"].startswith(version + ".")
    assert sorted(got["fmus"]) == sorted(expected["fmus"]) and len(got["fmus"]) == len(paths)
    for name, r in got["fmus"].items():
        assert r["instantiated"], (name, r)
        assert r["outputs"] == expected["fmus"][name]["outputs"], name  # repr: bit for bit
    # they did compute: all but the OceanCurrent (its default is no current) moved
    idle = {n for n, r in got["fmus"].items() if all(float(x) == 0 for x in r["outputs"].values())}
    assert idle == {"OceanCurrent"}
    assert "fmi2Fatal" not in err


@pytest.mark.parametrize("logging_on", [False, True])
def test_python_3_10_fails_instantiation_with_one_line(fmu_paths, logging_on):
    python = find_interpreter("3.10")
    if python is None:
        pytest.skip("no CPython 3.10 on this machine to show the failure message")
    # fmpy runs on 3.10; the FMU must refuse it before importing tomllib
    got, err = probe(host_python("3.10"), [fmu_paths["RemusPlant"]], logging_on)
    r = got["fmus"]["RemusPlant"]
    assert not r["instantiated"]
    line = f"RemusPlant FMU (remus-cosim): {NEED}; this host runs Python 3.10."
    assert [ln for ln in err.splitlines() if "fmi2Fatal" in ln] == [
        next(ln for ln in err.splitlines() if ln.startswith("fmi2Fatal: " + line))]
    assert "tomllib" not in err  # the reason is the version, not a traceback
    # with logging on or off: the FMU's binary (fmus/guard) passes warnings and errors on
    # always, only debug messages wait for loggingOn
    assert [m[0] for m in r["log"]] == [4]  # one message, fmi2Fatal
    assert line in r["log"][0][1]


def test_host_without_numpy_fails_instantiation_with_one_line(fmu_paths):
    got, err = probe(sys.executable, [fmu_paths["OceanCurrent"]], True, "--hide-numpy")
    r = got["fmus"]["OceanCurrent"]
    assert not r["instantiated"]
    line = f"OceanCurrent FMU (remus-cosim): {NEED}; numpy cannot be imported by this host's"
    assert err.count("fmi2Fatal: ") == 1 and f"fmi2Fatal: {line}" in err
    assert [m[0] for m in r["log"]] == [4] and line in r["log"][0][1]


def test_two_runs_at_once_make_a_venv_once(tmp_path, monkeypatch):
    """Two test runs on one machine: one makes the venv, the other waits and uses it."""
    import threading
    import time

    made = []

    def fake_run(cmd, **kwargs):
        made.append(cmd[1:3])
        if cmd[1:3] == ["-m", "venv"]:
            Path(cmd[-1], "bin").mkdir(parents=True, exist_ok=True)
        time.sleep(0.3)  # long enough for the other run to look in between
        return subprocess.CompletedProcess(cmd, 0, "", "")

    monkeypatch.setenv("REMUS_HOST_VENVS", str(tmp_path))
    monkeypatch.setattr(sys.modules[__name__], "find_interpreter", lambda v: sys.executable)
    monkeypatch.setattr(subprocess, "run", fake_run)
    got = []
    runs = [threading.Thread(target=lambda: got.append(host_python("3.99"))) for _ in range(2)]
    for t in runs:
        t.start()
    for t in runs:
        t.join(timeout=30)
    assert got == [str(tmp_path / "3.99" / "bin" / "python")] * 2
    assert made == [["-m", "venv"], ["-m", "pip"]]  # once, not once per run


def test_the_default_venv_folder_is_this_users(monkeypatch):
    monkeypatch.delenv("REMUS_HOST_VENVS", raising=False)
    root = venv_root()
    assert root.name == f"remus-host-venvs-{os.getuid()}"
    assert root.stat().st_uid == os.getuid() and not root.stat().st_mode & 0o022
