"""FMU kinds mixed in one scenario, and ``export-ssp --fmu-kind native`` as shipped.

A component's ``fmu`` may be a path to an .fmu: here the plant is the native kind and
the controller and reference the python kind. The fmpy master runs that mix with the
trajectories of the all-python run, to 1e-9 * max(1, max|y|) per signal (the kinds
compute the same operations; tests/fmus/native holds them to each other to 1e-9).
The all-native run is compared too, so a mix that silently loaded one kind throughout
would still have to match both.
"""

from __future__ import annotations

import sys
import zipfile

import interop_hosts as hosts
import numpy as np
import pytest
import subproc
from test_cross_tool import TOL, _master, _names

pytestmark = [pytest.mark.interop, pytest.mark.fmu]

ROOT = hosts.HERE.parents[2]
STOP = 10.0


def _load(fmu_dir, *overrides):
    from remus_cosim.scenarios.schema import load_scenario

    return load_scenario(ROOT / "scenarios" / "paper_steering.toml", fmu_dir=fmu_dir,
                         overrides=[f"simulation.stop={STOP}", *overrides])


def _max_scaled(a: dict, b: dict, names) -> float:
    return max(float(np.max(np.abs(a[n] - b[n]))) / max(1.0, float(np.max(np.abs(b[n]))))
               for n in names)


def test_native_plant_with_python_controller_equals_all_python(python_fmu_dir,
                                                               tmp_path_factory):
    from fmu_kinds import kind_folder

    from remus_cosim.fmus.kinds import fmu_kind_of

    native = kind_folder("native", tmp_path_factory)
    mixed = _load(python_fmu_dir, f"plant.fmu={native / 'RemusPlant.fmu'}")
    kinds = {c: fmu_kind_of(p) for c, p in mixed.binding.fmus.items()}
    assert kinds == {"plant": "native", "controller": "python", "reference": "python"}
    runs = {"mixed": _master(mixed), "python": _master(_load(python_fmu_dir)),
            "native": _master(_load(native))}
    names = [n for n in _names(mixed) if n in runs["python"]]
    assert len(names) >= 10
    assert _max_scaled(runs["mixed"], runs["python"], names) <= TOL
    assert _max_scaled(runs["mixed"], runs["native"], names) <= TOL
    assert max(np.ptp(runs["mixed"][n]) for n in names) > 1.0  # the loop moves


def test_cli_export_ssp_native_kind_runs_in_libcosim(tmp_path, tmp_path_factory):
    """``export-ssp --fmu-kind native`` packs native FMUs; libcosim runs the file as written."""
    from fmu_kinds import kind_folder

    from remus_cosim.fmus.kinds import fmu_kind_of

    out = tmp_path / "ps.ssp"
    p = subproc.run([sys.executable, "-m", "remus_cosim.runner.cli", "export-ssp",
                     "paper_steering", "--fmu-kind", "native", "--out", str(out)])
    assert p.returncode == 0, p.stderr
    with zipfile.ZipFile(out) as z:
        fmus = [n for n in z.namelist() if n.startswith("resources/") and n.endswith(".fmu")]
        z.extractall(tmp_path / "unzipped")
    assert len(fmus) == 3
    assert {fmu_kind_of(tmp_path / "unzipped" / n) for n in fmus} == {"native"}
    sc = _load(kind_folder("native", tmp_path_factory))
    ref = _master(sc)
    names = [n for n in _names(sc) if n in ref]
    n = sc.simulation.n_steps  # the first STOP seconds of the exported 100 s
    got = hosts.run_libcosim(out, n, names, tmp_path, osp=False)
    assert got["_status"] == 0, got["_stderr"][-2000:]
    assert _max_scaled(got, ref, names) <= TOL
