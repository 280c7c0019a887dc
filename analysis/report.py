"""``remus-cosim report DIR... --out report.html``: one page comparing runs.

A self-contained HTML file (figures embedded as base64 PNG): a table of
the runs (scenario, status, step, wall time), a metrics table with one
column per run, and each run's figures.
"""

from __future__ import annotations

import base64
import html
import json
import sys
from pathlib import Path


def _flatten(metrics: dict) -> dict[str, float | None]:
    """metrics.json -> {"errors / position / rms": value, ...} (numbers only)."""
    rows: dict[str, float | None] = {}
    for group in ("errors", "circles", "settling", "controls", "weights"):
        for name, figures in metrics.get(group, {}).items():
            for key, v in figures.items():
                if isinstance(v, bool) or not (v is None or isinstance(v, (int, float))):
                    continue
                if key in ("after", "band", "target"):
                    continue
                rows[f"{group} / {name} / {key}"] = v
    ref = metrics.get("reference")
    if ref:
        rows["reference / worst excess (<= 1 passes)"] = ref.get("worst_excess")
    return rows


def _fmt(v) -> str:
    if v is None:
        return "&mdash;"
    if isinstance(v, float):
        return f"{v:.4g}"
    return html.escape(str(v))


def build_report(result_dirs: list[Path]) -> str:
    runs = []
    for d in result_dirs:
        meta = json.loads((d / "run.json").read_text())
        metrics_file = d / "metrics.json"
        metrics = json.loads(metrics_file.read_text()) if metrics_file.exists() else {}
        label = f"{meta.get('scenario_name', d.name)} ({d.name})"
        runs.append((d, label, meta, metrics, _flatten(metrics)))
    keys: list[str] = []
    for *_, flat in runs:
        keys += [k for k in flat if k not in keys]

    out = ["<!doctype html><html><head><meta charset='utf-8'>",
           "<title>remus-cosim report</title><style>",
           "body{font-family:sans-serif;margin:2em;max-width:1200px}",
           "table{border-collapse:collapse;margin:1em 0}",
           "td,th{border:1px solid #ccc;padding:3px 8px;text-align:right}",
           "th:first-child,td:first-child{text-align:left}",
           "img{max-width:48%;margin:4px;border:1px solid #eee}",
           ".failed{color:#b00}</style></head><body>",
           "<h1>remus-cosim report</h1>", "<h2>Runs</h2><table>",
           "<tr><th>run</th><th>status</th><th>algorithm</th><th>step [s]</th>"
           "<th>t_end [s]</th><th>wall [s]</th><th>real-time factor</th></tr>"]
    for _, label, meta, _, _ in runs:
        cls = "" if meta["status"] == "completed" else " class='failed'"
        out.append(f"<tr><td>{html.escape(label)}</td><td{cls}>{html.escape(meta['status'])}"
                   f"</td><td>{meta['algorithm']}</td><td>{_fmt(meta['step'])}</td>"
                   f"<td>{_fmt(meta['t_end'])}</td><td>{_fmt(meta['wall_time_s'])}</td>"
                   f"<td>{_fmt(meta.get('real_time_factor'))}</td></tr>")
    out.append("</table>")
    for _, label, meta, _, _ in runs:
        if meta["status"] != "completed":
            out.append(f"<p class='failed'>{html.escape(label)}: "
                       f"{html.escape(meta['message'])}</p>")
    out.append("<h2>Metrics</h2><table><tr><th>metric</th>")
    out += [f"<th>{html.escape(label)}</th>" for _, label, *_ in runs]
    out.append("</tr>")
    for k in keys:
        out.append(f"<tr><td>{html.escape(k)}</td>")
        out += [f"<td>{_fmt(flat.get(k))}</td>" for *_, flat in runs]
        out.append("</tr>")
    out.append("</table>")
    for d, label, meta, _, _ in runs:
        pngs = sorted(d.glob("*.png"))
        out.append(f"<h2>{html.escape(label)}</h2>")
        if meta.get("scenario_content", {}).get("description"):
            out.append(f"<p>{html.escape(meta['scenario_content']['description'])}</p>")
        for p in pngs:
            b64 = base64.b64encode(p.read_bytes()).decode("ascii")
            out.append(f"<img alt='{html.escape(p.name)}' title='{html.escape(p.name)}' "
                       f"src='data:image/png;base64,{b64}'>")
    out.append("</body></html>")
    return "\n".join(out)


def cli_report(args) -> int:
    dirs = [Path(d) for d in args.result_dirs]
    bad = [d for d in dirs if not (d / "run.json").exists()]
    if bad:
        for d in bad:
            print(f"{d}: not a result folder (no run.json); make one with "
                  "`remus-cosim run SCENARIO --out DIR`", file=sys.stderr)
        return 2
    from remus_cosim.runner.results_io import unfinished_message

    for d in dirs:
        unfinished = unfinished_message(d)
        if unfinished:  # reported, and shown with its status in the page
            print(f"warning: {unfinished}", file=sys.stderr)
    out = Path(args.out).resolve()
    out.write_text(build_report(dirs), encoding="utf-8")
    # the default is ./report.html: always say where it went
    print(f"wrote {out} ({len(dirs)} run{'s' if len(dirs) != 1 else ''})")
    return 0
