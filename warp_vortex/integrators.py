"""Explicit Runge-Kutta methods as data (Butcher tableaus), as in scipy's ``_ivp/rk.py``.

One device kernel (:func:`warp_vortex.kernels.kernels`, ``explicit_rk``)
turns any tableau into a fused step, so a method is a table, not code.
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class Tableau:
    """Butcher tableau ``(a, b, c)`` of an explicit method of the given order.

    ``a`` is (S, S) strictly lower triangular, ``b`` and ``c`` are (S,).
    """

    name: str
    order: int
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray

    @property
    def stages(self) -> int:
        return len(self.b)


def _tableau(name, order, a, b):
    a = np.array(a, dtype=np.float64)
    return Tableau(name, order, a, np.array(b, dtype=np.float64), a.sum(axis=1))


TABLEAUS = {
    "euler": _tableau("euler", 1, [[0.0]], [1.0]),
    "rk4": _tableau(
        "rk4", 4,
        [[0, 0, 0, 0], [0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1, 0]],
        [1 / 6, 1 / 3, 1 / 3, 1 / 6],
    ),
}


def tableau(name: str) -> Tableau:
    """The tableau called ``name``; ``ValueError`` listing the known ones otherwise."""
    try:
        return TABLEAUS[name]
    except KeyError:
        raise ValueError(f"integrator = {name!r} is unknown; allowed: {', '.join(TABLEAUS)}") from None
