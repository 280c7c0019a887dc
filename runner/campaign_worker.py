"""What runs on a campaign worker: FMUs loaded once, instances reused, one run per call.

A worker process holds one :class:`WorkerState` per campaign: the FMUs are
extracted once (the FmuSet cache), every component of every variant is
instantiated once and later runs start with fmi2Reset (the slaves' own
constructors run again, so a run on a reused instance equals a run on a
fresh one, bit for bit; tests/runner/test_campaign.py checks it). An
instance that ended in fmi2Error or fmi2Fatal is released and replaced.

:func:`run_pair` returns a plain dict (picklable, JSON-able): the run's
factor values, status, reason, metrics, decimated traces, wall time.
"""

from __future__ import annotations

import io
import math
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from .campaign_spec import CampaignPlan, VariantPlan
from .master import FmuSet, FmuSlave, Master, Observer, fmu_slave

STATUSES = ("completed", "failed", "timeout", "error", "crashed")


class _Deadline(Observer):
    """Stops a run at the next step boundary once its wall-clock limit has passed."""

    def __init__(self, limit_s: float, every: int):
        self.limit, self.every = limit_s, max(1, every)
        self.fired = False
        self._t0 = time.perf_counter()

    def stepped(self, master, k, t):
        if time.perf_counter() - self._t0 > self.limit:
            self.fired = True
            master._interrupted = True  # the master's own stop flag: ends as "interrupted"


def metric_value(metrics: dict, name: str) -> float:
    """``kind.name.field`` (or ``kind.field``: propulsion.energy_proxy) out of
    compute_metrics' nested dict (names may hold dots)."""
    kind, rest = name.split(".", 1)
    if kind == "propulsion":
        v = metrics.get(kind, {}).get(rest)
    else:
        item, fld = rest.rsplit(".", 1)
        v = metrics.get(kind, {}).get(item, {}).get(fld)
    return math.nan if v is None else float(v)


class WorkerState:
    """One campaign's FMUs and instances inside one worker process."""

    def __init__(self, plan: CampaignPlan, fmu_files: dict[str, str]):
        self.plan = plan
        self.fmu_files = fmu_files  # FMU file name -> local path
        self.fmuset = FmuSet()
        self._slaves: dict[int, dict[str, FmuSlave]] = {}
        self._function = None
        if plan.function is not None:
            import importlib

            mod, _, fn = plan.function.partition(":")
            self._function = getattr(importlib.import_module(mod), fn)

    def slaves(self, vi: int) -> list[FmuSlave]:
        v = self.plan.variants[vi]
        have = self._slaves.setdefault(vi, {})
        out = []
        for comp in v.interfaces:
            s = have.get(comp)
            if s is None or s.state not in ("loaded", "instantiated", "initialized",
                                            "terminated"):
                if s is not None:
                    s.release()
                path = Path(self.fmu_files[v.fmus[comp]])
                s = fmu_slave(comp, path, v.interfaces[comp], self.fmuset.unzip(path), reuse=True)
                have[comp] = s
            out.append(s)
        return out

    def close(self) -> None:
        for group in self._slaves.values():
            for s in group.values():
                s.release()
        self._slaves.clear()
        self.fmuset.close()

    # ------------------------------------------------------------------ one run
    def _starts(self, v: VariantPlan, run: int, vi: int) -> dict[str, dict[str, Any]]:
        starts = {c: dict(d) for c, d in v.starts.items()}
        for j, f in enumerate(self.plan.factors):
            if not f.applies_to(vi):
                continue  # a coefficient this variant's FMU does not have
            x = float(self.plan.design[run, j])
            nominal = f.nominal_in(vi)
            for k, n in enumerate(f.variables):
                value: Any = x * nominal[k] if nominal is not None else x
                if f.vtype == "Integer":
                    value = int(round(value))
                elif f.vtype == "Boolean":
                    value = bool(value)
                starts.setdefault(f.component, {})[n] = value
        return starts

    def run_pair(self, run: int, vi: int, keep_result: bool = False) -> dict:
        plan = self.plan
        t0 = time.perf_counter()
        row: dict[str, Any] = {"run": run, "variant": vi, "status": "completed", "reason": "",
                               "metrics": [math.nan] * len(plan.metric_names),
                               "trace": None}
        try:
            if self._function is not None:
                self._run_function(run, row)
            else:
                self._run_scenario(run, vi, row, keep_result)
        except KeyboardInterrupt:
            raise  # not done: the client redoes it or stops
        except BaseException as e:  # noqa: BLE001 - the campaign goes on (a function that
            # calls exit() included); the row says what happened
            row["status"], row["reason"] = "error", f"{type(e).__name__}: {e}"
        row["wall_s"] = time.perf_counter() - t0
        return row

    def _run_function(self, run: int, row: dict) -> None:
        values = self._function(**{f.name: float(self.plan.design[run, j])
                                   for j, f in enumerate(self.plan.factors)})
        row["metrics"] = [float(values[m]) for m in self.plan.metric_names]

    def _run_scenario(self, run: int, vi: int, row: dict, keep_result: bool) -> None:
        plan = self.plan
        v = plan.variants[vi]
        slaves = self.slaves(vi)
        observers = []
        deadline = None
        n_steps = int(round((v.stop - v.start) / v.step))
        if plan.campaign.timeout is not None:
            deadline = _Deadline(plan.campaign.timeout, every=max(1, n_steps // 1000))
            observers.append(deadline)
        master = Master(slaves, v.connections, start=v.start, stop=v.stop, step=v.step,
                        algorithm=v.algorithm, step_multiples=v.step_multiples,
                        starts=self._starts(v, run, vi), events=v.events, outputs=v.outputs,
                        observers=observers, log_stream=io.StringIO())
        result = master.run()
        if result.status == "interrupted" and deadline is not None and deadline.fired:
            row["status"] = "timeout"
            row["reason"] = (f"wall-clock limit {plan.campaign.timeout:g} s reached at "
                             f"t = {result.t_end:.6g} s")
        elif result.status == "interrupted":
            raise KeyboardInterrupt  # a worker stopped by a signal: this run is not done
        elif result.status != "completed":
            # the FMU's own words (its log) say why; the master's message says where
            said = [ln for ln in result.log if not ln.startswith("[ok]")][-2:]
            row["status"] = "failed"
            row["reason"] = "; ".join([result.message, *said])
        if result.n_rows > 1 and row["status"] == "completed":
            from remus_cosim.analysis.metrics import compute_metrics

            shim = SimpleNamespace(metrics=v.metrics, reference_result=None, source=None)
            m = compute_metrics(shim, result)
            row["metrics"] = [metric_value(m, name) for name in plan.metric_names]
        row["trace"] = self._trace(result, v.metrics)
        if keep_result:
            row["result"] = {"columns": list(result.columns),
                             "table": np.column_stack([result.times, result.values]).tolist()}

    def _trace(self, result, metrics) -> dict | None:
        plan = self.plan
        if not plan.trace_signals or result.n_rows == 0:
            return None
        idx = np.arange(0, result.n_rows, plan.trace_every_steps)
        out = {"t": result.times[idx].tolist()}
        derived = self._derived(result, idx, metrics)
        for s in plan.trace_signals:
            out[s] = derived[s] if s in derived else result.column(s)[idx].tolist()
        return out

    def _derived(self, result, idx, m) -> dict[str, list[float]]:
        """The error and cross-track signals as analysis.metrics defines them."""
        from remus_cosim.analysis.metrics import cross_track, error_signal, path_cross_track

        col, t = result.column, result.times
        out = {}
        for e in m.errors:
            if f"error.{e.name}" in self.plan.trace_signals:
                desired = [col(d) if isinstance(d, str) else np.full_like(t, d)
                           for d in e.desired]
                err = error_signal([col(a) for a in e.actual], desired, e.angle)
                out[f"error.{e.name}"] = err[idx].tolist()
        for c in m.circles:
            if f"cross_track.{c.name}" in self.plan.trace_signals:
                ct = cross_track(col(c.x), col(c.y), c.centre, c.radius)
                out[f"cross_track.{c.name}"] = ct[idx].tolist()
        for p in m.paths:
            if f"cross_track.{p.name}" in self.plan.trace_signals:
                ct = path_cross_track(None, p, col)  # waypoints resolved in the plan
                out[f"cross_track.{p.name}"] = ct[idx].tolist()
        return out


# ------------------------------------------------------------------ process-level state
_STATES: dict[str, WorkerState] = {}


def install(key: str, plan: CampaignPlan, fmu_files: dict[str, str]) -> None:
    """Make this process ready for a campaign (the local pool's initializer, Dask's plugin)."""
    if key not in _STATES:
        _STATES[key] = WorkerState(plan, fmu_files)


def run_pairs(key: str, pairs: list[tuple[int, int]], keep_result: bool = False) -> list[dict]:
    """Run (run, variant) pairs on this process's state for campaign ``key``."""
    state = _STATES.get(key)
    if state is None:
        raise RuntimeError(f"campaign {key} is not installed on this worker")
    return [state.run_pair(r, v, keep_result) for r, v in pairs]


def uninstall(key: str) -> None:
    state = _STATES.pop(key, None)
    if state is not None:
        state.close()
