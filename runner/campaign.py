"""``remus-cosim campaign``: many runs of one scenario on a local pool or a Dask cluster.

:func:`run_campaign` is the Python entry point. The client (this process)
draws the design, hands (run, variant) pairs to an executor, and commits
each finished pair to the journal as it arrives (runner/campaign_store.py);
at the end it writes ``runs.parquet``, ``traces.parquet``,
``summary.json``, the figures and ``campaign.html``. The client never
loads an FMU itself and keeps no per-run data in memory.

Executors (docs/campaigns.md):

- ``local`` (default): a process pool of ``workers`` processes (spawned,
  one thread each: pythonfmu FMUs hold the GIL).
- ``dask``: a ``distributed.Client`` on a scheduler address (``tcp://`` or
  ``tls://``), or a ``LocalCluster`` when the address is ``"local"``. The
  FMUs and the plan reach every worker once, in a WorkerPlugin: workers
  need only ``pip install remus-cosim``, no shared file system.

Both run the same :func:`~remus_cosim.runner.campaign_worker.run_pairs`, and a
run's numbers come only from (campaign seed, run index): the tables are the
same bytes whatever the executor, worker count or completion order.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from .campaign_spec import CampaignPlan, load_campaign
from .campaign_store import CampaignStore, StoreError

EXIT_USER_ERROR = 2
EXIT_INTERRUPTED = 130


class _Stop:
    """SIGINT, SIGTERM and SIGHUP all end a campaign the same way: stop handing out work."""

    def __init__(self):
        self.signal: int | None = None
        self._previous: dict[int, Any] = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
                self._previous[sig] = signal.signal(sig, self._handler)
        return self

    def _handler(self, signum, frame):
        self.signal = signum

    def __exit__(self, *exc):
        for sig, prev in self._previous.items():
            signal.signal(sig, prev)

    @property
    def requested(self) -> bool:
        return self.signal is not None


# ------------------------------------------------------------------ executors
def _pool_init(key: str, plan: CampaignPlan, fmu_files: dict[str, str]) -> None:
    # the client owns Ctrl-C: a worker finishes or is terminated, never half-records
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    from .campaign_worker import install

    install(key, plan, fmu_files)


class LocalPool:
    """A process pool on this machine; each worker keeps its FMUs between runs."""

    def __init__(self, plan: CampaignPlan, key: str, workers: int):
        self.plan, self.key, self.workers = plan, key, workers
        self._pool = self._start()

    def _start(self):
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        return ProcessPoolExecutor(
            max_workers=self.workers, mp_context=mp.get_context("spawn"),
            initializer=_pool_init, initargs=(self.key, self.plan, dict(self.plan.fmu_paths)))

    def revive(self) -> None:
        """One dead worker breaks a process pool: start a new one."""
        if getattr(self._pool, "_broken", False):
            self.close(cancel=True)
            self._pool = self._start()

    def submit(self, pairs, keep_result):
        from concurrent.futures import Future
        from concurrent.futures.process import BrokenProcessPool

        from .campaign_worker import run_pairs

        try:
            return self._pool.submit(run_pairs, self.key, pairs, keep_result)
        except BrokenProcessPool as e:
            # a worker died since the client last looked: the pairs count as in flight
            # at that death, like the others the pool held
            lost: Future = Future()
            lost.set_exception(e)
            return lost

    def wait_any(self, futures, timeout):
        from concurrent.futures import FIRST_COMPLETED, wait

        done, _ = wait(futures, timeout=timeout, return_when=FIRST_COMPLETED)
        return done

    @staticmethod
    def result(future):
        return future.result()

    def close(self, cancel: bool = False) -> None:
        if cancel:
            # a stop was asked: don't wait for runs in flight (resume redoes them)
            procs = list(getattr(self._pool, "_processes", {}).values())
            self._pool.shutdown(wait=False, cancel_futures=True)
            for p in procs:
                with contextlib.suppress(Exception):
                    p.terminate()
            for p in procs:
                with contextlib.suppress(Exception):
                    p.join(timeout=10)
        else:
            self._pool.shutdown(wait=True)


def _make_plugin(key: str, plan: CampaignPlan, fmu_bytes: dict[str, bytes]):
    from distributed.diagnostics.plugin import WorkerPlugin

    class FmuPlugin(WorkerPlugin):
        name = f"remus-cosim-{key}"

        def __init__(self):
            self.key, self.plan, self.fmu_bytes = key, plan, fmu_bytes

        def setup(self, worker):
            from .campaign_worker import install

            folder = Path(worker.local_directory) / "remus-cosim-fmus" / self.key
            folder.mkdir(parents=True, exist_ok=True)
            files = {}
            for name, data in self.fmu_bytes.items():
                p = folder / name
                if not p.exists() or p.stat().st_size != len(data):
                    tmp = folder / f".{name}.tmp"
                    tmp.write_bytes(data)
                    os.replace(tmp, p)
                files[name] = str(p)
            install(self.key, self.plan, files)

        def teardown(self, worker):
            from .campaign_worker import uninstall

            uninstall(self.key)

    return FmuPlugin()


def check_scheduler(address: str | None, security) -> None:
    """StoreError for a scheduler address that cannot work, before --out is claimed."""
    if address is None or address == "local":
        return
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        proto, loc = parse_address(address, strict=True)
        parse_host_port(loc)
    except ValueError as e:
        raise StoreError(f"--scheduler {address!r}: {e}; expected an address such as "
                         "tcp://host:8786 or tls://host:8786, or 'local'") from None
    if proto == "tls" and security is None:
        import dask

        if not dask.config.get("distributed.comm.tls.client.cert", None) and \
                not dask.config.get("distributed.comm.tls.ca-file", None):
            raise StoreError(f"--scheduler {address}: a tls:// scheduler needs --tls-ca, "
                             "--tls-cert and --tls-key (or distributed.comm.tls.* in a Dask "
                             "config file)")


def dask_security(tls_ca: str | None, tls_cert: str | None, tls_key: str | None):
    """A distributed Security from certificate files, or None (Dask's config decides)."""
    if not (tls_ca or tls_cert or tls_key):
        return None
    missing = [n for n, v in (("--tls-ca", tls_ca), ("--tls-cert", tls_cert),
                              ("--tls-key", tls_key)) if not v]
    if missing:
        raise StoreError(f"TLS needs --tls-ca, --tls-cert and --tls-key; missing "
                         f"{', '.join(missing)}")
    for v in (tls_ca, tls_cert, tls_key):
        if not Path(v).is_file():
            raise StoreError(f"TLS file {v} not found")
    from distributed.security import Security

    return Security(tls_ca_file=tls_ca, tls_client_cert=tls_cert, tls_client_key=tls_key,
                    require_encryption=True)


class SchedulerLost(RuntimeError):
    """The Dask scheduler went away mid-campaign: nothing more can be run there."""


class DaskPool:
    """Runs pairs as Dask tasks; the plugin gives each worker its FMUs once."""

    def __init__(self, plan: CampaignPlan, key: str, address: str, workers: int,
                 security=None):
        from distributed import Client

        self._cluster = None
        if address == "local":
            from distributed import LocalCluster

            self._cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                         processes=True, host="127.0.0.1",
                                         dashboard_address=None, security=security)
            self._client = Client(self._cluster, security=security)
        else:
            self._client = Client(address, security=security, timeout="20s")
        fmu_bytes = {name: Path(p).read_bytes() for name, p in plan.fmu_paths.items()}
        self._client.register_plugin(_make_plugin(key, plan, fmu_bytes))
        self.key = key
        self.address = address
        n = len(self._client.scheduler_info(n_workers=-1).get("workers", {}))
        self.workers = max(1, n)

    def submit(self, pairs, keep_result):
        from .campaign_worker import run_pairs

        return self._client.submit(run_pairs, self.key, pairs, keep_result, pure=False)

    def wait_any(self, futures, timeout):
        from concurrent.futures import CancelledError

        from distributed import wait

        try:
            done, _ = wait(list(futures), timeout=timeout, return_when="FIRST_COMPLETED")
        except TimeoutError:
            return set()
        except (CancelledError, OSError) as e:  # the client cancels all when it loses it
            raise self._lost(e) from None
        return set(done)

    def result(self, future):
        from concurrent.futures import CancelledError

        try:
            return future.result()
        except (CancelledError, OSError) as e:  # nothing here cancels a single task
            raise self._lost(e) from None

    def _lost(self, e: BaseException) -> SchedulerLost:
        import logging

        # the client's own reconnection attempts would log tracebacks of the same loss
        for name in ("distributed", "distributed.client", "distributed.core",
                     "distributed.comm"):
            logging.getLogger(name).setLevel(logging.CRITICAL + 1)
        where = "the local Dask cluster" if self.address == "local" else \
            f"the Dask scheduler {self.address}"
        return SchedulerLost(f"{where} is gone ({type(e).__name__}); the runs in flight are "
                             "not done")

    def revive(self) -> None:
        """Dask reschedules the tasks of a lost worker itself."""

    def close(self, cancel: bool = False) -> None:
        if self._client.status == "running":
            with contextlib.suppress(Exception):
                self._client.unregister_worker_plugin(f"remus-cosim-{self.key}")
        with contextlib.suppress(Exception):
            self._client.close(timeout=10)
        if self._cluster is not None:
            with contextlib.suppress(Exception):
                self._cluster.close()


# ------------------------------------------------------------------ the client loop
class Progress:
    """Runs done / total, failures so far, rate and ETA (tqdm on a terminal, lines otherwise)."""

    def __init__(self, total: int, initial: int, name: str, stream=None, quiet=False):
        self.stream = stream or sys.stderr
        self.quiet = quiet
        self.total, self.done, self.failed = total, initial, 0
        self._t0, self._n0 = time.perf_counter(), initial
        self._bar = None
        self._last_print = 0.0
        if not quiet and getattr(self.stream, "isatty", lambda: False)():
            from tqdm import tqdm

            self._bar = tqdm(total=total, initial=initial, desc=name, unit="run",
                             file=self.stream, dynamic_ncols=True)

    def update(self, status: str) -> None:
        self.done += 1
        self.failed += status != "completed"
        if self._bar is not None:
            self._bar.update(1)
            self._bar.set_postfix_str(f"failed={self.failed}", refresh=False)
            return
        now = time.perf_counter()
        if not self.quiet and (now - self._last_print > 5.0 or self.done == self.total):
            self._last_print = now
            rate = (self.done - self._n0) / max(now - self._t0, 1e-9)
            eta = (self.total - self.done) / rate if rate > 0 else float("inf")
            print(f"campaign: {self.done}/{self.total} runs, {self.failed} not completed, "
                  f"{rate * 60:.1f} runs/min, ETA {eta:.0f} s", file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


def _pairs(plan: CampaignPlan, done: set[tuple[int, int]]) -> Iterator[tuple[int, int]]:
    for run in range(plan.n_runs):
        for vi in range(len(plan.labels)):
            if (run, vi) not in done:
                yield run, vi


def run_campaign(plan: CampaignPlan, out: str | Path, *, workers: int | None = None,
                 scheduler: str | None = None, security=None, resume: bool = False,
                 force: bool = False, save_runs: bool = False, report: bool = True,
                 progress: bool = True, stream=None, on_row=None) -> dict:
    """Run a loaded campaign into ``out``; returns campaign.json's content.

    ``scheduler``: None for the local pool, ``"local"`` for a Dask
    LocalCluster, else a Dask scheduler address. ``on_row(row)`` is called
    after each committed run (the bench samples the client's memory there).
    Raises StoreError when the folder cannot be used (nothing is run then).
    """
    stream = stream or sys.stderr
    workers = workers or os.cpu_count() or 1
    from .campaign_warnings import say_warnings

    say_warnings(plan, stream, prefix=f"campaign {plan.name}: ")
    store = CampaignStore(out, plan, resume=resume, force=force)
    try:
        return _run(plan, store, Path(out), workers, scheduler, security, save_runs, report,
                    progress, stream, on_row)
    finally:
        store.close()


def _run(plan, store, out, workers, scheduler, security, save_runs, report, progress,
         stream, on_row) -> dict:
    import json

    key = store.fingerprint
    t0 = time.perf_counter()
    executor = None
    status = "running"
    done = store.done()
    total = plan.n_runs * len(plan.labels)
    store.write_meta("running", done=len(done), executor=_executor_name(scheduler, workers))
    bar = Progress(total, len(done), plan.name, stream, quiet=not progress)
    try:
        with _Stop() as stop:
            if len(done) < total:
                executor = (LocalPool(plan, key, workers) if scheduler is None
                            else DaskPool(plan, key, scheduler, workers, security))
                status = _drive(executor, _pairs(plan, done), store, bar, stop, save_runs,
                                on_row)
            else:
                status = "completed"
    finally:
        bar.close()
        if executor is not None:
            executor.close(cancel=status != "completed")
        if status == "running":  # an exception: say so, keep what is committed
            store.write_meta("failed", done=len(store.done()),
                             executor=_executor_name(scheduler, workers))
    runs, _traces = store.write_tables()
    n_done = runs.num_rows
    if n_done:
        from remus_cosim.analysis.campaign_stats import summarize, write_summary

        summary = summarize(plan, runs)
        write_summary(out / "summary.json", summary)
        if report:
            from remus_cosim.analysis.campaign_report import write_report

            write_report(plan, out, runs, summary, stream=stream)
    final = "completed" if n_done == total and status == "completed" else status
    store.write_meta(final, done=n_done, wall_time_s=time.perf_counter() - t0,
                     executor=_executor_name(scheduler, workers))
    return json.loads((out / "campaign.json").read_text())


def _executor_name(scheduler, workers) -> str:
    if scheduler is None:
        return f"local pool, {workers} workers"
    if scheduler == "local":
        return f"dask LocalCluster, {workers} workers"
    return f"dask scheduler {scheduler}"


def _drive(executor, todo, store: CampaignStore, bar: Progress, stop: _Stop,
           save_runs: bool, on_row=None) -> str:
    """Keep the workers busy with a bounded window of tasks; commit each as it returns."""
    window = 2 * executor.workers
    in_flight: dict[Any, list] = {}
    exhausted = False
    crashes: dict[tuple[int, int], int] = {}
    # A dead worker fails every pair the pool held, and any of them may have killed it.
    # Each runs again alone; only a death while alone is counted against the pair, so a
    # pair is never blamed for a death it merely shared a pool with.
    suspects: list[tuple[int, int]] = []
    alone = None  # the future of the suspect running alone
    while True:
        if suspects and not in_flight and not stop.requested:
            pair = suspects.pop(0)
            alone = executor.submit([pair], save_runs)
            in_flight[alone] = [pair]
        while (not stop.requested and not suspects and alone is None and not exhausted
               and len(in_flight) < window):
            pair = next(todo, None)
            if pair is None:
                exhausted = True
                break
            in_flight[executor.submit([pair], save_runs)] = [pair]
        if stop.requested:
            return "interrupted"
        if not in_flight:
            return "completed"
        try:
            ready = executor.wait_any(list(in_flight), timeout=0.5)
        except SchedulerLost as e:
            print(f"campaign: {e}", file=bar.stream, flush=True)
            return "interrupted"
        for fut in ready:
            pairs = in_flight.pop(fut)
            ran_alone = fut is alone
            if ran_alone:
                alone = None
            try:
                rows = executor.result(fut)
            except SchedulerLost as e:
                print(f"campaign: {e}", file=bar.stream, flush=True)
                return "interrupted"
            except KeyboardInterrupt:  # a worker's run was stopped by a signal: not done
                if stop.requested:
                    return "interrupted"
                in_flight[executor.submit(pairs, save_runs)] = pairs
                continue
            except Exception as e:  # a worker died (segfault, OOM, killed)
                rows = []
                executor.revive()  # before anything is handed to it again
                for pair in pairs:
                    crashes[pair] = crashes.get(pair, 0) + ran_alone
                    if crashes[pair] >= 2:
                        rows.append({"run": pair[0], "variant": pair[1], "status": "crashed",
                                     "reason": f"the worker died twice running it "
                                               f"({type(e).__name__}: {e})",
                                     "metrics": [None] * len(store.plan.metric_names),
                                     "trace": None, "wall_s": 0.0})
                    else:
                        suspects.append(pair)
            for row in rows:
                store.append(row)
                if save_runs:
                    store.save_result(row)
                bar.update(row["status"])
                if on_row is not None:
                    on_row(row)


# ------------------------------------------------------------------ command line
def _err(msg: str) -> None:
    print(msg, file=sys.stderr)


def load_or_report(path: str, fmu_dir: str | None, runs: int | None = None,
                   kind: str | None = None) -> CampaignPlan | None:
    """The plan, or None after printing every problem. Without ``fmu_dir``, the FMUs
    come from the FMU cache of ``kind`` (built there once per source version, saying so)."""
    from remus_cosim.scenarios.schema import ScenarioError

    try:
        if fmu_dir is None:
            from remus_cosim.fmus.build import MODELS, available_models
            from remus_cosim.fmus.kinds import cached_fmus

            # every model: the variants may name any of them
            fmu_dir = str(cached_fmus([m for m in MODELS if m in available_models()],
                                      say=_err, kind=kind))
        plan = load_campaign(path, fmu_dir=fmu_dir, runs=runs)
        for w in plan.warnings:
            _err(f"{path}: warning: {w}")
        return plan
    except ScenarioError as e:
        for p in e.problems:
            _err(str(p))
        n = len(e.problems)
        _err(f"{n} problem{'s' if n != 1 else ''} in {path}")
        return None


def cli_campaign(args) -> int:
    path = Path(args.campaign)
    if not path.exists():
        from remus_cosim.scenarios import SHIPPED_DIR

        shipped = SHIPPED_DIR / "campaigns" / f"{args.campaign.removesuffix('.toml')}.toml"
        if "/" not in args.campaign and shipped.exists():
            path = shipped
        else:
            _err(f"{args.campaign}: no such campaign file, and no shipped campaign of that name")
            return EXIT_USER_ERROR
    if args.workers is not None and args.workers < 1:
        _err(f"--workers {args.workers}: must be at least 1")
        return EXIT_USER_ERROR
    plan = load_or_report(str(path), args.fmu_dir, args.runs, getattr(args, "fmu_kind", None))
    if plan is None:
        return EXIT_USER_ERROR
    from .campaign_spec import function_refusal, import_function

    why = function_refusal(plan.function, getattr(args, "allow_function", None))
    if why is None and plan.function is not None:
        try:
            import_function(plan.function)
        except ValueError as e:
            why = str(e)
    if why is not None:
        _err(f"{path}: {why}")
        return EXIT_USER_ERROR
    try:
        security = dask_security(args.tls_ca, args.tls_cert, args.tls_key)
        check_scheduler(args.scheduler, security)
        meta = run_campaign(plan, args.out, workers=args.workers, scheduler=args.scheduler,
                            security=security, resume=args.resume, force=args.force,
                            save_runs=args.save_runs, report=not args.no_report,
                            progress=not args.quiet)
    except StoreError as e:
        _err(str(e))
        return EXIT_USER_ERROR
    except OSError as e:  # a scheduler that is not there, a full disk
        _err(f"campaign {plan.name}: {e.strerror or e}")
        if (Path(args.out) / "campaign.json").exists():
            _err(f"what is in the journal is kept; once the cause is fixed, continue with "
                 f"`remus-cosim campaign {args.campaign} --out {args.out} --resume`")
        return 1
    print(f"{plan.name}: {meta['status']}: {meta['done']}/{meta['pairs']} runs "
          f"({plan.n_runs} samples x {len(plan.labels)} variants) in "
          f"{meta.get('wall_time_s', 0):.1f} s -> {args.out}")
    _print_headline(Path(args.out))
    if meta["status"] == "interrupted":
        _err(f"interrupted: {meta['done']} runs are committed; continue with "
             f"`remus-cosim campaign {args.campaign} --out {args.out} --resume`")
        return EXIT_INTERRUPTED
    return 0


def _print_headline(out: Path) -> None:
    import json

    p = out / "summary.json"
    if not p.exists():
        return
    s = json.loads(p.read_text())
    for label, v in s.get("variants", {}).items():
        if not v["n"]:
            print(f"  {label}: no runs done yet")
            continue
        line = f"  {label}: {v['n']} runs, failure rate {v['failure_rate']:.1%}"
        if v.get("pass_rate") is not None:
            line += f", pass rate {v['pass_rate']:.1%}"
        print(line)


def cli_validate_campaign(args) -> int:
    plan = load_or_report(args.scenario, args.fmu_dir, kind=getattr(args, "fmu_kind", None))
    if plan is None:
        return EXIT_USER_ERROR
    n = len(plan.labels)
    from .campaign_spec import function_refusal

    if function_refusal(plan.function, None):
        _err(f"{args.scenario}: note: function = {plan.function!r} was not imported (validate "
             "never runs a file's code); `campaign` runs it only with --allow-function "
             f"{plan.function}")
    print(f"{args.scenario}: OK: campaign of {plan.n_runs} samples x {n} "
          f"variant{'' if n == 1 else 's'} ({', '.join(plan.labels)}), {len(plan.factors)} "
          "factors, sampler "
          f"{plan.campaign.sampler}, {len(plan.metric_names)} metrics")
    from .campaign_warnings import say_warnings

    say_warnings(plan, sys.stderr, prefix=f"{args.scenario}: ")
    return 0
