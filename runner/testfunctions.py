"""Functions with known answers, run by campaigns through the same code path as the FMUs.

A campaign with ``function = "remus_cosim.runner.testfunctions:ishigami"``
instead of ``base`` samples, stores, summarises and analyses these exactly
as it does co-simulation runs; the tests compare the results with the
analytic values.
"""

from __future__ import annotations

import math

ISHIGAMI_A, ISHIGAMI_B = 7.0, 0.1


def ishigami(x1: float, x2: float, x3: float) -> dict[str, float]:
    """Ishigami & Homma (1990): y = sin x1 + a sin^2 x2 + b x3^4 sin x1, x_i ~ U(-pi, pi).

    With a = 7, b = 0.1: S1 = 0.3139, 0.4424, 0; ST = 0.5576, 0.4424, 0.2437
    (Saltelli et al. 2008, as quoted in shared/notes/campaigns.md).
    """
    y = math.sin(x1) + ISHIGAMI_A * math.sin(x2) ** 2 + ISHIGAMI_B * x3 ** 4 * math.sin(x1)
    return {"y": y}


def ishigami_indices(a: float = ISHIGAMI_A, b: float = ISHIGAMI_B) -> dict[str, tuple]:
    """The analytic first-order and total indices (variance decomposition in closed form)."""
    pi = math.pi
    v1 = 0.5 * (1 + b * pi ** 4 / 5) ** 2
    v2 = a ** 2 / 8
    v13 = b ** 2 * pi ** 8 * (1 / 18 - 1 / 50)
    var = v1 + v2 + v13
    return {"S1": (v1 / var, v2 / var, 0.0), "ST": ((v1 + v13) / var, v2 / var, v13 / var)}
