"""Subprocesses in tests: generous timeouts that say what the process was doing.

Quiet, the subprocesses of the suite take 1-60 s here; at load 5 on the
2-core machine the whole suite ran 4x slower (545 s against 140 s), and a
fixed 120 s timeout was the first suspect of a one-off error. So every
subprocess gets ``SLOW`` seconds (15 min), and a timeout fails the test with
the command and the tail of its output, not a bare TimeoutExpired.
"""

from __future__ import annotations

import subprocess

import pytest

SLOW = 900  # s; >= 15x the slowest quiet subprocess of the suite


def run(cmd, *, timeout: float = SLOW, **kw) -> subprocess.CompletedProcess:
    """``subprocess.run(cmd, capture_output=True, text=True)``; a timeout fails the test
    with the command and the last output lines."""
    kw.setdefault("capture_output", True)
    kw.setdefault("text", True)
    try:
        return subprocess.run(cmd, timeout=timeout, **kw)
    except subprocess.TimeoutExpired as e:
        pytest.fail(f"timed out after {timeout:g} s: {' '.join(map(str, cmd))}\n"
                    f"{describe(e)}")


def describe(e: subprocess.TimeoutExpired) -> str:
    def tail(x) -> str:
        if x is None:
            return "(nothing)"
        text = x.decode(errors="replace") if isinstance(x, bytes) else x
        return "\n".join(text.strip().splitlines()[-15:]) or "(nothing)"

    return f"last stdout:\n{tail(e.stdout)}\nlast stderr:\n{tail(e.stderr)}"
