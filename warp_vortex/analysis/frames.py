"""The groundwork every analysis shares: the frame window, failed ensembles, polar coordinates and
least-squares lines, over a Trajectory of E ensembles (conventions: :mod:`warp_vortex.analysis`)."""

from __future__ import annotations

import math
import numbers

import numpy as np
from numpy.typing import ArrayLike

from ..checks import checked
from ..engine.trajectory import Status

TWO_PI = 2.0 * math.pi

def time_grid(traj) -> tuple[np.ndarray, float]:
    """The (T,) time grid and its uniform step; validates the positions' and per-ensemble shapes."""
    if not all(hasattr(traj, name) for name in ("t", "positions", "status")):
        raise TypeError(f"traj must be a Trajectory (from simulate or Results.trajectory), not "
                        f"{type(traj).__name__}")
    t = np.asarray(traj.t, dtype=np.float64)
    p = np.shape(traj.positions)
    if t.ndim != 1 or len(p) != 4 or p[0] != t.size or p[3] != 3:
        raise ValueError(f"trajectory has t {t.shape} and positions {p}; expected (T,) and (T, E, N, 3)")
    for name in ("status", "fail_time", "min_distance"):
        shape = np.shape(getattr(traj, name, np.zeros(p[1])))
        if shape != (p[1],):
            raise ValueError(f"trajectory {name} has shape {shape}; expected (E,) = ({p[1]},) like its positions")
    if t.size < 2:
        raise ValueError("the trajectory needs at least two frames")
    step = (t[-1] - t[0]) / (t.size - 1)
    if not (step > 0 and np.allclose(np.diff(t), step, rtol=1e-9, atol=1e-12 * max(1.0, abs(t[-1])))):
        raise ValueError("traj.t must be a uniform, increasing grid of reduced times")
    return t, float(step)

def window_indices(t: np.ndarray, step: float, lo: float, hi: float) -> np.ndarray:
    """Indices of the frames t (T,) (uniform, ``step`` apart) with ``lo <= t <= hi`` to within 1e-9 step."""
    slack = 1e-9 * step
    return np.nonzero((t >= lo - slack) & (t <= hi + slack))[0]

def frames_in_window(t: ArrayLike, start: float) -> int:
    """Count the frames that a window from ``start`` to the end holds, as the analyses select them.

    Parameters
    ----------
    t : array_like
        (T,) uniform grid of reduced times tau (``Trajectory.t``).
    start : float
        Reduced time tau where the window begins (frames within 1e-9 of a step before it count).

    Returns
    -------
    int
        The number of frames with ``start <= t <= t[-1]``.

    Examples
    --------
    >>> from warp_vortex.analysis import frames_in_window
    >>> frames_in_window([0.0, 0.5, 1.0, 1.5, 2.0], 1.0)
    3
    """
    t = np.asarray(t, dtype=np.float64)
    return int(window_indices(t, (t[-1] - t[0]) / max(1, len(t) - 1), float(start), t[-1]).size)

def window_slice(traj, start, stop, min_frames: int = 3) -> slice:
    """Frames with ``start <= t <= stop`` (reduced times; None = the ends of the run)."""
    t, step = time_grid(traj)
    for name, value in (("start", start), ("stop", stop)):
        value = value.item() if isinstance(value, np.ndarray) and value.ndim == 0 else value
        if value is not None:
            checked(name, value, numbers.Real, lambda v: not math.isnan(v),
                    "a window bound is a reduced time tau (or None)")
    lo = t[0] if start is None else float(start)
    hi = t[-1] if stop is None else float(stop)
    slack = 1e-9 * step
    for name, value, end in (("start", lo, "first"), ("stop", hi, "last")):
        if not t[0] - slack <= value <= t[-1] + slack:
            raise ValueError(f"the window {name} = {value:g} lies outside the run [{t[0]:g}, {t[-1]:g}]; give a "
                             f"reduced time inside it, or None for the run's {end} frame")
    idx = window_indices(t, step, lo, hi)
    if idx.size < min_frames:
        raise ValueError(f"the window start = {lo:g}, stop = {hi:g} holds {idx.size} frames of the run "
                         f"[{t[0]:g}, {t[-1]:g}] (frames every {step:.4g} tau); at least {min_frames} are needed")
    return slice(int(idx[0]), int(idx[-1]) + 1)

def particle_index(traj, particle) -> int:
    """``particle`` as an index into the N spheres of ``traj``, or a ValueError naming it."""
    n = np.shape(traj.positions)[2]
    return int(checked("particle", particle, numbers.Integral, lambda v: 0 <= v < n,
                       f"must be an integer in [0, {n}) (the N = {n} spheres)"))

def frequency_array(name: str, value, ensembles: int) -> np.ndarray:
    """A frequency ``value`` (scalar or (E,), units Omega_1; NaN marks an ensemble without one, as
    :func:`mean_frequency` gives failed ones) broadcast to (E,); a wrong shape or an infinity is refused."""
    v = np.asarray(value, dtype=np.float64)
    if v.shape not in ((), (ensembles,)):
        raise ValueError(f"{name} has shape {v.shape}; expected a scalar or ({ensembles},) (one per ensemble)")
    if np.isinf(v).any():
        raise ValueError(f"{name} = {value!r} is invalid: frequencies must be finite (NaN: none for that ensemble)")
    return np.broadcast_to(v, (ensembles,)).copy()

def failed_ensembles(traj) -> np.ndarray:
    """(E,) bool: ensembles whose status is not OK."""
    return np.asarray(traj.status) != int(Status.OK)

def column_mean(y: np.ndarray) -> np.ndarray:
    """Mean over axis 0 of y (M, ...), summed along a contiguous axis so that each column's rounding
    is the same whatever the other columns are (NumPy reduces a strided axis 0 row by row, but a
    contiguous one pairwise)."""
    return np.ascontiguousarray(np.moveaxis(y, 0, -1)).mean(axis=-1)

def line_slope(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Least-squares slope of y (M, ...) against t (M,), column by column."""
    tc = t - t.mean()
    yc = y - column_mean(y)
    return column_mean(tc.reshape((-1,) + (1,) * (y.ndim - 1)) * yc) * tc.size / np.dot(tc, tc)

def detrend(t: np.ndarray, y: np.ndarray, omega=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Remove a straight line from the columns of y (M, E).

    ``omega=None``: the least-squares line; else the line of slope ``omega``
    (scalar or (E,)) through the column mean.  Returns (residual, slope,
    intercept at tau = 0), the latter two (E,).
    """
    slope = line_slope(t, y) if omega is None else np.broadcast_to(np.asarray(omega, dtype=np.float64),
                                                               y.shape[1:]).copy()
    intercept = column_mean(y) - slope * t.mean()
    return y - intercept - slope * t[:, None], slope, intercept

def taper(window, m: int) -> np.ndarray:
    """Taper of length m: None/"boxcar" (ones), an array, or any ``scipy.signal.get_window`` name."""
    if window is None or (isinstance(window, str) and window in ("boxcar", "rect", "rectangular", "none")):
        return np.ones(m)
    if not isinstance(window, (str, tuple)):
        w = np.asarray(window, dtype=np.float64)
        if w.shape != (m,):
            raise ValueError(f"a window array must have shape ({m},) (the frames of the window), got {w.shape}")
        return w
    from scipy.signal import get_window

    return np.asarray(get_window(window, m, fftbins=True), dtype=np.float64)

def largest_gap_middle(phi: np.ndarray) -> np.ndarray:
    """The angle (..., 1) in the middle of the largest angular gap between the angles ``phi`` (..., N) of
    one ring (radians, each within one turn of the smallest)."""
    s = np.sort(phi, axis=-1)
    gaps = np.diff(np.concatenate([s, s[..., :1] + TWO_PI], axis=-1), axis=-1)
    k = np.argmax(gaps, axis=-1)[..., None]
    return np.take_along_axis(s, k, -1) + 0.5 * np.take_along_axis(gaps, k, -1)

BLOCK_ELEMENTS = 1 << 19
"""Elements (frames x ensembles x spheres) that the passes over a whole run (polar coordinates, the
transition's sliding mean) take at a time: their temporaries stay near 4 MB each whatever the run's
length, and only their results are whole-run arrays."""

def polar_coordinates(traj, particle=None, radial: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """Unwrapped angles (T, E, N) (see :func:`angle`) and radial displacements r/R - 1 (T, E, N)
    (None unless ``radial``); with ``particle`` (an index) only that sphere's, (T, E).

    Frames go in blocks of :data:`BLOCK_ELEMENTS`.  The unwrapping is ``numpy.unwrap``'s along the
    frame axis, step for step: the same corrections, accumulated in the same order across the blocks.
    """
    time_grid(traj)
    positions = traj.positions
    frames = np.shape(positions)[0]
    pick = slice(None) if particle is None else particle
    p0 = np.asarray(positions[0], dtype=np.float64)
    first = np.arctan2(p0[..., 1], p0[..., 0])                   # (E, N)
    cut = largest_gap_middle(first)
    cut = cut - TWO_PI * np.round(cut / TWO_PI)  # into [-pi, pi]
    previous = (cut + np.mod(first - cut, TWO_PI))[:, pick]       # the branch of frame 0
    shape = (frames,) + previous.shape
    phi = np.empty(shape)
    phi[0] = previous
    rad = np.empty(shape) if radial else None
    if radial:
        rad[0] = np.hypot(p0[:, pick, 0], p0[:, pick, 1])
    correction = None
    block = max(1, BLOCK_ELEMENTS // max(1, previous.size))
    for lo in range(1, frames, block):
        hi = min(frames, lo + block)
        p = np.asarray(positions[lo:hi, :, pick], dtype=np.float64)
        raw = np.arctan2(p[..., 1], p[..., 0])
        if radial:
            rad[lo:hi] = np.hypot(p[..., 0], p[..., 1])
        dd = np.diff(raw, axis=0, prepend=previous[None])
        previous = raw[-1].copy()
        ddmod = np.mod(dd + math.pi, TWO_PI) - math.pi
        np.copyto(ddmod, math.pi, where=(ddmod == -math.pi) & (dd > 0))
        ddmod -= dd
        np.copyto(ddmod, 0.0, where=np.abs(dd) < math.pi)
        if correction is not None:                               # carry the sum over from the last block
            ddmod[0] += correction
        np.cumsum(ddmod, axis=0, out=ddmod)
        correction = ddmod[-1].copy()
        raw += ddmod
        phi[lo:hi] = raw
    if radial:
        rad /= traj.scene.radius
        rad -= 1.0
    return phi, rad

def interpolate_frames(y: np.ndarray, t0: float, step: float, times: np.ndarray) -> np.ndarray:
    """Linear interpolation of y (T, E, ...) on the uniform grid at times (K, E); NaN outside."""
    tn = y.shape[0]
    f = (times - t0) / step
    inside = (f >= -1e-9) & (f <= tn - 1 + 1e-9)
    f = np.clip(np.where(np.isfinite(f), f, 0.0), 0.0, tn - 1)
    i = np.minimum(np.floor(f).astype(np.int64), tn - 2)
    alpha = f - i
    extra = (1,) * (y.ndim - 2)
    ii = i.reshape(i.shape + extra)
    lo = np.take_along_axis(y, ii, axis=0)
    hi = np.take_along_axis(y, ii + 1, axis=0)
    out = lo + alpha.reshape(alpha.shape + extra) * (hi - lo)
    return np.where(inside.reshape(inside.shape + extra), out, np.nan)
