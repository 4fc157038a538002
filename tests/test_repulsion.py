"""The soft repulsion and its slope are finite and correct from contact to 1e6 a, in both precisions, for
m = 2..1000: the device functions (on Warp's CPU device) and the NumPy reference against exact rational
arithmetic; and the two reported overflows (float32 ros2 at R/a = 200, large m at 17 a) now run."""

import functools
import warnings
from fractions import Fraction

import numpy as np
import pytest
import warp as wp

import warp_vortex as wv
from warp_vortex.device import physics
from warp_vortex.model import reference as peers

EXPONENTS = sorted({*range(2, 41), 43, 44, 45, 64, 100, 127, 128, 200, 329, 330, 331, 500, 511, 512, 777, 999, 1000})
"""Every m to 40, the float32 (44) and float64 (330) thresholds of the reported failure, powers of two, 1000."""
STATIC_EXPONENTS = (2, 12, 44, 330, 1000)
"""The exponents also checked through :func:`warp_vortex.device.physics.static_repulsion_over_r`."""
DTYPES = {"float32": np.float32, "float64": np.float64}
STRENGTH = 1.0


def distances(dtype) -> np.ndarray:
    """Centre distances (units a) rounded to ``dtype``: the first number above contact, gaps 1e-6..1e6."""
    above = np.nextafter(dtype(2.0), dtype(np.inf))
    gaps = np.geomspace(1e-6, 1e6 - 2.0, 61)
    return np.unique(np.concatenate([[above], (2.0 + gaps).astype(dtype)]))


def exact(r: float, m: int, w: float = STRENGTH) -> tuple[Fraction, Fraction, float, float]:
    """(-(dV/dr)/r, d/dr(-dV/dr)) of V = w / (x^m - 1), x = r/2, in exact rational arithmetic, and the
    condition numbers |d ln f / d ln r| of both (how far the rounding of r alone moves them)."""
    x = Fraction(r) / 2
    big = x**m
    w = Fraction(w)
    den = big - 1
    over_r = w * m * x ** (m - 1) / (2 * Fraction(r) * den**2)
    slope = -w * m / 4 * x ** (m - 2) * ((m + 1) * big + (m - 1)) / den**3
    q = float(1 / den) if den > 2**-1000 else np.inf   # 1 / (X - 1)
    kappa_over_r = m + 2 + 2 * m * q
    kappa_slope = m + 3 + 3 * m * q + m * q  # a bound: ((m+1) X + m - 1) varies less than X
    return over_r, slope, kappa_over_r, kappa_slope


def check(got: float, want: Fraction, kappa: float, m: int, dtype, what: str) -> float:
    """Assert ``got`` is finite, of the right sign and within rounding of ``want``; return the error in
    units of eps (m + kappa).  Where |want| is below w m (m + 1) times the smallest normal number the value
    underflows: there only |got - want| <= that bound is asked."""
    info = np.finfo(dtype)
    assert np.isfinite(got), what
    assert got * float(np.sign(float(want)) or 1.0) >= 0.0, what
    floor = Fraction(STRENGTH * m * (m + 1)) * Fraction(float(info.tiny))
    if abs(want) <= floor:
        assert abs(Fraction(float(got)) - want) <= floor, what
        return 0.0
    rel = float(abs(Fraction(float(got)) - want) / abs(want))
    units = rel / (float(info.eps) * (m + kappa))
    assert units <= 1.0, f"{what}: relative error {rel:.3g} = {units:.3g} eps (m + kappa)"
    return units


@functools.cache
def device_kernel(precision: str):
    scalar = wp.float32 if precision == "float32" else wp.float64
    statics = tuple(physics.static_repulsion_over_r(m) for m in STATIC_EXPONENTS)

    @wp.kernel(enable_backward=False, module="unique")
    def evaluate(r: wp.array(dtype=scalar), exponents: wp.array(dtype=int), w: scalar,
                 over_r: wp.array2d(dtype=scalar), slope: wp.array2d(dtype=scalar),
                 unrolled: wp.array2d(dtype=scalar)):
        i, j = wp.tid()
        over_r[i, j] = physics.repulsion_over_r(r[j], w, exponents[i])
        slope[i, j] = physics.repulsion_slope(r[j], w, exponents[i])
        if i == 0:
            for s in range(wp.static(len(statics))):
                unrolled[s, j] = wp.static(statics[s])(r[j], w)

    return evaluate


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_device_repulsion_is_finite_and_exact_to_rounding_from_contact_to_1e6(precision):
    dtype = DTYPES[precision]
    r = distances(dtype)
    m = np.array(EXPONENTS, dtype=np.int32)
    dev = "cpu"
    over_r = wp.empty((len(m), len(r)), dtype=wp.dtype_from_numpy(dtype), device=dev)
    slope = wp.empty_like(over_r)
    static = wp.empty((len(STATIC_EXPONENTS), len(r)), dtype=wp.dtype_from_numpy(dtype), device=dev)
    wp.launch(device_kernel(precision), dim=(len(m), len(r)),
              inputs=[wp.array(r, device=dev), wp.array(m, device=dev), dtype(STRENGTH), over_r, slope, static],
              device=dev)
    over_r, slope, static = over_r.numpy(), slope.numpy(), static.numpy()
    worst = 0.0
    for j, rj in enumerate(r):
        for i, mi in enumerate(EXPONENTS):
            want_o, want_s, k_o, k_s = exact(float(rj), int(mi))
            where = f"{precision} m = {mi}, r = {float(rj)!r}"
            worst = max(worst, check(float(over_r[i, j]), want_o, k_o, int(mi), dtype, "over_r " + where),
                        check(float(slope[i, j]), want_s, k_s, int(mi), dtype, "slope " + where))
            if mi in STATIC_EXPONENTS:
                s = STATIC_EXPONENTS.index(mi)
                check(float(static[s, j]), want_o, k_o, int(mi), dtype, "static over_r " + where)
    assert worst > 0.0
    print(f"{precision}: worst error {worst:.3g} eps (m + kappa)")


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_numpy_repulsion_is_finite_and_exact_to_rounding_from_contact_to_1e6(precision):
    dtype = DTYPES[precision]
    r = distances(dtype)
    for m in EXPONENTS:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # no overflow or invalid operation escapes as a RuntimeWarning
            got = peers.repulsion_magnitude(r, dtype(STRENGTH), m)
        assert got.dtype == dtype
        for rj, g in zip(r, got, strict=True):
            want_o, _, k_o, _ = exact(float(rj), m)
            check(float(g), want_o * Fraction(float(rj)), k_o, m, dtype, f"numpy {precision} m = {m}, r = {rj!r}")


def test_float32_ros2_at_a_large_radius_runs_from_tau_0():
    """Was STEP_TOO_SMALL at tau = 0 for every ensemble: the slope's (X - 1)^3 overflowed to inf / inf."""
    scene = wv.Scene(3, 200.0, 10.0, precision="float32")
    traj = wv.simulate(scene, wv.perturbed_clusters(scene, 4, 0.01, seed=0), 0.2, dt=0.01, integrator="ros2",
                       record_every=10, progress=False)
    assert np.all(traj.status == 0), traj.status
    assert np.all(np.isfinite(traj.positions))


@pytest.mark.parametrize(("precision", "exponent"), [("float32", 44), ("float32", 1000), ("float64", 330),
                                                     ("float64", 1000)])
def test_large_exponents_at_17a_run(precision, exponent):
    """Was NONFINITE with the spheres 17 a apart: x^(m-1) overflowed, and inf / inf made NaN."""
    scene = wv.Scene(3, 10.0, 10.0, repulsion_exponent=exponent, precision=precision)
    start = wv.perturbed_clusters(scene, 2, 0.01, seed=0)
    v = wv.velocities(scene, start)
    assert np.all(np.isfinite(v))
    traj = wv.simulate(scene, start, 0.2, dt=0.01, record_every=10, progress=False)
    assert np.all(traj.status == 0), traj.status
