"""Special files, huge files, deep nesting and huge counts: refused with status 2, at once.

Each case runs the real CLI in a subprocess with a time limit: before the fix,
/dev/zero was read until memory ran out, a FIFO blocked for ever, deep
nesting gave RecursionError tracebacks and ``runs = 10**9`` an
ArrayMemoryError traceback.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from remus_cosim.runner.campaign_spec import MAX_RUNS
from remus_cosim.scenarios.schema import MAX_EXTENDS, MAX_FILE_BYTES, MAX_NESTING

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
CAMPAIGN = """schema_version = 1
base = "{base}"
sampler = "{sampler}"
{runs}
[factors]
{factors}
"""


def _cli(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "remus_cosim.runner.cli", *args],
                          capture_output=True, text=True, timeout=timeout,
                          stdin=subprocess.DEVNULL)


def _files(tmp: Path) -> dict[str, tuple[Path, str]]:
    """case -> (file, words the refusal must contain)."""
    fifo = tmp / "fifo.toml"
    os.mkfifo(fifo)
    (tmp / "deep_arrays.toml").write_text("x = " + "[" * 600 + "]" * 600 + "\n")
    (tmp / "deep_table.toml").write_text("[" + ".".join(["a"] * 20000) + "]\nx = 1\n")
    (tmp / "deep_inline.toml").write_text("x = " + "{a = " * 200 + "1" + "}" * 200 + "\n")
    (tmp / "big.toml").write_text("# " + "x" * (MAX_FILE_BYTES + 10) + "\n")
    (tmp / "bom.toml").write_bytes(b"\xef\xbb\xbf" + b'description = "x"\n')
    (tmp / "extends_zero.toml").write_text('extends = "/dev/zero"\n')
    (tmp / "extends_fifo.toml").write_text('extends = "fifo.toml"\n')
    chain = tmp / "chain"
    chain.mkdir()
    for i in range(1000):
        (chain / f"c{i}.toml").write_text(f'extends = "c{i + 1}.toml"\n' if i < 999 else
                                          'description = "end"\n')
    os.symlink("loop_b.toml", tmp / "loop_a.toml")
    os.symlink("loop_a.toml", tmp / "loop_b.toml")
    (tmp / "extends_loop.toml").write_text('extends = "loop_a.toml"\n')
    (tmp / "extends_deep.toml").write_text('extends = "' + "sub/" * 5000 + 'x.toml"\n')
    return {
        "/dev/zero": (Path("/dev/zero"), "not a regular file (a device)"),
        "/dev/urandom": (Path("/dev/urandom"), "not a regular file (a device)"),
        "a FIFO": (fifo, "not a regular file (a FIFO)"),
        "a folder": (tmp, "not a regular file (a folder)"),
        "600 nested arrays": (tmp / "deep_arrays.toml", f"nested more than {MAX_NESTING}"),
        "20000-deep table header": (tmp / "deep_table.toml", f"nested more than {MAX_NESTING}"),
        "200 nested inline tables": (tmp / "deep_inline.toml", "nested more than"),
        "a file above the size limit": (tmp / "big.toml", f"{MAX_FILE_BYTES} bytes"),
        "a UTF-8 BOM": (tmp / "bom.toml", "byte order mark"),
        "extends /dev/zero": (tmp / "extends_zero.toml", "not a regular file (a device)"),
        "extends a FIFO": (tmp / "extends_fifo.toml", "not a regular file (a FIFO)"),
        "a 1000-file extends chain": (chain / "c0.toml", f"more than {MAX_EXTENDS} files"),
        "an extends symlink loop": (tmp / "extends_loop.toml", "cannot be resolved"),
        "a 5000-deep extends path": (tmp / "extends_deep.toml", "not found"),
    }


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    return _files(tmp_path_factory.mktemp("special"))


CASES = [
    "/dev/zero", "/dev/urandom", "a FIFO", "a folder", "600 nested arrays",
    "20000-deep table header", "200 nested inline tables", "a file above the size limit",
    "a UTF-8 BOM", "extends /dev/zero", "extends a FIFO", "a 1000-file extends chain",
    "an extends symlink loop", "a 5000-deep extends path"]


@pytest.mark.parametrize("case", CASES)
def test_validate_refuses_special_and_deep_files(files, case):
    path, words = files[case]
    p = _cli("validate", str(path), timeout=30)
    assert p.returncode == 2, (case, p.stdout, p.stderr)
    assert "Traceback" not in p.stderr and words in p.stderr, (case, p.stderr[-800:])
    assert str(path) in p.stderr or "extends" in p.stderr


@pytest.mark.parametrize("case", ["/dev/zero", "a FIFO", "20000-deep table header",
                                  "a 1000-file extends chain"])
def test_run_refuses_special_and_deep_files(files, case, tmp_path):
    path, words = files[case]
    p = _cli("run", str(path), "--out", str(tmp_path / "out"), timeout=30)
    assert p.returncode == 2, (case, p.stderr)
    assert "Traceback" not in p.stderr and words in p.stderr
    assert not (tmp_path / "out").exists()


FUNCTION = """schema_version = 1
function = "remus_cosim.runner.testfunctions:ishigami"
sampler = "{sampler}"
{runs}
[metrics]
collect = ["y"]

[factors]
{factors}
"""


@pytest.mark.parametrize("sampler, runs, factors", [
    ("random", "runs = 1_000_000_000", 'x1 = { dist = "uniform", low = 0, high = 1 }'),
    ("lhs", f"runs = {MAX_RUNS + 1}", 'x1 = { dist = "uniform", low = 0, high = 1 }'),
    ("sobol", "runs = 524288", "\n".join(f'x{i} = {{ dist = "uniform", low = 0, high = 1 }}'
                                         for i in (1, 2, 3))),
    ("grid", "", "\n".join(f'x{i} = {{ dist = "uniform", low = 0, high = 1, levels = 100000 }}'
                           for i in (1, 2))),
    ("grid", "", 'x1 = { dist = "uniform", low = 0, high = 1, levels = 10_000_000_000 }'),
], ids=["runs 1e9", "runs above the cap", "sobol rows above the cap", "a grid of 1e10 points",
        "1e10 levels"])
def test_huge_counts_are_refused_before_anything_is_drawn(tmp_path, sampler, runs, factors):
    path = tmp_path / "huge.toml"
    path.write_text(FUNCTION.format(sampler=sampler, runs=runs, factors=factors))
    p = _cli("validate", str(path), timeout=60)
    assert p.returncode == 2, p.stdout + p.stderr
    assert "Traceback" not in p.stderr and "MemoryError" not in p.stderr, p.stderr[-800:]
    assert f"{MAX_RUNS}" in p.stderr, p.stderr[-800:]
