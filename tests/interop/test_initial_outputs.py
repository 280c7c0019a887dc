"""Row 0 in every host: the controller's first output answers the initial measurement.

FMI 2.0 lets an importer set inputs and read outputs in Initialization Mode;
the runner's master, libcosim and Ecos all propagate the connections there,
then read the outputs after fmi2ExitInitializationMode as the values at t0.
The FMUs compute their outputs on demand in that mode (fmus.base), so the
plant's initial state reaches the controller before its first output is
formed. Check, per host: the controller's tau (and actuator commands) at
t = 0 equal the controller library's law applied to the plant's initial
outputs and the reference's initial outputs, as that host recorded them.
The scenarios start away from zero, so an answer to zero inputs (what the
FMUs gave before issue 12) fails.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import interop_hosts as hosts
import numpy as np
import pytest

from remus_cosim.controller.api import Measurement, Reference
from remus_cosim.controller.rbf_smc import preset
from remus_cosim.runner.export import export_notes, export_ssp

pytestmark = pytest.mark.interop

ROOT = hosts.HERE.parents[2]
HOSTS = ("master", "libcosim-osp", "libcosim-ssp", "ecospy")
# scenario -> overrides. The controllers take their mode preset only (the law below). The
# 6-DOF scenarios start on their set-points, so the plant starts off them here; in the
# circle the line-of-sight reference reads the plant's eta: a chain of two connections.
SCENARIOS = {
    "paper_steering": [],
    "remus6dof_depth_heading": ["plant.eta0=[0, 0, 4, 0, 0, 0.2]"],
    "remus6dof_circle": ["plant.eta0=[13, 2, 9, 0, 0, 1.3]"],
}


def _vec(row: dict, comp: str, base: str) -> np.ndarray:
    return np.array([row[f"{comp}.{base}[{i}]"] for i in range(1, 7)])


def _master_all_outputs(sc) -> dict[str, np.ndarray]:
    """The runner's master recording every Real output (not only the scenario's [outputs])."""
    from remus_cosim.runner.master import FmuSet, FmuSlave, Master

    b, sim = sc.binding, sc.simulation
    fmus = FmuSet()
    try:
        slaves = [FmuSlave(n, b.fmus[n], b.interfaces[n], fmus.unzip(b.fmus[n]))
                  for n in sc.components]
        m = Master(slaves, b.connections, start=sim.start, stop=sim.stop, step=sim.step,
                   starts=b.starts, events=b.events)
        result = m.run()
    finally:
        fmus.close()
    assert result.status == "completed", result.message
    return {name: result.column(name) for name in result.columns}


@pytest.fixture(scope="module", params=list(SCENARIOS))
def first_rows(request, real_fmu_dir, tmp_path_factory):
    """Per host, the row at t0 of every Real output: {host: {"comp.var": value}}."""
    from remus_cosim.scenarios.schema import load_scenario

    name = request.param
    sc = load_scenario(ROOT / "scenarios" / f"{name}.toml", fmu_dir=real_fmu_dir,
                       overrides=["simulation.stop=0.02", *SCENARIOS[name]])
    assert export_notes(sc) == [], export_notes(sc)
    tmp = tmp_path_factory.mktemp(f"t0_{name}_{real_fmu_dir.name}")
    ssp = export_ssp(sc, tmp / f"{name}.ssp")
    folder = hosts.unzip(ssp, tmp / "unzipped")
    names = [f"{c}.{v}" for c, iface in sc.binding.interfaces.items()
             for v, var in iface.variables.items()
             if var.causality == "output" and var.type == "Real"]
    n = sc.simulation.n_steps
    jobs = {
        "libcosim-osp": lambda: hosts.run_libcosim(folder / "OspSystemStructure.xml", n, names,
                                                   tmp, osp=True),
        "libcosim-ssp": lambda: hosts.run_libcosim(ssp, n, names, tmp, osp=False),
        "ecospy": lambda: hosts.run_ecospy(ssp, n, names, tmp, sc.simulation.step),
    }
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {k: pool.submit(f) for k, f in jobs.items()}
        runs = {"master": _master_all_outputs(sc)}
        runs.update({k: f.result() for k, f in futures.items()})
    rows = {host: {k: float(v[0]) for k, v in run.items() if not k.startswith("_")}
            for host, run in runs.items()}
    return sc, rows


@pytest.mark.parametrize("host", HOSTS)
def test_controller_output_at_t0_is_the_law_on_the_initial_measurement(first_rows, host):
    sc, rows = first_rows
    row = rows[host]
    plant_start = sc.binding.starts["plant"]
    eta0 = np.array([plant_start[f"eta0[{i}]"] for i in range(1, 7)])
    nu0 = np.array([plant_start[f"nu0[{i}]"] for i in range(1, 7)])
    # the measurement the host recorded at t0 is the plant's initial state (not zero) ...
    np.testing.assert_array_equal(_vec(row, "plant", "eta"), eta0)
    np.testing.assert_array_equal(_vec(row, "plant", "nu"), nu0)
    assert np.any(eta0 != 0.0) and np.any(nu0 != 0.0)
    meas = Measurement(eta=_vec(row, "plant", "eta"), eta_dot=_vec(row, "plant", "eta_dot"),
                       nu=_vec(row, "plant", "nu"))
    ref = Reference(eta_d=_vec(row, "reference", "eta_d"),
                    eta_d_dot=_vec(row, "reference", "eta_d_dot"),
                    eta_d_ddot=_vec(row, "reference", "eta_d_ddot"), u_d=row["reference.u_d"])
    # ... and the controller's first output is the library's law applied to it
    mode_var = sc.binding.interfaces["controller"].variables["mode"]
    ctrl = preset(mode_var.item_name(sc.binding.starts["controller"]["mode"]))
    _, out = ctrl.step(ctrl.initial_state(), meas, ref, sc.simulation.start, 0.0)
    got = _vec(row, "controller", "tau")
    assert np.any(out.tau != 0.0)
    np.testing.assert_allclose(got, out.tau, rtol=1e-12, atol=1e-12)
    for actuator in ("rudder", "stern_plane", "propeller_rpm"):
        assert row[f"controller.{actuator}"] == pytest.approx(getattr(out, actuator),
                                                              rel=1e-12, abs=1e-12)
    # what the answer to zero inputs would have been is different (the test can fail)
    zero = Measurement(eta=np.zeros(6), eta_dot=np.zeros(6), nu=np.zeros(6))
    _, out0 = ctrl.step(ctrl.initial_state(), zero, ref, sc.simulation.start, 0.0)
    assert np.max(np.abs(out0.tau - out.tau)) > 1e-3


def test_every_host_records_the_same_first_row(first_rows):
    _, rows = first_rows
    keys = sorted(rows["master"])
    for host in HOSTS[1:]:
        got = np.array([rows[host][k] for k in keys])
        want = np.array([rows["master"][k] for k in keys])
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12, err_msg=host)
