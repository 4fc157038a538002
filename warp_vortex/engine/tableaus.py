"""Integration methods as data (Butcher tableaus), as in scipy's ``_ivp/rk.py``.

One device kernel per family turns any tableau into a fused step: fixed-step
explicit methods (:func:`warp_vortex.device.layouts.arrays.tableau_kernel`), adaptive
embedded pairs (:mod:`warp_vortex.device.adaptive`, ``explicit``) and the
linearly implicit Rosenbrock method ``ros2`` (:mod:`warp_vortex.device.adaptive`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np


@dataclasses.dataclass(frozen=True)
class Tableau:
    """Butcher tableau ``(a, b, c)`` of a method of the given order.

    The methods the package runs are in :data:`TABLEAUS` (:func:`tableau` looks one up); each parameter
    is kept as the attribute of the same name.

    Parameters
    ----------
    name : str
        The value of ``simulate(integrator=...)``.
    order : int
        The order of the method.
    a : numpy.ndarray
        (S, S) stage coefficients, strictly lower triangular (explicit stages).
    b : numpy.ndarray
        (S,) weights of the step.
    c : numpy.ndarray
        (S,) stage times, the row sums of ``a``.
    b_err : numpy.ndarray or None, default None
        Adaptive pairs: (S,) weights of the local error estimate ``h sum_l b_err_l k_l``.
    error_order : int or None, default None
        Adaptive pairs: the order of that estimate (None: a fixed-step method).
    family : {"explicit", "rosenbrock"}, default "explicit"
        Which device kernel runs the method.
    description : str, default ""
        One line for listings.
    gamma : float, default 0.0
        A Rosenbrock method's ``gamma``, the diagonal of its stage matrices ``1 - gamma h A``.
    fused_layouts : tuple of str, default ()
        The kernel layouts of :mod:`warp_vortex.device.layouts` with a fused kernel of this method (RK4:
        registers, packed, lanes); every method runs in the ``arrays`` layout.

    Examples
    --------
    >>> import warp_vortex as wv
    >>> rk45 = wv.TABLEAUS["rk45"]
    >>> rk45.stages, rk45.order, rk45.error_order, rk45.adaptive
    (7, 5, 4, True)
    >>> wv.TABLEAUS["rk4"].c.tolist()
    [0.0, 0.5, 0.5, 1.0]
    """

    name: str
    order: int
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    b_err: np.ndarray | None = None
    error_order: int | None = None
    family: str = "explicit"
    description: str = ""
    gamma: float = 0.0
    fused_layouts: tuple[str, ...] = ()

    @property
    def stages(self) -> int:
        """Number of stages s (the length of b)."""
        return len(self.b)

    @property
    def adaptive(self) -> bool:
        """Whether the method has an embedded error estimate (b_err) for step-size control."""
        return self.error_order is not None


def _tableau(name, order, a, b, b_err=None, error_order=None, family="explicit", description="", gamma=0.0,
             fused_layouts=()):
    a = np.array(a, dtype=np.float64)
    return Tableau(name, order, a, np.array(b, dtype=np.float64), a.sum(axis=1),
                   None if b_err is None else np.array(b_err, dtype=np.float64), error_order, family, description,
                   gamma, tuple(fused_layouts))


_DP_A = [
    [0, 0, 0, 0, 0, 0, 0],
    [1 / 5, 0, 0, 0, 0, 0, 0],
    [3 / 40, 9 / 40, 0, 0, 0, 0, 0],
    [44 / 45, -56 / 15, 32 / 9, 0, 0, 0, 0],
    [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729, 0, 0, 0],
    [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656, 0, 0],
    [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0],
]
_DP_B = [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0]
_DP_E = [-71 / 57600, 0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40]

TABLEAUS = {
    "euler": _tableau("euler", 1, [[0.0]], [1.0], description="explicit Euler, fixed step"),
    "rk4": _tableau(
        "rk4", 4,
        [[0, 0, 0, 0], [0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1, 0]],
        [1 / 6, 1 / 3, 1 / 3, 1 / 6],
        description="classical Runge-Kutta, fixed step (the paper's method)",
        fused_layouts=("registers", "packed", "lanes"),
    ),
    "rk23": _tableau(
        "rk23", 3,
        [[0, 0, 0, 0], [1 / 2, 0, 0, 0], [0, 3 / 4, 0, 0], [2 / 9, 1 / 3, 4 / 9, 0]],
        [2 / 9, 1 / 3, 4 / 9, 0],
        b_err=[5 / 72, -1 / 12, -1 / 9, 1 / 8], error_order=2,
        description="Bogacki-Shampine 3(2), adaptive step per ensemble",
    ),
    "rk45": _tableau(
        "rk45", 5, _DP_A, _DP_B, b_err=_DP_E, error_order=4,
        description="Dormand-Prince 5(4), adaptive step per ensemble",
    ),
    "ros2": _tableau(
        "ros2", 2, [[0.0, 0.0], [1.0, 0.0]], [1.5, 0.5], b_err=[0.5, 0.5], error_order=1, family="rosenbrock",
        description="Rosenbrock W-method ROS2, repulsion implicit, adaptive step per ensemble",
        gamma=1.0 + 1.0 / math.sqrt(2.0),
    ),
}


def tableau(name: str) -> Tableau:
    """Look up the method called ``name`` in :data:`TABLEAUS`.

    Parameters
    ----------
    name : str
        A key of :data:`TABLEAUS`: ``"euler"``, ``"rk4"``, ``"rk23"``, ``"rk45"`` or ``"ros2"``.

    Returns
    -------
    Tableau
        The method.

    Raises
    ------
    ValueError
        For an unknown name, listing the known ones.
    """
    try:
        return TABLEAUS[name]
    except KeyError:
        raise ValueError(f"integrator = {name!r} is unknown; allowed: {', '.join(TABLEAUS)}") from None
