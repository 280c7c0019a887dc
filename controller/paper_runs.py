"""The paper's two experiments as plain-numpy closed loops; prints the docs/controller.md figures.

    python -m remus_cosim.controller.paper_runs [--t-steer 100] [--h 0.01] [--delay 1] [--six-dof]

Steering (paper Sec. 5.1): eta0 = [x, y] = [1, 0], nu0 = [u, v] = [0.05, 0.05],
circle x_d = 10 cos(0.2 t) + 1, y_d = 10 sin(0.2 t); figure: RMS position error
over t >= 20 s. Diving (Sec. 5.2): [z, theta, w, q] = [0.6, 0.3, 0.5, 0.5],
regulation to 0; figures: |z| and |theta| at 10 s. The controller sees the
plant outputs of the previous step (delay = 1, as a Jacobi co-simulation).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from remus_cosim.plant.paper_models import PaperDivingPlant, PaperSteeringPlant

from .allocation import AllocationParams
from .baselines import ComputedTorque, Pid, boundary_layer_smc, pd
from .closed_loop import simulate
from .guidance import CircleLos
from .rbf import grid_centres
from .rbf_smc import preset
from .reference import Circle, Constant, LosCircle

STEER_ETA0 = np.array([1.0, 0.0, 0, 0, 0, 0])
STEER_NU0 = np.array([0.05, 0.05, 0, 0, 0, 0])
DIVE_ETA0 = np.array([0, 0, 0.6, 0, 0.3, 0])
DIVE_NU0 = np.array([0, 0, 0.5, 0, 0.5, 0])


def steering_run(controller, t_end=100.0, h=0.01, delay=1, reference=None, current=(0, 0, 0)):
    r = simulate(PaperSteeringPlant(), controller, reference or Circle(), STEER_ETA0, STEER_NU0,
                 t_end, h, delay=delay, current_ned=current)
    m = r["t"] >= 20.0 - 1e-9
    err = np.hypot(*(r["eta"][m, :2] - r["eta_d"][m, :2]).T)
    r["rms_after_20"] = float(np.sqrt(np.mean(err**2)))
    return r


def diving_run(controller, t_end=10.0, h=0.01, delay=1):
    r = simulate(PaperDivingPlant(), controller, Constant(), DIVE_ETA0, DIVE_NU0, t_end, h,
                 delay=delay)
    r["z_end"], r["theta_end"] = float(r["eta"][-1, 2]), float(r["eta"][-1, 4])
    return r


def six_dof_runs(h=0.01):
    """auv_6dof on Prestero's 6-DOF plant: a depth/heading step and an LOS circle."""
    from remus_cosim.plant.params import load_parameter_set
    from remus_cosim.plant.remus6dof import Remus6DOFPlant

    p = load_parameter_set()
    alloc = AllocationParams.from_params(p)
    plant = Remus6DOFPlant(p)
    cruise = np.array([1.5, 0, 0, 0, 0, 0.0])
    # cruising start: the propeller already at Prestero's nominal 1500 rpm
    x0 = plant.initial_state(np.zeros(6), cruise, actuators=(0.0, 0.0, 1500.0))
    ctrls = [("RBF-SMC AUV_6DOF", preset("auv_6dof", alloc=alloc)),
             ("PD on s", pd("auv_6dof", alloc=alloc)), ("PID", Pid(mode="auv_6dof", alloc=alloc)),
             ("boundary-layer SMC", boundary_layer_smc("auv_6dof", alloc=alloc))]
    print(f"auv_6dof, Prestero 6-DOF, h = {h} s: step to z = 5 m, psi = 0.5 rad, u = 1.5 m/s; "
          f"values at 60 s")
    step = Constant(eta_d=(0, 0, 5.0, 0, 0, 0.5), u_d=1.5)
    for name, c in ctrls:
        r = simulate(plant, c, step, np.zeros(6), cruise, 60.0, h, x0=x0)
        print(f"  {name:20s} z {r['eta'][-1, 2]:.4f} m  psi {r['eta'][-1, 5]:.4f} rad  "
              f"u {r['nu'][-1, 0]:.4f} m/s  theta {r['eta'][-1, 4]:+.4f} rad  "
              f"min theta {r['eta'][:, 4].min():+.3f} rad")
    R = 10.0
    los = LosCircle(los=CircleLos(centre=(R, 0.0), radius=R), z_d=2.0, u_d=1.5)
    print("auv_6dof LOS circle R = 10 m at z = 2 m, 1.5 m/s: RMS radial error over 60..120 s")
    for name, c in ctrls:
        r = simulate(plant, c, los, np.zeros(6), cruise, 120.0, h, x0=x0)
        m = r["t"] >= 60.0
        radial = np.hypot(r["eta"][m, 0] - R, r["eta"][m, 1]) - R
        print(f"  {name:20s} {np.sqrt(np.mean(radial**2)):.3f} m  max|z - 2| "
              f"{np.abs(r['eta'][m, 2] - 2).max():.4f} m  rudder TV "
              f"{np.abs(np.diff(r['rudder'][m])).sum():.2f} rad")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-steer", type=float, default=100.0)
    ap.add_argument("--h", type=float, default=0.01)
    ap.add_argument("--delay", type=int, default=1)
    ap.add_argument("--six-dof", action="store_true", help="also the auv_6dof runs")
    a = ap.parse_args(argv)
    print(f"steering, {a.t_steer:g} s, h = {a.h} s, delay = {a.delay}: "
          f"RMS |p - p_d| over t >= 20 s")
    for name, c in [("RBF-SMC Gamma=15", preset("paper_steering")),
                    ("RBF-SMC Gamma=100", preset("paper_steering", Gamma=100.0)),
                    ("RBF-SMC 7x7 grid", preset("paper_steering", widths=1.0,
                                                centres=grid_centres(-1.5, 1.5, 7))),
                    ("PD on s", pd("paper_steering")), ("PID", Pid(mode="paper_steering")),
                    ("boundary-layer SMC", boundary_layer_smc("paper_steering")),
                    ("computed torque", ComputedTorque(mode="paper_steering"))]:
        t0 = time.perf_counter()
        r = steering_run(c, a.t_steer, a.h, a.delay)
        print(f"  {name:20s} {r['rms_after_20']:.4f} m   max|tau| {np.abs(r['tau']).max():7.1f} N"
              f"   ||W|| end {r['W_norm'][-1]:7.2f}   ({time.perf_counter() - t0:.1f} s wall)")
    print(f"diving, 10 s, h = {a.h} s, delay = {a.delay}: z and theta at 10 s")
    for name, c in [("RBF-SMC Gamma=15", preset("paper_diving")), ("PD on s", pd("paper_diving")),
                    ("PID", Pid(mode="paper_diving")),
                    ("boundary-layer SMC", boundary_layer_smc("paper_diving")),
                    ("computed torque", ComputedTorque(mode="paper_diving"))]:
        r = diving_run(c, 10.0, a.h, a.delay)
        print(f"  {name:20s} z {r['z_end'] * 100:+8.4f} cm   theta {r['theta_end']:+.2e} rad")
    if a.six_dof:
        six_dof_runs(a.h)


if __name__ == "__main__":
    main()
