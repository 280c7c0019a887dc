"""Toy plant FMU for the interop tests: a damped 2-state system stepped by RK4.

x' = A x + u, with A picked by the String parameter ``model``. The output
``eta[i]`` is the state after the last step, so the FMU has no direct
feed-through (like the real plants); it imports numpy on purpose, to exercise
the same interpreter set-up as the real FMUs.
"""

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real, String

_A = {
    "oscillator": np.array([[0.0, 1.0], [-4.0, -0.4]]),
    "decay": np.array([[-1.0, 0.0], [0.0, -2.0]]),
}


class ToyPlant(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.model = "oscillator"
        self.eta0 = np.array([1.0, 0.0])
        self.u = np.zeros(2)
        self.x = self.eta0.copy()
        self.register_variable(String("model", causality=Fmi2Causality.parameter,
                                      variability=Fmi2Variability.fixed))
        for i in range(2):
            self.register_variable(Real(
                f"eta0[{i + 1}]", causality=Fmi2Causality.parameter,
                variability=Fmi2Variability.fixed,
                getter=lambda i=i: float(self.eta0[i]),
                setter=lambda v, i=i: self._set_eta0(i, v)))
        for i in range(2):
            self.register_variable(Real(
                f"u[{i + 1}]", causality=Fmi2Causality.input,
                getter=lambda i=i: float(self.u[i]),
                setter=lambda v, i=i: self.u.__setitem__(i, v)))
        for i in range(2):
            self.register_variable(Real(
                f"eta[{i + 1}]", causality=Fmi2Causality.output,
                getter=lambda i=i: float(self.x[i])))

    def _set_eta0(self, i, value):
        # The output must be right already in initialisation mode: libcosim
        # and Ecos read it there to initialise the connected inputs.
        self.eta0[i] = value
        self.x[i] = value

    def exit_initialization_mode(self):
        if self.model not in _A:
            raise ValueError(f"ToyPlant: model must be one of {sorted(_A)}, got {self.model!r}")
        self.x = self.eta0.copy()

    def do_step(self, current_time, step_size):
        A, u, h = _A[self.model], self.u.copy(), step_size

        def f(x):
            return A @ x + u

        k1 = f(self.x)
        k2 = f(self.x + 0.5 * h * k1)
        k3 = f(self.x + 0.5 * h * k2)
        k4 = f(self.x + h * k3)
        self.x = self.x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return True
