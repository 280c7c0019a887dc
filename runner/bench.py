"""``remus-cosim bench``: the co-simulation against its own lower bound, side by side.

For each benchmark scenario (``paper_steering``, ``remus6dof_depth_heading``;
100 s at 0.01 s) and in one process and run:

(a) the monolithic loop (:class:`MonolithicLoop`): the same plant,
    controller, current and reference library objects that the FMUs hold,
    stepped by a plain Python loop with no FMI, with the master's Jacobi
    data flow and one-step delay, so it gives the master's trajectories;
(b) this project's master (``remus_cosim.runner.master``) with the FMUs;
(c) libcosim (libcosimpy) with the same FMUs, from the scenario's exported
    ``OspSystemStructure.xml`` (``remus_cosim.runner.export``).

Printed for each: wall and process-CPU time per simulated second, the
real-time factor, the ratio (b)/(a), the FMI overhead per component per
step ((b) - (a) over components x steps), the master's own overhead per
component per step (``master.measure_overhead``: null components), peak
memory (tracemalloc, beyond the result storage), and the growth of the cost
with simulated time (25/50/100 s; linear means a slope ratio of 1). The
targets of issues 5 and 7 are printed beside the figures with PASS/MISS.
The machine (cores, CPU model, load average) is printed too: the machine is
shared, so wall-clock figures move with the load; ratios are measured in
one run and CPU time is the steadier figure.

"Same library objects": the monolithic loop instantiates each FMU's own
slave class from the code bundled inside the unzipped FMU (the exact code
the FMU runs, even if the working tree has moved on since the build), sets
the scenario's start values, and asks it for its library objects
(``make_plant``, ``make_controller``, ``make_trajectory``, ``make_model``).
It then never touches the slave again: per step it calls only
``plant.step/outputs``, ``controller.step``, ``trajectory.evaluate/step``
and ``current.step``, exactly as the slaves' ``setup``/``step`` do.
"""

from __future__ import annotations

import contextlib
import cProfile
import importlib
import math
import os
import platform
import pstats
import re
import sys
import tempfile
import time
import tracemalloc
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from remus_cosim.scenarios import SHIPPED_DIR
from remus_cosim.scenarios.schema import Scenario, load_scenario

from .master import FmuSet, Master, NullSlave, Result, master_for, measure_overhead

BENCH_SCENARIOS = ("paper_steering", "remus6dof_depth_heading")
BENCH_STOP = 100.0  # s, at the scenario's step (0.01 s)
GROWTH_STOPS = (25.0, 50.0, 100.0)
REPEATS = 3  # timed runs per figure, the best (least CPU) kept: single runs are noisy here
WHAT = ("compare", "libcosim", "overhead", "growth", "memory", "profile", "campaign")
DEFAULT_WHAT = ("compare", "libcosim", "overhead", "growth", "memory")
_KEEP: list = []  # libcosim executions are never destroyed (see time_libcosim)

# targets (issue 7, issue 5), on this project's 2-core machine
TARGET_RATIO = 1.3  # (b)/(a): the FMI boundary costs at most 30 %
TARGET_WALL = {"remus6dof_depth_heading": 1.5, "paper_steering": 1.0}  # s for 100 s
TARGET_MASTER_US = 15.0  # master's own overhead per component per step
# the native kind against the python kind on the 6-DOF closed loop
TARGET_NATIVE_MASTER = 8.0  # (b) python / (b') native, both through the fmpy master
TARGET_NATIVE_LIBCOSIM = 30.0  # (b) python through the master / (c') native in libcosim
TARGET_NATIVE_CAMPAIGN = 6.0  # campaign runs per minute on 2 workers, native / python


class BenchError(RuntimeError):
    """The bench cannot run a scenario (an FMU kind it does not know, an event it cannot apply)."""


def grid_time(t: float) -> float:
    """As ``fmus.base.grid_time``: the FMUs snap communication times to whole ns."""
    return round(t * 1e9) / 1e9


# --------------------------------------------------------------------------
# the library objects, from the code bundled in each FMU


_ENTRY = re.compile(r'import_module\(\s*"([A-Za-z0-9_.]+)"\s*\)')


def bundled_slave_class(unzip_dir: Path, model_name: str) -> type:
    """The slave class an unzipped FMU runs, imported from its ``resources/`` bundle.

    The entry script (``resources/<Model>_<hash>.py``, named in
    ``slavemodule.txt``) subclasses ``<bundle>.fmus.models.<module>.<Model>``;
    the bundle's package name carries the hash of its sources, so it cannot
    collide with the working tree's packages or another build.
    """
    res = Path(unzip_dir) / "resources"
    entry = res / ((res / "slavemodule.txt").read_text().strip() + ".py")
    m = _ENTRY.search(entry.read_text())
    if m is None:
        raise BenchError(f"{entry}: cannot find the bundled slave module")
    if str(res) not in sys.path:
        sys.path.insert(0, str(res))
    return getattr(importlib.import_module(m.group(1)), model_name)


def _convert(port_type: str, value: Any) -> Any:
    # what the master's set_values and the slave's setter do to a start value
    return {"Real": float, "Integer": int, "Boolean": bool, "String": str,
            "Enumeration": int}[port_type](value)


# --------------------------------------------------------------------------
# components of the monolithic loop: each mirrors its slave's setup()/step()


@dataclass
class _Comp:
    name: str
    inputs: list[str]  # Real input names, in port order
    outputs: list[str]  # Real output names, in port order
    u: np.ndarray = field(init=False)
    y: np.ndarray = field(init=False)
    slave: Any = None

    def __post_init__(self):
        self.u = np.zeros(len(self.inputs))
        self.y = np.zeros(len(self.outputs))
        self.iu = {n: i for i, n in enumerate(self.inputs)}
        self.iy = {n: i for i, n in enumerate(self.outputs)}

    def uslice(self, base: str, n: int) -> slice:
        a = self.iu[f"{base}[1]"]
        return slice(a, a + n)

    def yslice(self, base: str, n: int) -> slice:
        a = self.iy[f"{base}[1]"]
        return slice(a, a + n)


class _PlantComp(_Comp):
    def setup(self, t0: float) -> None:
        s, api = self.slave, self.api
        self.PlantInputs = api.PlantInputs
        self.plant = s.make_plant()
        self.x = np.asarray(self.plant.initial_state(s.vec("eta0"), s.vec("nu0")), dtype=float)
        self.i_r, self.i_s, self.i_p = (self.iu[n] for n in ("rudder", "stern_plane",
                                                              "propeller_rpm"))
        self.s_tau, self.s_cur = self.uslice("tau_ext", 6), self.uslice("current_ned", 3)
        self.s_eta, self.s_nu = self.yslice("eta", 6), self.yslice("nu", 6)
        self.s_etad = self.yslice("eta_dot", 6)
        self.o_scalars = [self.iy[n] for n in ("depth", "speed", "rudder_actual",
                                               "stern_plane_actual", "propeller_rpm_actual")]
        self.i_uw = self.iy.get("u_water")  # None in FMUs built before the output existed
        self._write(self._inputs())

    def _inputs(self):
        u = self.u
        return self.PlantInputs(rudder=float(u[self.i_r]), stern_plane=float(u[self.i_s]),
                                propeller_rpm=float(u[self.i_p]), tau_ext=u[self.s_tau].copy(),
                                current_ned=u[self.s_cur].copy())

    def _write(self, inputs) -> None:
        o = self.plant.outputs(self.x, inputs)
        y = self.y
        y[self.s_eta] = o.eta
        y[self.s_nu] = o.nu
        y[self.s_etad] = o.eta_dot
        d, sp, ra, sa, pa = self.o_scalars
        y[d], y[sp], y[ra], y[sa], y[pa] = (o.depth, o.speed, o.rudder_actual,
                                            o.stern_plane_actual, o.propeller_rpm_actual)
        if self.i_uw is not None:
            y[self.i_uw] = o.u_water

    def step(self, t: float, h: float) -> None:
        inputs = self._inputs()
        self.x = np.asarray(self.plant.step(self.x, inputs, grid_time(t), h), dtype=float)
        self._write(inputs)


class _ControllerComp(_Comp):
    def setup(self, t0: float) -> None:
        s, api = self.slave, self.api
        self.Measurement, self.Reference = api.Measurement, api.Reference
        self.ctrl = s.make_controller()
        self.state = self.ctrl.initial_state()
        self.s_in = [self.uslice(b, 6) for b in ("eta", "eta_dot", "nu", "eta_d", "eta_d_dot",
                                                  "eta_d_ddot")]
        self.i_ud = self.iu["u_d"]
        # u_water only for surge_speed = water, as the FMU's slave passes it
        self.i_uw = self.iu["u_water"] if s.item("surge_speed") == "water" else None
        self.s_tau, self.s_s = self.yslice("tau", 6), self.yslice("s", 6)
        self.s_fh = self.yslice("f_hat", 6)
        self.o_scalars = [self.iy[n] for n in ("rudder", "stern_plane", "propeller_rpm",
                                               "W_norm", "theta_d")]
        meas, ref = self._inputs()
        _, out = self.ctrl.step(self.state, meas, ref, s.start_time, 0.0)
        self._write(out)

    def _inputs(self):
        u = self.u
        a, b, c, d, e, f = (u[s].copy() for s in self.s_in)
        uw = None if self.i_uw is None else float(u[self.i_uw])
        return (self.Measurement(eta=a, eta_dot=b, nu=c, u_water=uw),
                self.Reference(eta_d=d, eta_d_dot=e, eta_d_ddot=f, u_d=float(u[self.i_ud])))

    def _write(self, out) -> None:
        y = self.y
        y[self.s_tau] = out.tau
        y[self.s_s] = out.s
        y[self.s_fh] = out.f_hat
        r, sp, p, w, th = self.o_scalars
        y[r], y[sp], y[p], y[w], y[th] = (out.rudder, out.stern_plane, out.propeller_rpm,
                                          out.W_norm, out.theta_d)

    def step(self, t: float, h: float) -> None:
        meas, ref = self._inputs()
        self.state, out = self.ctrl.step(self.state, meas, ref, grid_time(t), h)
        self._write(out)


class _ReferenceComp(_Comp):
    def setup(self, t0: float) -> None:
        s = self.slave
        self.traj = s.make_trajectory()
        self.ref_state = self.traj.initial_state() if hasattr(self.traj, "initial_state") \
            else None
        self.s_eta = self.uslice("eta", 6)
        self.s_d, self.s_dd = self.yslice("eta_d", 6), self.yslice("eta_d_dot", 6)
        self.s_ddd, self.i_ud = self.yslice("eta_d_ddot", 6), self.iy["u_d"]
        v = s.v
        self.ud_override = (v["u_d_set"] if v["trajectory"] == "waypoints"
                            and v["u_d_set"] != -1.0 else None)
        self._write(s.start_time)

    def _write(self, t: float) -> None:
        eta = self.u[self.s_eta].copy()
        if self.ref_state is None:
            ref = self.traj.evaluate(t, eta)
        else:
            self.ref_state, ref = self.traj.step(self.ref_state, t, eta)
        y = self.y
        y[self.s_d] = ref.eta_d
        y[self.s_dd] = ref.eta_d_dot
        y[self.s_ddd] = ref.eta_d_ddot
        y[self.i_ud] = ref.u_d if self.ud_override is None else self.ud_override

    def step(self, t: float, h: float) -> None:
        self._write(grid_time(t + h))


class _CurrentComp(_Comp):
    def setup(self, t0: float) -> None:
        s = self.slave
        self.model = s.make_model()
        self.state = replace(self.model.initial_state(), t=s.start_time)
        if type(self.model).__name__ == "ScheduledCurrent":  # its row at the start time
            self.state = replace(self.model.step(self.state, 0.0, s.start_time)[0], k=0)
        self.s_c = self.yslice("current_ned", 3)
        self.i_sp, self.i_dir = self.iy["current_speed"], self.iy["current_direction"]
        self._write(self.model.current(self.state))

    def _write(self, c) -> None:
        y = self.y
        y[self.s_c] = c
        y[self.i_sp], y[self.i_dir] = self.state.speed, self.state.direction

    def step(self, t: float, h: float) -> None:
        self.state, c = self.model.step(self.state, h, t_new=grid_time(t + h))
        self._write(c)


def _kind(cls: type) -> type[_Comp]:
    for attr, kind in (("make_plant", _PlantComp), ("make_controller", _ControllerComp),
                       ("make_trajectory", _ReferenceComp), ("make_model", _CurrentComp)):
        if hasattr(cls, attr):
            return kind
    raise BenchError(f"{cls.__name__}: not a plant, controller, reference or current FMU; "
                     "the monolithic loop knows only those")


class MonolithicLoop:
    """Scenario components as library objects in a plain loop (no FMI); same results as the master.

    Mirrors ``remus_cosim.runner.master.Master`` for a bound scenario: start values,
    then Initialization Mode as the master drives it (``len(components)``
    passes of: every component sets up from its inputs so far, i.e. the FMUs'
    on-demand initial outputs, then the connections propagate), then the
    set-up of exitInitializationMode (the initial outputs: row 0), then per step
    ``k`` (``t = t0 + k h`` from the counter), Jacobi: every due component
    takes its inputs from the outputs at ``t_k``, then every due component
    steps. Step multiples as in the master; events only on Real inputs.
    ``library="fmu"`` takes the code bundled in each FMU; ``"repo"`` the
    working tree's ``fmus.models`` classes (no FMU file needed but the
    interfaces).
    """

    def __init__(self, scenario: Scenario, fmus: FmuSet | None = None, library: str = "fmu"):
        if scenario.simulation.algorithm != "jacobi":
            raise BenchError(f"algorithm {scenario.simulation.algorithm!r}: the monolithic "
                             "loop does Jacobi only")
        b = scenario.binding
        sim = scenario.simulation
        self.t0, self.h, self.n_steps = float(sim.start), float(sim.step), sim.n_steps
        self.every = scenario.outputs.every
        self.comps: dict[str, _Comp] = {}
        fmus = fmus or FmuSet()
        for name in scenario.components:
            iface = b.interfaces[name]
            if library == "fmu":
                cls = bundled_slave_class(fmus.unzip(b.fmus[name]), iface.model_name)
            elif library == "repo":
                cls = _repo_slave_class(iface.model_name)
            else:
                raise ValueError(f"library {library!r}: allowed 'fmu', 'repo'")
            pkg = cls.__module__.split(".fmus.")[0] + "." if ".fmus." in cls.__module__ else ""
            ports = cls.PORTS
            real_in = [p.name for p in ports if p.causality == "input" and p.type == "Real"]
            real_out = [p.name for p in ports if p.causality == "output" and p.type == "Real"]
            comp = _kind(cls)(name, real_in, real_out)
            comp.api = _Api(pkg)
            slave = cls(instance_name=name)
            by_name = {p.name: p for p in ports}
            for var, value in b.starts.get(name, {}).items():
                slave.v[var] = _convert(by_name[var].type, value)
            slave.setup_experiment(self.t0, self.t0 + self.n_steps * self.h)
            problems = slave.check_parameters()
            if problems:
                raise BenchError(f"{name}: " + "; ".join(problems))
            for i, n in enumerate(real_in):
                comp.u[i] = slave.v[n]
            comp.slave = slave
            self.comps[name] = comp
        self.mult = {n: c.step_multiple for n, c in scenario.components.items()}
        # the signal vector: every component's outputs, concatenated
        offset, pos = {}, 0
        for n, c in self.comps.items():
            offset[n] = pos
            pos += len(c.outputs)
        self.Y = np.zeros(pos)
        self._dst: dict[str, list[int]] = {n: [] for n in self.comps}
        self._src: dict[str, list[int]] = {n: [] for n in self.comps}
        for con in b.connections:
            self._dst[con.dst].append(self.comps[con.dst].iu[con.dst_var])
            self._src[con.dst].append(offset[con.src] + self.comps[con.src].iy[con.src_var])
        self._offset = offset
        self.events: dict[int, list[tuple[str, int, float]]] = {}
        for k, comp, var, v in b.events:
            c = self.comps[comp]
            if var not in c.iu:
                raise BenchError(f"event on {comp}.{var}: the monolithic loop applies events "
                                 "to Real inputs only")
            self.events.setdefault(k, []).append((comp, c.iu[var], float(v)))
        self.outputs = list(b.outputs)
        self.columns = [f"{c}.{v}" for c, v in self.outputs]
        self._rec = np.array([offset[c] + self.comps[c].iy[v] for c, v in self.outputs],
                             dtype=np.intp)
        n_rows = self.n_steps // self.every + 1
        self.time = self.t0 + np.arange(n_rows) * self.every * self.h
        self.data = np.full((n_rows, len(self.outputs)), np.nan)
        self.row = 0

    def _publish(self, name: str) -> None:
        a = self._offset[name]
        c = self.comps[name]
        self.Y[a:a + len(c.y)] = c.y

    def _gather(self, name: str) -> None:
        if self._dst[name]:
            self.comps[name].u[self._dst[name]] = self.Y[self._src[name]]

    def initialize(self) -> None:
        # Initialization Mode: the master reads every output (an FMU sets up on demand
        # from the inputs set so far) and propagates, len(comps) times; set-up is a pure
        # function of parameters and inputs, so setting up every component per pass
        # gives what the FMUs give
        for _ in range(len(self.comps)):
            for n, c in self.comps.items():
                c.setup(self.t0)
                self._publish(n)
            for n in self.comps:
                self._gather(n)
        for n, c in self.comps.items():  # exitInitializationMode
            c.setup(self.t0)
            self._publish(n)
        self.data[0] = self.Y[self._rec]
        self.row = 1

    def loop(self) -> None:
        Y, h, t0, every = self.Y, self.h, self.t0, self.every
        plan = []
        for n, c in self.comps.items():
            a = self._offset[n]
            dst = np.asarray(self._dst[n], dtype=np.intp)
            src = np.asarray(self._src[n], dtype=np.intp)
            plan.append((c, c.u, dst, src, len(dst) > 0, c.y, a, a + len(c.y), self.mult[n]))
        rec, data, events = self._rec, self.data, self.events
        for k in range(self.n_steps):
            t = t0 + k * h
            if k in events:
                for comp, i, v in events[k]:
                    self.comps[comp].u[i] = v
            for _c, u, dst, src, has_in, _y, _a, _b, m in plan:
                if has_in and k % m == 0:
                    u[dst] = Y[src]
            for c, _u, _dst, _src, _has_in, y, a, b, m in plan:
                if k % m == 0:
                    c.step(t, m * h)
                if (k + 1) % m == 0:
                    Y[a:b] = y
            if (k + 1) % every == 0:
                data[self.row] = Y[rec]
                self.row += 1

    def run(self) -> Result:
        w0 = time.perf_counter()
        self.initialize()
        self.loop()
        wall = time.perf_counter() - w0
        return Result(columns=self.columns, time=self.time, data=self.data, n_rows=self.row,
                      status="completed", steps_done=self.n_steps,
                      t_end=self.t0 + self.n_steps * self.h, wall_time=wall)


class _Api:
    """The library classes a component builds its calls from, in the same bundle as its code."""

    def __init__(self, pkg: str):
        self.pkg = pkg

    @property
    def PlantInputs(self):  # noqa: N802 (a class)
        return importlib.import_module(self.pkg + "plant.interface").PlantInputs

    @property
    def Measurement(self):  # noqa: N802
        return importlib.import_module(self.pkg + "controller.api").Measurement

    @property
    def Reference(self):  # noqa: N802
        return importlib.import_module(self.pkg + "controller.api").Reference


_REPO_MODULES = {"RemusPlant": "remus_plant", "RemusFossenPlant": "fossen_plant",
                 "RbfSmcController": "rbf_smc", "PidController": "pid",
                 "ComputedTorqueController": "computed_torque", "Reference": "reference",
                 "OceanCurrent": "ocean_current"}


def _repo_slave_class(model_name: str) -> type:
    if model_name not in _REPO_MODULES:
        raise BenchError(f"{model_name}: no slave class in fmus.models for it; allowed: "
                         + ", ".join(_REPO_MODULES))
    module = importlib.import_module(f"remus_cosim.fmus.models.{_REPO_MODULES[model_name]}")
    return getattr(module, model_name)


# --------------------------------------------------------------------------
# timed runs


@dataclass
class Timing:
    label: str
    wall: float  # s, the stepping loop only
    cpu: float  # s, process CPU over the loop
    init: float  # s, instantiate + initialise (not in wall)
    sim_time: float  # s simulated
    steps: int
    components: int
    result: Result | None = None
    extra: dict = field(default_factory=dict)

    @property
    def wall_per_sim_s(self) -> float:
        return self.wall / self.sim_time

    @property
    def rtf(self) -> float:
        return self.sim_time / self.wall if self.wall > 0 else math.inf


def load(name: str, fmu_dir: str | Path, stop: float | None = None) -> Scenario:
    path = Path(name) if name.endswith(".toml") else SHIPPED_DIR / f"{name}.toml"
    ov = [] if stop is None else [f"simulation.stop={stop!r}"]
    return load_scenario(path, overrides=ov, fmu_dir=fmu_dir)


def time_monolithic(sc: Scenario, fmus: FmuSet, library: str = "fmu") -> Timing:
    w0 = time.perf_counter()
    loop = MonolithicLoop(sc, fmus, library)
    loop.initialize()
    init = time.perf_counter() - w0
    w0, c0 = time.perf_counter(), time.process_time()
    loop.loop()
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    res = Result(columns=loop.columns, time=loop.time, data=loop.data, n_rows=loop.row,
                 status="completed", steps_done=loop.n_steps,
                 t_end=loop.t0 + loop.n_steps * loop.h, wall_time=wall)
    return Timing("(a) monolithic", wall, cpu, init, loop.n_steps * loop.h, loop.n_steps,
                  len(loop.comps), res)


def time_master(sc: Scenario, fmus: FmuSet) -> Timing:
    w0 = time.perf_counter()
    m, _ = master_for(sc, fmus=fmus)
    try:
        m.initialize()
        init = time.perf_counter() - w0
        w0, c0 = time.perf_counter(), time.process_time()
        m._loop()
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        exchange = exchange_cost(m)
    finally:
        m._shutdown()
    res = Result(columns=m.columns, time=m._time, data=m._data, n_rows=m._row,
                 status="completed", steps_done=m.n_steps, t_end=m.t_stop, wall_time=wall)
    return Timing("(b) master+FMUs", wall, cpu, init, m.n_steps * m.h, m.n_steps,
                  len(m.slaves), res, extra={"exchange_us": exchange})


def exchange_cost(m: Master, repeats: int = 2000) -> float:
    """CPU us per step of the data exchange alone: every slave's fmi2SetReal + fmi2GetReal.

    Measured on the run's own instances after the run (same value references,
    same counts), without stepping: the inputs are set to the values they
    already hold. This is the part of (b) - (a) that no slave code can remove:
    pythonfmu builds a Python list entry per value and calls the slave's
    set_real/get_real, fmpy goes through ctypes.
    """
    fmu_slaves = [s for s in m.slaves.values() if hasattr(s, "set_inputs")]
    c0 = time.process_time()
    for _ in range(repeats):
        for s in fmu_slaves:
            s.set_inputs()
            s.get_outputs()
    return (time.process_time() - c0) / repeats * 1e6


def time_libcosim(sc: Scenario, work: Path, compare: Result | None = None) -> Timing:
    """libcosim on the scenario's exported OspSystemStructure.xml, in this process.

    Two time series (the first two recorded outputs) are observed and
    compared with ``compare`` (the master's result), from step 1 on
    (libcosimpy returns no sample for step 0).
    """
    import zipfile

    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    from .export import export_ssp

    ssp = export_ssp(sc, work / f"{sc.name}.ssp")
    folder = work / f"{sc.name}_ssp"
    with zipfile.ZipFile(ssp) as z:
        z.extractall(folder)
    n = sc.simulation.n_steps
    log_output_level(CosimLogLevel.WARNING)
    w0 = time.perf_counter()
    ex = CosimExecution.from_osp_config_file(str(folder / "OspSystemStructure.xml"))
    names = [f"{c}.{v}" for c, v in sc.binding.outputs[:2]]
    obs = CosimObserver.create_time_series(buffer_size=n + 2)
    ex.add_observer(obs)
    refs = {}
    for info in ex.slave_infos():
        comp = info.name.decode()
        idx = ex.slave_index_from_instance_name(comp)
        for v in ex.slave_variables(idx):
            refs[f"{comp}.{v.name.decode()}"] = (idx, v.reference)
    for nm in names:
        obs.start_time_series(*refs[nm], CosimVariableType.REAL)
    init = time.perf_counter() - w0
    w0, c0 = time.perf_counter(), time.process_time()
    ok = ex.step(n)  # initialisation happens in the first step call
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    # never destroyed: destroying the execution unloads the pythonfmu libraries while
    # this interpreter still holds objects made through them (see master.FmuSlave.free)
    _KEEP.append((ex, obs))
    if not ok:
        raise BenchError(f"libcosim failed: {ex.status()}")
    extra = {}
    if compare is not None:
        worst = 0.0
        for nm in names:
            _t, steps, v = obs.time_series_real_samples(*refs[nm], from_step=1, sample_count=n)
            ref = compare.column(nm)[np.asarray(steps, dtype=np.intp)]
            worst = max(worst, float(np.max(np.abs(np.asarray(v) - ref))))
        extra["max_diff_vs_master"] = worst
        extra["compared"] = names
    return Timing("(c) libcosim", wall, cpu, init, n * sc.simulation.step, n,
                  len(sc.components), None, extra)


def null_overhead_cpu(sc: Scenario, repeats: int = 3) -> float:
    """``master.measure_overhead`` in process CPU time: best loop CPU per component per step, us.

    The same null components and loop; CPU time does not count the time this
    process waits for a core, so it is the figure a quiet machine would show.
    """
    b, sim = sc.binding, sc.simulation
    best = math.inf
    for _ in range(repeats):
        m = Master([NullSlave(n, b.interfaces[n]) for n in sc.components], b.connections,
                   start=sim.start, stop=sim.stop, step=sim.step, algorithm=sim.algorithm,
                   step_multiples={n: c.step_multiple for n, c in sc.components.items()},
                   starts=b.starts, events=b.events, outputs=b.outputs,
                   record_every=sc.outputs.every)
        m.initialize()
        c0 = time.process_time()
        m._loop()
        best = min(best, time.process_time() - c0)
        m._shutdown()
    return best / (len(sc.components) * sim.n_steps) * 1e6


def same_trajectories(a: Result, b: Result) -> tuple[bool, float]:
    """(bit for bit, max |a - b|) over every recorded row and column."""
    if a.columns != b.columns or a.n_rows != b.n_rows:
        raise BenchError(f"results differ in shape: {a.n_rows} x {len(a.columns)} against "
                         f"{b.n_rows} x {len(b.columns)}")
    x, y = a.values, b.values
    return bool(np.array_equal(x, y)), float(np.max(np.abs(x - y))) if x.size else 0.0


def peak_memory(run, storage_bytes: int) -> dict[str, float]:
    """tracemalloc peak of ``run()`` (Python and numpy allocations) and its part beyond storage."""
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        run()
        cur, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    return {"peak_mb": (peak - base) / 1e6, "storage_mb": storage_bytes / 1e6,
            "beyond_storage_mb": (peak - base - storage_bytes) / 1e6}


# --------------------------------------------------------------------------
# profile: where the time goes


# (label, file path part, function names, cumulative?) ; indented labels nest in the one above
PROFILE_KEYS = (
    ("FMI fmi2SetReal (master FmuSlave.set_inputs)", "runner/master.py", ("set_inputs",), True),
    ("  pythonfmu set_real (Python, per value)", "pythonfmu/fmi2slave.py", ("set_real",), True),
    ("FMI fmi2GetReal (master FmuSlave.get_outputs)", "runner/master.py", ("get_outputs",),
     True),
    ("  pythonfmu get_real (Python, per value)", "pythonfmu/fmi2slave.py", ("get_real",), True),
    ("FMI fmi2DoStep (master FmuSlave.do_step)", "runner/master.py", ("do_step",), True),
    ("  slave do_step (fmus/base.py, NaN check)", "fmus/base.py", ("do_step",), True),
    ("    slave vec/set_vec/set_outputs", "fmus/base.py", ("vec", "set_vec", "set_outputs"),
     True),
    ("    plant slave step (plant_base.py)", "fmus/models/plant_base.py", ("step",), True),
    ("    controller slave step", "fmus/models/controller_base.py", ("step",), True),
    ("    reference slave step", "fmus/models/reference.py", ("step",), True),
    ("bench components (runner/bench.py)", "runner/bench.py", ("step",), True),
    ("plant.step (library)", "plant/", ("step",), True),
    ("plant.outputs (library)", "plant/", ("outputs",), True),
    ("controller.step (library)", "controller/", ("step",), True),
    ("  Measurement/Reference checks (api.py)", "controller/api.py", ("__post_init__",), True),
    ("reference evaluate (library)", "controller/reference.py", ("evaluate",), True),
    ("current step (library)", "plant/current.py", ("step",), True),
    ("master loop, own time (Master._loop)", "runner/master.py", ("_loop",), False),
    ("bench loop, own time (MonolithicLoop.loop)", "runner/bench.py", ("loop",), False),
)


def profile_breakdown(fn) -> tuple[list[tuple[str, float]], float, pstats.Stats]:
    """Run ``fn`` under cProfile: (label, seconds) for PROFILE_KEYS, total own time, stats.

    Figures are cumulative (the function and what it calls) except the loops'
    own time. ``controller.step`` counts the controllers' step methods only
    (controller/reference.py's are the reference's).
    """
    pr = cProfile.Profile()
    pr.enable()
    fn()
    pr.disable()
    st = pstats.Stats(pr)
    sums = {k[0]: 0.0 for k in PROFILE_KEYS}
    total = 0.0
    for (file, _line, func), (_cc, _nc, tt, ct, _callers) in st.stats.items():
        total += tt
        file = file.replace(os.sep, "/")
        for label, part, funcs, cumulative in PROFILE_KEYS:
            if part in file and func in funcs:
                if label.startswith("controller.step") and file.endswith("reference.py"):
                    continue
                if label.startswith("plant.step") and file.endswith("current.py"):
                    continue
                sums[label] += ct if cumulative else tt
    return [(k, v) for k, v in sums.items() if v > 0], total, st


def top_functions(st: pstats.Stats, n: int = 12) -> list[tuple[str, float, int]]:
    """(file:function, own seconds, calls) of the ``n`` functions with most own time."""
    rows = []
    for (file, line, func), (_cc, nc, tt, _ct, _callers) in st.stats.items():
        parts = file.replace(os.sep, "/").split("/")
        short = "/".join(parts[-2:]) if len(parts) > 1 else file
        rows.append((f"{short}:{line}({func})", tt, nc))
    rows.sort(key=lambda r: -r[1])
    return rows[:n]


# --------------------------------------------------------------------------
# the command


def machine() -> str:
    model = "unknown CPU"
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    return f"{os.cpu_count()} cores, {model}, Python {platform.python_version()}, {load_text()}"


def load_text() -> str:
    try:
        one, five, fifteen = os.getloadavg()
        return f"load average {one:.2f} {five:.2f} {fifteen:.2f} (1, 5, 15 min)"
    except OSError:
        return "load average unknown"


def _verdict(ok: bool) -> str:
    return "PASS" if ok else "MISS"


def _row(t: Timing, base: Timing | None) -> str:
    ratio = f"{t.wall / base.wall:6.2f}" if base is not None else "     -"
    return (f"  {t.label:18s} {t.wall:8.3f} s {t.cpu:8.3f} s {t.wall_per_sim_s * 1e3:9.2f} ms "
            f"{t.rtf:8.1f}x {ratio}   init {t.init:.2f} s")


def bench_scenario(name: str, fmu_dir: str | Path, what: set[str], stop: float,
                   fmus: FmuSet, work: Path, out=print,
                   native_dir: str | Path | None = None) -> dict[str, Any]:
    """Every selected measurement for one scenario; prints as it goes, returns the figures.

    ``fmu_dir`` holds the python kind (the monolithic loop runs the code bundled in it);
    ``native_dir``, if given, the native kind, timed as (b') and (c') beside (b) and (c).
    """
    sc = load(name, fmu_dir, stop)
    n_comp, n = len(sc.components), sc.simulation.n_steps
    figs: dict[str, Any] = {"scenario": name, "stop": stop, "steps": n, "components": n_comp}
    out(f"\n== {name}: {stop:g} s at {sc.simulation.step:g} s ({n} steps), {n_comp} components")
    if "compare" in what:
        # best of REPEATS (by CPU time) for (a) and (b): single runs move by 5-20 % here
        a = min((time_monolithic(sc, fmus) for _ in range(REPEATS)), key=lambda t: t.cpu)
        b = min((time_master(sc, fmus) for _ in range(REPEATS)), key=lambda t: t.cpu)
        same, diff = same_trajectories(a.result, b.result)
        c = None
        if "libcosim" in what:
            try:
                c = time_libcosim(sc, work, compare=b.result)
            except Exception as e:  # an optional host: report it, keep the other figures
                out(f"  (c) libcosim: not run ({type(e).__name__}: {e})")
        bn = cn = None
        if native_dir is not None:
            sc_n = load(name, native_dir, stop)
            bn = min((time_master(sc_n, fmus) for _ in range(REPEATS)), key=lambda t: t.cpu)
            bn.label = "(b') master+native"
            if "libcosim" in what:
                try:
                    cn = time_libcosim(sc_n, work, compare=b.result)
                    cn.label = "(c') libcosim+native"
                except Exception as e:
                    out(f"  (c') libcosim on the native kind: not run ({type(e).__name__}: {e})")
        out(f"  (a), (b), (b'): the best of {REPEATS} runs by CPU time; (c), (c'): one run")
        out(f"  {'':18s} {'loop wall':>10s} {'loop CPU':>10s} {'per sim s':>12s} "
            f"{'RT factor':>9s} {'/ (a)':>6s}")
        for t in (a, b, c, bn, cn):
            if t is not None:
                out(_row(t, a))
        fmi_us = (b.wall - a.wall) / (n_comp * n) * 1e6
        fmi_cpu_us = (b.cpu - a.cpu) / (n_comp * n) * 1e6
        out(f"  (a) vs (b) trajectories: {'bit for bit' if same else 'DIFFER'} "
            f"(max |a - b| = {diff:.3g} over {a.result.n_rows} rows x "
            f"{len(a.result.columns)} columns)")
        if c is not None and "max_diff_vs_master" in c.extra:
            out(f"  (c) vs (b): max |c - b| = {c.extra['max_diff_vs_master']:.3g} on "
                f"{', '.join(c.extra['compared'])}")
        out(f"  FMI overhead ((b) - (a)) per component per step: {fmi_us:.1f} us wall, "
            f"{fmi_cpu_us:.1f} us CPU")
        ex = b.extra["exchange_us"]
        a_step = a.cpu / n * 1e6
        out(f"  of it, fmi2SetReal + fmi2GetReal alone (every component, no step): {ex:.1f} us "
            f"per step, CPU; (a) plus only that would be {(a_step + ex) / a_step:.2f} x (a)")
        ratio, cpu_ratio = b.wall / a.wall, b.cpu / a.cpu
        out(f"  target (b)/(a) <= {TARGET_RATIO}: wall {ratio:.2f} "
            f"{_verdict(ratio <= TARGET_RATIO)}, CPU {cpu_ratio:.2f} "
            f"{_verdict(cpu_ratio <= TARGET_RATIO)}")
        if name in TARGET_WALL and math.isclose(stop, BENCH_STOP):
            tw = TARGET_WALL[name]
            out(f"  target (b) 100 s in <= {tw} s: wall {b.wall:.2f} s {_verdict(b.wall <= tw)}, "
                f"CPU {b.cpu:.2f} s {_verdict(b.cpu <= tw)}")
        if bn is not None:
            same_n, diff_n = same_trajectories(b.result, bn.result)
            r_master, r_master_cpu = b.wall / bn.wall, b.cpu / bn.cpu
            out(f"  (b') native vs (b) python trajectories: max |b' - b| = {diff_n:.3g}")
            out(f"  native kind through the fmpy master, (b) / (b'): wall {r_master:.1f} x, CPU "
                f"{r_master_cpu:.1f} x (target >= {TARGET_NATIVE_MASTER:g}: "
                f"{_verdict(r_master_cpu >= TARGET_NATIVE_MASTER)} on CPU)")
            own = null_overhead_cpu(sc_n)
            per = bn.cpu / (n_comp * n) * 1e6
            out(f"  where (b')'s time goes, per component per step (CPU): {per:.2f} us in all, of "
                f"it the master's own loop (null components) {own:.2f} us, "
                f"{max(per - own, 0.0):.2f} us in fmpy's ctypes calls and the C models")
            figs.update(bn_wall=bn.wall, bn_cpu=bn.cpu, native_vs_python=r_master_cpu,
                        native_max_diff=diff_n, native_us=per, master_own_us=own)
            if cn is not None:
                r_cosim, r_cosim_cpu = b.wall / cn.wall, b.cpu / cn.cpu
                out(f"  native kind in libcosim, (b) / (c'): wall {r_cosim:.1f} x, CPU "
                    f"{r_cosim_cpu:.1f} x (target >= {TARGET_NATIVE_LIBCOSIM:g}: "
                    f"{_verdict(r_cosim_cpu >= TARGET_NATIVE_LIBCOSIM)} on CPU); libcosim's own "
                    f"cost per step (CPU): {cn.cpu / n * 1e6:.1f} us for {n_comp} components, "
                    f"against {bn.cpu / n * 1e6:.1f} us through the fmpy master")
                figs["libcosim_native_vs_python"] = r_cosim_cpu
        figs.update(a_wall=a.wall, a_cpu=a.cpu, b_wall=b.wall, b_cpu=b.cpu,
                    c_wall=None if c is None else c.wall, ratio=ratio, cpu_ratio=cpu_ratio,
                    fmi_us=fmi_us, fmi_cpu_us=fmi_cpu_us, bit_for_bit=same, max_diff=diff,
                    exchange_us=ex)
    if "overhead" in what:
        o = measure_overhead(sc)
        us, cpu_us = o["us_per_component_step"], null_overhead_cpu(sc)
        out(f"  master's own overhead (null components, best of 3), per component per step: "
            f"wall {us:.2f} us {_verdict(us <= TARGET_MASTER_US)}, CPU {cpu_us:.2f} us "
            f"{_verdict(cpu_us <= TARGET_MASTER_US)} (target <= {TARGET_MASTER_US:g} us)")
        figs["master_us"], figs["master_cpu_us"] = us, cpu_us
    if "growth" in what:
        stops = [s for s in GROWTH_STOPS if s <= stop] or [stop / 4, stop / 2, stop]
        if len(stops) < 3:
            stops = [stop / 4, stop / 2, stop]
        rows = []
        for s in stops:
            sc_s = load(name, fmu_dir, s)
            ta = min((time_monolithic(sc_s, fmus) for _ in range(REPEATS)),
                     key=lambda t: t.cpu)
            tb = min((time_master(sc_s, fmus) for _ in range(REPEATS)), key=lambda t: t.cpu)
            rows.append((s, ta, tb))
        out(f"  growth with simulated time (loop CPU s, best of {REPEATS}; wall in brackets):")
        for s, ta, tb in rows:
            out(f"    {s:7g} s: (a) {ta.cpu:7.3f} [{ta.wall:7.3f}]   (b) {tb.cpu:7.3f} "
                f"[{tb.wall:7.3f}]")
        for lab, idx in (("(a)", 1), ("(b)", 2)):
            (s0, *r0), (s1, *r1), (s2, *r2) = rows
            slope1 = (r1[idx - 1].cpu - r0[idx - 1].cpu) / (s1 - s0)
            slope2 = (r2[idx - 1].cpu - r1[idx - 1].cpu) / (s2 - s1)
            sr = slope2 / slope1 if slope1 > 0 else math.inf
            out(f"    {lab} slope {s1:g}-{s2:g} s / slope {s0:g}-{s1:g} s = {sr:.2f} "
                f"(linear: 1; {_verdict(0.75 <= sr <= 1.33)} within 0.75-1.33)")
            figs[f"slope_ratio_{lab}"] = sr
    if "memory" in what:
        half = load(name, fmu_dir, stop / 2)
        for lab, make in (("(a)", lambda s: (lambda: MonolithicLoop(s, fmus).run())),
                          ("(b)", lambda s: (lambda: _master_run(s, fmus)))):
            res = []
            for s in (half, sc):
                cols = len(s.binding.outputs)
                rows_ = s.simulation.n_steps // s.outputs.every + 1
                res.append(peak_memory(make(s), 8 * (rows_ * cols + rows_)))
            growth = res[1]["beyond_storage_mb"] - res[0]["beyond_storage_mb"]
            out(f"  memory {lab}: tracemalloc peak {res[0]['peak_mb']:.2f} MB ({stop / 2:g} s), "
                f"{res[1]['peak_mb']:.2f} MB ({stop:g} s); result storage "
                f"{res[1]['storage_mb']:.2f} MB; beyond storage {res[0]['beyond_storage_mb']:.2f}"
                f" -> {res[1]['beyond_storage_mb']:.2f} MB (growth {growth:+.3f} MB: "
                f"{_verdict(abs(growth) < 0.5)} flat within 0.5 MB)")
            figs[f"mem_{lab}"] = res
    if "profile" in what:
        for lab, prepare in (("(a) monolithic", lambda: _prepared_monolithic(sc, fmus)),
                             ("(b) master+FMUs", lambda: _prepared_master(sc, fmus))):
            loop, done = prepare()
            try:
                rows, total, st = profile_breakdown(loop)
            finally:
                done()
            out(f"  profile {lab}, stepping loop only (cProfile: it inflates every call; "
                f"read the shares), us per step: total {total / n * 1e6:.0f}")
            for label, v in rows:
                out(f"    {label:48s} {v / n * 1e6:8.1f} us {100 * v / total:5.1f} %")
            out("    most own time:")
            for f, tt, nc in top_functions(st, 10):
                out(f"      {tt / n * 1e6:7.1f} us/step {nc / n:5.1f} calls/step  {f}")
    return figs


def _prepared_monolithic(sc: Scenario, fmus: FmuSet):
    loop = MonolithicLoop(sc, fmus)
    loop.initialize()
    return loop.loop, lambda: None


def _prepared_master(sc: Scenario, fmus: FmuSet):
    m, _ = master_for(sc, fmus=fmus)
    m.initialize()
    return m._loop, m._shutdown


def _master_run(sc: Scenario, fmus: FmuSet) -> None:
    m, _ = master_for(sc, fmus=fmus)
    m.initialize()
    try:
        m._loop()
    finally:
        m._shutdown()


def _bench_dirs(args) -> tuple[Path, Path | None]:
    """(python-kind folder, native-kind folder or None) for the bench.

    ``--fmu-dir`` names the python kind's folder (the monolithic loop runs the code bundled
    in those FMUs); the native kind comes from the FMU cache. ``--fmu-kind python`` leaves the
    native kind out.
    """
    from remus_cosim.fmus.build import MODELS, available_models
    from remus_cosim.fmus.kinds import cached_fmus

    def say(line: str) -> None:
        print(line, file=sys.stderr)

    models = [m for m in MODELS if m in available_models()]
    given = getattr(args, "fmu_dir", None)
    fmu_dir = Path(given) if given else cached_fmus(models, say=say, kind="python")
    if getattr(args, "fmu_kind", None) == "python":
        return fmu_dir, None
    return fmu_dir, cached_fmus(models, say=say, kind="native")


def _parse_what(items: list[str] | None) -> tuple[set[str], dict[str, str]]:
    """``--what`` words, and ``key=value`` settings (stop=, scenarios=a,b)."""
    what: set[str] = set()
    opts: dict[str, str] = {}
    for it in items or []:
        if "=" in it:
            k, v = it.split("=", 1)
            if k not in ("stop", "scenarios"):
                raise BenchError(f"--what {it!r}: unknown setting {k!r}; allowed: stop=SECONDS, "
                                 "scenarios=NAME[,NAME]")
            opts[k] = v
        elif it == "all":
            what |= set(WHAT)
        elif it in WHAT:
            what.add(it)
        else:
            raise BenchError(f"--what {it!r}: allowed {', '.join(WHAT)}, all, stop=SECONDS, "
                             "scenarios=NAME[,NAME]")
    if "libcosim" in what:  # (c) is shown beside (a) and (b)
        what.add("compare")
    return what or set(DEFAULT_WHAT), opts


def cli_bench(args) -> int:
    """``remus-cosim bench [--fmu-dir DIR] [--what compare libcosim overhead growth memory
    profile all] [--stop 100] [--scenarios paper_steering,remus6dof_depth_heading]``.

    ``stop=`` and ``scenarios=`` words inside ``--what`` are still read (older spelling).
    """
    try:
        what, opts = _parse_what(getattr(args, "what", None))
        stop = getattr(args, "stop", None)
        stop = float(opts.get("stop", BENCH_STOP) if stop is None else stop)
        if not (stop > 0 and math.isfinite(stop)):
            raise BenchError(f"stop={stop!r}: must be a positive number of seconds")
    except (BenchError, ValueError) as e:
        print(f"remus-cosim bench: {e}", file=sys.stderr)
        return 2
    names = (getattr(args, "scenarios", None) or opts.get("scenarios", ",".join(BENCH_SCENARIOS))
             ).split(",")
    fmu_dir, native_dir = _bench_dirs(args)
    print(f"remus-cosim bench on {machine()}")
    print("  other jobs on this machine slow the wall-clock figures; loop CPU is this "
          "process's own time; ratios come from one run")
    fmus = FmuSet()
    status = 0
    if "campaign" in what:  # a campaign bench of its own (runner/campaign_bench.py)
        from .campaign_bench import bench_campaign

        bench_campaign(fmu_dir, stop=stop, native_dir=native_dir)
        what = what - {"campaign"}
        if not what:
            names = []
    with tempfile.TemporaryDirectory(prefix="remus-bench-") as work:
        for name in names:
            try:
                bench_scenario(name, fmu_dir, what, stop, fmus, Path(work),
                               native_dir=native_dir)
            except Exception as e:
                from remus_cosim.scenarios.schema import ScenarioError

                if isinstance(e, ScenarioError | BenchError):
                    print(f"remus-cosim bench: {name}: {e}", file=sys.stderr)
                    status = 2
                else:
                    raise
    fmus.close()
    print(f"\n(at the end: {load_text()})")
    return status
