"""Cross-tool on the shipped scenarios with the real FMUs.

The scenario is exported, then run by this project's master, by libcosim
(from the exported ``OspSystemStructure.xml`` and from the ``.ssp``), by
Ecos through ecospy, and by the ``ecos`` command line (a non-Python host:
with the libpython preload for the python kind, with no Python in its
environment for the native kind). Every check runs on both FMU kinds
(``real_fmu_dir``), each kind against the master on the same kind.

Same algorithm (Jacobi), same step: the trajectories agree to 1e-9
relative to each signal's scale (``atol = 1e-9 max(1, max|y|)``: forces
reach 1e2 N, where a few ulps are 1e-13), and the ``ecos`` CSV to its
printed precision (6 decimals).

To stay in the test budget every scenario runs only its first seconds
(``SCENARIOS``); a difference in algorithm, time grid or start-up shows
from the first steps on. The python kind runs ``PYTHON_SCENARIOS`` only
(the slow duplicates: pythonfmu FMUs run the same loop several times slower,
and the native kind covers every scenario). Known differences are listed in ``KNOWN`` with
their cause, as strict expected failures.
"""

from __future__ import annotations

import sys
from concurrent.futures import ThreadPoolExecutor

import interop_hosts as hosts
import numpy as np
import pytest
import subproc
from test_cross_tool import CSV_TOL, TOL, _master, _names

from remus_cosim.runner.export import export_notes, export_ssp

pytestmark = pytest.mark.interop

ROOT = hosts.HERE.parents[2]
# scenario -> simulated horizon, s (the 6-DOF one past its set-point step at 10 s)
SCENARIOS = {"paper_steering": 10.0, "remus6dof_depth_heading": 20.0, "paper_diving": 10.0,
             # four FMUs, the current a seeded Gauss-Markov process (state across steps)
             "remus6dof_depth_heading_gauss_markov": 10.0,
             # the controller on NavigationSensors measurements: noise, sample and hold,
             # latency, dropouts and dead reckoning, all in the FMU state across steps
             "remus6dof_depth_heading_sensors": 10.0}
# the python kind: the scenarios that carry the other hosts' checks of pythonfmu itself
PYTHON_SCENARIOS = ("paper_steering", "remus6dof_depth_heading")

# (scenario, check) -> (why it fails, strict). Strict entries turn an unexpected pass into
# a failure, so a fixed cause is noticed. Empty: the crashes at exit these tests once
# carried (scipy inside the FMUs; pythonfmu's exit use-after-free) are fixed at their
# cause (docs/interop.md), and every host must now exit cleanly.
KNOWN: dict[tuple[str, str], tuple[str, bool]] = {}


def _known(request, scenario: str, check: str) -> None:
    reason, strict = KNOWN.get((scenario, check), (None, True))
    request.applymarker(pytest.mark.xfail(reason is not None, reason=reason or "",
                                          strict=strict))


@pytest.fixture(scope="module", params=list(SCENARIOS))
def runs(request, real_fmu_dir, fmu_kind, tmp_path_factory):
    from remus_cosim.scenarios.schema import load_scenario

    name = request.param
    if fmu_kind == "python" and name not in PYTHON_SCENARIOS:
        pytest.skip("python kind: a slow duplicate (PYTHON_SCENARIOS); the native kind runs it")
    sc = load_scenario(ROOT / "scenarios" / f"{name}.toml",
                       overrides=[f"simulation.stop={SCENARIOS[name]}"], fmu_dir=real_fmu_dir)
    assert export_notes(sc) == [], export_notes(sc)
    tmp = tmp_path_factory.mktemp(f"{name}_{fmu_kind}")
    ssp = export_ssp(sc, tmp / f"{name}.ssp")
    folder = hosts.unzip(ssp, tmp / "unzipped")
    sim, names = sc.simulation, _names(sc)
    n = sim.n_steps
    jobs = {
        "libcosim-osp": lambda: hosts.run_libcosim(folder / "OspSystemStructure.xml", n, names,
                                                   tmp, osp=True),
        "libcosim-ssp": lambda: hosts.run_libcosim(ssp, n, names, tmp, osp=False),
        "ecospy": lambda: hosts.run_ecospy(ssp, n, names, tmp, sim.step, sim.start),
        "ecos-cli": lambda: hosts.run_ecos_cli(ssp, sim.step, sim.start, sim.stop, tmp / "cli",
                                               hosts.host_env(fmu_kind)),
    }
    # the ecos copy before any thread forks a host (run_ecos_cli says why)
    hosts.ecos_executable(tmp / "cli" / "bin")
    # each host is a subprocess: two at a time (two cores) while our master runs here
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {k: pool.submit(f) for k, f in jobs.items()}
        out = {"name": name, "scenario": sc, "names": names, "master": _master(sc)}
        out.update({k: f.result() for k, f in futures.items()})
    return out


def _scale(y) -> float:
    return max(1.0, float(np.max(np.abs(y))))


@pytest.mark.parametrize("host", ["libcosim-osp", "libcosim-ssp", "ecospy"])
def test_same_trajectories_as_our_master(runs, host, request):
    _known(request, runs["name"], host)
    # judged by the file the host wrote (its exit status: the next test)
    ref, got = runs["master"], runs[host]
    n = runs["scenario"].simulation.n_steps
    compared = 0
    for name in runs["names"]:  # steps 0..n (libcosim's step 0 read from libcosimc)
        if name not in ref:  # not recorded by the scenario's [outputs]
            continue
        assert got[name].shape == (n + 1,), name
        err = float(np.max(np.abs(got[name] - ref[name])))
        assert err <= TOL * _scale(ref[name]), (name, err)
        compared += 1
    assert compared >= 10
    moving = [m for m in runs["names"] if m in ref and np.ptp(ref[m]) > 1e-3]
    assert len(moving) >= 4  # a closed loop that does something


@pytest.mark.parametrize("host", ["libcosim-osp", "libcosim-ssp", "ecospy"])
def test_python_hosts_exit_cleanly(runs, host, request):
    _known(request, runs["name"], "python-exit")
    got = runs[host]
    assert got["_status"] == 0, got["_stderr"][-2000:]


def test_ecos_command_line_output(runs, request):
    _known(request, runs["name"], "ecos-cli")
    proc, csv_path = runs["ecos-cli"]
    assert csv_path.exists(), f"status {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    got = hosts.read_ecos_csv(csv_path)
    n = runs["scenario"].simulation.n_steps
    assert np.array_equal(got["_iterations"], np.arange(n + 1))
    ref = runs["master"]
    compared = 0
    for name in runs["names"]:
        if name in ref:
            err = float(np.max(np.abs(got[name] - ref[name])))
            assert err <= CSV_TOL, (name, err)
            compared += 1
    assert compared >= 10


def test_ecos_command_line_exits_cleanly(runs, request):
    _known(request, runs["name"], "ecos-exit")
    proc, _ = runs["ecos-cli"]
    assert proc.returncode == 0, f"status {proc.returncode}"


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_fmus_import_no_scipy(scenario, python_fmu_dir, tmp_path):
    """What the FMUs import, a C host's interpreter must finalise again: no scipy there.

    The python kind only: it is about pythonfmu's embedded interpreter (a native FMU
    imports nothing).
    """
    out = tmp_path / "modules.npz"
    proc = subproc.run([sys.executable, str(hosts.HERE), "modules",
                        str(ROOT / "scenarios" / f"{scenario}.toml"), "3", str(out),
                        str(python_fmu_dir)])
    # judged by the file it wrote; the exit status is the exit tests' subject
    assert out.exists(), f"status {proc.returncode}: {proc.stderr}"
    modules = set(np.load(out)["modules"].tolist())
    assert any(m.startswith("remus_") for m in modules)  # the FMU bundles did load
    assert "scipy" not in modules
