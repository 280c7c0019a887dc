"""Cross-tool: one exported closed loop, the same trajectories in every host.

Hosts: an independent fmpy Jacobi loop (``hosts.reference_jacobi``), this
project's master, libcosim from the exported ``OspSystemStructure.xml`` and
from the ``.ssp``, Ecos from the ``.ssp`` through ecospy, and Ecos's
``ecos`` command line (a non-Python host, with the libpython preload).

All are fixed-step Jacobi with the same step, so the trajectories agree to
rounding: the only differences are how each host forms the communication
time (``t0 + k h``; libcosim ``k * h_ns`` in integer ns; Ecos ``t += h``),
a few ulps. The tolerance is 1e-9, absolute on values of order 1.
The ``ecos`` CLI prints its CSV with C's ``%f`` (6 decimals), so its file
is compared at that precision: |diff| <= 5e-7 plus rounding slack.

The python kind only: the toy FMUs are pythonfmu scripts, and the preload
test is about pythonfmu's binary (the native kind of the project's FMUs runs
in the same hosts in test_cross_tool_scenarios.py and test_fmu_*.py).
"""

from __future__ import annotations

import interop_hosts as hosts
import numpy as np
import pytest

from remus_cosim.runner.export import embedded_python_env

pytestmark = pytest.mark.interop

TOL = 1e-9
CSV_TOL = 5e-7 + 1e-12  # half a unit of Ecos' 6th printed decimal


def _names(scenario) -> list[str]:
    """Every Real output of every component, ``comp.var``."""
    b = scenario.binding
    return [f"{c}.{n}" for c, iface in b.interfaces.items()
            for n, v in iface.variables.items() if v.causality == "output" and v.type == "Real"]


def _reference(scenario, names):
    b, sim = scenario.binding, scenario.simulation
    conns = [(c.src, c.src_var, c.dst, c.dst_var) for c in b.connections]
    return hosts.reference_jacobi({c: str(p) for c, p in b.fmus.items()}, b.starts, conns,
                                  sim.step, sim.n_steps, names, t0=sim.start)


def _master(scenario) -> dict[str, np.ndarray]:
    """This project's master (remus_cosim.runner.master) on the scenario, in this process."""
    from remus_cosim.runner.master import master_for

    m, fmus = master_for(scenario)
    try:
        result = m.run()
    finally:
        fmus.close()
    assert result.status == "completed", result.message
    out = {name: result.column(name) for name in result.columns}
    out["_t"] = result.times
    out["_status"], out["_stderr"] = 0, ""
    return out


def _max_diff(a, b):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))))


@pytest.fixture(scope="module")
def toy_runs(toy_scenario, toy_ssp, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("toy_runs")
    sim = toy_scenario.simulation
    names = _names(toy_scenario)
    folder = hosts.unzip(toy_ssp, tmp / "unzipped")
    return {
        "names": names,
        "reference": _reference(toy_scenario, names),
        "master": _master(toy_scenario),
        "libcosim-osp": hosts.run_libcosim(folder / "OspSystemStructure.xml", sim.n_steps,
                                           names, tmp, osp=True),
        "libcosim-ssp": hosts.run_libcosim(toy_ssp, sim.n_steps, names, tmp, osp=False),
        "ecospy": hosts.run_ecospy(toy_ssp, sim.n_steps, names, tmp, sim.step, sim.start),
    }


def test_toy_loop_moves(toy_runs, toy_scenario):
    """The loop is not trivial: the states move and the controller acts."""
    ref = toy_runs["reference"]
    assert len(toy_runs["names"]) == 4
    assert ref["plant.eta[1]"][0] == 0.5 and ref["plant.eta[2]"][0] == -0.25
    assert ref["ctrl.u[1]"][0] == pytest.approx(-3.0 * 0.5)  # fed in initialisation mode
    for name in toy_runs["names"]:
        assert np.ptp(ref[name]) > 0.1, name
    assert len(ref["plant.eta[1]"]) == toy_scenario.simulation.n_steps + 1


def test_toy_loop_master_equals_the_reference(toy_runs, toy_scenario):
    """Our master against the independent 40-line loop: same algorithm, same numbers."""
    ref, got = toy_runs["reference"], toy_runs["master"]
    sim = toy_scenario.simulation
    assert np.array_equal(got["_t"], sim.start + np.arange(sim.n_steps + 1) * sim.step)
    for name in toy_runs["names"]:
        assert _max_diff(got[name], ref[name]) <= TOL, name


@pytest.mark.parametrize("host", ["master", "libcosim-osp", "libcosim-ssp", "ecospy"])
def test_toy_loop_same_in_every_python_host(toy_runs, host, toy_scenario):
    ref, got = toy_runs["reference"], toy_runs[host]
    assert got["_status"] == 0, got["_stderr"]
    n = toy_scenario.simulation.n_steps
    for name in toy_runs["names"]:  # steps 0..n (libcosim's step 0 read from libcosimc)
        assert got[name].shape == (n + 1,), name
        assert _max_diff(got[name], ref[name]) <= TOL, name


def test_toy_loop_time_grids(toy_runs, toy_scenario):
    sim = toy_scenario.simulation
    k = np.arange(sim.n_steps + 1)
    # libcosim: integer nanoseconds, exactly k * h
    assert np.array_equal(toy_runs["libcosim-osp"]["_t_ns"], k * round(sim.step * 1e9))
    # Ecos: t += h, so the grid drifts by ulps from t0 + k h
    t = toy_runs["ecospy"]["_t"]
    assert _max_diff(t, sim.start + k * sim.step) < 1e-12


def test_toy_loop_ecos_command_line(toy_runs, toy_ssp, toy_scenario, tmp_path):
    """The non-Python host: ``ecos simulate`` with the documented environment."""
    sim = toy_scenario.simulation
    proc, csv_path = hosts.run_ecos_cli(toy_ssp, sim.step, sim.start, sim.stop, tmp_path,
                                        embedded_python_env())
    assert csv_path.exists(), f"status {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    got = hosts.read_ecos_csv(csv_path)
    assert np.array_equal(got["_iterations"], np.arange(sim.n_steps + 1))
    ref = toy_runs["reference"]
    for name in toy_runs["names"]:
        assert _max_diff(got[name], ref[name]) <= CSV_TOL, name
    # judged by its file first; a clean exit is required too (pythonfmu #228 family)
    assert proc.returncode == 0, proc.stderr


def test_ecos_command_line_needs_the_preload(toy_ssp, toy_scenario, tmp_path):
    """Without libpython preloaded the FMU cannot start: documented, and seen here."""
    import os

    sim = toy_scenario.simulation
    env = {k: v for k, v in os.environ.items()
           if k not in ("LD_PRELOAD", "PYTHONHOME", "PYTHONPATH")}
    proc, csv_path = hosts.run_ecos_cli(toy_ssp, sim.step, sim.start, sim.stop, tmp_path, env)
    assert proc.returncode != 0
    rows = csv_path.read_text().splitlines() if csv_path.exists() else []
    assert len(rows) <= 1  # at most the header: no step was taken


def test_step_multiples_same_in_libcosim(toy_fmu_dir, tmp_path):
    """A controller at 4 h: our master and libcosim (OSP-IS stepSize, SSP StepSizeHint)."""
    from remus_cosim.runner.export import export_notes, export_ssp
    from remus_cosim.scenarios.schema import load_scenario

    sc = load_scenario(hosts.HERE.parent / "toy" / "toy_loop_multirate.toml",
                       fmu_dir=toy_fmu_dir)
    assert sc.components["ctrl"].step_multiple == 4
    assert "libcosim only" in export_notes(sc)[0]
    ssp = export_ssp(sc, tmp_path / "multirate.ssp")
    names, n = _names(sc), sc.simulation.n_steps
    ours = _master(sc)
    folder = hosts.unzip(ssp, tmp_path / "unzipped")
    for system, osp in ((folder / "OspSystemStructure.xml", True), (ssp, False)):
        got = hosts.run_libcosim(system, n, names, tmp_path, osp=osp)
        assert got["_status"] == 0, got["_stderr"]
        for name in names:
            sampled = np.flatnonzero(np.isfinite(got[name]))
            # libcosim samples the controller at its own steps 0, 4, 8, ..., the plant at all
            want = np.arange(0, n + 1, 4) if name.startswith("ctrl.") else np.arange(0, n + 1)
            assert np.array_equal(sampled, want), name
            assert _max_diff(got[name][sampled], ours[name][sampled]) <= TOL, name
        # the held controller output really is held in our master between its steps
        u = ours["ctrl.u[1]"]
        assert np.all(u[1:4] == u[0]) and u[4] != u[3]
