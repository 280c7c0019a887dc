"""Warnings about what a campaign file asks and its samples can not give.

Nothing here refuses a file (campaign_spec does that); these are said by
``validate`` and in a campaign's first lines, before any run, so that a
sensitivity ranking over fewer samples than factors, or a pass criterion
that the run's stop time or the metrics' transient makes impossible (a
silent 0 % pass rate), is known before the hours are spent.
"""

from __future__ import annotations

import math

ALPHA = 0.05
FIELLER_VAR = 1.06  # as analysis.campaign_stats: Var(atanh(rho_s)) ~ 1.06 / (n - 3)
WEAK_RHO = 0.8  # a design that can only find |rho| above this finds only the obvious

# metrics that are a time since the run's start (s): none can exceed the run's length
_TIME_FIELDS = ("settling_time", "completion_time")
# metrics that are judged after [metrics] transient: none exist when it covers the run
_JUDGED_KINDS = ("errors.", "circles.", "paths.")
_FRACTIONS = ("judged_fraction", "saturated_fraction")
_JUDGED_FIELDS = ("rms", "max", "mean")  # the fields computed after the transient only


def smallest_detectable_rho(n: int, k: int) -> float:
    """|rho| that reaches Holm's first step (p < alpha / k) with n samples, Fisher z."""
    from scipy import stats

    if n <= 3:
        return 1.0
    z = float(stats.norm.ppf(1 - ALPHA / (2 * max(k, 1))))
    return math.tanh(z * math.sqrt(FIELLER_VAR / (n - 3)))


def samples_for_rho(rho: float, k: int) -> int:
    """The fewest samples with which |rho| = rho reaches Holm's first step over k factors."""
    n = 4
    while smallest_detectable_rho(n, k) > rho:
        n += 1
    return n


def campaign_warnings(plan) -> list[str]:
    """One sentence per thing the plan's samples or run length make impossible or weak."""
    out: list[str] = []
    c = plan.campaign
    n = plan.n_runs
    sampled = [f for f in plan.factors if not f.is_seed]
    k = len(sampled)
    if k and c.sampler != "sobol":
        if n < k:
            out.append(f"{n} samples for {k} sampled factors: fewer samples than factors, "
                       "a sensitivity ranking is noise (chance alone gives large |rho|); "
                       f"use runs = {max(k, samples_for_rho(0.5, k))} at least (no fewer "
                       "samples than factors, and a |rho| of 0.5 then survives Holm's "
                       "correction)")
        rho = smallest_detectable_rho(n, k)
        if n >= k and rho > WEAK_RHO:
            out.append(f"{n} samples for {k} factors: only |rho| above {rho:.2f} can survive "
                       "Holm's correction; a moderate dependence will not be found")
    if c.metrics.pass_ and 0 < n < 10:
        from remus_cosim.analysis.campaign_stats import wilson

        lo, hi = wilson(n // 2, n)
        out.append(f"{n} samples for a pass rate: its 95 % interval is up to "
                   f"{100 * (hi - lo):.0f} points wide")
    # variants of one run length and transient are judged once, named only if they differ
    groups: dict[tuple[float, float, float], list[str]] = {}
    for v in plan.variants or ():
        groups.setdefault((v.start, v.stop, v.metrics.transient), []).append(v.label)
    judged = [m for m in plan.metric_names
              if m.startswith(_JUDGED_KINDS) and m.rsplit(".", 1)[-1] in _JUDGED_FIELDS]
    for (_start, stop, transient), labels in groups.items():
        if judged and transient >= stop:
            where = "" if len(groups) == 1 else f" in {', '.join(labels)}"
            out.append(f"the metrics' transient ({transient:g} s) is not before the stop time "
                       f"({stop:g} s){where}: {', '.join(judged)} will have no value")
    for name, crit in c.metrics.pass_.items():
        field = name.rsplit(".", 1)[-1]
        for (start, stop, transient), labels in groups.items():
            length = stop - start
            where = name if len(groups) == 1 else f"{name} in {', '.join(labels)}"
            if field in _TIME_FIELDS:
                if crit.min is not None and crit.min > length:
                    out.append(f"pass criterion {where} >= {crit.min:g} s is impossible: "
                               f"the run lasts {length:g} s; every run fails")
                elif crit.max is not None and crit.max > length:
                    out.append(f"pass criterion {where} <= {crit.max:g} s in a run of "
                               f"{length:g} s: what comes after {length:g} s is never seen "
                               "and fails (a pass rate of 0 % if nothing settles by then); "
                               f"make the run at least {crit.max:g} s (simulation stop)")
            if name.startswith(_JUDGED_KINDS) and transient >= stop:
                out.append(f"pass criterion on {where}: the metrics' transient "
                           f"({transient:g} s) is not before the stop time "
                           f"({stop:g} s), nothing is judged and every run fails")
            if field in _FRACTIONS and ((crit.min is not None and crit.min > 1)
                                        or (crit.max is not None and crit.max < 0)):
                out.append(f"pass criterion on {where}: a fraction lies in [0, 1]; "
                           "every run fails")
    return out


def say_warnings(plan, stream, prefix: str = "") -> list[str]:
    ws = campaign_warnings(plan)
    for w in ws:
        print(f"{prefix}warning: {w}", file=stream, flush=True)
    return ws
