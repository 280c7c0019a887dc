"""The two kinds of FMUs give the same numbers on every shipped scenario.

Each scenario runs through the fmpy master twice, once on the python kind (pythonfmu) and
once on the native kind (C), for its full length or its first 300 s. Trajectories agree
within 1e-9 relative at every recorded row (an absolute floor of 1e-12 times the column's
largest magnitude, so a value crossing zero is judged against its signal's scale), and every
metric agrees to 6 significant digits (5e-7 relative).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from remus_cosim.analysis.metrics import compute_metrics
from remus_cosim.fmus.build import MODELS
from remus_cosim.fmus.kinds import cached_fmus, fmu_kind_of
from remus_cosim.runner.master import master_for
from remus_cosim.scenarios import SHIPPED_DIR
from remus_cosim.scenarios.schema import load_scenario

pytestmark = [pytest.mark.fmu, pytest.mark.e2e, pytest.mark.slow]

SCENARIOS = sorted(p.stem for p in SHIPPED_DIR.glob("*.toml"))
MAX_STOP = 300.0
RTOL, FLOOR, METRIC_RTOL = 1e-9, 1e-12, 5e-7


@pytest.fixture(scope="module")
def fmu_dirs(tmp_path_factory, monkeypatch_module):
    monkeypatch_module.setenv("REMUS_COSIM_FMU_CACHE", str(tmp_path_factory.mktemp("cache")))
    return {kind: cached_fmus(list(MODELS), kind=kind) for kind in ("python", "native")}


@pytest.fixture(scope="module")
def monkeypatch_module():
    with pytest.MonkeyPatch.context() as mp:
        yield mp


def _run(name: str, fmu_dir: Path):
    path = SHIPPED_DIR / f"{name}.toml"
    sc = load_scenario(path, fmu_dir=fmu_dir)
    if sc.simulation.stop - sc.simulation.start > MAX_STOP:
        sc = load_scenario(path, overrides=[f"simulation.stop={sc.simulation.start + MAX_STOP}"],
                           fmu_dir=fmu_dir)
    master, fmus = master_for(sc)
    try:
        result = master.run(catch_signals=False)
    finally:
        fmus.close()
    return sc, result


def _flat(d, prefix=""):
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _flat(v, f"{prefix}{k}.")
    elif isinstance(d, list | tuple):
        for i, v in enumerate(d):
            yield from _flat(v, f"{prefix}{i}.")
    else:
        yield prefix.rstrip("."), d


def test_every_native_fmu_is_native(fmu_dirs):
    kinds = {m: fmu_kind_of(fmu_dirs["native"] / f"{m}.fmu") for m in MODELS}
    assert kinds == dict.fromkeys(MODELS, "native")


@pytest.mark.parametrize("name", SCENARIOS)
def test_native_kind_gives_the_python_kinds_numbers(fmu_dirs, name):
    sc_p, py = _run(name, fmu_dirs["python"])
    sc_n, nat = _run(name, fmu_dirs["native"])
    assert (py.status, nat.status) == ("completed", "completed"), (py.message, nat.message)
    assert nat.columns == py.columns and nat.n_rows == py.n_rows
    np.testing.assert_array_equal(nat.times, py.times)
    a, b = nat.values, py.values
    scale = np.nanmax(np.abs(b), axis=0)
    tol = RTOL * np.abs(b) + FLOOR * np.maximum(scale, 1.0)
    err = np.abs(a - b)
    bad = ~(err <= tol)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        worst = int(np.nanargmax(np.where(bad, err / np.maximum(tol, 1e-300), 0).max(axis=0)))
        pytest.fail(f"{name}: {int(bad.sum())} values differ beyond tolerance; first "
                    f"{py.columns[col]} at t = {py.times[row]}: native {a[row, col]!r}, python "
                    f"{b[row, col]!r}; worst column {py.columns[worst]}")
    m_p, m_n = dict(_flat(compute_metrics(sc_p, py))), dict(_flat(compute_metrics(sc_n, nat)))
    assert m_n.keys() == m_p.keys()
    for k, x in m_p.items():
        y = m_n[k]
        if isinstance(x, float) and isinstance(y, float):
            same = (math.isnan(x) and math.isnan(y)) or abs(y - x) <= METRIC_RTOL * abs(x) \
                or x == y
            assert same, f"{name}: metric {k}: native {y!r}, python {x!r}"
        else:
            assert y == x, f"{name}: metric {k}: native {y!r}, python {x!r}"
