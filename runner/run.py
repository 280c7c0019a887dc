"""``remus-cosim run | validate | info``: the runner behind the command line.

``run_scenario(scenario, out_dir)`` is the Python entry point: it runs the
master, writes ``results.csv`` (time first, ``component.variable``
columns), ``run.json`` (scenario, FMUs with GUIDs, versions, step, wall
time, how the run ended), ``metrics.json`` and the PNG figures.
"""

from __future__ import annotations

import platform
import re
import sys
from contextlib import suppress
from pathlib import Path
from typing import Any

from remus_cosim.scenarios import SHIPPED_DIR
from remus_cosim.scenarios.schema import (
    Scenario,
    ScenarioError,
    load_scenario,
    read_interface,
    resolve_fmu,
)

from .results_io import (
    CsvStream,
    OutDirError,
    RunRecord,
    SignalGuard,
    StreamRows,
    claim_out_dir,
    rows_per_block,
    write_json_atomic,
)

EXIT_USER_ERROR = 2
EXIT_RUN_FAILED = 1
EXIT_INTERRUPTED = 130


def _err(msg: str) -> None:
    print(msg, file=sys.stderr)


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for pkg in ("remus-cosim", "fmpy", "pythonfmu", "numpy", "scipy", "pydantic"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def run_metadata(scenario: Scenario, result, extra: dict | None = None) -> dict[str, Any]:
    """The content of run.json (``result=None``: before the run, nothing reached yet)."""
    b = scenario.binding
    sim = scenario.simulation
    if result is None:
        result = _NotStarted()
    return {
        "scenario": str(scenario.source) if scenario.source else None,
        "scenario_name": scenario.name,
        "scenario_content": scenario.model_dump(mode="json", by_alias=True),
        "fmus": {n: {"path": str(b.fmus[n]), "model_name": i.model_name, "guid": i.guid,
                     "fmi_version": i.fmi_version, "generation_tool": i.generation_tool}
                 for n, i in b.interfaces.items()},
        "versions": _versions(),
        "algorithm": sim.algorithm,
        "start": sim.start, "stop": sim.stop, "step": sim.step, "n_steps": sim.n_steps,
        "step_multiples": {n: c.step_multiple for n, c in scenario.components.items()},
        "status": result.status,
        "message": result.message,
        "steps_done": result.steps_done,
        "t_end": result.t_end,
        "rows": result.rows_written if result.rows_written is not None else result.n_rows,
        "wall_time_s": result.wall_time,
        "real_time_factor": ((result.t_end - sim.start) / result.wall_time
                             if result.wall_time > 0 and result.t_end is not None else None),
        "fmu_log": result.log[-200:],
        "notes": scenario.notes,
        **(extra or {}),
    }


def run_scenario(scenario: Scenario, out_dir: str | Path, *, progress: bool = True,
                 plots: bool = True, observers=(), force: bool = False,
                 signals: SignalGuard | None = None) -> tuple[Any, dict]:
    """Run a bound scenario and write every output file into ``out_dir``.

    Returns (Result, metrics dict). The folder is claimed first
    (``results_io.claim_out_dir``: refused if it holds another run, unless
    ``force``; raises ``OutDirError``), run.json says "running" before the
    first step, rows are streamed to ``results.csv.part`` and renamed to
    results.csv at the end, then run.json gets the final status. Partial
    results are written too when the run fails or is interrupted.
    ``signals``: the caller's :class:`~.results_io.SignalGuard` (the CLI
    installs one before loading); without one a guard is installed here.
    """
    with claim_out_dir(out_dir, force=force) as folder:
        if signals is not None:
            return _run_into(scenario, folder.path, progress, plots, observers, signals)
        with SignalGuard() as guard:
            return _run_into(scenario, folder.path, progress, plots, observers, guard)


def _run_into(scenario: Scenario, out: Path, progress: bool, plots: bool, observers,
              signals: SignalGuard) -> tuple[Any, dict]:
    from remus_cosim.analysis.metrics import compute_metrics

    from .master import ProgressBar, master_for

    sim = scenario.simulation
    obs = list(observers)
    if progress:
        obs.append(ProgressBar(sim.n_steps, desc=scenario.name))
    master, fmus = master_for(scenario, observers=obs)
    # from here on a signal asks the master to stop (it stops before its first step if
    # one came during the set-up below), so run.json never says "running" for nothing
    signals.master = master
    signals.phase = "simulating"
    try:
        record = RunRecord(out, run_metadata(scenario, None))
        stream = CsvStream(out / "results.csv", master.columns)
        master.observers.append(StreamRows(stream, rows_per_block(sim.step,
                                                                  scenario.outputs.every)))
        result = master.run(catch_signals=False)
    finally:
        signals.phase = "finishing"  # from here on a signal is only noted
        signals.master = None
        fmus.close()
    if stream.error and result.status == "completed":
        result.status, result.message = "failed", stream.error
    elif stream.error and stream.error not in result.message:
        result.message += f" (then: {stream.error})"
    stream.close()
    result.rows_written = stream.rows
    metrics: dict = {}
    if result.n_rows > 1 and not stream.error:
        metrics = compute_metrics(scenario, result)
    meta = run_metadata(scenario, result)
    if signals.received:
        meta["signals"] = list(signals.received)
    try:
        write_json_atomic(out / "metrics.json", metrics)
        record.finish(result.status, **meta)
    except OSError as e:  # a full disk after the rows: say so, keep what is there
        result.status = "failed"
        result.message += f" (then: cannot write run.json or metrics.json in {out}: {e})"
        with suppress(OSError):
            record.finish("failed", message=result.message)
    if plots and result.status == "completed" and scenario.plots.kind != "none":
        from remus_cosim.analysis.plots import plot_result_dir

        say = (lambda line: print(line, file=sys.stderr, flush=True)) if progress else None
        signals.phase = "plotting"
        try:
            plot_result_dir(out, say=say)
        except KeyboardInterrupt:
            signals.phase = "finishing"
            why = _label(signals.received[-1] if signals.received else "SIGINT")
            result.status = "interrupted"
            result.message = (f"interrupted ({why}) while drawing the figures; the simulation "
                              "completed and results.csv is complete")
            record.finish("interrupted", message=result.message,
                          signals=list(signals.received), figures="incomplete")
        finally:
            signals.phase = "finishing"
    return result, metrics


def _label(name: str) -> str:
    return "Ctrl-C" if name == "SIGINT" else name


class _NotStarted:
    status, message, steps_done, n_rows, wall_time, log = "running", "", 0, 0, 0.0, []
    rows_written = 0

    def __init__(self):
        self.t_end = None


SHIPPED = SHIPPED_DIR


def resolve_scenario(name: str) -> str:
    """A path as given, else a shipped scenario by name (``paper_diving``)."""
    p = Path(name)
    if not p.exists():
        shipped = SHIPPED / (name if name.endswith(".toml") else f"{name}.toml")
        if "/" not in name and shipped.exists():
            return str(shipped)
    return name


def _say(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def default_fmu_dir(scenario: str | Path, overrides=(), kind: str | None = None) -> Path:
    """Without ``--fmu-dir``: the FMU cache of ``kind`` (default native), with the FMUs the
    scenario names built into it.

    Raises ScenarioError for a scenario that does not parse (its problems).
    """
    from remus_cosim.fmus.build import MODELS
    from remus_cosim.fmus.kinds import cached_fmus

    sc = load_scenario(scenario, overrides=overrides, bind=False)
    # model names only (a path is the user's FMU); an unknown name is the checker's to report
    named = [c.fmu for c in sc.components.values()
             if "/" not in c.fmu and not c.fmu.endswith(".fmu") and c.fmu in MODELS]
    return cached_fmus(named, say=_say, kind=kind)


def _load(args) -> Scenario | None:
    args.scenario = resolve_scenario(args.scenario)
    if not Path(args.scenario).exists():
        names = ", ".join(sorted(q.stem for q in SHIPPED.glob("*.toml")))
        _err(f"{args.scenario}: no such scenario file, and no shipped scenario of that name; "
             f"shipped: {names}")
        return None
    try:
        if args.fmu_dir is None:
            args.fmu_dir = default_fmu_dir(args.scenario, args.set,
                                           getattr(args, "fmu_kind", None))
        return load_scenario(args.scenario, overrides=args.set, fmu_dir=args.fmu_dir)
    except ScenarioError as e:
        n = len(e.problems)
        for p in e.problems:
            _err(str(p))
        _err(f"{n} problem{'s' if n != 1 else ''} in {args.scenario}")
        return None


def _sweep_runs(scenario: Scenario, args):
    """(tag, scenario) per run, each variant loaded just before it runs (a long sweep
    starts at once). The values were checked against the FMU when the base loaded."""
    if scenario.sweep is None:
        yield "", scenario
        return
    from remus_cosim.scenarios.check import sweep_variant

    for v in scenario.sweep.values:
        tag = f"{scenario.sweep.variable}={v}".replace("/", "_")
        yield tag, sweep_variant(scenario, v)


def cli_run(args) -> int:
    # SIGINT, SIGTERM, SIGHUP: one way, every phase; a process that exits after the run
    # (main() with argv=None) keeps the handlers to the end
    with SignalGuard(restore=not getattr(args, "whole_process", False)) as signals:
        try:
            return _cli_run(args, signals)
        except KeyboardInterrupt:
            name = signals.first or "SIGINT"
            done = signals.runs_done
            _err(f"{args.scenario}: interrupted ({_label(name)}) during start-up, before the "
                 "first step; " + (f"{done} finished run{'s' if done != 1 else ''} in "
                                   f"{args.out}" if done else "nothing was run"))
            return EXIT_INTERRUPTED
        except OutDirError as e:
            _err(str(e))
            return EXIT_USER_ERROR
        except OSError as e:  # the folder was fine when claimed, then e.g. the disk filled
            _err(f"--out {args.out}: cannot write the results: {e}")
            return EXIT_RUN_FAILED


def _cli_run(args, signals: SignalGuard) -> int:
    scenario = _load(args)
    if scenario is None:
        return EXIT_USER_ERROR
    sweep = scenario.sweep is not None
    parent = claim_out_dir(args.out, force=args.force) if sweep else None
    status = 0
    try:
        n = len(scenario.sweep.values) if sweep else 1
        for i, (tag, sc) in enumerate(_sweep_runs(scenario, args)):
            if signals.received:  # noted while the last run was finishing: no next run
                _err(f"{scenario.name}: sweep stopped ({_label(signals.first)}) after {i} of "
                     f"{n} runs; the finished runs are in {args.out}")
                status = EXIT_INTERRUPTED
                break
            out = Path(args.out) / tag if tag else Path(args.out)
            label = f"{sc.name}{' [' + tag + ']' if tag else ''}"
            if sweep and not args.quiet:
                print(f"[{i + 1}/{n}] {label} -> {out}", flush=True)
            signals.phase = "start-up"
            result, metrics = run_scenario(sc, out, progress=not args.quiet,
                                           plots=not args.no_plots, force=args.force,
                                           signals=signals)
            signals.runs_done += 1
            if result.status == "completed":
                rtf = (result.t_end - sc.simulation.start) / max(result.wall_time, 1e-12)
                print(f"{label}: {result.steps_done} steps to t = {result.t_end:.6g} s in "
                      f"{result.wall_time:.3f} s wall ({rtf:.3g}x real time) -> {out}")
                for line in _summary(metrics) + sc.notes:
                    print("  " + line)
                continue
            _err(f"{label}: {result.status}: {result.message}")
            rows = result.rows_written
            _err(f"partial results ({rows} row{'s' if rows != 1 else ''}, up to t = "
                 f"{result.times[rows - 1] if rows else float('nan'):.10g} s) "
                 f"written to {out / 'results.csv'}")
            status = EXIT_INTERRUPTED if result.status == "interrupted" else EXIT_RUN_FAILED
            break
    except ScenarioError as e:
        for p in e.problems:
            _err(str(p))
        return EXIT_USER_ERROR
    finally:
        if parent is not None:
            parent.release()
    return status


def _summary(metrics: dict) -> list[str]:
    lines = []
    for name, m in metrics.get("errors", {}).items():
        if m["rms"] != m["rms"]:  # NaN: the run ended before the transient window
            lines.append(f"error {name}: no samples after the {m['after']:g} s transient "
                         f"(RMS over the whole run {m['rms_all']:.4g})")
            continue
        lines.append(f"error {name}: RMS {m['rms']:.4g}, max {m['max']:.4g} after "
                     f"{m['after']:g} s")
    for name, m in metrics.get("circles", {}).items():
        lines.append(f"cross-track {name}: RMS {m['rms']:.4g}, max {m['max']:.4g} after "
                     f"{m['after']:g} s")
    for name, m in metrics.get("paths", {}).items():
        done = m["completion_time"]
        end = "not completed" if done is None else f"completed at {done:.4g} s"
        lines.append(f"cross-track {name} (legs, turns excluded): RMS {m['rms']:.4g}, max "
                     f"{m['max']:.4g}; {end}")
    if "propulsion" in metrics:
        lines.append(f"propulsion energy proxy: {metrics['propulsion']['energy_proxy']:.4g} "
                     "krpm^3 s")
    for name, m in metrics.get("settling", {}).items():
        st = m["settling_time"]
        lines.append(f"settling {name}: {'not settled' if st is None else f'{st:.3g} s'}, "
                     f"overshoot {m['overshoot_percent']:.3g} %")
    ref = metrics.get("reference")
    if ref:
        note = "" if ref["covers_reference"] else ", the run is shorter than the reference"
        lines.append(f"reference result: {'PASS' if ref['pass'] else 'FAIL'} "
                     f"(worst {ref['worst_variable']}: {ref['worst_excess']:.3g} of tolerance"
                     f"{note})")
    return lines


def cli_validate(args) -> int:
    scenario = _load(args)
    if scenario is None:
        return EXIT_USER_ERROR
    b = scenario.binding
    sim = scenario.simulation
    print(f"{args.scenario}: OK: {len(scenario.components)} components, "
          f"{len(b.connections)} scalar connections, {sim.n_steps} steps of {sim.step:g} s "
          f"({sim.algorithm}), {len(b.outputs)} recorded outputs")
    return 0


def cli_info(args) -> int:
    if args.fmu_dir is None and "/" not in args.fmu and not args.fmu.endswith(".fmu"):
        from remus_cosim.fmus.build import MODELS
        from remus_cosim.fmus.kinds import cached_fmus

        if args.fmu not in MODELS:
            _err(f"{args.fmu}: not an FMU of this project; known: {', '.join(MODELS)} "
                 "(or give a path to an .fmu)")
            return EXIT_USER_ERROR
        args.fmu_dir = cached_fmus([args.fmu], say=_say, kind=getattr(args, "fmu_kind", None))
    p = resolve_fmu(args.fmu, Path("."), args.fmu_dir)
    if not p.exists():
        _err(f"{args.fmu}: FMU not found at {p}")
        return EXIT_USER_ERROR
    try:
        iface = read_interface(p)
    except Exception as e:
        _err(f"{p}: cannot read the modelDescription: {e}")
        return EXIT_USER_ERROR
    from remus_cosim.fmus.kinds import fmu_kind_of

    print(f"{iface.model_name}  ({fmu_kind_of(p)} kind, FMI {iface.fmi_version}, GUID "
          f"{iface.guid}, {iface.generation_tool or 'unknown tool'})")
    print(f"{p}")
    for caus in ("parameter", "input", "output"):
        names = iface.names(caus)
        if not names:
            continue
        print(f"\n{caus}s:")
        for n in names:
            v = iface.variables[n]
            unit = f" [{v.unit}]" if v.unit else ""
            start = f" = {v.start}" if v.start is not None else ""
            print(f"  {n:<24} {v.type:<8} {v.variability:<10}{unit}{start}{_start_note(v)}")
    if any(v.items for v in iface.variables.values()):
        print("\nA choice is set by item name in a scenario (mode = \"auv_6dof\"); the FMU "
              "holds the item's number.")
    return 0


def _start_note(v) -> str:
    """What a start value means when the FMU's description says (``-1: the mode preset``)."""
    if v.items is not None and v.start is not None:
        return f'  ("{v.item_name(int(v.start))}"; items: {", ".join(v.items)})'
    if v.start is None or v.type not in ("Real", "Integer"):
        return ""
    x = float(v.start)
    text = f"{x:g}"
    m = re.search(rf"(?:^|; ){re.escape(text)}: (.+)$", v.description)
    if not m:
        return ""
    meaning = m.group(1)
    if v.name.endswith("]"):  # a vector element: its description ends ": <element label>"
        meaning = meaning.rsplit(": ", 1)[0]
    return f"  ({text} means: {meaning})"
