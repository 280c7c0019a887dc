"""Run an exported system in other FMI hosts, each in its own process.

Every host runs in a subprocess and is judged by the file it leaves
(``.npz`` for the Python APIs, the host's own CSV for the ``ecos`` command
line): pythonfmu FMUs that import numpy may crash a C/C++ host at process
exit (pythonfmu issue #228), and such a crash must not take pytest with it
or hide behind a good exit status.

Results are ``{"comp.var": array}`` indexed by step number ``k`` (time
``t0 + k h``), ``k = 0..n``. libcosim samples a component with a step
multiple m at its own steps only (0, m, 2m, ...): NaN in between. Its step 0
(the values after initialisation) is read from libcosimc directly, because
libcosimpy's wrapper drops it (``_libcosim_samples``, docs/interop.md).

Used as a script by the tests: ``python interop_hosts.py HOST SYSTEM N OUT.npz VAR...``
with HOST one of ``libcosim-osp``, ``libcosim-ssp``, ``ecospy``, ``reference``.
"""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve()
TIMEOUT = 240  # s, per host run


# ---------------------------------------------------------------------------
# the hosts (run inside the child process)


def _libcosim_samples(obs, idx: int, ref: int, n: int):
    """Real samples of steps 0..n from libcosim's time-series observer.

    libcosimpy's ``time_series_real_samples`` trims its arrays by counting the
    zeros among the step numbers, so it drops step 0 (and, from step 0, the
    last sample too). This calls the same libcosimc function and keeps the
    number of samples the function returns.
    """
    from ctypes import POINTER, c_double, c_int, c_int64, c_size_t, c_uint32

    from libcosimpy._internal import libcosimc, wrap_function
    from libcosimpy.CosimObserver import CosimObserver

    m = n + 1
    get = wrap_function(lib=libcosimc(), funcname="cosim_observer_slave_get_real_samples",
                        argtypes=[POINTER(CosimObserver), c_int, c_uint32, c_int64, c_size_t,
                                  c_double * m, c_int64 * m, c_int64 * m], restype=c_int64)
    values, steps, times = (c_double * m)(), (c_int64 * m)(), (c_int64 * m)()
    count = get(obs.ptr(), idx, ref, 0, m, values, steps, times)
    if count < 0:
        raise RuntimeError(f"libcosim: no samples for slave {idx}, reference {ref}")
    return times[:count], steps[:count], values[:count]


def _libcosim(path: str, n: int, names: list[str], osp: bool) -> dict[str, np.ndarray]:
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    ex = (CosimExecution.from_osp_config_file(path) if osp
          else CosimExecution.from_ssp_file(path))
    # the default time-series buffer keeps the last 10000 samples only
    obs = CosimObserver.create_time_series(buffer_size=n + 2)
    ex.add_observer(obs)
    refs = {}
    for info in ex.slave_infos():
        comp = info.name.decode()
        idx = ex.slave_index_from_instance_name(comp)
        for v in ex.slave_variables(idx):
            refs[f"{comp}.{v.name.decode()}"] = (idx, v.reference)
    for name in names:
        obs.start_time_series(*refs[name], CosimVariableType.REAL)
    if not ex.step(n):
        raise RuntimeError(f"libcosim failed: {ex.status()}")
    out = {"_t_ns": np.full(n + 1, -1, dtype=np.int64)}
    for name in names:
        t, steps, v = _libcosim_samples(obs, *refs[name], n)
        steps = np.asarray(steps, dtype=np.int64)
        # a component with a step multiple m is sampled at its own steps 0, m, 2m, ...
        if len(steps) == 0 or steps[0] != 0 or steps[-1] != n or np.any(np.diff(steps) <= 0):
            raise RuntimeError(f"libcosim {name}: steps {steps[:3]}..{steps[-3:]}, not 0..{n}")
        arr = np.full(n + 1, np.nan)
        arr[steps] = v
        out[name] = arr
        out["_t_ns"][steps] = t
    return out


def _ecospy(path: str, n: int, names: list[str]) -> dict[str, np.ndarray]:
    from ecospy import EcosLib, EcosSimulation

    EcosLib.set_log_level("warn")
    h = float(os.environ["INTEROP_STEP"])
    sim = EcosSimulation(ssp_path=path, step_size=h)
    rows, times = [], []
    try:
        sim.init(start_time=float(os.environ.get("INTEROP_START", "0")), parameter_set="default")
        get = [(c, v) for c, v in (name.split(".", 1) for name in names)]
        rows.append([sim.get_real(f"{c}::{v}") for c, v in get])
        times.append(sim.get_time())
        for _ in range(n):
            times.append(sim.step(1))
            rows.append([sim.get_real(f"{c}::{v}") for c, v in get])
        sim.terminate()
    finally:
        sim.free()
    arr = np.array(rows)
    out = {name: arr[:, i] for i, name in enumerate(names)}
    out["_t"] = np.array(times)
    return out


def _omsimulator_api(path: str, n: int, names: list[str]) -> dict[str, np.ndarray]:
    """OMSimulator's Python API (oms3): ``simulate`` with a CSV result file, read back.

    The API does not read the step size the SSP carries: ``setFixedStepSize`` gives it.
    Not ``stepUntil`` once per step: its clock adds h each step, so after ten steps of
    0.01 it stands at 0.09999999999999999 and ``stepUntil(0.1)`` takes one step too many.
    """
    from OMSimulator import SSP

    h, t0 = float(os.environ["INTEROP_STEP"]), float(os.environ.get("INTEROP_START", "0"))
    result = Path(os.environ["INTEROP_RESULT"])
    ssp = SSP(path)
    im = ssp.instantiate()
    im.setFixedStepSize(h)
    im.setStartTime(t0)
    im.setStopTime(t0 + n * h)
    im.setResultFile(str(result))
    im.initialize()
    im.simulate()
    im.terminate()
    im.delete()
    return read_omsimulator_csv(result, n, h, t0)


def read_omsimulator_csv(path: Path, n: int, h: float, t0: float = 0.0) -> dict[str, np.ndarray]:
    """OMSimulator's CSV result -> ``{"comp.var": array}`` at steps 0..n, and ``_t``.

    Its columns are ``system.comp.var`` (Python API) or ``system.system.comp.var`` (command
    line: the model and its root system both carry the SSD's system name); the project's
    variable names have no dot. It writes a row at every communication time, and a second one at
    the same time after the connections were transferred; outputs are equal in both, the
    first is kept. Times are mapped to the step k = round((t - t0) / h).
    """
    with open(path, newline="") as f:
        rows = list(csv.reader(f, skipinitialspace=True))
    header, body = rows[0], [r for r in rows[1:] if r]
    t = np.array([float(r[0]) for r in body])
    k = np.rint((t - t0) / h).astype(int)
    first = np.flatnonzero(np.r_[True, np.diff(k) != 0])
    if not np.array_equal(k[first], np.arange(n + 1)):
        raise RuntimeError(f"OMSimulator {path.name}: steps {k[first][:5]}..., not 0..{n}")
    out = {"_t": t[first]}
    for i, col in enumerate(header[1:], start=1):
        name = ".".join(col.split(".")[-2:])
        out[name] = np.array([float(body[j][i]) for j in first])
    return out


def reference_jacobi(fmus: dict[str, str], starts: dict[str, dict], connections, h: float,
                     n: int, names: list[str], t0: float = 0.0) -> dict[str, np.ndarray]:
    """An independent 40-line Jacobi master on fmpy: the oracle the hosts are held to.

    FMI 2.0 start-up order; start values before initialisation; connections
    applied in initialisation mode (as often as there are FMUs, so chains
    settle) and before every step (outputs of step k feed step k+1); time
    ``t0 + k h`` from the step counter.
    """
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    inst, vrs, dirs = {}, {}, []
    try:
        for comp, path in fmus.items():
            md = read_model_description(path, validate=False)
            d = extract(path)
            dirs.append(d)
            s = FMU2Slave(guid=md.guid, unzipDirectory=d, instanceName=comp,
                          modelIdentifier=md.coSimulation.modelIdentifier)
            s.instantiate()
            inst[comp] = s
            vrs[comp] = {v.name: (v.valueReference, v.type) for v in md.modelVariables}
            s.setupExperiment(startTime=t0)
        for comp, values in starts.items():
            for var, value in values.items():
                vr, typ = vrs[comp][var]
                setter = {"Real": inst[comp].setReal, "Integer": inst[comp].setInteger,
                          "Enumeration": inst[comp].setInteger,
                          "Boolean": inst[comp].setBoolean, "String": inst[comp].setString}[typ]
                setter([vr], [value])
        for s in inst.values():
            s.enterInitializationMode()

        def transfer():
            for a, va, b, vb in connections:
                inst[b].setReal([vrs[b][vb][0]], inst[a].getReal([vrs[a][va][0]]))

        for _ in inst:
            transfer()
        for s in inst.values():
            s.exitInitializationMode()
        get = [(inst[c], vrs[c][v][0]) for c, v in (name.split(".", 1) for name in names)]
        rows = [[s.getReal([vr])[0] for s, vr in get]]
        for k in range(n):
            transfer()
            for s in inst.values():
                s.doStep(currentCommunicationPoint=t0 + k * h, communicationStepSize=h)
            rows.append([s.getReal([vr])[0] for s, vr in get])
        for s in inst.values():
            s.terminate()
    finally:
        for s in inst.values():
            s.freeInstance()
        for d in dirs:
            shutil.rmtree(d, ignore_errors=True)
    arr = np.array(rows)
    return {name: arr[:, i] for i, name in enumerate(names)}


# ---------------------------------------------------------------------------
# the parent side


def _child(host: str, system: Path, n: int, names: list[str], tmp: Path,
           env: dict[str, str] | None = None, replace_env: bool = False
           ) -> dict[str, np.ndarray]:
    out = tmp / f"{host}.npz"
    proc = subprocess.run([sys.executable, str(HERE), host, str(system), str(n), str(out), *names],
                          capture_output=True, text=True, timeout=TIMEOUT,
                          env=dict(env or {}) if replace_env else {**os.environ, **(env or {})})
    if not out.exists():
        raise AssertionError(f"{host} wrote no result (status {proc.returncode}):\n"
                             f"{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    with np.load(out) as data:
        result = {k: data[k] for k in data.files}
    result["_status"] = proc.returncode
    result["_stderr"] = proc.stderr
    return result


def run_libcosim(system: Path, n: int, names: list[str], tmp: Path, osp: bool):
    """libcosim on an OspSystemStructure.xml (``osp=True``) or an .ssp / SSP folder."""
    return _child("libcosim-osp" if osp else "libcosim-ssp", system, n, names, tmp)


def run_ecospy(ssp: Path, n: int, names: list[str], tmp: Path, step: float, start: float = 0.0):
    return _child("ecospy", ssp, n, names, tmp,
                  env={"INTEROP_STEP": repr(step), "INTEROP_START": repr(start)})


def omsimulator_root() -> Path | None:
    """The unpacked OMSimulator install folder named by REMUS_OMSIMULATOR, or None."""
    root = os.environ.get("REMUS_OMSIMULATOR")
    return Path(root) if root else None


def run_omsimulator_api(ssp: Path, n: int, names: list[str], tmp: Path, step: float,
                        start: float = 0.0, env: dict[str, str] | None = None):
    """OMSimulator's Python API in a child process (its package from REMUS_OMSIMULATOR)."""
    root = omsimulator_root()
    pkg = str(root / "lib" / "x86_64-linux-gnu")
    base = dict(env if env is not None else os.environ)
    path = os.pathsep.join(p for p in (pkg, base.get("PYTHONPATH")) if p)
    return _child("omsimulator-api", ssp, n, names, tmp,
                  env={**base, "PYTHONPATH": path, "INTEROP_STEP": repr(step),
                       "INTEROP_START": repr(start),
                       "INTEROP_RESULT": str(tmp / f"oms_api_{ssp.stem}.csv")},
                  replace_env=True)


def run_omsimulator_cli(ssp: Path, stop: float, workdir: Path, env: dict[str, str]
                        ) -> tuple[subprocess.CompletedProcess, Path]:
    """``OMSimulator FILE.ssp --stopTime=... --resultFile=...``; the process and its CSV.

    The command line takes the step from the SSD's ``oms:FixedStepMaster`` annotation but
    not the stop time from ``ssd:DefaultExperiment`` (it stops at 1 s): ``--stopTime``.
    """
    exe = omsimulator_root() / "bin" / "OMSimulator"
    workdir.mkdir(parents=True, exist_ok=True)
    result = workdir / f"{ssp.stem}_oms.csv"
    proc = subprocess.run([str(exe), str(ssp), f"--stopTime={stop!r}",
                           f"--resultFile={result}"], cwd=workdir, env=env,
                          capture_output=True, text=True, timeout=TIMEOUT)
    return proc, result


def unzip(ssp: Path, dest: Path) -> Path:
    with zipfile.ZipFile(ssp) as z:
        z.extractall(dest)
    return dest


def ecos_executable(dest: Path) -> Path:
    """The ``ecos`` command line from the ecospy wheel, copied executable into ``dest``.

    The wheel installs it without the execute bit; a copy leaves the
    installed package untouched.
    """
    import ecospy

    src = Path(ecospy.__file__).parent / "binaries" / "ecos"
    dest.mkdir(parents=True, exist_ok=True)
    exe = dest / "ecos"
    shutil.copy2(src, exe)
    exe.chmod(0o755)
    return exe


def host_env(kind: str) -> dict[str, str]:
    """The environment a C/C++ host gets for FMUs of ``kind`` (``native`` or ``python``).

    The python kind needs the interpreter preloaded (``embedded_python_env``); the native
    kind needs nothing, so its host runs with LD_PRELOAD, PYTHONHOME and PYTHONPATH removed:
    a native FMU that still needed Python would fail there.
    """
    from remus_cosim.runner.export import embedded_python_env

    if kind == "python":
        return embedded_python_env()
    return {k: v for k, v in os.environ.items()
            if k not in ("LD_PRELOAD", "PYTHONHOME", "PYTHONPATH")}


def run_ecos_cli(ssp: Path, step: float, start: float, stop: float, workdir: Path,
                 env: dict[str, str]) -> tuple[subprocess.CompletedProcess, Path]:
    """``ecos simulate`` on ``ssp`` in ``workdir``; returns the process and its CSV path.

    The stop time is given half a step late: Ecos adds the step to its time
    (t += h) and runs while ``t + h <= stop``, so with ``stop`` itself the
    rounding of the sum drops the last step (99 of 100 steps at h = 0.01).

    The copy of the ``ecos`` binary is made here unless ``workdir/bin/ecos``
    exists: a caller that runs other hosts in threads copies it first, because
    a child forked by another thread while the copy is still open for writing
    holds that descriptor until its exec, and exec of the copy then fails with
    ETXTBSY ("Text file busy"; seen once in a full run).
    """
    exe = workdir / "bin" / "ecos"
    if not exe.exists():
        exe = ecos_executable(workdir / "bin")
    cmd = [str(exe), "simulate", "--path", str(ssp), "--stepSize", repr(step),
           "--startTime", repr(start), "--stopTime", repr(stop + step / 2),
           "--parameterSet", "default", "--noParallel", "--logLevel", "warn"]
    proc = subprocess.run(cmd, cwd=workdir, env=env, capture_output=True, text=True,
                          timeout=TIMEOUT)
    return proc, workdir / f"{ssp.stem}.csv"


def read_ecos_csv(path: Path) -> dict[str, np.ndarray]:
    """Ecos' CSV: ``iterations, time, comp::var[REAL], ...`` -> ``{"comp.var": array}``."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f, skipinitialspace=True))
    header, body = rows[0], [r for r in rows[1:] if r]
    out: dict[str, np.ndarray] = {}
    for i, col in enumerate(header):
        if col == "iterations":
            out["_iterations"] = np.array([int(r[i]) for r in body])
        elif col == "time":
            out["_t"] = np.array([float(r[i]) for r in body])
        elif col.endswith("[REAL]"):
            comp, var = col[: -len("[REAL]")].split("::", 1)
            out[f"{comp}.{var}"] = np.array([float(r[i]) for r in body])
    return out


def _modules_loaded_by_fmus(scenario_file: str, fmu_dir: str, n: int) -> list[str]:
    """Top-level modules that the scenario's FMUs import when they run ``n`` steps.

    What an FMU imports is what a C host's interpreter must finalise again:
    scipy there crashes ``Py_FinalizeEx`` (see docs/interop.md).
    """
    from remus_cosim.scenarios.schema import load_scenario

    sc = load_scenario(scenario_file, fmu_dir=fmu_dir)
    before = {m.split(".")[0] for m in sys.modules}
    b, sim = sc.binding, sc.simulation
    names = [f"{c}.{v}" for c, iface in b.interfaces.items() for v in iface.names("output")
             if iface.variables[v].type == "Real"][:1]
    conns = [(c.src, c.src_var, c.dst, c.dst_var) for c in b.connections]
    reference_jacobi({c: str(p) for c, p in b.fmus.items()}, b.starts, conns, sim.step, n,
                     names, t0=sim.start)
    return sorted({m.split(".")[0] for m in sys.modules} - before)


def _main(argv: list[str]) -> int:
    host, system, n, out, *names = argv
    if host == "modules":
        np.savez(out, modules=np.array(_modules_loaded_by_fmus(system, names[0], int(n))))
        return 0
    n = int(n)
    if host == "libcosim-osp":
        result = _libcosim(system, n, names, osp=True)
    elif host == "libcosim-ssp":
        result = _libcosim(system, n, names, osp=False)
    elif host == "ecospy":
        result = _ecospy(system, n, names)
    elif host == "omsimulator-api":
        result = _omsimulator_api(system, n, names)
    else:
        raise SystemExit(f"unknown host {host!r}")
    np.savez(out, **result)
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
