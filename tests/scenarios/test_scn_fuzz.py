"""Generated bad input: mutated shipped scenarios through `validate` and `run`.

Hypothesis mutates the shipped scenario files (values replaced by NaN, inf,
huge or negative numbers, wrong types, strings; keys deleted, added or
renamed; bytes that are not UTF-8; files cut short) and feeds them to the
real CLI with the real FMUs. Whatever the file, `validate` exits 0 or 2 and
never prints a traceback; `run` exits 0, 1 (the FMU refused a legal but
wild value) or 2. Derandomised, so CI runs the same cases every time;
validation runs in-process through ``main()`` (a few thousand cases in well
under a minute here), a few cases in subprocesses prove that nothing reaches
stderr as a traceback there either.
"""

from __future__ import annotations

import copy
import math
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from remus_cosim.fmus.testing import built_fmus
from remus_cosim.runner.cli import main

pytestmark = [pytest.mark.fmu]

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
SHIPPED = sorted(p.name for p in SCENARIOS.glob("*.toml"))
N_VALIDATE = 3000
N_RUN = 30

WILD = [math.nan, math.inf, -math.inf, 1e300, -1e300, 1e-300, 0, -1, 0.0, -30.0, 2**40,
        2**31, True, "", "bogus", "6dof", "paper_diving", "plant.eta", "é\u0000x", [],
        [math.nan], [1, 2], ["a"], {}, {"x": 1}, {"fmu": "RemusPlant"}]


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """The shipped scenarios (and their references) in a scratch folder, and the FMUs."""
    root = tmp_path_factory.mktemp("fuzz")
    shutil.copytree(SCENARIOS, root / "scenarios", ignore=shutil.ignore_patterns("*.py",
                                                                                 "__pycache__"))
    fmu_dir = next(iter(built_fmus(tmp_path_factory.mktemp("fmus")).values())).parent
    return root / "scenarios", fmu_dir


def _paths(d, prefix=()):
    """Every key path in a nested dict/list."""
    if isinstance(d, dict):
        for k, v in d.items():
            yield (*prefix, k)
            yield from _paths(v, (*prefix, k))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield (*prefix, i)
            yield from _paths(v, (*prefix, i))


def _parent(d, path):
    for k in path[:-1]:
        d = d[k]
    return d


@st.composite
def mutated(draw, names=SHIPPED, only_starts=False):
    """(file name, file bytes): a shipped scenario with one to three mutations
    (``only_starts``: start values replaced, the file stays valid TOML and UTF-8)."""
    name = draw(st.sampled_from(names))
    data = tomllib.loads((SCENARIOS / name).read_text(encoding="utf-8"))
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _paths(data)
                 if not only_starts or (len(p) > 3 and p[0] == "components" and p[2] == "start")]
        path = draw(st.sampled_from(paths)) if paths else ("x",)
        parent = _parent(data, path)
        op = draw(st.sampled_from(["replace"] if only_starts else
                                  ["replace", "replace", "replace", "delete", "add", "rename"]))
        key = path[-1]
        if op == "replace":  # a copy: WILD's lists and dicts must not change between cases
            parent[key] = copy.deepcopy(draw(st.sampled_from(WILD) | st.floats()
                                             | st.integers(-2**63, 2**63 - 1)
                                             | st.text(max_size=5)))
        elif op == "delete":
            del parent[key]
        elif op == "add" and isinstance(parent, dict):
            parent[draw(st.sampled_from(["extra", "stop", "fmu", "start", "time", "set"]))] = \
                copy.deepcopy(draw(st.sampled_from(WILD)))
        elif op == "rename" and isinstance(parent, dict):
            parent[f"{key}_x"] = parent.pop(key)
    text = tomli_w.dumps(data).encode("utf-8")
    tail = draw(st.sampled_from(["keep"] if only_starts else
                                ["keep", "keep", "keep", "cut", "latin1", "bom"]))
    if tail == "cut":
        text = text[: draw(st.integers(0, len(text)))]
    elif tail == "latin1":
        at = draw(st.integers(0, len(text)))
        text = text[:at] + b"\xe9\xff" + text[at:]
    elif tail == "bom":
        text = b"\xef\xbb\xbf" + text
    return name, text


def _write(folder: Path, name: str, text: bytes) -> Path:
    p = folder / f"fuzz_{name}"  # beside the others: extends and references resolve
    p.write_bytes(text)
    return p


@settings(max_examples=N_VALIDATE, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(case=mutated())
def test_validate_is_total_on_mutated_scenarios(world, capsys, case):
    folder, fmu_dir = world
    path = _write(folder, *case)
    status = main(["validate", str(path), "--fmu-dir", str(fmu_dir)])
    out = capsys.readouterr()
    assert status in (0, 2), out.err
    assert "Traceback" not in out.err + out.out
    if status == 2:  # a user mistake always says what is wrong, and where
        assert str(path) in out.err or "--set" in out.err


@settings(max_examples=N_RUN, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(case=mutated(names=["paper_diving.toml", "paper_steering.toml",
                           "remus6dof_depth_heading_gauss_markov.toml"], only_starts=True))
def test_run_is_total_on_mutated_scenarios(world, capsys, tmp_path_factory, case):
    folder, fmu_dir = world
    path = _write(folder, *case)
    out_dir = tmp_path_factory.mktemp("run")
    # short runs: the step grid may have been mutated, so stop is set only where it fits
    status = main(["run", str(path), "--out", str(out_dir), "--fmu-dir", str(fmu_dir),
                   "--quiet", "--no-plots", "--set", "simulation.stop=0.2",
                   "--set", "simulation.step=0.01", "--force"])
    out = capsys.readouterr()
    assert status in (0, 1, 2), out.err
    assert "Traceback" not in out.err + out.out


@pytest.mark.parametrize("command, text, extra", [
    ("validate", b"schema_version = 1\n# \xe9\xff\n", []),
    ("validate", (SCENARIOS / "paper_diving.toml").read_bytes(), ["--set", "simulation.stop=inf"]),
    ("run", (SCENARIOS / "paper_diving.toml").read_bytes()
     .replace(b"stop = 50.0", b"stop = nan"), ["--out", "OUT"]),
    ("run", (SCENARIOS / "paper_diving.toml").read_bytes(), ["--out", "OUT", "--set",
                                                             "plant.substeps=0"]),
])
def test_no_traceback_reaches_stderr_in_a_subprocess(world, tmp_path, command, text, extra):
    folder, fmu_dir = world
    path = _write(folder, "sub.toml", text)
    extra = [str(tmp_path / "o") if a == "OUT" else a for a in extra]
    p = subprocess.run([sys.executable, "-m", "remus_cosim.runner.cli", command, str(path),
                        "--fmu-dir", str(fmu_dir), *extra], capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 2, p.stderr
    assert "Traceback" not in p.stderr and p.stderr.strip()
