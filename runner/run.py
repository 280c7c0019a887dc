"""``remus-cosim run | validate | info``: the runner behind the command line.

``run_scenario(scenario, out_dir)`` is the Python entry point: it runs the
master, writes ``results.csv`` (time first, ``component.variable``
columns), ``run.json`` (scenario, FMUs with GUIDs, versions, step, wall
time, how the run ended), ``metrics.json`` and the PNG figures.
"""

from __future__ import annotations

import json
import math
import platform
import re
import sys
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
    """The content of run.json."""
    b = scenario.binding
    sim = scenario.simulation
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
        "rows": result.n_rows,
        "wall_time_s": result.wall_time,
        "real_time_factor": ((result.t_end - sim.start) / result.wall_time
                             if result.wall_time > 0 else None),
        "fmu_log": result.log[-200:],
        "notes": scenario.notes,
        **(extra or {}),
    }


def run_scenario(scenario: Scenario, out_dir: str | Path, *, progress: bool = True,
                 plots: bool = True, observers=()) -> tuple[Any, dict]:
    """Run a bound scenario and write every output file into ``out_dir``.

    Returns (Result, metrics dict). Partial results are written too when the
    run fails or is interrupted.
    """
    from remus_cosim.analysis.metrics import compute_metrics

    from .master import ProgressBar, master_for

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    obs = list(observers)
    if progress:
        obs.append(ProgressBar(scenario.simulation.n_steps, desc=scenario.name))
    master, fmus = master_for(scenario, observers=obs)
    try:
        result = master.run()
    finally:
        fmus.close()
    result.write_csv(out / "results.csv")
    metrics: dict = {}
    if result.n_rows > 1:
        metrics = compute_metrics(scenario, result)
    meta = run_metadata(scenario, result)
    (out / "metrics.json").write_text(json.dumps(_json_safe(metrics), indent=2) + "\n")
    (out / "run.json").write_text(json.dumps(meta, indent=2) + "\n")
    if plots and result.n_rows > 1 and scenario.plots.kind != "none":
        from remus_cosim.analysis.plots import plot_result_dir

        say = (lambda line: print(line, file=sys.stderr, flush=True)) if progress else None
        plot_result_dir(out, say=say)
    return result, metrics


SHIPPED = SHIPPED_DIR


def resolve_scenario(name: str) -> str:
    """A path as given, else a shipped scenario by name (``paper_diving``)."""
    p = Path(name)
    if not p.exists():
        shipped = SHIPPED / (name if name.endswith(".toml") else f"{name}.toml")
        if "/" not in name and shipped.exists():
            return str(shipped)
    return name


def _json_safe(x):
    """NaN and inf -> null: metrics.json stays strict JSON for other tools."""
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_json_safe(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _say(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def default_fmu_dir(scenario: str | Path, overrides=()) -> Path:
    """Without ``--fmu-dir``: the FMU cache, with the FMUs the scenario names built into it.

    Raises ScenarioError for a scenario that does not parse (its problems).
    """
    from remus_cosim.fmus.build import MODELS, cached_fmus

    sc = load_scenario(scenario, overrides=overrides, bind=False)
    # model names only (a path is the user's FMU); an unknown name is the checker's to report
    named = [c.fmu for c in sc.components.values()
             if "/" not in c.fmu and not c.fmu.endswith(".fmu") and c.fmu in MODELS]
    return cached_fmus(named, say=_say)


def _load(args) -> Scenario | None:
    args.scenario = resolve_scenario(args.scenario)
    if not Path(args.scenario).exists():
        names = ", ".join(sorted(q.stem for q in SHIPPED.glob("*.toml")))
        _err(f"{args.scenario}: no such scenario file, and no shipped scenario of that name; "
             f"shipped: {names}")
        return None
    try:
        if args.fmu_dir is None:
            args.fmu_dir = default_fmu_dir(args.scenario, args.set)
        return load_scenario(args.scenario, overrides=args.set, fmu_dir=args.fmu_dir)
    except ScenarioError as e:
        n = len(e.problems)
        for p in e.problems:
            _err(str(p))
        _err(f"{n} problem{'s' if n != 1 else ''} in {args.scenario}")
        return None


def _sweep_runs(scenario: Scenario, args) -> list[tuple[str, Scenario]]:
    if scenario.sweep is None:
        return [("", scenario)]
    runs = []
    for v in scenario.sweep.values:
        ov = list(args.set) + [f"{scenario.sweep.variable}={json.dumps(v)}"]
        sc = load_scenario(args.scenario, overrides=ov, fmu_dir=args.fmu_dir)
        tag = f"{scenario.sweep.variable}={v}".replace("/", "_")
        runs.append((tag, sc))
    return runs


def cli_run(args) -> int:
    scenario = _load(args)
    if scenario is None:
        return EXIT_USER_ERROR
    try:
        runs = _sweep_runs(scenario, args)
    except ScenarioError as e:
        for p in e.problems:
            _err(str(p))
        return EXIT_USER_ERROR
    status = 0
    for tag, sc in runs:
        out = Path(args.out) / tag if tag else Path(args.out)
        result, metrics = run_scenario(sc, out, progress=not args.quiet, plots=not args.no_plots)
        label = f"{sc.name}{' [' + tag + ']' if tag else ''}"
        if result.status == "completed":
            rtf = (result.t_end - sc.simulation.start) / max(result.wall_time, 1e-12)
            print(f"{label}: {result.steps_done} steps to t = {result.t_end:.6g} s in "
                  f"{result.wall_time:.3f} s wall ({rtf:.0f}x real time) -> {out}")
            for line in _summary(metrics) + sc.notes:
                print("  " + line)
        else:
            _err(f"{label}: {result.status}: {result.message}")
            _err(f"partial results ({result.n_rows} row{'s' if result.n_rows != 1 else ''}, "
                 f"up to t = "
                 f"{result.times[result.n_rows - 1] if result.n_rows else float('nan'):.10g} s) "
                 f"written to {out / 'results.csv'}")
            status = EXIT_INTERRUPTED if result.status == "interrupted" else EXIT_RUN_FAILED
            break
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
        from remus_cosim.fmus.build import MODELS, cached_fmus

        if args.fmu not in MODELS:
            _err(f"{args.fmu}: not an FMU of this project; known: {', '.join(MODELS)} "
                 "(or give a path to an .fmu)")
            return EXIT_USER_ERROR
        args.fmu_dir = cached_fmus([args.fmu], say=_say)
    p = resolve_fmu(args.fmu, Path("."), args.fmu_dir)
    if not p.exists():
        _err(f"{args.fmu}: FMU not found at {p}")
        return EXIT_USER_ERROR
    try:
        iface = read_interface(p)
    except Exception as e:
        _err(f"{p}: cannot read the modelDescription: {e}")
        return EXIT_USER_ERROR
    print(f"{iface.model_name}  (FMI {iface.fmi_version}, GUID {iface.guid}, "
          f"{iface.generation_tool or 'unknown tool'})")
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
