"""OMSimulator runs the exported SSP unchanged: its command line and its Python API (oms3).

OMSimulator is found only through REMUS_OMSIMULATOR (its unpacked ``install/`` folder);
without it these tests skip and say so. Scenarios: paper_steering (10 s) and
remus6dof_depth_heading (20 s, past its set-point step at 10 s), both FMU kinds; each
run is held to the fmpy master on the same FMUs (``_master``).

The command line gets no Python in its environment for the native kind, and the
libpython preload (``embedded_python_env``) for the python kind; the Python API is a
Python process, so the python kind loads there with no preload.

Tolerance: 1e-9 * max(1, max|y|) per signal, as for libcosim and Ecos. OMSimulator's
clock adds h every step (it drifts ~1.4e-11 s by t = 100 s), so the FMUs see times that
differ from t0 + k h by ulps, and its CSV prints 12 significant digits (5e-12 relative):
measured <= 5e-12 relative on paper_steering. A step taken late or twice differs by
1e-3 and more from the first step it happens on.
"""

from __future__ import annotations

import interop_hosts as hosts
import numpy as np
import pytest
from test_cross_tool import TOL, _master, _names

from remus_cosim.runner.export import export_ssp

pytestmark = [pytest.mark.interop, pytest.mark.fmu]

ROOT = hosts.HERE.parents[2]
SCENARIOS = {"paper_steering": 10.0, "remus6dof_depth_heading": 20.0}


@pytest.fixture(scope="module")
def oms_root():
    root = hosts.omsimulator_root()
    if root is None:
        pytest.skip("REMUS_OMSIMULATOR is not set (the unpacked OMSimulator install/ folder)")
    assert (root / "bin" / "OMSimulator").is_file(), f"no bin/OMSimulator in {root}"
    return root


@pytest.fixture(scope="module", params=list(SCENARIOS))
def exported(request, oms_root, real_fmu_dir, fmu_kind, tmp_path_factory):
    from remus_cosim.scenarios.schema import load_scenario

    name = request.param
    sc = load_scenario(ROOT / "scenarios" / f"{name}.toml", fmu_dir=real_fmu_dir,
                       overrides=[f"simulation.stop={SCENARIOS[name]}"])
    tmp = tmp_path_factory.mktemp(f"oms_{name}_{fmu_kind}")
    ssp = export_ssp(sc, tmp / f"{name}.ssp")
    return {"name": name, "scenario": sc, "ssp": ssp, "tmp": tmp, "kind": fmu_kind,
            "master": _master(sc)}


def _compare(got: dict, exp: dict) -> int:
    sc, ref = exp["scenario"], exp["master"]
    n, h = sc.simulation.n_steps, sc.simulation.step
    assert np.max(np.abs(got["_t"] - (sc.simulation.start + np.arange(n + 1) * h))) < 1e-9
    compared = 0
    for name in _names(sc):
        if name not in ref:
            continue
        assert got[name].shape == (n + 1,), name
        err = float(np.max(np.abs(got[name] - ref[name])))
        assert err <= TOL * max(1.0, float(np.max(np.abs(ref[name])))), (name, err)
        compared += 1
    assert compared >= 10
    return compared


def test_omsimulator_command_line(exported):
    sc = exported["scenario"]
    if exported["kind"] == "python" and exported["name"] != "paper_steering":
        pytest.skip("python kind: paper_steering only (the command line runs pythonfmu "
                    "FMUs 5-12x slower; the native kind covers the scenario)")
    proc, result = hosts.run_omsimulator_cli(exported["ssp"], sc.simulation.stop,
                                             exported["tmp"] / "cli",
                                             hosts.host_env(exported["kind"]))
    assert result.is_file(), f"status {proc.returncode}\n{proc.stdout[-2000:]}\n{proc.stderr}"
    got = hosts.read_omsimulator_csv(result, sc.simulation.n_steps, sc.simulation.step,
                                     sc.simulation.start)
    _compare(got, exported)
    assert proc.returncode == 0, proc.stderr[-2000:]


def test_omsimulator_python_api(exported):
    sc = exported["scenario"]
    names = [n for n in _names(sc) if n in exported["master"]]
    got = hosts.run_omsimulator_api(exported["ssp"], sc.simulation.n_steps, names,
                                    exported["tmp"], sc.simulation.step, sc.simulation.start,
                                    env=hosts.host_env("native"))
    _compare(got, exported)
    assert got["_status"] == 0, got["_stderr"][-2000:]
