"""Committed reference results: decimate a run into ``scenarios/reference/``.

``python -m scenarios.refdata RESULT_DIR OUT.csv --every 1.0 --vars plant.eta ...``
keeps one row per ``every`` seconds and the named columns (a vector name
such as ``plant.eta`` keeps all its elements), at 17 significant digits.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import numpy as np


def decimate(result_csv: str | Path, out_csv: str | Path, every: float,
             variables: list[str]) -> int:
    """Write the decimated reference file; returns the number of rows."""
    from .master import read_csv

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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m scenarios.refdata", description=__doc__)
    ap.add_argument("result_dir")
    ap.add_argument("out")
    ap.add_argument("--every", type=float, default=1.0, help="seconds between rows")
    ap.add_argument("--vars", nargs="+", required=True)
    a = ap.parse_args(argv)
    n = decimate(Path(a.result_dir) / "results.csv", a.out, a.every, a.vars)
    print(f"{a.out}: {n} rows")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
