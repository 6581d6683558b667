"""CPG network of the paper's equations 1-3, as a linear time-invariant system.

Each active hinge i has an x_i and a y_i neuron joined by the internal weight w_i, and the x
neurons of neighbouring hinges are coupled antisymmetrically (w_ji = -w_ij)::

    dx_i/dt = w_i y_i + sum_j W[i, j] x_j
    dy_i/dt = -w_i x_i
    out_i   = tanh(x_i)

With z = [x; y] this is dz/dt = M z for a constant antisymmetric M, so one integration step is
a constant matrix P and ``step`` is a single matrix-vector product. Note: the paper's equation 2
prints dy_i/dt = w_i x_i; equation 1 and the text (w_xy = -w_yx) give the minus sign used here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from numbers import Integral

import numpy as np
import scipy.linalg

from tol_controller.checks import require_choice, require_finite_vector, require_number

INITIAL_STATE: float = math.sqrt(2) / 2
INTEGRATORS = ("rk4", "euler", "exact")


def _checked_pairs(pairs: Sequence[tuple[int, int]], n: int) -> list[tuple[int, int]]:
    """Validate neighbour pairs: integer (i, j) with 0 <= i < j < n and no duplicates."""
    checked: list[tuple[int, int]] = []
    seen: set[tuple[int, int]] = set()
    for k, pair in enumerate(pairs):
        if len(pair) != 2:
            raise ValueError(f"pair {k} must be (i, j), got {pair!r}")
        i, j = pair
        if not all(isinstance(v, Integral) and not isinstance(v, bool) for v in (i, j)):
            raise ValueError(f"pair {k} indices must be integers, got {pair!r}")
        i, j = int(i), int(j)
        if not (0 <= i < n and 0 <= j < n):
            raise ValueError(f"pair {k} index out of range for {n} joints: {(i, j)}")
        if i >= j:
            raise ValueError(f"pair {k} must have i < j, got {(i, j)}")
        if (i, j) in seen:
            raise ValueError(f"duplicate pair {(i, j)} at position {k}")
        seen.add((i, j))
        checked.append((i, j))
    return checked


def system_matrix(
    internal: np.ndarray, pairs: Sequence[tuple[int, int]], coupling: np.ndarray
) -> np.ndarray:
    """2n x 2n matrix M with d/dt [x; y] = M [x; y].

    For a pair (i, j) with weight c, x_i feeds dx_j with +c and x_j feeds dx_i with -c, so M
    is antisymmetric. Inputs are validated as in ``CpgNetwork``.
    """
    w = require_finite_vector("internal", internal)
    c = require_finite_vector("coupling", coupling)
    n = w.size
    checked = _checked_pairs(pairs, n)
    if c.size != len(checked):
        raise ValueError(f"coupling length {c.size} does not match number of pairs {len(checked)}")
    m = np.zeros((2 * n, 2 * n))
    for (i, j), weight in zip(checked, c):
        m[j, i] = weight
        m[i, j] = -weight
    idx = np.arange(n)
    m[idx, n + idx] = w
    m[n + idx, idx] = -w
    return m


def _propagator(m: np.ndarray, dt: float, integrator: str) -> np.ndarray:
    """One-step matrix P with z(t + dt) ~= P z(t) for the chosen integrator."""
    size = m.shape[0]
    eye = np.eye(size)
    if size == 0:
        return eye
    h = dt * m
    if integrator == "euler":
        return eye + h
    if integrator == "rk4":
        h2 = h @ h
        return eye + h + h2 / 2 + (h2 @ h) / 6 + (h2 @ h2) / 24
    return scipy.linalg.expm(h)


class CpgNetwork:
    """A CPG network with a precomputed one-step propagator, stepped at a fixed dt."""

    def __init__(
        self,
        internal: np.ndarray | Sequence[float],
        pairs: Sequence[tuple[int, int]],
        coupling: np.ndarray | Sequence[float],
        dt: float,
        integrator: str = "rk4",
    ) -> None:
        """Validate the weights, build M and P, and start at x = y = sqrt(2)/2."""
        require_choice("integrator", integrator, INTEGRATORS)
        dt = require_number("dt", dt, 0, strict=True)
        matrix = system_matrix(internal, pairs, coupling)
        self._n = matrix.shape[0] // 2
        self._dt = dt
        self._integrator = integrator
        self._propagator = _propagator(matrix, dt, integrator)
        self._state = np.empty(2 * self._n)
        self._scratch = np.empty(2 * self._n)
        self.reset()

    @property
    def n(self) -> int:
        """Number of joints (CPGs)."""
        return self._n

    @property
    def dt(self) -> float:
        """Integration step in seconds."""
        return self._dt

    @property
    def integrator(self) -> str:
        """Name of the integrator the propagator was built with."""
        return self._integrator

    @property
    def state(self) -> np.ndarray:
        """Copy of the current state [x; y], length 2n."""
        return self._state.copy()

    def reset(self) -> None:
        """Return to the paper's initial state x = y = sqrt(2)/2."""
        self._state.fill(INITIAL_STATE)

    def step(self) -> np.ndarray:
        """Advance one dt and return the outputs tanh(x) as a new length-n array."""
        np.matmul(self._propagator, self._state, out=self._scratch)
        self._state, self._scratch = self._scratch, self._state
        return np.tanh(self._state[: self._n])

    def output(self) -> np.ndarray:
        """Outputs tanh(x) of the current state, without stepping."""
        return np.tanh(self._state[: self._n])
