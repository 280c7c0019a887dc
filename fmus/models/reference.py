"""Reference: the paper's set-points and trajectories, and line-of-sight guidance.

Thin slave over ``controller.reference``: ``trajectory`` picks the shape, the
other parameters fill its fields. The outputs after doStep(t, h) are the
reference at t + h with analytic derivatives; the line-of-sight shapes use
the measured ``eta`` input held over the step. The initial outputs are the
reference at the start time.
"""

from __future__ import annotations

import math

import numpy as np

from remus_cosim.controller.guidance import CircleLos, LineLos, WaypointLos
from remus_cosim.controller.reference import TRAJECTORIES, make_reference

from ..base import Diverged, ParameterProblem, PortSlave, all_finite, grid_time
from ..ports import ETA_DDOT_UNITS, ETA_DOT_UNITS, ETA_LABELS, ETA_UNITS, Port, vector

N_STEPS = 4  # step set-points offered as parameters
N_WAYPOINTS = 8  # waypoints offered as parameters
AUTO = -1.0


def _step_ports() -> tuple[Port, ...]:
    ports: list[Port] = []
    for k in range(1, N_STEPS + 1):
        ports.append(Port(f"step_time[{k}]", "parameter",
                          f"Time of step set-point {k} (step; set-point 1 holds from the start)",
                          unit="s", start=0.0 if k == 1 else float(10 * (k - 1))))
        ports += vector(f"step{k}_eta_d", "parameter", ETA_LABELS, ETA_UNITS,
                        f"Step set-point {k}", start=0.0)
    return tuple(ports)


OUTPUTS = ("eta_d", "eta_d_dot", "eta_d_ddot", "u_d")


class Reference(PortSlave):
    MODEL_DESCRIPTION = ("Reference generator: circle, constant, step, helix, waypoints and "
                         "line-of-sight guidance, with analytic first and second derivatives")
    INITIAL_INPUTS = dict.fromkeys(OUTPUTS, ("eta",))  # line-of-sight guidance reads eta
    DOC_EQUATIONS = """
<ul>
<li>circle (paper Sec. 5.1): <code>x_d = c_x + R cos(omega t + phase)</code>,
<code>y_d = c_y + R sin(omega t + phase)</code>, psi_d the path tangent; helix adds
<code>z_d = z + climb_rate t</code>.</li>
<li>constant: eta_d = const_eta_d; step: set-points step{k}_eta_d from step_time[k], each
jump blended by the quintic 10 s^3 - 15 s^4 + 6 s^5 over rise_time (0: a true step).</li>
<li>waypoints: rest-to-rest minimum-jerk legs through the first wp_count points.</li>
<li>los_circle / los_line / los_waypoints (legs through the first wp_count points,
switching within accept_radius): psi_d from line-of-sight guidance on the measured position
(input eta), <code>psi_d = alpha - atan(y_e / lookahead)</code>, depth z_d, speed u_d.</li>
</ul>
<p>Derivatives are analytic. The outputs after doStep(t, h) are the reference at t + h.</p>
"""
    PORTS = (
        *vector("eta", "input", ETA_LABELS, ETA_UNITS,
                "Measured position and attitude (line-of-sight guidance only)", start=0.0),
        *vector("eta_d", "output", ETA_LABELS, ETA_UNITS, "Reference eta_d"),
        *vector("eta_d_dot", "output", ETA_LABELS, ETA_DOT_UNITS,
                "First time derivative of eta_d (analytic)"),
        *vector("eta_d_ddot", "output", ETA_LABELS, ETA_DDOT_UNITS,
                "Second time derivative of eta_d (analytic)"),
        Port("u_d", "output", "Surge speed reference", unit="m/s"),
        Port("trajectory", "parameter", "Shape of the reference",
             type="Integer", start="circle", choices=tuple(TRAJECTORIES)),
        Port("radius", "parameter", "Circle radius R (circle, helix, los_circle; paper 10 m)",
             unit="m", start=10.0, min=0.0),
        Port("omega", "parameter", "Angular rate of the circle (paper 0.2 rad/s as printed)",
             unit="rad/s", start=0.2),
        *vector("centre", "parameter", ("x, north", "y, east"), "m",
                "Circle centre (paper (1, 0) m)", start=(1.0, 0.0)),
        Port("phase", "parameter", "Phase of the circle at t = 0", unit="rad", start=0.0),
        Port("z_d", "parameter", "Depth of circle, helix start and line-of-sight shapes",
             unit="m", start=0.0),
        Port("climb_rate", "parameter", "Depth rate of the helix (positive: descending)",
             unit="m/s", start=0.05),
        Port("u_d_set", "parameter", "Surge speed reference; -1: the shape's default (circle: "
             "|R omega|; constant, step: 0; waypoints: the path speed; line of sight: 1.5)",
             unit="m/s", start=AUTO, min=AUTO),
        *vector("const_eta_d", "parameter", ETA_LABELS, ETA_UNITS,
                "Set-point of the constant shape (paper diving: 0)", start=0.0),
        Port("step_count", "parameter", f"Number of step set-points used (1..{N_STEPS})",
             type="Integer", start=2, min=1, max=N_STEPS),
        *_step_ports(),
        Port("rise_time", "parameter", "Quintic blend time of each step; 0: a true step",
             unit="s", start=0.0, min=0.0),
        Port("wp_count", "parameter", f"Number of waypoints used (2..{N_WAYPOINTS}); los_line "
             "uses the first two", type="Integer", start=2, min=2, max=N_WAYPOINTS),
        *vector("wp_x", "parameter", [f"waypoint {k}" for k in range(1, N_WAYPOINTS + 1)], "m",
                "Waypoint x (north)", start=[0.0, 100.0] + [0.0] * (N_WAYPOINTS - 2)),
        *vector("wp_y", "parameter", [f"waypoint {k}" for k in range(1, N_WAYPOINTS + 1)], "m",
                "Waypoint y (east)", start=0.0),
        *vector("wp_z", "parameter", [f"waypoint {k}" for k in range(1, N_WAYPOINTS + 1)], "m",
                "Waypoint z (down)", start=0.0),
        Port("wp_speed", "parameter", "Mean speed of each waypoint leg", unit="m/s",
             start=1.0, min=0.0),
        Port("lookahead", "parameter", "Line-of-sight lookahead distance", unit="m",
             start=4.0, min=0.0),
        Port("direction", "parameter", "los_circle direction: +1 angle increasing (the paper's "
             "circle), -1 the other way", type="Integer", start=1, min=-1, max=1),
        Port("accept_radius", "parameter", "los_waypoints: switch to the next leg within this "
             "distance of the leg's end (or past it)", unit="m",
             start=WaypointLos(((0.0, 0.0), (1.0, 0.0))).accept_radius, min=0.0),
    )

    def make_trajectory(self):
        v = self.v
        name = self.item("trajectory")
        u = None if v["u_d_set"] == AUTO else v["u_d_set"]
        if v["u_d_set"] < 0 and u is not None:
            raise ParameterProblem(f"parameter u_d_set = {u!r} is negative")
        centre = tuple(self.vec("centre"))
        if name in ("circle", "helix"):
            kw = {"radius": v["radius"], "omega": v["omega"], "centre": centre,
                  "phase": v["phase"], "u_d": u}
            if name == "circle":
                kw["z"] = v["z_d"]
            else:
                kw.update(z0=v["z_d"], climb_rate=v["climb_rate"])
            return make_reference(name, **kw)
        if name == "constant":
            return make_reference(name, eta_d=tuple(self.vec("const_eta_d")), u_d=u or 0.0)
        if name == "step":
            n = v["step_count"]
            return make_reference(
                name, times=tuple(v[f"step_time[{k}]"] for k in range(1, n + 1)),
                values=tuple(tuple(self.vec(f"step{k}_eta_d")) for k in range(1, n + 1)),
                rise_time=v["rise_time"], u_d=u or 0.0)
        n = v["wp_count"]
        pts = np.column_stack([self.vec("wp_x"), self.vec("wp_y"), self.vec("wp_z")])[:n]
        if name == "waypoints":
            return make_reference(name, points=tuple(map(tuple, pts)), speed=v["wp_speed"],
                                  t0=self.start_time)
        if name == "los_circle":
            los = CircleLos(centre=centre, radius=v["radius"], direction=v["direction"],
                            lookahead=v["lookahead"])
        elif name == "los_line":
            los = LineLos(tuple(pts[0, :2]), tuple(pts[1, :2]), v["lookahead"])
        elif name == "los_waypoints":
            los = WaypointLos(tuple(map(tuple, pts[:, :2])), lookahead=v["lookahead"],
                              accept_radius=v["accept_radius"])
        else:  # a shape the library added and this FMU does not map yet
            raise ParameterProblem(f"parameter trajectory = {name!r} is not supported by "
                                   "this FMU version")
        return make_reference(name, los=los, z_d=v["z_d"], u_d=1.5 if u is None else u)

    def setup(self) -> None:
        self.traj = self.make_trajectory()
        # stateful shapes (los_waypoints: the active leg) step their state
        self.ref_state = self.traj.initial_state() if hasattr(self.traj, "initial_state") \
            else None
        self.write(self.start_time)

    def write(self, t: float) -> None:
        if self.ref_state is None:
            ref = self.traj.evaluate(t, self.vec("eta"))
        else:
            state, ref = self.traj.step(self.ref_state, t, self.vec("eta"))
        if self.item("trajectory") == "waypoints" and self.v["u_d_set"] != AUTO:
            ref.u_d = self.v["u_d_set"]
        if not (all_finite(ref.eta_d, ref.eta_d_dot, ref.eta_d_ddot)
                and math.isfinite(ref.u_d)):
            raise Diverged(f"reference became non-finite at t = {t!r}")
        if self.ref_state is not None:
            self.ref_state = state
        self.write_ports(OUTPUTS, [*ref.eta_d.tolist(), *ref.eta_d_dot.tolist(),
                                   *ref.eta_d_ddot.tolist(), float(ref.u_d)])

    def step(self, t: float, h: float) -> None:
        self.write(grid_time(t + h))

    def internal_state(self) -> dict:
        return {"ref_state": self.ref_state}

    def restore_internal_state(self, state: dict) -> None:
        self.ref_state = state["ref_state"]
