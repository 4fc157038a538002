"""Device building blocks: forces and pair mobility blocks as ``@wp.func``.

Every pairwise mobility model has the same signature::

    pair(r, inv_r, table) -> (A, B, A_s, B_s)

for the centre distance ``r`` (units ``a``) and its reciprocal ``inv_r``
(both from one :func:`separation`): the pair block is
``mu_ij = A(r) 1 + B(r) rhat rhat`` and the self block
``mu_ii = 1 + sum_j [A_s(r_ij) 1 + B_s(r_ij) rhat rhat]``, in units of the
Stokes mobility ``mu_t``.  ``table`` is the model's coefficient array on the
device (a one-element dummy for models without one).  Oseen and RPY have no
self corrections (``has_self = False``): the kernels then skip those terms at
compile time, as they skip the whole pair loop for ``"none"`` (free
draining), which has no pair function.  A model is a choice of function,
never a fork of the kernels.

All functions are generic over ``float32``/``float64``: literals go through
``type(r)(...)`` and only binary-exact literals are written, so no float32
constant leaks into a float64 kernel.
"""


import functools
from collections.abc import Callable
from typing import Any

import numpy as np
import warp as wp

from . import stokesian as stokesian_device
from .twobody import packed_table, twobody_pair

_INVERSE_SQRT = """#if defined(__CUDA_ARCH__)
return rsqrt(x);
#else
return decltype(x)(1.0) / wp::sqrt(x);
#endif
"""


@wp.func_native(_INVERSE_SQRT)
def inverse_sqrt(x: wp.float64) -> wp.float64:
    """``1 / sqrt(x)``: CUDA's ``rsqrt`` (within 1 ulp, no division) on the GPU, ``1 / sqrt`` on the CPU."""
    ...


@wp.func_native(_INVERSE_SQRT)
def inverse_sqrt(x: wp.float32) -> wp.float32:  # noqa: F811 (the float32 overload)
    ...


@wp.func
def separation(d: Any):
    """``(|d|, 1 / |d|)`` of a separation vector from one reciprocal square root (no division)."""
    r2 = wp.dot(d, d)
    inv_r = inverse_sqrt(r2)
    return r2 * inv_r, inv_r


@wp.func
def oseen_pair(r: Any, inv_r: Any, table: wp.array(dtype=Any)):
    """Oseen tensor ``(3 / 4r) (1 + rhat rhat)``: A = B = 3/(4r)."""
    c = type(r)(0.75) * inv_r
    return c, c, type(r)(0.0), type(r)(0.0)


@wp.func
def rpy_pair(r: Any, inv_r: Any, table: wp.array(dtype=Any)):
    """Rotne-Prager-Yamakawa block, with the overlap form for ``r < 2a``.

    ``r >= 2``: A = 3/(4r) (1 + 2/(3 r^2)), B = 3/(4r) (1 - 2/r^2);
    ``r < 2``:  A = 1 - 9r/32,             B = 3r/32.
    """
    one = type(r)(1.0)
    zero = type(r)(0.0)
    if r >= type(r)(2.0):
        c = type(r)(0.75) * inv_r
        inv_r2 = inv_r * inv_r
        return c * (one + type(r)(2.0) / type(r)(3.0) * inv_r2), c * (one - type(r)(2.0) * inv_r2), zero, zero
    return one - type(r)(0.28125) * r, type(r)(0.09375) * r, zero, zero


@wp.func
def rpy_pair_selected(r: Any, inv_r: Any, table: wp.array(dtype=Any)):
    """:func:`rpy_pair` with the far or overlap form chosen by a select, not a branch: the same values,
    and code the CPU's vectoriser can pack (:mod:`warp_vortex.device.layouts.packed`)."""
    one = type(r)(1.0)
    zero = type(r)(0.0)
    c = type(r)(0.75) * inv_r
    inv_r2 = inv_r * inv_r
    far = r >= type(r)(2.0)
    a = wp.where(far, c * (one + type(r)(2.0) / type(r)(3.0) * inv_r2), one - type(r)(0.28125) * r)
    b = wp.where(far, c * (one - type(r)(2.0) * inv_r2), type(r)(0.09375) * r)
    return a, b, zero, zero


@wp.func
def trap_force(p: Any, ring_radius: Any, trap_constant: Any):
    """Drive plus harmonic radial trap on a sphere at in-plane position ``p``.

    ``F = e_phi - K_r (|p| - R) e_r`` in units of ``F_phi``.
    """
    r, inv_r = separation(p)
    e_r = inv_r * p
    e_phi = type(p)(-e_r[1], e_r[0])
    return e_phi - trap_constant * (r - ring_radius) * e_r


@wp.func
def integer_power(x: Any, m: int):
    """``x^m`` for an integer ``m >= 0`` by repeated squaring: about 2 log2(m) multiplications."""
    result = type(x)(1.0)
    base = x
    k = m
    while k > 0:
        if k & 1:
            result = result * base
        k = k >> 1
        if k > 0:
            base = base * base
    return result


FAR_POWER = {"float32": 2.0**40, "float64": 2.0**120}
"""The switch point of the repulsion's far form, in ``X = x^m`` (``x = r/2``), per precision: beyond it the
near form's ``(X - 1)^2`` (float32 slope: ``(X - 1)^3``) could overflow, and ``1 / X`` is below rounding."""


@wp.func
def far_power(x: Any):
    """:data:`FAR_POWER` of ``x``'s precision: 2^40 in float32 (``1 + 2^-30`` rounds to 1 there), 2^120 in
    float64 (and for Python floats)."""
    one = type(x)(1.0)
    coarse = one + type(x)(9.313225746154785e-10) == one  # 2^-30
    return type(x)(1099511627776.0) if coarse else type(x)(1.329227995784916e36)  # 2^40, 2^120


@wp.func
def repulsion_from_power(r: Any, x: Any, x_m1: Any, strength: Any, exponent: int):
    """:func:`repulsion_over_r` given x = r/2 and x^(m-1).

    With ``X = x^m``: the near form ``W m x^(m-1) / (2 r (X - 1)^2)`` up to ``X = ``:func:`far_power`, beyond
    it the far form ``W m / (2 r x X)``, which drops ``(1 - 1/X)^-2`` (below rounding there) and cannot
    overflow: a power or product that overflows to inf gives 0, the true value being below
    ``W m`` times the smallest normal number.  One select, one division.
    """
    x_m = x_m1 * x
    den = x_m - type(r)(1.0)
    far = x_m > far_power(r)
    num = type(r)(1.0) if far else x_m1
    a = x if far else den
    b = x_m if far else den
    return strength * type(r)(exponent) * num / (type(r)(2.0) * a * b * r)


@functools.cache
def static_power(k: int):
    """A ``wp.func`` ``x -> x^k`` for a fixed integer ``k >= 0``: the repeated squaring of
    :func:`integer_power` unrolled at compile time (no loop, no branch; 2 log2(k) multiplications)."""
    if k < 0:
        raise ValueError(f"k = {k!r} is invalid: the power must be an integer >= 0")
    if k == 0:
        @wp.func
        def power(x: Any):
            return type(x)(1.0)
    elif k == 1:
        @wp.func
        def power(x: Any):
            return x
    else:
        half = static_power(k // 2)
        if k % 2:
            @wp.func
            def power(x: Any):
                h = wp.static(half)(x)
                return h * h * x
        else:
            @wp.func
            def power(x: Any):
                h = wp.static(half)(x)
                return h * h
    return power


@functools.cache
def static_repulsion_over_r(exponent: int):
    """``(r, W) ->`` :func:`repulsion_over_r` for a fixed exponent ``m``, with x^(m-1) from
    :func:`static_power`."""
    power = static_power(exponent - 1)

    @wp.func
    def repulsion(r: Any, strength: Any):
        x = r * type(r)(0.5)
        return repulsion_from_power(r, x, wp.static(power)(x), strength, exponent)

    return repulsion


@wp.func
def repulsion_over_r(r: Any, strength: Any, exponent: int):
    """``-(dV/dr) / r`` of ``V = W [(r/2)^m - 1]^-1`` (positive: repulsive), units ``F_phi / a``.

    The repulsive force on sphere i from j is this times ``r_i - r_j``; one division.  Finite for every
    ``r > 2`` in both precisions (:func:`repulsion_from_power`: the far form beyond ``(r/2)^m = ``
    :func:`far_power`, 0 where the true value is below ``W m`` times the smallest normal number).
    """
    x = r * type(r)(0.5)
    return repulsion_from_power(r, x, integer_power(x, exponent - 1), strength, exponent)


@wp.func
def repulsion_slope(r: Any, strength: Any, exponent: int):
    """d/dr of the repulsion magnitude ``-dV/dr`` (negative), units ``F_phi / a``.

    With x = r/2 and X = x^m: ``-(W m / 4) x^(m-2) [(m+1) X + (m-1)] / (X - 1)^3`` up to
    ``X = ``:func:`far_power`, beyond it ``-W m (m+1) / (4 x^2 X)`` (relative terms ``~4/X`` below rounding
    dropped), which cannot overflow, as in :func:`repulsion_from_power`.
    """
    x = r * type(r)(0.5)
    x_m2 = integer_power(x, exponent - 2)
    x_m = x_m2 * x * x
    den = x_m - type(r)(1.0)
    m = type(r)(exponent)
    far = x_m > far_power(r)
    c = type(r)(1.0) if far else x_m2
    bracket = m + type(r)(1.0) if far else (m + type(r)(1.0)) * x_m + m - type(r)(1.0)
    a = x if far else den
    b = x_m if far else den
    return -strength * m * type(r)(0.25) * c * bracket / (a * a * b)


PAIR_FUNCTIONS: dict[str, Callable | None] = {
    "none": None, "oseen": oseen_pair, "rpy": rpy_pair, "twobody": twobody_pair, "stokesian": None}
"""Each model's pair function ``pair(r, inv_r, table) -> (A, B, A_s, B_s)``; None where it has none (free
draining, or a many-body model, whose velocity kernels call :func:`warp_vortex.device.stokesian.functions`)."""

TABLE_LOADERS: dict[str, Callable[[], np.ndarray] | None] = {
    "none": None, "oseen": None, "rpy": None, "twobody": packed_table, "stokesian": stokesian_device.packed_table}
"""Each model's coefficient table on the host, to be copied to the device; None where it has none."""
