"""A campaign function that kills the worker process running it, for the pool's crash path.

``y = x``, except that ``x = 2`` ends its process (``os._exit``, as a segfault in an FMU
would) every time, and ``x = 4`` the first time only: it leaves a marker file in the
folder named by ``$REMUS_COSIM_TEST_DEATHS`` before it dies, and completes when the marker
is there. Spawned workers inherit the variable from the client.
"""

from __future__ import annotations

import os
from pathlib import Path

ENV = "REMUS_COSIM_TEST_DEATHS"
ALWAYS, ONCE = 2.0, 4.0


def die_on(x: float) -> dict[str, float]:
    if x == ALWAYS:
        os._exit(1)
    if x == ONCE:
        marker = Path(os.environ[ENV]) / "died_once"
        if not marker.exists():
            marker.touch()
            os._exit(1)
    return {"y": x}
