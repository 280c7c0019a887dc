"""Gaussian radial-basis-function layer of the paper's controller.

Implements the paper's eq. (8)-(10):

    h_j(x) = exp(-||x - c_j||^2 / (2 b_j^2)),   j = 1..m          (8)
    f_hat  = W^T h(x)                                              (9), (10)

The project uses one small network per controlled channel i (the paper's
centre matrices have two rows, i.e. a 2-D input). Two input choices:

- ``"e_de"`` (default, paper Sec. 3.2): x_i = [e_i, de_i];
- ``"full"`` (paper Sec. 4): x_i = [e_i, de_i, eta_d_i, deta_d_i, ddeta_d_i],
  each entry divided by a user-given scale (the reference amplitudes), so the
  paper's small centres still make sense for a 5-D input.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RBF_INPUTS = ("e_de", "full")


@dataclass(frozen=True)
class RbfLayer:
    """Centres ``c`` (n_in x m, one column per node) and widths ``b`` (m,)."""

    centres: np.ndarray
    widths: np.ndarray

    def __post_init__(self):
        c = np.atleast_2d(np.asarray(self.centres, dtype=float))
        b = np.asarray(self.widths, dtype=float)
        if b.ndim == 0:
            b = np.full(c.shape[1], float(b))
        if b.shape != (c.shape[1],):
            raise ValueError(
                f"RbfLayer: widths must be a scalar or have one entry per node "
                f"({c.shape[1]} nodes), got shape {b.shape}")
        if not np.all(b > 0):
            raise ValueError(f"RbfLayer: widths must be positive, got {b}")
        if not np.all(np.isfinite(c)):
            raise ValueError("RbfLayer: centres must be finite")
        object.__setattr__(self, "centres", c)
        object.__setattr__(self, "widths", b)

    @property
    def n_in(self) -> int:
        return self.centres.shape[0]

    @property
    def n_nodes(self) -> int:
        return self.centres.shape[1]

    def activations(self, x: np.ndarray) -> np.ndarray:
        """Hidden-layer output h(x) of eq. (8), shape (m,)."""
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n_in,):
            raise ValueError(f"RbfLayer: input must have shape ({self.n_in},), got {x.shape}")
        d2 = np.sum((x[:, None] - self.centres) ** 2, axis=0)
        return np.exp(-d2 / (2.0 * self.widths**2))

    def activations_batch(self, X: np.ndarray) -> np.ndarray:
        """h for several inputs at once: X (k, n_in) -> (k, m)."""
        d2 = np.sum((X[:, :, None] - self.centres[None, :, :]) ** 2, axis=1)
        return np.exp(-d2 / (2.0 * self.widths**2))

    def output(self, W: np.ndarray, x: np.ndarray) -> float:
        """f_hat = W^T h(x) of eq. (9)-(10) for a single-output network (W shape (m,))."""
        return float(np.dot(W, self.activations(x)))


def paper_centres(row: np.ndarray, n_rows: int = 2) -> np.ndarray:
    """Centre matrix whose every row is ``row`` (the paper writes both rows equal)."""
    row = np.asarray(row, dtype=float)
    return np.tile(row, (n_rows, 1))


def grid_centres(lo: float, hi: float, n: int) -> np.ndarray:
    """Centres on an n x n grid over [lo, hi]^2 of the [e, de] plane (2 x n^2).

    An alternative to the paper's centres that spans the operating range
    (docs/controller.md: a 7 x 7 grid over [-1.5, 1.5]^2 with b = 1 cuts the
    steering RMS error from 0.54 m to 0.18 m at Gamma = 15)."""
    if not (n >= 1 and hi > lo):
        raise ValueError(f"grid_centres: need n >= 1 and hi > lo, got n={n}, lo={lo}, hi={hi}")
    g = np.linspace(lo, hi, int(n))
    E, DE = np.meshgrid(g, g)
    return np.vstack([E.ravel(), DE.ravel()])


def channel_input(kind: str, e: float, de: float, eta_d: float = 0.0, deta_d: float = 0.0,
                  ddeta_d: float = 0.0, scale: np.ndarray | None = None) -> np.ndarray:
    """Network input of one channel: ``[e, de]`` or the normalised 5-D input."""
    if kind == "e_de":
        x = np.array([e, de])
    elif kind == "full":
        x = np.array([e, de, eta_d, deta_d, ddeta_d])
    else:
        raise ValueError(f"rbf_input must be one of {RBF_INPUTS}, got {kind!r}")
    if scale is not None:
        scale = np.asarray(scale, dtype=float)
        if scale.shape != x.shape or not np.all(scale > 0):
            raise ValueError(
                f"rbf_input_scale must be {x.size} positive numbers for rbf_input={kind!r}, "
                f"got {scale}")
        x = x / scale
    return x
