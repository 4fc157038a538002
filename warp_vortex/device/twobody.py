"""The exact two-sphere mobility functions on the device: ``twobody_pair(r, inv_r, table)``.

A transcription of :func:`warp_vortex.model.twobody.evaluate_tables` (piecewise
Chebyshev tables in log(s - 2) near contact and 1/s far away, closed forms
below s - 2 = 1e-5) into a ``@wp.func``.  The tables ship with the package
(``data/twobody_tables.npz``, made by ``python -m warp_vortex.device.twobody``
from :func:`warp_vortex.model.twobody.device_tables`; a test checks that the
shipped file equals a fresh build), so the device path needs only NumPy.

Packed table layout (float, length ``OFFSET + (NSEG + 1) * 4 * (DEGREE + 1)``):
the scalars of :data:`SCALARS` in order, then ``coef`` flattened C-order.
"""

import functools
import pathlib
import sys
from typing import Any

import numpy as np
import warp as wp

TABLE_FILE = pathlib.Path(__file__).resolve().parents[1] / "data" / "twobody_tables.npz"
SCALARS = ("s_join", "u_scale", "xi_min", "v0", "inv_dv", "xi_floor", "tail_q_a", "tail_q_b", "tail_xp",
           "tail_yp_a", "tail_yp_b", "tail_yp_c", "tail_ym_a", "tail_ym_b", "tail_ym_c")
OFFSET = wp.constant(len(SCALARS))
NSEG = wp.constant(6)
DEGREE = wp.constant(18)


@functools.cache
def packed_table() -> np.ndarray:
    """The packed float64 table (see the module docstring)."""
    with np.load(TABLE_FILE) as data:
        coef = data["coef"]
        scalars = [float(data[name]) for name in SCALARS]
        if coef.shape != (NSEG + 1, 4, DEGREE + 1) or int(data["nseg_near"]) != NSEG or int(data["degree"]) != DEGREE:
            raise RuntimeError(f"{TABLE_FILE} does not match NSEG = {NSEG}, DEGREE = {DEGREE}")
    return np.concatenate([np.array(scalars), coef.ravel()])


def write_table(path=TABLE_FILE) -> None:
    """Build the tables from :mod:`warp_vortex.model.twobody` (needs SciPy) and save them."""
    from ..model.twobody import device_tables

    t = device_tables()
    np.savez(path, **{k: np.asarray(v) for k, v in t.items()})


@wp.func
def chebyshev_sum(table: wp.array(dtype=Any), base: int, degree: int, x: Any):
    """``sum_k c_k T_k(x)`` (Clenshaw) of the ``degree + 1`` coefficients at ``table[base:]``."""
    x2 = x + x
    b1 = type(x)(0.0)
    b2 = type(x)(0.0)
    for kk in range(degree):
        b0 = table[base + degree - kk] + x2 * b1 - b2
        b2 = b1
        b1 = b0
    return table[base] + x * b1 - b2


@wp.func
def _clenshaw(table: wp.array(dtype=Any), seg: int, row: int, x: Any):
    return chebyshev_sum(table, OFFSET + (seg * 4 + row) * (DEGREE + 1), DEGREE, x)


@wp.func
def twobody_functions(s: Any, table: wp.array(dtype=Any)):
    """(x11a, x12a, y11a, y12a) of two equal force-driven, torque-free spheres at distance s (units a)."""
    one = type(s)(1.0)
    xi = wp.max(s - type(s)(2.0), table[5])
    q = type(s)(0.0)
    xp = type(s)(0.0)
    yp = type(s)(0.0)
    ym = type(s)(0.0)
    mult = xi
    if s >= table[0]:
        x = (one / s) * table[1] - one
        q = _clenshaw(table, NSEG, 0, x)
        xp = _clenshaw(table, NSEG, 1, x)
        yp = _clenshaw(table, NSEG, 2, x)
        ym = _clenshaw(table, NSEG, 3, x)
        mult = one
    elif xi >= table[2]:
        t = (wp.log(xi) - table[3]) * table[4]
        seg = wp.min(int(t), NSEG - 1)
        x = type(s)(2.0) * (t - type(s)(seg)) - one
        q = _clenshaw(table, seg, 0, x)
        xp = _clenshaw(table, seg, 1, x)
        yp = _clenshaw(table, seg, 2, x)
        ym = _clenshaw(table, seg, 3, x)
    else:
        big_l = -wp.log(xi)
        q = type(s)(2.0) + xi * (table[6] * big_l + table[7])
        xp = table[8]
        yp = table[9] + table[10] / (big_l + table[11])
        ym = table[12] + table[13] / (big_l + table[14])
    xm = q * mult
    half = type(s)(0.5)
    return half * (xp + xm), half * (xp - xm), half * (yp + ym), half * (yp - ym)


@wp.func
def twobody_pair(r: Any, inv_r: Any, table: wp.array(dtype=Any)):
    """Pair and self blocks ``(A, B, A_s, B_s)`` of the exact two-sphere mobility."""
    x11, x12, y11, y12 = twobody_functions(r, table)
    return y12, x12 - y12, y11 - type(r)(1.0), x11 - y11


if __name__ == "__main__":
    write_table(sys.argv[1] if len(sys.argv) > 1 else TABLE_FILE)
    print(f"wrote {TABLE_FILE if len(sys.argv) < 2 else sys.argv[1]}")
