"""Shared by every layer: tests/ on sys.path for the helper modules that live here (scn_fakes),
a throw-away FMU cache, a frozen copy of the FMU sources, and the ``long`` tests that run only
with ``--run-long``."""

import os
import shutil
import sys
import tempfile
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
ROOT = Path(__file__).resolve().parents[1]

# FMUs built on demand by `remus-cosim run` without --fmu-dir go to a throw-away
# cache, never to the user's ~/.cache (fmus.build.fmu_cache_root)
os.environ.setdefault("REMUS_COSIM_FMU_CACHE", tempfile.mkdtemp(prefix="remus_fmu_cache_"))
# and the extracted FMUs (runner.master.FmuSet) to this run's own folder: the user's
# ~/.cache/remus-cosim/fmus is shared by every run on the machine, and one run's
# pruning of old extractions removed folders another run was loading FMUs from
os.environ.setdefault("REMUS_COSIM_CACHE", tempfile.mkdtemp(prefix="remus_unzip_cache_"))


@pytest.fixture
def source_copy(tmp_path):
    """A frozen copy of plant/, controller/, fmus/ (a src_root for fmus.build)."""
    root = tmp_path / "src"
    for pkg in ("plant", "controller", "fmus"):
        shutil.copytree(ROOT / pkg, root / pkg, ignore=shutil.ignore_patterns("__pycache__"))
    return root


def pytest_addoption(parser):
    parser.addoption("--run-long", action="store_true", default=False,
                     help="also run the tests marked long (whole missions and runs that take "
                          "minutes; CI passes it)")


def pytest_collection_modifyitems(config, items):
    # a long test checks what only a whole mission shows; the default run leaves it out so
    # that it stays fast, and says so in its skip reason
    if config.getoption("--run-long"):
        return
    skip = pytest.mark.skip(reason="long: whole missions and runs; pass --run-long to run it")
    for item in items:
        if "long" in item.keywords:
            item.add_marker(skip)
