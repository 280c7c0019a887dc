"""A campaign's figures and its one-page ``campaign.html``.

Figures (``figures/*.png``): the pass rate per variant with its Wilson
interval and the criterion; per trace signal, the median and the 5th-95th
percentile band over time for each variant (the envelope); per metric,
histograms per variant; the metric against its most influential factors
(largest |Spearman|); the sensitivity ranking with the intervals, the
factors that survive Holm's correction in colour and the rest grey (Sobol
indices with their bootstrap intervals as error bars); for a grid over two
factors, a heat map of each metric's median. Every figure names n and the
variants. ``campaign.html`` opens with the answer (pass rates, significant
paired differences, surviving sensitivities), then the tables and the
figures (base64), so it is one self-contained file.
"""

from __future__ import annotations

import base64
import html
import math
import sys
from pathlib import Path

import numpy as np

from .report import _fmt  # one number format for both reports

MAX_METRIC_FIGURES = 8  # histograms/scatters for at most this many metrics


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    tmp = path.with_name(f".{path.stem}.tmp.png")
    fig.savefig(tmp, dpi=90, bbox_inches="tight", metadata={"Software": None})
    _plt().close(fig)
    tmp.replace(path)
    return path


_UNITS = {"settling_time": "s", "completion_time": "s", "overshoot_percent": "%",
          "judged_fraction": "fraction", "saturated_fraction": "fraction of the run",
          "peak_fraction_of_limit": "fraction of the limit", "legs_reached": "legs",
          "total_variation_per_s": "signal unit / s", "energy_proxy": "(rpm/1000)^3 s",
          "integral_sq": "signal unit^2 s", "integral_abs": "signal unit s"}


def metric_label(m: str) -> str:
    """The metric's name with its unit where the field fixes it (errors carry the signal's)."""
    unit = _UNITS.get(m.rsplit(".", 1)[-1])
    if unit is None and m.startswith(("errors.", "circles.", "paths.")):
        unit = "signal unit (m or rad)"
    return f"{m} [{unit}]" if unit else m


def trace_label(s: str) -> str:
    """A trace signal with its unit: eta[1..3] m, eta[4..6] rad, the error signals m or rad."""
    import re

    hit = re.search(r"eta(?:_d)?\[(\d)\]$", s)
    if hit:
        return f"{s} [{'m' if int(hit.group(1)) <= 3 else 'rad'}]"
    if s.startswith(("error.", "cross_track.")):
        return f"{s} [m or rad, as the metric's signals]"
    return s


def criterion_text(plan) -> str:
    """The pass criterion as one line: 'a <= 60, b >= 0.5' (runs that fail count as failing)."""
    parts = []
    for name, c in plan.campaign.metrics.pass_.items():
        if c.min is not None and c.max is not None:
            parts.append(f"{c.min:g} <= {name} <= {c.max:g}")
        elif c.max is not None:
            parts.append(f"{name} <= {c.max:g}")
        else:
            parts.append(f"{name} >= {c.min:g}")
    return ", ".join(parts)


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def envelope(t: np.ndarray, y: np.ndarray, run: np.ndarray):
    """(times, p5, p50, p95) over the runs at each stored time (NaN where none is finite)."""
    times, ti = np.unique(t, return_inverse=True)
    runs, ri = np.unique(run, return_inverse=True)
    grid = np.full((len(runs), len(times)), np.nan)
    grid[ri, ti] = y
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # a time with no finite value
            lo, mid, hi = np.nanpercentile(grid, [5, 50, 95], axis=0)
    return times, lo, mid, hi


def _panels(labels: tuple[str, ...]) -> dict[str, list[str]]:
    """Variants crossed over several keys (``plant/controller``): one panel per value of
    all keys but the last, so a panel compares the last key's alternatives."""
    groups: dict[str, list[str]] = {}
    for label in labels:
        head = label.rsplit("/", 1)[0] if "/" in label else ""
        groups.setdefault(head, []).append(label)
    return groups


def envelope_figures(plan, traces, fig_dir: Path) -> list[Path]:
    plt = _plt()
    if traces.num_rows == 0:
        return []
    t = traces.column("t").to_numpy()
    run = traces.column("run").to_numpy()
    variant = traces.column("variant").to_numpy(zero_copy_only=False).astype(str)
    panels = _panels(plan.labels)
    out = []
    for s in plan.trace_signals:
        y = traces.column(s).to_numpy().astype(float)
        fig, axes = plt.subplots(len(panels), 1, figsize=(8, 3.6 * len(panels)),
                                 squeeze=False, sharex=True)
        for ax, (head, labels) in zip(axes[:, 0], panels.items(), strict=True):
            for label in labels:
                sel = variant == label
                if not sel.any():
                    continue
                times, lo, mid, hi = envelope(t[sel], y[sel], run[sel])
                short = label[len(head) + 1:] if head else label
                n = len(np.unique(run[sel]))
                (line,) = ax.plot(times, mid, label=f"{short} median (n = {n})")
                ax.fill_between(times, lo, hi, alpha=0.2, color=line.get_color(),
                                label=f"{short} 5th-95th percentile")
            ax.set_ylabel(trace_label(s))
            ax.set_title(f"{s}: median and 5th-95th percentile band over the runs"
                         f"{f' ({head})' if head else ''}", fontsize=9)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
        axes[-1, 0].set_xlabel("t [s]")
        out.append(_save(fig, fig_dir / f"envelope_{_safe(s)}.png"))
    return out


def metric_figures(plan, runs, summary, fig_dir: Path) -> list[Path]:
    plt = _plt()
    variant = runs.column("variant").to_numpy(zero_copy_only=False).astype(str)
    status = runs.column("status").to_numpy(zero_copy_only=False).astype(str)
    out = []
    sampled = [f.name for f in plan.factors if not f.is_seed]
    for m in plan.metric_names[:MAX_METRIC_FIGURES]:
        y = runs.column(m).to_numpy().astype(float)
        ok = np.isfinite(y) & (status == "completed")
        if not ok.any():
            continue
        fig, ax = plt.subplots(figsize=(6, 3.4))
        bins = np.histogram_bin_edges(y[ok], bins=min(30, max(5, int(ok.sum() ** 0.5))))
        for label in plan.labels:
            sel = ok & (variant == label)
            if sel.any():
                miss = int(((variant == label) & ~ok).sum())
                ax.hist(y[sel], bins=bins, alpha=0.5,
                        label=f"{label} (n = {int(sel.sum())}, {miss} without a value)")
        ax.set_xlabel(metric_label(m))
        ax.set_ylabel("runs")
        ax.legend(fontsize=7)
        ax.set_title(f"{m}: distribution per variant", fontsize=9)
        out.append(_save(fig, fig_dir / f"hist_{_safe(m)}.png"))
        # the factors it depends on most
        rows = summary["sensitivity"]["spearman"].get(plan.labels[0], {}).get(m, {})
        rho = {f: r for f, r in rows.items() if r.get("rho") is not None}
        top = sorted((f for f in sampled if f in rho), key=lambda f: -abs(rho[f]["rho"]))[:3]
        if top:
            fig, axes = plt.subplots(1, len(top), figsize=(5 * len(top), 3.4), squeeze=False,
                                     sharey=True)
            for ax, f in zip(axes[0], top, strict=True):
                x = runs.column(f).to_numpy().astype(float)
                for label in plan.labels:
                    sel = ok & (variant == label)
                    ax.scatter(x[sel], y[sel], s=8, alpha=0.6, label=label)
                r = rho[f]
                mark = "" if r["significant"] else ", not significant"
                ax.set_xlabel(f"{f}\nrho {r['rho']:+.2f} in {plan.labels[0]}, n = {r['n']}\n"
                              f"Holm p {r['p_holm']:.2g}{mark}", fontsize=8)
                ax.grid(True, alpha=0.3)
            axes[0][0].set_ylabel(metric_label(m))
            axes[0][0].legend(fontsize=7)
            fig.suptitle(f"{m} against the factors of largest |rho|", fontsize=9)
            out.append(_save(fig, fig_dir / f"scatter_{_safe(m)}.png"))
    return out


def sensitivity_figure(plan, summary, fig_dir: Path) -> list[Path]:
    plt = _plt()
    label = plan.labels[0]
    sob = summary["sensitivity"].get("sobol", {}).get(label)
    rho = summary["sensitivity"]["spearman"].get(label, {})
    n_runs = summary["variants"].get(label, {}).get("n", 0)
    out = []
    for m in plan.metric_names[:MAX_METRIC_FIGURES]:
        if sob and isinstance(sob.get(m), dict) and "error" not in sob[m]:
            names = list(sob[m])
            st = np.array([sob[m][n]["ST"] for n in names])
            s1 = np.array([sob[m][n]["S1"] for n in names])
            order = np.argsort(-st)
            fig, ax = plt.subplots(figsize=(6, 0.4 * len(names) + 1.2))
            yy = np.arange(len(names))
            ax.barh(yy - 0.2, st[order], 0.4, label="total ST", capsize=2,
                    xerr=[sob[m][names[i]]["ST_conf"] for i in order])
            ax.barh(yy + 0.2, s1[order], 0.4, label="first order S1", capsize=2,
                    xerr=[sob[m][names[i]]["S1_conf"] for i in order])
            ax.set_yticks(yy, [names[i] for i in order])
            ax.invert_yaxis()
            ax.axvline(0, color="k", lw=0.5)
            ax.set_xlabel("Sobol index (share of the variance); bars: 95 % bootstrap interval")
            ax.set_title(f"Sobol indices of {m}\n({label}, n = {n_runs} runs)", fontsize=9)
            ax.legend(fontsize=7)
        else:
            r = {f: v for f, v in rho.get(m, {}).items() if v.get("rho") is not None}
            if not r:
                continue
            names = sorted(r, key=lambda f: -abs(r[f]["rho"]))[:15]
            n = max(r[f]["n"] for f in names)
            fig, ax = plt.subplots(figsize=(6.5, 0.35 * len(names) + 1.6))
            yy = np.arange(len(names))
            vals = np.array([r[f]["rho"] for f in names])
            lo = np.array([r[f]["ci95"][0] if r[f]["ci95"][0] is not None else r[f]["rho"]
                           for f in names])
            hi = np.array([r[f]["ci95"][1] if r[f]["ci95"][1] is not None else r[f]["rho"]
                           for f in names])
            sig = np.array([r[f]["significant"] for f in names])
            colors = np.where(sig, "tab:blue", "lightgrey")
            ax.barh(yy, vals, color=colors, xerr=np.clip([vals - lo, hi - vals], 0, None),
                    capsize=2,
                    error_kw={"ecolor": "dimgrey", "lw": 0.8})
            ax.set_yticks(yy, [f"{f}{' *' if r[f]['significant'] else ''}" for f in names])
            for t, s_ in zip(ax.get_yticklabels(), sig, strict=True):
                t.set_color("k" if s_ else "grey")
            ax.invert_yaxis()
            ax.axvline(0, color="k", lw=0.5)
            ax.set_xlim(-1.05, 1.05)
            if n > 3:  # |rho| that chance alone exceeds in 5 % of samples, one factor
                from scipy import stats

                crit = math.tanh(float(stats.norm.ppf(0.975)) * math.sqrt(1.06 / (n - 3)))
                for x in (-crit, crit):
                    ax.axvline(x, color="tab:red", ls=":", lw=0.8)
            n_sig = int(sig.sum())
            ax.set_xlabel("Spearman rank correlation rho, 95 % interval (Fisher z);\n"
                          "blue, *: Holm-adjusted p < 0.05 over all "
                          f"{len(rho.get(m, {}))} factors; grey: not; red dotted: "
                          "about the 5 % chance level of one factor", fontsize=8)
            k = len(rho.get(m, {}))
            shown = f"the {len(names)} largest |rho| of {k} factors" if len(names) < k \
                else f"{k} factors"
            ax.set_title(f"{m}: rank correlation with {shown}\n({label}, n = {n} of {n_runs} "
                         f"runs with a value; {n_sig} of {k} factors survive the correction)",
                         fontsize=9)
        out.append(_save(fig, fig_dir / f"sensitivity_{_safe(m)}.png"))
    return out


def pass_rate_figure(plan, summary, fig_dir: Path) -> list[Path]:
    """Pass rate per variant with its Wilson 95 % interval, the criterion in the title."""
    if not plan.campaign.metrics.pass_:
        return []
    plt = _plt()
    labels = [lb for lb in plan.labels if summary["variants"].get(lb, {}).get("n")]
    if not labels:
        return []
    v = [summary["variants"][lb] for lb in labels]
    rate = np.array([x["pass_rate"] for x in v])
    lo = np.array([x["pass_ci95"][0] for x in v])
    hi = np.array([x["pass_ci95"][1] for x in v])
    fig, ax = plt.subplots(figsize=(6, 0.45 * len(labels) + 1.6))
    yy = np.arange(len(labels))
    err = np.clip([100 * (rate - lo), 100 * (hi - rate)], 0, None)  # rounding
    ax.barh(yy, 100 * rate, xerr=err, capsize=3,
            color="tab:green", alpha=0.7)
    ax.set_yticks(yy, [f"{lb} ({x['passed']}/{x['n']})" for lb, x in zip(labels, v,
                                                                             strict=True)])
    ax.invert_yaxis()
    ax.set_xlim(0, 100)
    ax.set_xlabel("pass rate [%], bars: Wilson 95 % interval")
    ax.set_title(f"pass: {criterion_text(plan)}\n(a failed run or a missing value fails)",
                 fontsize=9)
    return [_save(fig, fig_dir / "pass_rate.png")]


def heatmap_figures(plan, runs, fig_dir: Path) -> list[Path]:
    """For a grid over exactly two sampled factors: the median of each metric per cell."""
    sampled = [f for f in plan.factors if not f.is_seed]
    if plan.campaign.sampler != "grid" or len(sampled) != 2:
        return []
    plt = _plt()
    fx, fy = sampled
    x = runs.column(fx.name).to_numpy().astype(float)
    y = runs.column(fy.name).to_numpy().astype(float)
    variant = runs.column("variant").to_numpy(zero_copy_only=False).astype(str)
    xs, ys = np.unique(x), np.unique(y)
    out = []
    for label in plan.labels:
        for m in plan.metric_names[:MAX_METRIC_FIGURES]:
            z = runs.column(m).to_numpy().astype(float)
            grid = np.full((len(ys), len(xs)), np.nan)
            for i, yv in enumerate(ys):
                for j, xv in enumerate(xs):
                    v = z[(x == xv) & (y == yv) & (variant == label)]
                    v = v[np.isfinite(v)]
                    if len(v):
                        grid[i, j] = np.median(v)
            fig, ax = plt.subplots(figsize=(1.0 * len(xs) + 2.5, 0.6 * len(ys) + 1.8))
            im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis_r")
            ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs])
            ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys])
            ax.set_xlabel(fx.name)
            ax.set_ylabel(fy.name)
            n = int(((variant == label) & np.isfinite(z)).sum())
            for i in range(len(ys)):
                for j in range(len(xs)):
                    if np.isfinite(grid[i, j]):  # dark text on the light (low) cells
                        light = im.norm(grid[i, j]) < 0.5
                        ax.text(j, i, f"{grid[i, j]:.3g}", ha="center", va="center",
                                fontsize=7, color="k" if light else "w")
            fig.colorbar(im, ax=ax, label=f"median {metric_label(m)}")
            ax.set_title(f"median {m} per cell ({label}, n = {n} runs)", fontsize=9)
            out.append(_save(fig, fig_dir / f"heatmap_{_safe(label)}_{_safe(m)}.png"))
    return out


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.1f} %"


def answer_html(plan, summary) -> list[str]:
    """The answer first: pass rates with their intervals, the paired differences whose 95 %
    interval excludes 0, the sensitivities that survive Holm's correction."""
    e = html.escape
    out = ["<h2>The answer</h2>"]
    crit = criterion_text(plan)
    if crit:
        out.append(f"<p>Pass criterion: {e(crit)} (a failed run or a missing value fails). "
                   "Interval: Wilson 95 %.</p><table><tr><th>variant</th><th>passed / runs"
                   "</th><th>pass rate</th><th>95 % interval</th></tr>")
        for label, v in summary["variants"].items():
            lo, hi = v.get("pass_ci95", [None, None])
            out.append(f"<tr><td>{e(label)}</td><td>{v.get('passed', '-')} / {v['n']}</td>"
                       f"<td>{_pct(v['pass_rate'])}</td><td>[{_pct(lo)}, {_pct(hi)}]</td></tr>")
        out.append("</table>")
    else:
        out.append("<p>No pass criterion: the file sets no [metrics.pass].</p>")
    sig = [(p, m, d) for p in summary["pairs"] for m, d in p["metrics"].items()
           if d.get("significant")]
    n_tests = sum(len(p["metrics"]) for p in summary["pairs"])
    if summary["pairs"]:
        out.append(f"<p>Paired differences (same samples, paired t, 95 %): {len(sig)} of "
                   f"{n_tests} exclude 0 (not corrected for the {n_tests} comparisons: "
                   "read them as one test each).</p>")
        if sig:
            out.append("<table><tr><th>metric</th><th>a - b</th><th>n</th><th>mean</th>"
                       "<th>95 % interval</th><th>p</th><th>better</th></tr>")
            higher = set(plan.campaign.metrics.higher_is_better)
            for p, m, d in sig:
                a_better = (d["mean_diff"] > 0) == (m in higher)
                out.append(f"<tr><td>{e(m)}</td><td>{e(p['a'])} - {e(p['b'])}</td>"
                           f"<td>{d['n']}</td><td>{_fmt(d['mean_diff'])}</td>"
                           f"<td>[{_fmt(d['ci95'][0])}, {_fmt(d['ci95'][1])}]</td>"
                           f"<td>{d['p']:.2g}</td><td>{e(p['a'] if a_better else p['b'])}"
                           "</td></tr>")
            out.append("</table>")
    rows = []
    for label, per_m in summary["sensitivity"]["spearman"].items():
        for m, per_f in per_m.items():
            rows += [(label, m, f, r) for f, r in per_f.items() if r.get("significant")]
    n_fac = max((len(per_f) for per_m in summary["sensitivity"]["spearman"].values()
                 for per_f in per_m.values()), default=0)
    out.append(f"<p>Sensitivities (Spearman rho, Holm-corrected over the {n_fac} factors per "
               f"variant and metric, family-wise 5 %; interval Fisher z 95 %): {len(rows)} "
               "survive.</p>")
    if rows:
        out.append("<table><tr><th>metric</th><th>variant</th><th>factor</th><th>rho</th>"
                   "<th>95 % interval</th><th>n</th><th>p (Holm)</th></tr>")
        for label, m, f, r in sorted(rows, key=lambda t: (t[1], t[0], -abs(t[3]["rho"]))):
            out.append(f"<tr><td>{e(m)}</td><td>{e(label)}</td><td>{e(f)}</td>"
                       f"<td>{r['rho']:+.2f}</td><td>[{r['ci95'][0]:+.2f}, "
                       f"{r['ci95'][1]:+.2f}]</td><td>{r['n']}</td>"
                       f"<td>{r['p_holm']:.2g}</td></tr>")
        out.append("</table>")
    return out


def build_html(plan, summary, figures: list[Path]) -> str:
    out = ["<!doctype html><html><head><meta charset='utf-8'>",
           f"<title>campaign {html.escape(plan.name)}</title><style>",
           "body{font-family:sans-serif;margin:2em;max-width:1300px}",
           "table{border-collapse:collapse;margin:1em 0}",
           "td,th{border:1px solid #ccc;padding:3px 8px;text-align:right;font-size:90%}",
           "th:first-child,td:first-child{text-align:left}",
           "img{max-width:48%;margin:4px;border:1px solid #eee}</style></head><body>",
           f"<h1>campaign {html.escape(plan.name)}</h1>",
           f"<p>{html.escape(plan.campaign.description)}</p>",
           f"<p>{plan.n_runs} samples ({plan.campaign.sampler}) x {len(plan.labels)} variants "
           f"({html.escape(', '.join(plan.labels))}), {len(plan.factors)} factors.</p>",
           *answer_html(plan, summary),
           f"<h2>The design</h2><p>{plan.n_runs} samples ({plan.campaign.sampler}, "
           f"seed {plan.campaign.seed}) x "
           f"{len(plan.labels)} variants; factors: "
           f"{html.escape(', '.join(f.name for f in plan.factors)) or 'none'}</p>"]
    out.append("<h2>Variants</h2><table><tr><th>variant</th><th>runs</th><th>completed</th>"
               "<th>failure rate</th><th>pass rate</th></tr>")
    for label, v in summary["variants"].items():
        out.append(f"<tr><td>{html.escape(label)}</td><td>{v['n']}</td><td>{v['completed']}"
                   f"</td><td>{_fmt(v['failure_rate'])}</td><td>{_fmt(v['pass_rate'])}</td>"
                   "</tr>")
    out.append("</table><h2>Metrics</h2><table><tr><th>metric</th><th>variant</th>"
               "<th>mean</th><th>std</th><th>p5</th><th>p50</th><th>p95</th><th>min (run)</th>"
               "<th>max (run)</th><th>missing</th></tr>")
    for m in plan.metric_names:
        for label, v in summary["variants"].items():
            d = v["metrics"][m]
            out.append(f"<tr><td>{html.escape(m)}</td><td>{html.escape(label)}</td>"
                       + "".join(f"<td>{_fmt(d[k])}</td>" for k in ("mean", "std", "p5", "p50",
                                                                     "p95"))
                       + f"<td>{_fmt(d['min'])} ({_fmt(d['min_run'])})</td>"
                       f"<td>{_fmt(d['max'])} ({_fmt(d['max_run'])})</td>"
                       f"<td>{d['missing']}</td></tr>")
    out.append("</table>")
    if summary["pairs"]:
        out.append("<h2>Paired differences (same samples)</h2><table><tr><th>metric</th>"
                   "<th>a - b</th><th>n</th><th>mean</th><th>95 % interval</th>"
                   "<th>p</th><th>a better in</th></tr>")
        for p in summary["pairs"]:
            for m, d in p["metrics"].items():
                lo, hi = d["ci95"]
                out.append(f"<tr><td>{html.escape(m)}</td><td>{html.escape(p['a'])} - "
                           f"{html.escape(p['b'])}</td><td>{d['n']}</td>"
                           f"<td>{_fmt(d['mean_diff'])}</td><td>[{_fmt(lo)}, {_fmt(hi)}]</td>"
                           f"<td>{_fmt(d.get('p'))}</td><td>{_fmt(d['win_rate'])}</td></tr>")
        out.append("</table>")
    out.append("<h2>Figures</h2>")
    for f in figures:
        data = base64.b64encode(f.read_bytes()).decode()
        out.append(f"<img alt='{html.escape(f.stem)}' src='data:image/png;base64,{data}'>")
    out.append("</body></html>")
    return "\n".join(out)


def write_report(plan, out: Path, runs, summary, stream=None) -> Path:
    """Draw the figures into ``out/figures`` and write ``out/campaign.html``."""
    import pyarrow.parquet as pq

    stream = stream or sys.stderr
    fig_dir = out / "figures"
    fig_dir.mkdir(exist_ok=True)
    print(f"campaign {plan.name}: drawing the figures into {fig_dir}", file=stream, flush=True)
    traces = pq.read_table(out / "traces.parquet")
    figures = (pass_rate_figure(plan, summary, fig_dir)
               + envelope_figures(plan, traces, fig_dir) + heatmap_figures(plan, runs, fig_dir)
               + metric_figures(plan, runs, summary, fig_dir)
               + sensitivity_figure(plan, summary, fig_dir))
    page = out / "campaign.html"
    tmp = out / ".campaign.html.tmp"
    tmp.write_text(build_html(plan, summary, figures), encoding="utf-8")
    tmp.replace(page)
    return page
