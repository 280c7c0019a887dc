"""``remus-cosim bench --what campaign``: campaign throughput, per-run overhead, client memory.

Three measurements in one run, printed as ratios against the targets of
issue 10 (docs/campaigns.md, "Speed"):

1. Throughput of one campaign (remus6dof_depth_heading in a Gauss-Markov
   current, 100 s, coefficients normal(1, 0.1)) on the local pool with 1 and
   with 2 workers: runs per minute in the steady state (first to last
   finished run, so the pool's start-up is reported apart); target: 2
   workers >= 1.8 x one worker on 2 cores.
2. Per-run overhead inside a worker: everything a run costs besides the
   master's step loop (reset and start values, initialisation, metrics,
   traces), measured in this process on reused instances, as a share of the
   loop of a 100 s 6-DOF run; target <= 5 %.
3. The client's memory over a 2000-run campaign of a 1 s scenario: resident
   set size after 10 %, 50 % and 100 % of the runs; target: flat (the last
   no more than a few MB above the first).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from .campaign import run_campaign
from .campaign_spec import load_campaign
from .campaign_worker import WorkerState

_CAMPAIGN = """
schema_version = 1
description = "bench: remus6dof_depth_heading in a Gauss-Markov current"
base = "remus6dof_depth_heading_gauss_markov"
set = ["simulation.stop={stop}"]
runs = {runs}
seed = 1
sampler = "random"

[factors]
"current.speed" = {{ dist = "uniform", low = 0.0, high = 0.5 }}
"current.direction" = {{ dist = "uniform", low = 0.0, high = 6.283185307179586 }}
"current.seed" = {{ dist = "seed" }}

[[uncertainty]]
component = "plant"
coefficients = "hydrodynamic"
scale = {{ dist = "normal", mean = 1.0, std = 0.1 }}

[metrics]
collect = ["errors.depth.rms_all", "errors.heading.rms_all",
           "controls.plant.rudder_actual.total_variation_per_s"]
"""


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    import os

    return pages * os.sysconf("SC_PAGE_SIZE") / 2 ** 20


def _plan(folder: Path, fmu_dir, stop: float, runs: int):
    p = folder / f"bench_{stop:g}_{runs}.toml"
    p.write_text(_CAMPAIGN.format(stop=stop, runs=runs))
    return load_campaign(p, fmu_dir=fmu_dir)


def throughput(folder: Path, fmu_dir, workers: int, runs: int, stop: float) -> dict:
    plan = _plan(folder, fmu_dir, stop, runs)
    stamps: list[float] = []
    t0 = time.perf_counter()
    run_campaign(plan, folder / f"tp{workers}", workers=workers, report=False, progress=False,
                 on_row=lambda row: stamps.append(time.perf_counter()))
    total = time.perf_counter() - t0
    # steady state: from the first finished run to the last, per run after the first
    steady = (stamps[-1] - stamps[0]) / (len(stamps) - 1) if len(stamps) > 1 else total
    return {"workers": workers, "runs": len(stamps), "total_s": total,
            "first_s": stamps[0] - t0, "runs_per_min": 60.0 / steady,
            "runs_per_min_total": 60.0 * len(stamps) / total}


def overhead(folder: Path, fmu_dir, stop: float, repeats: int = 3) -> dict:
    """Run pairs on one WorkerState; the master's loop timed apart from the rest."""
    from . import master as master_mod

    plan = _plan(folder, fmu_dir, stop, repeats + 1)
    loop_times: list[float] = []
    original = master_mod.Master._loop

    def timed_loop(self):
        t = time.perf_counter()
        try:
            original(self)
        finally:
            loop_times.append(time.perf_counter() - t)

    state = WorkerState(plan, dict(plan.fmu_paths))
    master_mod.Master._loop = timed_loop
    try:
        state.run_pair(0, 0)  # the first run loads and instantiates: not counted
        pairs = []
        for run in range(1, repeats + 1):
            t = time.perf_counter()
            state.run_pair(run, 0)
            pairs.append((time.perf_counter() - t, loop_times[-1]))
    finally:
        master_mod.Master._loop = original
        state.close()
    best_total, best_loop = min(pairs, key=lambda p: p[0] - p[1])
    return {"loop_s": best_loop, "rest_s": best_total - best_loop,
            "share": (best_total - best_loop) / best_loop}


def client_memory(folder: Path, fmu_dir, runs: int = 2000, workers: int = 2) -> dict:
    plan = _plan(folder, fmu_dir, 1.0, runs)
    total = runs
    marks = {max(1, total // 10): None, total // 2: None, total: None}
    count = [0]

    def on_row(row):
        count[0] += 1
        if count[0] in marks:
            marks[count[0]] = _rss_mb()

    t0 = time.perf_counter()
    run_campaign(plan, folder / "memory", workers=workers, report=False, progress=False,
                 on_row=on_row)
    return {"runs": runs, "rss_mb": marks, "wall_s": time.perf_counter() - t0}


def bench_campaign(fmu_dir, out=print, runs_per_worker: int = 6, stop: float = 100.0,
                   memory_runs: int = 2000, native_dir=None) -> dict:
    """Every measurement above; prints as it goes, returns the figures.

    ``fmu_dir`` holds the python kind; with ``native_dir`` the 2-worker throughput of the
    native kind is measured too, against the python kind's.
    """
    figs: dict = {}
    with tempfile.TemporaryDirectory(prefix="remus-bench-campaign-") as tmp:
        folder = Path(tmp)
        out(f"\n== campaign: remus6dof_depth_heading_gauss_markov, {stop:g} s, 47 factors")
        tp = {}
        for w in (1, 2):
            tp[w] = throughput(folder, fmu_dir, w, runs_per_worker * 2, stop)
            out(f"  {w} worker{'s' if w > 1 else ' '}: {tp[w]['runs_per_min']:6.1f} runs/min "
                f"steady ({tp[w]['runs_per_min_total']:.1f} with start-up), first run after "
                f"{tp[w]['first_s']:.1f} s, {tp[w]['runs']} runs in {tp[w]['total_s']:.1f} s")
        ratio = tp[2]["runs_per_min"] / tp[1]["runs_per_min"]
        out(f"  2 workers / 1 worker: {ratio:.2f} (target >= 1.8 on 2 cores: "
            f"{'PASS' if ratio >= 1.8 else 'MISS'})")
        figs["throughput"] = tp
        figs["speedup"] = ratio
        if native_dir is not None:
            (folder / "native").mkdir()
            nat = throughput(folder / "native", native_dir, 2, runs_per_worker * 6, stop)
            r = nat["runs_per_min"] / tp[2]["runs_per_min"]
            out(f"  native kind, 2 workers: {nat['runs_per_min']:6.1f} runs/min steady, "
                f"{r:.1f} x the python kind's (target >= 6: {'PASS' if r >= 6 else 'MISS'})")
            figs["native_throughput"], figs["native_vs_python"] = nat, r
        oh = overhead(folder, fmu_dir, stop)
        out(f"  per-run overhead on a reused worker: {oh['rest_s'] * 1e3:.1f} ms besides a "
            f"{oh['loop_s']:.2f} s step loop = {100 * oh['share']:.2f} % (target <= 5 %: "
            f"{'PASS' if oh['share'] <= 0.05 else 'MISS'})")
        # the same seen from the client: a run's steady period on one worker, journal,
        # transport and scheduling included, against the loop alone
        whole = 60.0 / tp[1]["runs_per_min"] / oh["loop_s"] - 1.0
        out(f"  seen from the client (1 worker, steady): {100 * whole:.2f} % above the loop "
            "(transport, journal fsync, scheduling included)")
        oh["share_client"] = whole
        figs["overhead"] = oh
        mem = client_memory(folder, fmu_dir, memory_runs)
        rss = list(mem["rss_mb"].items())
        grow = rss[-1][1] - rss[0][1]
        out(f"  client memory over {memory_runs} runs of 1 s: "
            + ", ".join(f"{mb:.1f} MB after {n}" for n, mb in rss)
            + f"; growth {grow:+.1f} MB ({'flat: PASS' if grow < 10 else 'MISS'}); "
            f"{mem['runs'] / mem['wall_s'] * 60:.0f} runs/min")
        figs["memory"] = mem
    return figs
