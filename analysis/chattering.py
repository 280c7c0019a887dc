"""The chattering table: robust terms sign, sat, tanh and the PID, on the same sensor noise.

``python -m remus_cosim.analysis.chattering --fmu-dir build/fmus`` runs
``remus6dof_depth_heading_sensors`` (controller on NavigationSensors
measurements, seed 1) once per controller: the RbfSmcController in mode
auv_6dof with ``robust`` = sign, sat and tanh (the mode's phi = 0.05 for
sat and tanh), and the PidController; then the same four on the true state
(``remus6dof_depth_heading``, no sensors) for contrast. It prints one
Markdown table (the one in README.md and docs/controller.md).

Figures, over the steady phase ``t >= --after`` (default 60 s; both steps
happen at 10 s and settle by 34 s):

- fin total variation per second, ``sum |delta_{k+1} - delta_k| / T``
  (``analysis.metrics.control_figures``), of the fins after their limit and
  lag (``plant.rudder_actual``, ``plant.stern_plane_actual``) and of the
  controller's commands (``controller.rudder``, ``controller.stern_plane``);
- tracking error of the true state, RMS of ``z_d - z`` and of the wrapped
  ``psi_d - psi`` (``analysis.metrics.error_signal``).

The noise is the same in every run with sensors: each sensor channel has
its own random stream and samples on a fixed schedule, so the controller
cannot change the noise it sees.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .metrics import after, control_figures, error_signal, rms

SENSORS = "remus6dof_depth_heading_sensors"
IDEAL = "remus6dof_depth_heading"
CASES = (  # label, overrides
    ("RBF-SMC, sign", ('controller.robust="sign"',)),
    ("RBF-SMC, sat", ('controller.robust="sat"',)),
    ("RBF-SMC, tanh", ('controller.robust="tanh"',)),
    ("PID", ("controller.fmu=PidController",)),
)


@dataclass(frozen=True)
class Row:
    label: str
    sensors: bool
    rudder_tv: float  # rad/s, fin after limit and lag
    stern_tv: float  # rad/s
    rudder_cmd_tv: float  # rad/s, controller command
    stern_cmd_tv: float  # rad/s
    depth_rms: float  # m
    heading_rms: float  # rad


def figures(t: np.ndarray, col, label: str, sensors: bool, t_from: float) -> Row:
    """The row of one run from its recorded columns (``col(name) -> array``)."""
    late = t >= t_from - 1e-9
    tv = {n: control_figures(t[late], col(n)[late])["total_variation_per_s"]
          for n in ("plant.rudder_actual", "plant.stern_plane_actual", "controller.rudder",
                    "controller.stern_plane")}
    depth = error_signal([col("plant.eta[3]")], [col("reference.eta_d[3]")])
    heading = error_signal([col("plant.eta[6]")], [col("reference.eta_d[6]")], angle=True)
    return Row(label, sensors, tv["plant.rudder_actual"], tv["plant.stern_plane_actual"],
               tv["controller.rudder"], tv["controller.stern_plane"],
               rms(after(t, depth, t_from)), rms(after(t, heading, t_from)))


def run_case(name: str, overrides: tuple[str, ...], fmu_dir: str | Path, seed: int):
    from remus_cosim.runner.master import master_for
    from remus_cosim.scenarios import SHIPPED_DIR
    from remus_cosim.scenarios.schema import load_scenario

    extra = (f"sensors.seed={seed}",) if name == SENSORS else ()
    sc = load_scenario(SHIPPED_DIR / f"{name}.toml", overrides=[*overrides, *extra],
                       fmu_dir=fmu_dir)
    m, fmus = master_for(sc)
    try:
        result = m.run()
    finally:
        fmus.close()
    if result.status != "completed":
        raise SystemExit(f"{name} {' '.join(overrides)}: {result.message}")
    return result


def table(fmu_dir: str | Path, seed: int = 1, t_from: float = 60.0) -> list[Row]:
    rows = []
    for name, sensors in ((SENSORS, True), (IDEAL, False)):
        for label, overrides in CASES:
            r = run_case(name, overrides, fmu_dir, seed)
            rows.append(figures(r.times, r.column, label, sensors, t_from))
    return rows


def markdown(rows: list[Row], t_from: float) -> str:
    deg = 180.0 / math.pi
    lines = ["| controller | measurements | fin TV rudder / stern plane (deg/s) | "
             "command TV rudder / stern plane (deg/s) | depth RMS (cm) | heading RMS (deg) |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r.label} | {'sensors' if r.sensors else 'true state'} | "
                     f"{r.rudder_tv * deg:.3g} / {r.stern_tv * deg:.3g} | "
                     f"{r.rudder_cmd_tv * deg:.3g} / {r.stern_cmd_tv * deg:.3g} | "
                     f"{r.depth_rms * 100:.3g} | {r.heading_rms * deg:.3g} |")
    lines.append(f"\n(t >= {t_from:g} s; TV: total variation per second)")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m remus_cosim.analysis.chattering",
                                 description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--fmu-dir", default="build/fmus")
    ap.add_argument("--seed", type=int, default=1, help="NavigationSensors seed")
    ap.add_argument("--after", type=float, default=60.0, help="start of the steady phase, s")
    a = ap.parse_args(argv)
    print(markdown(table(a.fmu_dir, a.seed, a.after), a.after))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
