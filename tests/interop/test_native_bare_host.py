"""A native FMU needs nothing from its host: a bare venv drives one with ctypes only.

The venv is made by ``python -m venv --without-pip`` under tmp_path: no packages at all,
so no numpy, scipy or fmpy (checked there: importing them fails). Its Python runs
``ctypes_host.py`` (standard library only) on the native RemusPlant and Reference FMUs:
load the binary, instantiate, set start values, initialise, step 20 times, read
outputs. The numbers equal fmpy's run of the same FMU (fmus.testing.Instance), to
1e-12 relative: both drivers step with t = k h, the same calls in the same order.
The python kind of the same FMU cannot start there: it needs numpy in its host's
Python (its fmi2Instantiate says so and returns NULL).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import subproc

pytestmark = [pytest.mark.interop, pytest.mark.fmu]

HERE = Path(__file__).resolve().parent
N, H = 20, 0.05
CASES = {
    "RemusPlant": ({"nu0[1]": 1.5, "rudder": 0.05, "stern_plane": 0.02,
                    "propeller_rpm": 1200.0},
                   [f"eta[{i}]" for i in range(1, 7)] + [f"nu[{i}]" for i in range(1, 7)]),
    "Reference": ({}, [f"eta_d[{i}]" for i in range(1, 7)]),
}


@pytest.fixture(scope="module")
def bare_python(tmp_path_factory) -> Path:
    venv = tmp_path_factory.mktemp("bare") / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True,
                   timeout=300)
    py = venv / "bin" / "python"
    for module in ("numpy", "scipy", "fmpy"):
        r = subprocess.run([str(py), "-c", f"import {module}"], capture_output=True,
                           timeout=60)
        assert r.returncode != 0, f"{module} is importable in the bare venv"
    return py


def _drive(py: Path, fmu: Path, start: dict, outputs: list[str], tmp: Path):
    spec = tmp / "spec.json"
    spec.write_text(json.dumps({"start": start, "n": N, "h": H, "outputs": outputs}))
    return subproc.run([str(py), str(HERE / "ctypes_host.py"), str(fmu), str(spec)],
                       env={"PATH": "/usr/bin:/bin"})


def _fmpy(fmu: Path, start: dict, outputs: list[str]) -> dict[str, float]:
    from remus_cosim.fmus.testing import Instance

    inst = Instance(fmu, start_values=start)
    try:
        for k in range(N):
            inst.slave.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
        return dict(zip(outputs, inst.slave.getReal([inst.vars[o].valueReference
                                                     for o in outputs]), strict=True))
    finally:
        inst.free()


@pytest.fixture(scope="module")
def native_dir(tmp_path_factory):
    from fmu_kinds import kind_folder

    return kind_folder("native", tmp_path_factory)


@pytest.mark.parametrize("model", sorted(CASES))
def test_native_fmu_runs_in_a_host_without_numpy(bare_python, native_dir, model, tmp_path):
    start, outputs = CASES[model]
    p = _drive(bare_python, native_dir / f"{model}.fmu", start, outputs, tmp_path)
    assert p.returncode == 0, p.stderr[-3000:]
    got = json.loads(p.stdout.splitlines()[-1])
    assert not {"numpy", "scipy", "fmpy"} & set(got["modules"])
    want = _fmpy(native_dir / f"{model}.fmu", start, outputs)
    np.testing.assert_allclose([got["outputs"][o] for o in outputs],
                               [want[o] for o in outputs], rtol=1e-12, atol=1e-14)
    assert max(abs(v) for v in want.values()) > 1e-3  # the FMU did something


def test_python_kind_does_not_load_there(bare_python, python_fmu_dir, tmp_path):
    """The same driver on the pythonfmu FMU fails: that kind needs Python in its host."""
    start, outputs = CASES["Reference"]
    p = _drive(bare_python, python_fmu_dir / "Reference.fmu", start, outputs, tmp_path)
    assert p.returncode != 0
    assert "fmi2Instantiate returned NULL" in p.stderr and "numpy" in p.stderr, p.stderr
