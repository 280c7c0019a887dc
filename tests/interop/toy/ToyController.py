"""Toy controller FMU for the interop tests: u = -K eta + sin(omega t).

The output is computed in ``do_step`` from the input sampled at the start
of the step and the time at its end, and once at the end of initialisation
from the initial inputs, so a run reveals when a host feeds the inputs:
before the first step or not, Jacobi or Gauss-Seidel.
"""

import math

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class ToyController(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.gain = 2.0
        self.omega = 1.5
        self.eta = [0.0, 0.0]
        self.u = [0.0, 0.0]
        self.register_variable(Real("gain", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        self.register_variable(Real("omega", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        for i in range(2):
            self.register_variable(Real(
                f"eta[{i + 1}]", causality=Fmi2Causality.input,
                getter=lambda i=i: self.eta[i],
                setter=lambda v, i=i: self.eta.__setitem__(i, v)))
        for i in range(2):
            self.register_variable(Real(
                f"u[{i + 1}]", causality=Fmi2Causality.output,
                getter=lambda i=i: self.u[i]))

    def _law(self, t):
        return [-self.gain * e + math.sin(self.omega * t) for e in self.eta]

    def exit_initialization_mode(self):
        self.t0 = 0.0
        self.u = self._law(0.0)

    def do_step(self, current_time, step_size):
        self.u = self._law(current_time + step_size)
        return True
