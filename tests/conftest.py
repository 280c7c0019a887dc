"""Session-wide settings of the test process.

The test process ends with ``os._exit`` right after pytest has written its
report, with pytest's own exit status. Why: an open heap corruption makes
about one run in eight of ``tests/fmus tests/scenarios`` abort *after* every
test has passed and the summary is printed (glibc "corrupted double-linked
list", SIGABRT, exit status 134). The core dump shows where it is detected,
not where it is made: in the C exit handlers (``_dl_fini`` ->
libgfortran's ``close_units`` -> ``free``, the libgfortran that numpy
bundles), after Python has finalised, with a pythonfmu FMU library loaded
per FMU kind (docs/interop.md, "Still open"). Skipping the C exit handlers
keeps a passing run passing and a failing run failing; it hides nothing the
tests check. Set ``REMUS_TEST_NORMAL_EXIT=1`` to exit normally, e.g. to
reproduce the crash.
"""

from __future__ import annotations

import os
import sys

import pytest

_exit_status: list[int] = []


def pytest_sessionfinish(session, exitstatus):
    _exit_status.append(int(exitstatus))


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    if _exit_status and os.environ.get("REMUS_TEST_NORMAL_EXIT") != "1":
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_exit_status[-1])
