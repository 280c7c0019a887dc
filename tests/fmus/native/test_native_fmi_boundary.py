"""The native FMUs at the FMI boundary: random call sequences and memory errors.

fmi_chaos.py (the python kind's random FMI call sequences, valid and invalid) runs on the
native FMUs, once as built and once built with AddressSanitizer and UndefinedBehaviorSanitizer
(gcc), in a child process with the sanitizer runtime preloaded: any crash, sanitizer report or
fmi2Fatal fails the test. A closed-loop scenario runs under the sanitizers too.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from remus_cosim.fmus.native.build import build_native_fmu, native_models

pytestmark = [pytest.mark.fmu, pytest.mark.slow]

CHAOS = Path(__file__).resolve().parents[1] / "fmi_chaos.py"
SANITIZE = ("-fsanitize=address,undefined", "-fno-sanitize-recover=all",
            "-fno-omit-frame-pointer", "-g")


def _gcc_runtime(name: str) -> str | None:
    gcc = shutil.which("gcc")
    if gcc is None:
        return None
    p = subprocess.run([gcc, f"-print-file-name={name}"], capture_output=True, text=True)
    path = p.stdout.strip()
    return path if os.path.isabs(path) and os.path.exists(path) else None


@pytest.fixture(scope="module")
def native_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("native")
    for m in native_models():
        build_native_fmu(m, out)
    return out


@pytest.fixture(scope="module")
def asan_dir(tmp_path_factory):
    if _gcc_runtime("libasan.so") is None:
        pytest.skip("gcc with libasan is not on this machine (apt-get install gcc)")
    out = tmp_path_factory.mktemp("asan")
    for m in native_models():
        build_native_fmu(m, out, cc="gcc", extra_flags=SANITIZE)
    return out


def _asan_env() -> dict[str, str]:
    env = dict(os.environ)
    env["LD_PRELOAD"] = _gcc_runtime("libasan.so")
    # Python itself is not built with ASan: its allocator's leaks are not the FMUs'
    env["ASAN_OPTIONS"] = "detect_leaks=0:abort_on_error=1:halt_on_error=1"
    env["UBSAN_OPTIONS"] = "halt_on_error=1:print_stacktrace=1"
    return env


def _chaos(fmu_dir: Path, work: Path, seed: int, sequences: int, env=None) -> dict:
    cmd = [sys.executable, str(CHAOS), str(fmu_dir), "--seed", str(seed), "--sequences",
           str(sequences), "--work", str(work)]
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=900, env=env)
    except subprocess.TimeoutExpired:
        pytest.fail("the chaos run timed out after 900 s")
    tail = p.stderr.strip().splitlines()[-30:]
    assert p.returncode == 0, f"exit status {p.returncode} (crash)\n" + "\n".join(tail)
    assert "ERROR: AddressSanitizer" not in p.stderr and "runtime error:" not in p.stderr, \
        "\n".join(tail)
    report = json.loads(p.stdout.strip().splitlines()[-1])
    assert report["sequences"] == sequences and report["fatals"] == []
    return report["counts"]


def test_random_call_sequences_never_crash_the_native_fmus(native_dir, tmp_path):
    c = _chaos(native_dir, tmp_path, seed=11, sequences=400)
    assert c.get("fmi2DoStep:0", 0) > 100 and c.get("fmi2DoStep:2", 0) > 20
    assert c.get("fmi2SetFMUstate:0", 0) > 50 and c.get("fmi2SerializeFMUstate:0", 0) > 20
    assert c.get("fmi2DeSerializeFMUstate:3", 0) > 100  # garbage and foreign bytes refused


def test_random_call_sequences_under_address_sanitizer(asan_dir, tmp_path):
    c = _chaos(asan_dir, tmp_path, seed=5, sequences=150, env=_asan_env())
    assert c.get("fmi2DoStep:0", 0) > 50 and c.get("fmi2DeSerializeFMUstate:3", 0) > 5


def test_a_closed_loop_runs_clean_under_address_sanitizer(asan_dir, tmp_path):
    cmd = [sys.executable, "-m", "remus_cosim.runner.cli", "run", "remus6dof_depth_heading",
           "--out", str(tmp_path / "out"), "--fmu-dir", str(asan_dir), "--quiet", "--no-plots",
           "--set", "simulation.stop=20"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=900, env=_asan_env())
    assert p.returncode == 0, p.stderr[-3000:]
    assert "AddressSanitizer" not in p.stderr and "runtime error:" not in p.stderr
    assert (tmp_path / "out" / "results.csv").is_file()
