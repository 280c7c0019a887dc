"""Committed reference results: decimate a run into ``scenarios/reference/``.

``python -m remus_cosim.analysis.refdata RESULT_DIR OUT.csv --every 1.0 --vars plant.eta ...``
keeps one row per ``every`` seconds and the named columns (a vector name
such as ``plant.eta`` keeps all its elements), at 17 significant digits.

``python -m remus_cosim.analysis.refdata --regenerate --fmu-dir build/fmus`` re-runs
every shipped scenario that has a ``[reference_result]`` and rewrites its
file with the same columns and spacing (do this, and say why in the commit,
when a change to a plant or controller moves the trajectories on purpose).
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np


def decimate(result_csv: str | Path, out_csv: str | Path, every: float,
             variables: list[str]) -> int:
    """Write the decimated reference file; returns the number of rows."""
    from remus_cosim.runner.master import read_csv

    cols, data = read_csv(result_csv)
    keep = []
    for v in variables:
        hit = [c for c in cols if c == v or re.fullmatch(re.escape(v) + r"\[\d+\]", c)]
        if not hit:
            raise SystemExit(f"{result_csv}: no column {v!r}")
        keep += [c for c in hit if c not in keep]
    t = data[:, 0]
    dt = t[1] - t[0]
    stride = max(1, int(round(every / dt)))
    rows = data[::stride]
    table = np.column_stack([rows[:, 0]] + [rows[:, 1 + cols.index(c)] for c in keep])
    np.savetxt(out_csv, table, delimiter=",", header=",".join(["time"] + keep), comments="",
               fmt="%.17g")
    return len(rows)


def regenerate(fmu_dir: str | Path, names: list[str] | None = None) -> None:
    """Re-run the shipped scenarios with a reference result; rewrite the files."""
    import tempfile

    from remus_cosim.runner.master import read_csv
    from remus_cosim.runner.run import run_scenario
    from remus_cosim.scenarios import SHIPPED_DIR
    from remus_cosim.scenarios.schema import load_scenario

    here = SHIPPED_DIR
    for path in sorted(here.glob("*.toml")):
        if names and path.stem not in names:
            continue
        sc = load_scenario(path, fmu_dir=fmu_dir)
        if sc.reference_result is None:
            continue
        ref = here / sc.reference_result.file
        cols, old = read_csv(ref)
        every = float(old[1, 0] - old[0, 0])
        with tempfile.TemporaryDirectory() as tmp:
            result, _ = run_scenario(sc, tmp, progress=False, plots=False)
            if result.status != "completed":
                raise SystemExit(f"{path.name}: {result.message}")
            n = decimate(Path(tmp) / "results.csv", ref, every, cols)
        print(f"{ref}: {n} rows")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m remus_cosim.analysis.refdata", description=__doc__)
    ap.add_argument("result_dir", nargs="?")
    ap.add_argument("out", nargs="?")
    ap.add_argument("--every", type=float, default=1.0, help="seconds between rows")
    ap.add_argument("--vars", nargs="+")
    ap.add_argument("--regenerate", nargs="*", metavar="SCENARIO",
                    help="re-run shipped scenarios (all, or these names) and rewrite references")
    ap.add_argument("--fmu-dir", default="build/fmus")
    a = ap.parse_args(argv)
    if a.regenerate is not None:
        regenerate(a.fmu_dir, a.regenerate)
        return 0
    if not (a.result_dir and a.out and a.vars):
        ap.error("give RESULT_DIR OUT --vars ..., or --regenerate")
    n = decimate(Path(a.result_dir) / "results.csv", a.out, a.every, a.vars)
    print(f"{a.out}: {n} rows")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
