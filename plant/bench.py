"""Benchmark: microseconds per RK4 step of the plants (``python -m remus_cosim.plant.bench``).

Target for the 6-DOF model: <= 40 us per RK4 step (one substep) on the
project's 2-core machine. Prints numbers; it asserts nothing.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from .integrators import rk4_step
from .interface import PlantInputs
from .paper_models import PaperDivingPlant, PaperSteeringPlant
from .params import load_parameter_set
from .remus6dof import Remus6DOFPlant, rhs


def _per_step_us(step, x, n: int, repeats: int) -> tuple[float, float]:
    """Best (wall-clock, process CPU) microseconds per call over the repeats.

    CPU time (time.process_time) is what this process itself spent; on a machine
    shared with other jobs it is the steadier figure, wall-clock the honest one.
    """
    best_wall = best_cpu = float("inf")
    for _ in range(repeats):
        xk = x
        t0, c0 = time.perf_counter(), time.process_time()
        for _k in range(n):
            xk = step(xk)
        best_wall = min(best_wall, (time.perf_counter() - t0) / n * 1e6)
        best_cpu = min(best_cpu, (time.process_time() - c0) / n * 1e6)
    return best_wall, best_cpu


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m remus_cosim.plant.bench", description=__doc__)
    ap.add_argument("--steps", type=int, default=20000, help="steps per timing run")
    ap.add_argument("--repeats", type=int, default=5, help="timing runs (best is reported)")
    ap.add_argument("--params", default="prestero2001", help="parameter set name or path")
    args = ap.parse_args(argv)
    p = load_parameter_set(args.params)
    h = 0.01
    plant = Remus6DOFPlant(p, substeps=1)
    x0 = plant.initial_state(np.zeros(6), np.array([1.5, 0, 0, 0, 0, 0]))
    calm = [0.05, 0.02, 1500.0, 0, 0, 0, 0, 0, 0, 0.0, 0.0, 0.0]
    current = calm[:9] + [0.2, -0.1, 0.0]
    inputs = PlantInputs(rudder=0.05, stern_plane=0.02, propeller_rpm=1500.0)
    rows = [
        ("6dof fast, step_u, no current", _per_step_us(
            lambda x: plant.step_u(x, calm, h), x0, args.steps, args.repeats)),
        ("6dof fast, step_u, with current", _per_step_us(
            lambda x: plant.step_u(x, current, h), x0, args.steps, args.repeats)),
        ("6dof fast, Plant.step(PlantInputs)", _per_step_us(
            lambda x: plant.step(x, inputs, 0.0, h), x0, args.steps, args.repeats)),
        ("6dof reference rhs (matrices)", _per_step_us(
            lambda x: rk4_step(lambda t, y: rhs(t, y, np.array(current), p), 0.0, x, h),
            x0, max(args.steps // 50, 50), 2)),
    ]
    tau_in = PlantInputs(tau_ext=np.array([1.0, 1.0, 1.0, 0.0, 1.0, 0.0]))
    for plant_r in (PaperDivingPlant(p), PaperSteeringPlant(p)):
        xr = plant_r.initial_state(np.zeros(6), np.array([1.5, 0, 0, 0, 0, 0]))
        rows.append((f"{type(plant_r).__name__}.step", _per_step_us(
            lambda x, pr=plant_r: pr.step(x, tau_in, 0.0, h), xr,
            max(args.steps // 10, 100), 2)))
    print(f"RK4, one substep of {h} s, parameter set {p.name}; best of {args.repeats} runs; "
          "target for the 6-DOF fast path: <= 40 us")
    print(f"  {'':40s} {'wall':>9s}    {'cpu':>9s}")
    for name, (wall, cpu) in rows:
        print(f"  {name:40s} {wall:9.1f} us {cpu:9.1f} us  per step")
    try:
        load = os.getloadavg()[0]
        print(f"  (1-min load average {load:.2f} on {os.cpu_count()} cores: other jobs "
              "slow the wall-clock figures)")
    except OSError:
        pass


if __name__ == "__main__":
    main()
