"""Every FMU, of each kind, in a non-Python host: the `ecos` command line of the ecospy
wheel (C++).

For the python kind the host gets the environment docs/fmus.md prescribes for any
C/C++ importer (LD_PRELOAD of libpython); for the native kind none of it (no
preload, no PYTHONHOME or PYTHONPATH: ``interop_hosts.host_env``). It runs in a
child process and is judged by the CSV it writes: 20 steps of 0.05 s; the CSV has
the rows t = 0 .. 0.95 (Ecos logs before each step, so the state after the last step
is not written); for RemusPlant and Reference the library's numbers at the CSV's
print precision (6 decimals).

Exit status (python kind; every native FMU must exit cleanly): FMUs that import
scipy (plant/integrators.py imports it at module level; ComputedTorqueController
builds a paper model) crash at the host's exit, after the CSV is complete: pythonfmu
finalizes the interpreter when the host unloads the FMU, and scipy's _uarray
extension crashes in that garbage collection (cause found in docs/interop.md);
measured 7 crashes in 10 runs of ComputedTorqueController. Not random enough to mark
a strict expected failure, so the exit status is asserted only for the FMUs that do
not import scipy.
"""

from __future__ import annotations

import csv
import importlib.util
import subprocess
import sysconfig
from pathlib import Path

import interop_hosts as hosts
import numpy as np
import pytest

from remus_cosim.controller.reference import make_reference
from remus_cosim.fmus.build import available_models
from remus_cosim.plant.interface import PlantInputs
from remus_cosim.plant.params import load_parameter_set
from remus_cosim.plant.remus6dof import Remus6DOFPlant

pytestmark = [pytest.mark.interop, pytest.mark.fmu]
# the ecospy wheel's command-line host, found without importing ecospy (the wheel
# installs it without the execute bit, so the tests run an executable copy)
ECOS = Path(importlib.util.find_spec("ecospy").origin).parent / "binaries" / "ecos"
LIBPYTHON = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME")
N, H = 20, 0.05
IMPORTS_SCIPY = {"ComputedTorqueController"}


@pytest.fixture(scope="module")
def runs(real_fmu_dir, fmu_kind, tmp_path_factory):
    """model -> (exit status, CSV rows as dicts), each FMU run once by the ecos CLI."""
    fmus = {p.stem: p for p in sorted(real_fmu_dir.glob("*.fmu"))}
    ecos = hosts.ecos_executable(tmp_path_factory.mktemp("ecos_bin"))
    env = hosts.host_env(fmu_kind)
    out = {}
    for model, path in fmus.items():
        work = tmp_path_factory.mktemp(f"ecos_{model}_{fmu_kind}")
        r = subprocess.run([str(ecos), "simulate", "--path", str(path), "--stopTime",
                            str(N * H), "--stepSize", str(H)], cwd=work, env=env,
                           capture_output=True, text=True, timeout=300)
        files = list(work.glob("*.csv"))
        rows = []
        if files:
            with files[0].open() as f:
                rows = [{k.strip(): v.strip() for k, v in row.items()}
                        for row in csv.DictReader(f, skipinitialspace=True)]
        out[model] = (r.returncode, rows, r.stdout[-2000:] + r.stderr[-2000:])
    return out


def column(rows, name):
    return np.array([float(r[f"instance::{name}[REAL]"]) for r in rows])


def test_environment_is_there():
    assert ECOS.is_file() and LIBPYTHON.is_file()


@pytest.mark.parametrize("model", sorted(available_models()))
def test_ecos_cli_runs_every_step(runs, model):
    status, rows, log = runs[model]
    assert len(rows) == N, log
    assert float(rows[-1]["time"]) == pytest.approx((N - 1) * H)


@pytest.mark.parametrize("model", sorted(available_models()))
def test_ecos_cli_exits_cleanly(runs, model, fmu_kind):
    if fmu_kind == "python" and model in IMPORTS_SCIPY:
        pytest.skip("python kind: imports scipy, which may crash at the host's exit (above)")
    assert runs[model][0] == 0, runs[model][2]


def test_ecos_cli_gives_library_numbers(runs):
    rows = runs["Reference"][1]
    r = make_reference("circle").evaluate((N - 1) * H)
    got = [column(rows, f"eta_d[{i}]")[-1] for i in (1, 2, 6)]
    np.testing.assert_allclose(got, r.eta_d[[0, 1, 5]], atol=5e-7)
    plant = Remus6DOFPlant(load_parameter_set())
    x = plant.initial_state(np.zeros(6), np.zeros(6))
    for k in range(N - 1):
        x = plant.step(x, PlantInputs(), k * H, H)
    rows = runs["RemusPlant"][1]
    got = [column(rows, f"eta[{i}]")[-1] for i in range(1, 7)]
    np.testing.assert_allclose(got, x[:6], atol=5e-7)
    assert abs(x[2]) > 1e-4  # the buoyant vehicle did rise
