"""OceanCurrent: constant, seeded Gauss-Markov or scheduled ocean current in NED.

Thin slave over ``plant.current``. The outputs after doStep(t, h) are the
current at t + h (the model is stepped to exactly that time); the initial
outputs are the current at the start time. The whole model state, including
the random generator's, is in the FMU state, so a restored state continues
bit-identically.
"""

from __future__ import annotations

from dataclasses import replace

from remus_cosim.plant.current import ConstantCurrent, GaussMarkovCurrent, ScheduledCurrent

from ..base import PortSlave, grid_time
from ..ports import NED_LABELS, Port, vector

CURRENT_MODELS = ("constant", "gauss_markov", "schedule")
N_ROWS = 8  # schedule rows offered as parameters
_GM = GaussMarkovCurrent()
_ROWS = [f"row {k}" for k in range(1, N_ROWS + 1)]
DIRECTION = "direction the water moves toward, clockwise from north"


class OceanCurrent(PortSlave):
    MODEL_DESCRIPTION = ("Ocean current velocity in NED: constant, first-order Gauss-Markov "
                         "(seeded) or a time schedule")
    DOC_EQUATIONS = """
<p><code>current_ned = [V cos(beta), V sin(beta), w_c]</code>, beta the direction the water
moves toward (clockwise from north), w_c positive down (Fossen 2011, sec. 8.3).</p>
<ul><li>constant: V = speed, beta = direction.</li>
<li>gauss_markov (Fossen 2011 eq. 8.5), exact discretisation per step:
<code>x_{k+1} = x_mean + a (x_k - x_mean) + sigma sqrt(1 - a^2) n_k</code>, a = exp(-h/T),
for x = V and beta, n_k standard normal from numpy's PCG64 seeded by <code>seed</code>;
V clipped to [0, max_speed]. The realisation depends on the step sizes.</li>
<li>schedule: rows (t, V, beta, w_c) held from each t (interpolation "hold") or
interpolated ("linear").</li></ul>
"""
    PORTS = (
        *vector("current_ned", "output", NED_LABELS, "m/s", "Ocean current velocity, NED"),
        Port("current_speed", "output", "Horizontal current speed V", unit="m/s"),
        Port("current_direction", "output", f"Current direction beta, {DIRECTION}", unit="rad"),
        Port("current_model", "parameter", "Current model", type="Integer", start="constant",
             choices=CURRENT_MODELS),
        Port("speed", "parameter", "Speed V (constant) or mean speed (gauss_markov)",
             unit="m/s", start=0.0, min=0.0),
        Port("direction", "parameter", f"Direction (constant) or mean direction "
             f"(gauss_markov), {DIRECTION}", unit="rad", start=0.0),
        Port("vertical", "parameter", "Vertical current w_c, positive down (constant, "
             "gauss_markov)", unit="m/s", start=0.0),
        Port("speed_sigma", "parameter", "Stationary standard deviation of the speed "
             "(gauss_markov)", unit="m/s", start=_GM.speed_sigma, min=0.0),
        Port("speed_time_constant", "parameter", "Time constant of the speed (gauss_markov)",
             unit="s", start=_GM.speed_time_constant, min=0.0),
        Port("direction_sigma", "parameter", "Stationary standard deviation of the direction "
             "(gauss_markov)", unit="rad", start=_GM.direction_sigma, min=0.0),
        Port("direction_time_constant", "parameter", "Time constant of the direction "
             "(gauss_markov)", unit="s", start=_GM.direction_time_constant, min=0.0),
        Port("max_speed", "parameter", "Upper clip of the speed (gauss_markov)", unit="m/s",
             start=_GM.max_speed, min=0.0),
        Port("seed", "parameter", "Seed of the PCG64 random generator (gauss_markov)",
             type="Integer", start=_GM.seed, min=0, max=2147483647),
        Port("schedule_count", "parameter", f"Schedule rows used (1..{N_ROWS})",
             type="Integer", start=1, min=1, max=N_ROWS),
        *vector("schedule_t", "parameter", _ROWS, "s", "Schedule row start time (increasing)",
                start=[float(10 * k) for k in range(N_ROWS)]),
        *vector("schedule_speed", "parameter", _ROWS, "m/s", "Schedule row speed", start=0.0,
                min=0.0),
        *vector("schedule_direction", "parameter", _ROWS, "rad",
                f"Schedule row direction, {DIRECTION}", start=0.0),
        *vector("schedule_vertical", "parameter", _ROWS, "m/s",
                "Schedule row vertical current, positive down", start=0.0),
        Port("interpolation", "parameter", "Schedule between rows: held or linear",
             type="Integer", start="hold", choices=("hold", "linear")),
    )
    DEFAULT_EXPERIMENT = (0.0, 100.0, 0.1)

    def make_model(self):
        v = self.v
        model = self.item("current_model")
        if model == "constant":
            return ConstantCurrent(speed=v["speed"], direction=v["direction"],
                                   vertical=v["vertical"])
        if model == "gauss_markov":
            return GaussMarkovCurrent(
                mean_speed=v["speed"], speed_sigma=v["speed_sigma"],
                speed_time_constant=v["speed_time_constant"], mean_direction=v["direction"],
                direction_sigma=v["direction_sigma"],
                direction_time_constant=v["direction_time_constant"],
                max_speed=v["max_speed"], vertical=v["vertical"], seed=v["seed"])
        n = v["schedule_count"]
        rows = tuple((v[f"schedule_t[{k}]"], v[f"schedule_speed[{k}]"],
                      v[f"schedule_direction[{k}]"], v[f"schedule_vertical[{k}]"])
                     for k in range(1, n + 1))
        return ScheduledCurrent(rows=rows, interpolation=self.item("interpolation"))

    def setup(self) -> None:
        self.model = self.make_model()
        self.state = replace(self.model.initial_state(), t=self.start_time)
        if isinstance(self.model, ScheduledCurrent):  # its row at the start time
            self.state = replace(self.model.step(self.state, 0.0, self.start_time)[0], k=0)
        self.write(self.model.current(self.state))

    def write(self, c) -> None:
        self.set_outputs(current_ned=c, current_speed=self.state.speed,
                         current_direction=self.state.direction)

    def step(self, t: float, h: float) -> None:
        self.state, c = self.model.step(self.state, h, t_new=grid_time(t + h))
        self.write(c)

    def internal_state(self) -> dict:
        return {"state": self.state}

    def restore_internal_state(self, state: dict) -> None:
        self.state = state["state"]
