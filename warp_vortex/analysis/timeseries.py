"""Host-side analysis of trajectories: angles, mean frequencies, spectra, limit cycles, passings.

Everything here is NumPy (SciPy only where a function says so, imported
inside it) and works on a :class:`~warp_vortex.engine.simulate.Trajectory` of any
number ``E`` of ensembles at once, vectorised over ensembles.  The result for
one ensemble never depends on which other ensembles are batched with it.

Units and conventions
---------------------
* Lengths in the sphere radius ``a``; angles in radians.
* Time is the reduced time ``tau = Omega_1 t`` of ``traj.t``; frequencies
  are angular frequencies per unit ``tau``, i.e. in units of the lone-sphere
  angular velocity ``Omega_1 = 1/R``.  ``traj.t`` must be a uniform grid.
* Spheres circle in the direction of increasing polar angle ``phi`` (the
  drive ``F_phi = +1``); "ahead" means larger ``phi``.
* Frames must be dense enough that no sphere turns by ``pi`` or more between
  two frames (otherwise the time unwrapping of the angles is ambiguous).
* Failed ensembles (``traj.status != 0``) are frozen from ``fail_time`` on;
  every frequency-like estimator gives NaN for them and :func:`cycle_type`
  says ``"failed"``.

Relative coordinates
--------------------
The rigid rotation of the whole ring is removed with the *relative
coordinates* of sphere ``i``: the radial displacement ``r_i / R - 1`` and the
angular offset ``psi_i = phi_i - Phi`` from the mean angle
``Phi = mean_i phi_i`` (both dimensionless / radians).  They are invariant
under a rigid rotation of the ensemble and keep the sphere labels, so the
period of a limit cycle found from them is the time after which every
sphere is back in its own role (for three drafting spheres that is three
times the period of the unlabelled pattern, and ``2 pi / period`` is the
fundamental ``omega*`` of ``phi_i(tau) - <Omega> tau``).  Returns are
compared modulo whole laps: a sphere that has gained exactly one turn on
the others is back in the same relative state.
"""

from __future__ import annotations

import dataclasses
import math
import numbers

import numpy as np

from ..checks import checked, positive_integer, positive_real
from ..engine.simulate import Status

TWO_PI = 2.0 * math.pi

__all__ = [
    "HarmonicFit", "LimitCycle", "angle", "angular_velocity", "characteristic_frequency",
    "cycle_type", "fit_harmonics", "frames_in_window", "harmonic_ratios", "limit_cycle", "mean_frequency",
    "passings", "radial_displacement", "spectrum",
]


# --------------------------------------------------------------------------- helpers

def _grid(traj) -> tuple[np.ndarray, float]:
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


def _window(t: np.ndarray, step: float, lo: float, hi: float) -> np.ndarray:
    """Indices of the frames t (T,) (uniform, ``step`` apart) with ``lo <= t <= hi`` to within 1e-9 step."""
    slack = 1e-9 * step
    return np.nonzero((t >= lo - slack) & (t <= hi + slack))[0]


def frames_in_window(t, start: float) -> int:
    """How many frames of the uniform grid of reduced times ``t`` (T,) a window from ``start`` to the end
    holds, counted as the analyses select them."""
    t = np.asarray(t, dtype=np.float64)
    return int(_window(t, (t[-1] - t[0]) / max(1, len(t) - 1), float(start), t[-1]).size)


def _frames(traj, start, stop, min_frames: int = 3) -> slice:
    """Frames with ``start <= t <= stop`` (reduced times; None = the ends of the run)."""
    t, step = _grid(traj)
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
    idx = _window(t, step, lo, hi)
    if idx.size < min_frames:
        raise ValueError(f"the window start = {lo:g}, stop = {hi:g} holds {idx.size} frames of the run "
                         f"[{t[0]:g}, {t[-1]:g}] (frames every {step:.4g} tau); at least {min_frames} are needed")
    return slice(int(idx[0]), int(idx[-1]) + 1)


def _particle(traj, particle) -> int:
    """``particle`` as an index into the N spheres of ``traj``, or a ValueError naming it."""
    n = np.shape(traj.positions)[2]
    return int(checked("particle", particle, numbers.Integral, lambda v: 0 <= v < n,
                       f"must be an integer in [0, {n}) (the N = {n} spheres)"))


def _omega_array(name: str, value, ensembles: int) -> np.ndarray:
    """A frequency ``value`` (scalar or (E,), units Omega_1; NaN marks an ensemble without one, as
    :func:`mean_frequency` gives failed ones) broadcast to (E,); a wrong shape or an infinity is refused."""
    v = np.asarray(value, dtype=np.float64)
    if v.shape not in ((), (ensembles,)):
        raise ValueError(f"{name} has shape {v.shape}; expected a scalar or ({ensembles},) (one per ensemble)")
    if np.isinf(v).any():
        raise ValueError(f"{name} = {value!r} is invalid: frequencies must be finite (NaN: none for that ensemble)")
    return np.broadcast_to(v, (ensembles,)).copy()


def _failed(traj) -> np.ndarray:
    """(E,) bool: ensembles whose status is not OK."""
    return np.asarray(traj.status) != int(Status.OK)


def _colmean(y: np.ndarray) -> np.ndarray:
    """Mean over axis 0 of y (M, ...), summed along a contiguous axis so that each column's rounding
    is the same whatever the other columns are (NumPy reduces a strided axis 0 row by row, but a
    contiguous one pairwise)."""
    return np.ascontiguousarray(np.moveaxis(y, 0, -1)).mean(axis=-1)


def _slope(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Least-squares slope of y (M, ...) against t (M,), column by column."""
    tc = t - t.mean()
    yc = y - _colmean(y)
    return _colmean(tc.reshape((-1,) + (1,) * (y.ndim - 1)) * yc) * tc.size / np.dot(tc, tc)


def _detrend(t: np.ndarray, y: np.ndarray, omega=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Remove a straight line from the columns of y (M, E).

    ``omega=None``: the least-squares line; else the line of slope ``omega``
    (scalar or (E,)) through the column mean.  Returns (residual, slope,
    intercept at tau = 0), the latter two (E,).
    """
    slope = _slope(t, y) if omega is None else np.broadcast_to(np.asarray(omega, dtype=np.float64),
                                                               y.shape[1:]).copy()
    intercept = _colmean(y) - slope * t.mean()
    return y - intercept - slope * t[:, None], slope, intercept


def _window_weights(window, m: int) -> np.ndarray:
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


def _largest_gap_middle(phi: np.ndarray) -> np.ndarray:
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


def _polar(traj, particle=None, radial: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """Unwrapped angles (T, E, N) (see :func:`angle`) and radial displacements r/R - 1 (T, E, N)
    (None unless ``radial``); with ``particle`` (an index) only that sphere's, (T, E).

    Frames go in blocks of :data:`BLOCK_ELEMENTS`.  The unwrapping is ``numpy.unwrap``'s along the
    frame axis, step for step: the same corrections, accumulated in the same order across the blocks.
    """
    _grid(traj)
    positions = traj.positions
    frames = np.shape(positions)[0]
    pick = slice(None) if particle is None else particle
    p0 = np.asarray(positions[0], dtype=np.float64)
    first = np.arctan2(p0[..., 1], p0[..., 0])                   # (E, N)
    cut = _largest_gap_middle(first)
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


def _interp_frames(y: np.ndarray, t0: float, step: float, times: np.ndarray) -> np.ndarray:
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


# --------------------------------------------------------------------------- angles

def angle(traj) -> np.ndarray:
    """Unwrapped polar angles ``phi_i(tau)`` of every sphere, shape (T, E, N), radians.

    Each sphere's angle is continuous in time (``numpy.unwrap`` along the
    frame axis).  The branch at frame 0 is the same for all spheres of an
    ensemble and is cut in the middle of the largest angular gap between
    neighbours, so that a compact cluster starts contiguous: all
    ``phi_i(0)`` lie within one turn ``[c, c + 2 pi)``, ``c`` in ``(-pi, pi]``.
    Differences ``phi_i - phi_j`` then measure the position along the ring
    without jumps of ``2 pi``.
    """
    return _polar(traj, radial=False)[0]


def radial_displacement(traj) -> np.ndarray:
    """Relative radial displacements ``r_i / R - 1``, shape (T, E, N), dimensionless."""
    return _polar(traj)[1]


def angular_velocity(traj) -> np.ndarray:
    """Instantaneous mean angular velocity ``d Phi / d tau`` over ``Omega_1``, shape (T, E).

    ``Phi(tau)`` is the mean over spheres of the unwrapped angles
    (:func:`angle`); the derivative is ``numpy.gradient`` on the time grid:
    second-order central differences inside, second-order one-sided at the
    two ends (error ``~ step^2 |Phi'''| / 6``).
    """
    t, _ = _grid(traj)
    if t.size < 3:
        raise ValueError("angular_velocity needs at least three frames")
    return np.gradient(angle(traj).mean(axis=-1), t, axis=0, edge_order=2)


def mean_frequency(traj, start=None, stop=None) -> np.ndarray:
    """Mean orbital frequency ``<Omega> / Omega_1`` of each ensemble, shape (E,).

    The least-squares slope of the mean unwrapped angle ``Phi(tau)`` over the
    frames with ``start <= tau <= stop`` (reduced times; default: the whole
    run).  For a rigid rotation it is exact to rounding.  For an oscillating
    ``Phi`` a window that is not a whole number of oscillation periods biases
    the slope by at most ``~12 A / (nu L^2)`` (amplitude ``A``, frequency
    ``nu``, window length ``L``); :func:`limit_cycle` gives the bias-free
    mean over whole periods.  Failed ensembles give NaN.
    """
    sl = _frames(traj, start, stop, min_frames=2)
    t, _ = _grid(traj)
    out = _slope(t[sl], angle(traj)[sl].mean(axis=-1))
    out[_failed(traj)] = np.nan
    return out


# --------------------------------------------------------------------------- spectra

def spectrum(traj, particle: int = 0, start=None, stop=None, window="hann", pad: int = 1,
             omega_mean=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fourier cosine / sine coefficients of ``phi_particle(tau) - <Omega> tau``.

    Parameters
    ----------
    traj : Trajectory
    particle : index of the sphere whose angle is analysed.
    start, stop : reduced-time window (default: the whole run); ``M`` frames
        at the step ``dtau`` of ``traj.t``.
    window : taper; ``"hann"`` (default, periodic/DFT-even Hann from
        ``scipy.signal.get_window``), ``None`` or ``"boxcar"`` (none), any
        other ``scipy.signal.get_window`` name, or an (M,) array.
    pad : zero-padding factor (integer >= 1): the tapered signal is padded to
        ``n = pad * M`` samples.  Padding interpolates the spectrum on a finer
        grid (bin ``pad * k`` equals bin ``k`` of the unpadded transform) but
        does not sharpen it.
    omega_mean : None (default) removes the least-squares straight line of
        ``phi_particle`` over the window; a number or (E,) array removes
        ``omega_mean * tau`` and the mean instead.  The least-squares slope of
        an oscillating signal over a window of ``L`` is biased by up to
        ``~12 A / (omega L^2)``; the left-over ramp leaks into the low bins,
        weakly with the Hann taper (``~ k^-3``), strongly with none (``~ 1/k``).

    Returns
    -------
    omega : (F,) angular frequencies in units of ``Omega_1`` (per unit tau),
        ``omega_k = 2 pi k / (n dtau)``, ``F = n // 2 + 1``.  The resolution
        (main-lobe scale) is ``2 pi / (M dtau)``, i.e. ``2 pi / duration``;
        the Hann main lobe is two resolution bins wide on each side.
    a, b : (F, E) coefficients such that, for a component on the grid,
        ``phi - <Omega> tau ~ sum_k a_k cos(omega_k tau) + b_k sin(omega_k tau)``
        with the phase referred to ``tau = 0`` (not to the window start).
        Amplitude correction: the transform is divided by the coherent gain
        ``sum(w) / 2`` of the taper (``sum(w)`` for ``k = 0`` and the
        Nyquist bin), so a sinusoid exactly on a bin gets its true ``a, b``.
        Off the bins, the Hann peak is low by up to 15 % (scalloping, at half
        a bin) and spread over neighbouring bins; use :func:`fit_harmonics`
        for accurate frequencies and amplitudes.  Failed ensembles are NaN.
    """
    sl = _frames(traj, start, stop)
    t, step = _grid(traj)
    tw = t[sl]
    m = tw.size
    pad = positive_integer("pad", pad)
    phi = _polar(traj, _particle(traj, particle), radial=False)[0][sl]
    if omega_mean is not None:
        omega_mean = _omega_array("omega_mean", omega_mean, phi.shape[1])
    x, _, _ = _detrend(tw, phi, omega_mean)
    w = _window_weights(window, m)
    n = pad * m
    spec = np.fft.rfft(x * w[:, None], n=n, axis=0)
    omega = TWO_PI * np.arange(spec.shape[0]) / (n * step)
    spec = spec * np.exp(-1j * omega * tw[0])[:, None]  # phase referred to tau = 0
    gain = np.full(omega.shape, 0.5 * w.sum())
    gain[0] = w.sum()
    if n % 2 == 0:
        gain[-1] = w.sum()
    a = spec.real / gain[:, None]
    b = -spec.imag / gain[:, None]
    b[0] = 0.0
    if n % 2 == 0:
        b[-1] = 0.0
    bad = _failed(traj)
    a[:, bad] = np.nan
    b[:, bad] = np.nan
    return omega, a, b


@dataclasses.dataclass
class HarmonicFit:
    """Least-squares fit ``phi_p(tau) ~ c + s tau + sum_h a_h cos(h w tau) + b_h sin(h w tau)``.

    Attributes (E = ensembles, H = harmonics)
    ----------
    omega : (E,) fundamental ``w = omega*`` in units of ``Omega_1``.
    a, b : (H, E) cosine / sine coefficients (radians) of harmonic
        ``h = 1..H``, phase referred to ``tau = 0``.
    amplitude : (H, E) ``hypot(a, b)``.
    phase : (H, E) ``theta_h`` with ``a cos + b sin = amplitude cos(h w tau - theta_h)``.
    slope : (E,) fitted trend ``s`` (the sphere's mean angular velocity over ``Omega_1``).
    intercept : (E,) ``c`` (radians).
    rms : (E,) root-mean-square residual (radians).
    omega_guess : (E,) the spectral estimate the fit started from.
    converged : (E,) bool, the last Gauss-Newton step moved ``w`` by less
        than ``1e-6`` of a resolution bin.
    particle, start, stop : the sphere and window analysed.
    """

    omega: np.ndarray
    a: np.ndarray
    b: np.ndarray
    amplitude: np.ndarray
    phase: np.ndarray
    slope: np.ndarray
    intercept: np.ndarray
    rms: np.ndarray
    omega_guess: np.ndarray
    converged: np.ndarray
    particle: int
    start: float
    stop: float


def _fundamental_guess(tw, x, step, window, pad, min_cycles, peak_threshold, max_multiple,
                       peak_tolerance, max_peaks=8) -> np.ndarray:
    """Spectral estimate of the fundamental (E,): the approximate GCD of the main peaks.

    Main peaks: local maxima of the tapered, zero-padded amplitude spectrum
    at ``omega >= min_cycles * 2 pi / L`` and above ``peak_threshold`` times
    the largest one (at most ``max_peaks``), located by Gaussian (log-
    parabolic) interpolation.  Candidates are ``omega_q / m`` for every main
    peak ``q`` and ``m = 1..max_multiple``; a candidate ``f`` is consistent
    when every main peak lies within ``peak_tolerance (1 + n/m)`` resolution
    bins of a multiple ``n f`` (``n >= 1``).  The largest consistent candidate
    is the fundamental (so a dominant 2nd or 3rd harmonic, or a missing
    fundamental, still gives the right ``f``), refined as the amplitude-
    weighted least-squares ``f = sum A n omega / sum A n^2`` over the peaks.
    NaN where no candidate is consistent or the spectrum is empty.
    """
    m, e = x.shape
    w = _window_weights(window, m)
    n = pad * m
    amp = np.abs(np.fft.rfft(x * w[:, None], n=n, axis=0))
    dw = TWO_PI / (n * step)
    res = TWO_PI / (m * step)
    kmin = max(1, int(math.ceil(min_cycles * pad)))
    f_len = amp.shape[0]
    out = np.full(e, np.nan)
    if f_len - 1 <= kmin + 1:
        return out
    inner = amp[kmin:f_len - 1]
    local = (inner > amp[kmin - 1:f_len - 2]) & (inner >= amp[kmin + 1:f_len])
    top = inner.max(axis=0)
    local &= inner >= peak_threshold * top
    local &= top > 0
    masked = np.where(local, inner, -1.0)
    q = min(max_peaks, masked.shape[0])
    order = np.argsort(-masked, axis=0, kind="stable")[:q]  # (Q, E)
    valid = np.take_along_axis(masked, order, 0) > 0
    k = order + kmin
    tiny = np.finfo(float).tiny
    la = np.log(np.maximum(np.take_along_axis(amp, k - 1, 0), tiny))
    lb = np.log(np.maximum(np.take_along_axis(amp, k, 0), tiny))
    lc = np.log(np.maximum(np.take_along_axis(amp, k + 1, 0), tiny))
    den = la - 2.0 * lb + lc
    delta = np.where(den < 0, 0.5 * (la - lc) / np.where(den < 0, den, -1.0), 0.0)
    wq = (k + np.clip(delta, -0.5, 0.5)) * dw          # (Q, E) peak frequencies
    aq = np.exp(lb)                                    # (Q, E) peak heights
    mult = np.arange(1, max_multiple + 1, dtype=np.float64)
    cand = (wq[:, None, :] / mult[None, :, None]).reshape(-1, e)          # (C, E)
    cand_m = np.broadcast_to(mult[None, :, None], (q, max_multiple, e)).reshape(-1, e)
    cand_ok = np.repeat(valid, max_multiple, axis=0) & (cand >= (min_cycles - 0.5) * res)
    with np.errstate(invalid="ignore", divide="ignore"):
        harm = np.rint(wq[None, :, :] / cand[:, None, :])                  # (C, Q, E)
        tol = peak_tolerance * res * (1.0 + harm / cand_m[:, None, :])
        fits = (harm >= 1) & (np.abs(wq[None] - harm * cand[:, None, :]) <= tol)
    consistent = cand_ok & np.all(fits | ~valid[None], axis=1)            # (C, E)
    best = np.max(np.where(consistent, cand, -np.inf), axis=0)
    found = np.isfinite(best)
    with np.errstate(invalid="ignore", divide="ignore"):
        nb = np.where(valid, np.rint(wq / np.where(found, best, 1.0)), 0.0)  # harmonic numbers
        wgt = np.where(valid, aq, 0.0)
        refined = (wgt * nb * wq).sum(0) / (wgt * nb * nb).sum(0)
    out[found] = refined[found]
    return out


def _gauss_newton(u, x, nu0, harmonics, iterations):
    """Fit x (M, E) ~ c0 + c1 u + sum_h a_h cos(h nu u) + b_h sin(h nu u) for nu (E,).

    ``u`` (M,) is the window time scaled to [-1, 1].  Variable projection:
    the linear coefficients are solved exactly for the current ``nu``, then a
    damped Gauss-Newton step on all parameters updates ``nu`` (clipped to
    ``pi / (4 h_max)`` per step).  Harmonics are brought in in two stages
    (h <= 3 first) to widen the basin of convergence.  Fixed iteration counts
    per ensemble keep results independent of the batch.
    """
    e, m = x.shape[1], x.shape[0]
    hs_all = np.arange(1, harmonics + 1, dtype=np.float64)
    nu = nu0.copy()
    xt = np.ascontiguousarray(x.T)[..., None]          # (E, M, 1)
    ones = np.ones((e, m, 1))
    uu = np.broadcast_to(u[None, :, None], (e, m, 1))

    def basis(nu, hs):
        th = nu[:, None, None] * (u[None, :, None] * hs[None, None, :])
        c, s = np.cos(th), np.sin(th)
        return np.concatenate([ones, uu, c, s], axis=-1), c, s

    def solve(mat, rhs):
        return np.linalg.solve(mat, rhs)

    stages = [min(3, harmonics), harmonics] if harmonics > 3 else [harmonics]
    per_stage = max(1, iterations // len(stages))
    last = np.full(e, np.inf)
    for h_stage in stages:
        hs = hs_all[:h_stage]
        clip = math.pi / (4.0 * h_stage)
        for _ in range(per_stage):
            bmat, c, s = basis(nu, hs)
            bt = bmat.transpose(0, 2, 1)
            coef = solve(bt @ bmat, bt @ xt)          # (E, P, 1)
            a = coef[:, 2:2 + h_stage, 0]
            b = coef[:, 2 + h_stage:, 0]
            d = ((-a[:, None, :] * s + b[:, None, :] * c) * (u[:, None] * hs[None, :])[None]).sum(-1)
            jac = np.concatenate([bmat, d[..., None]], axis=-1)
            r = xt - bmat @ coef
            jt = jac.transpose(0, 2, 1)
            g = jt @ jac
            diag = np.einsum("eii->ei", g)
            g = g + (1e-10 * diag + 1e-300)[..., None] * np.eye(g.shape[-1])[None]
            step = solve(g, jt @ r)[:, -1, 0]
            step = np.clip(np.where(np.isfinite(step), step, 0.0), -clip, clip)
            nu = nu + step
            last = np.abs(step)
    bmat, _, _ = basis(nu, hs_all)
    bt = bmat.transpose(0, 2, 1)
    coef = solve(bt @ bmat, bt @ xt)[..., 0]
    rms = np.sqrt(np.mean((xt[..., 0] - (bmat @ coef[..., None])[..., 0]) ** 2, axis=1))
    return nu, coef, rms, last


def fit_harmonics(traj, particle: int = 0, start=None, stop=None, harmonics: int = 5, omega=None,
                  window="hann", pad: int = 4, min_cycles: float = 3.0, peak_threshold: float = 0.1,
                  max_multiple: int = 6, peak_tolerance: float = 0.25, min_amplitude: float = 1e-9,
                  iterations: int = 8) -> HarmonicFit:
    """Fundamental frequency and harmonics of ``phi_particle(tau) - <Omega> tau``.

    1. The spectral guess (unless ``omega`` is given): Hann-tapered (``window``),
       ``pad``-times zero-padded spectrum of the detrended angle; the main
       peaks are located to a fraction of a bin by Gaussian (log-parabolic)
       interpolation, and the fundamental is their approximate greatest
       common divisor (see below), not simply the strongest peak.
    2. Refinement: nonlinear least squares (Gauss-Newton with variable
       projection) of ``c + s tau + sum_{h=1..harmonics} a_h cos(h w tau) +
       b_h sin(h w tau)`` to the untapered angle over the window, for ``w``,
       ``s``, ``c`` and all ``a_h, b_h``.  With white noise ``sigma`` on ``M``
       frames the error of ``w`` is about ``sqrt(12/M) sigma / (A_1 L)``.

    Choice of the fundamental: candidates ``omega_q / m`` (``q`` a main peak
    above ``peak_threshold`` times the highest, ``m <= max_multiple``); the
    largest candidate of which every main peak is an integer multiple within
    ``peak_tolerance * (1 + n/m)`` resolution bins ``2 pi / L`` wins.  Only
    fundamentals with at least ``min_cycles`` periods in the window are
    considered.

    Parameters
    ----------
    traj : Trajectory, positions (T, E, N, 3).
    particle : the sphere analysed, in ``[0, N)``.
    start, stop : window in reduced time tau (default: the whole run).
    omega : None, or a starting value of ``w`` (scalar or (E,), units Omega_1, below the frames'
        Nyquist frequency ``pi / dtau``) that skips step 1.
    harmonics : number ``H`` of harmonics fitted (>= 1).
    window, pad : taper and zero-padding factor of the spectral guess (as in :func:`spectrum`).
    min_cycles, peak_threshold, max_multiple, peak_tolerance : the choice of the fundamental (above).
    iterations : Gauss-Newton steps (>= 1).
    min_amplitude : where the largest fitted amplitude is below this (radians),
        there is no relative motion to speak of and ``omega`` is NaN.

    Returns
    -------
    HarmonicFit with (E,) / (H, E) arrays; NaN for failed ensembles and where
    no fundamental is found.
    """
    harmonics = positive_integer("harmonics", harmonics)
    iterations = positive_integer("iterations", iterations)
    pad = positive_integer("pad", pad)
    max_multiple = positive_integer("max_multiple", max_multiple)
    for name, value in (("min_cycles", min_cycles), ("peak_threshold", peak_threshold),
                        ("peak_tolerance", peak_tolerance), ("min_amplitude", min_amplitude)):
        positive_real(name, value)
    particle = _particle(traj, particle)
    sl = _frames(traj, start, stop, min_frames=2 * harmonics + 4)
    t, step = _grid(traj)
    tw = t[sl]
    phi = _polar(traj, particle, radial=False)[0][sl]
    e = phi.shape[1]
    x, slope0, icpt0 = _detrend(tw, phi)
    if omega is None:
        guess = _fundamental_guess(tw, x, step, window, pad, min_cycles, peak_threshold, max_multiple,
                                   peak_tolerance)
    else:
        guess = _omega_array("omega", omega, e)
        nyquist = math.pi / step
        if not np.all(np.isnan(guess) | ((guess > 0) & (guess < nyquist))):
            raise ValueError(f"omega = {omega!r} is invalid: a starting fundamental must lie in (0, {nyquist:.4g}) "
                             f"Omega_1 (below the Nyquist frequency pi / dtau of the frames)")
    bad = _failed(traj) | ~np.isfinite(guess) | ~np.all(np.isfinite(x), axis=0)
    tm = 0.5 * (tw[0] + tw[-1])
    half = 0.5 * (tw[-1] - tw[0])
    u = (tw - tm) / half
    nu0 = np.where(bad, 1.0, guess) * half
    xs = np.where(bad[None, :], 0.0, x)
    h = harmonics
    nu = np.empty(e)
    coef = np.empty((e, 2 * h + 2))
    rms = np.empty(e)
    last = np.empty(e)
    chunk = max(1, int(3.0e6 // (tw.size * (2 * h + 3))))
    for lo in range(0, e, chunk):  # bounded memory; each ensemble's arithmetic is the same in any chunk
        s = slice(lo, min(e, lo + chunk))
        nu[s], coef[s], rms[s], last[s] = _gauss_newton(u, xs[:, s], nu0[s], h, iterations)
    w_fit = nu / half
    a_c = coef[:, 2:2 + h].T
    b_c = coef[:, 2 + h:].T
    delta = np.arange(1, h + 1)[:, None] * w_fit[None, :] * tm  # refer phases to tau = 0
    a0 = a_c * np.cos(delta) - b_c * np.sin(delta)
    b0 = a_c * np.sin(delta) + b_c * np.cos(delta)
    amplitude = np.hypot(a0, b0)
    slope = slope0 + coef[:, 1] / half
    intercept = icpt0 + coef[:, 0] - coef[:, 1] * tm / half
    bad |= ~(amplitude.max(axis=0) >= min_amplitude)
    converged = last < 1e-6 * math.pi
    out = [w_fit, a0, b0, amplitude, np.arctan2(b0, a0), slope, intercept, rms]
    for arr in out:
        arr[..., bad] = np.nan
    converged[bad] = False
    return HarmonicFit(omega=out[0], a=out[1], b=out[2], amplitude=out[3], phase=out[4], slope=out[5],
                       intercept=out[6], rms=out[7], omega_guess=np.where(_failed(traj), np.nan, guess),
                       converged=converged, particle=particle, start=float(tw[0]), stop=float(tw[-1]))


def characteristic_frequency(traj, start=None, stop=None, particle: int = 0, **kwargs) -> np.ndarray:
    """Characteristic frequency ``omega*`` of the relative motion, (E,), units of ``Omega_1``.

    The fundamental ``w`` of ``phi_particle(tau) - <Omega> tau`` over
    ``[start, stop]`` from :func:`fit_harmonics` (spectral GCD of the main
    peaks, refined beyond the FFT bin by a least-squares fit of a sinusoid
    with harmonics); keyword arguments go to :func:`fit_harmonics`.  NaN for
    failed ensembles and where no relative motion or fundamental is found.

    This is the fundamental of *one sphere's* angle, as in the paper's
    Fourier analysis (Figs. 6 and 7, fourier-spectrum and
    characteristic_frequency).  In the three-sphere drafting cycle it equals
    ``2 pi / LimitCycle.period`` (the labelled period of all relative
    coordinates); where the chosen sphere's own angle repeats several times
    per labelled period (seen for four spheres in weak traps) it is an integer
    multiple of that.  The window should lie inside the periodic regime
    (e.g. ``start=LimitCycle.onset``): a transient in it spoils the fit.
    """
    return fit_harmonics(traj, particle=particle, start=start, stop=stop, **kwargs).omega


def harmonic_ratios(traj, start=None, stop=None, particle: int = 0, **kwargs) -> np.ndarray:
    """Amplitudes of the 2nd and 3rd harmonic over that of the fundamental, shape (E, 2).

    From the least-squares fit of :func:`fit_harmonics` (``harmonics >= 3``,
    default 5); amplitude = ``hypot(a_h, b_h)`` in radians.  NaN where the
    fit is NaN.
    """
    kwargs["harmonics"] = positive_integer("harmonics", kwargs.get("harmonics", 5))
    if kwargs["harmonics"] < 3:
        raise ValueError(f"harmonics = {kwargs['harmonics']} is invalid: harmonic_ratios needs harmonics >= 3")
    amp = fit_harmonics(traj, particle=particle, start=start, stop=stop, **kwargs).amplitude
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.stack([amp[1] / amp[0], amp[2] / amp[0]], axis=-1)


# --------------------------------------------------------------------------- limit cycles

@dataclasses.dataclass
class LimitCycle:
    """Per-ensemble limit-cycle analysis (all arrays (E,) unless noted); see :func:`limit_cycle`.

    Attributes
    ----------
    periodic : bool, the relative coordinates return to themselves on the
        Poincare section within ``tolerance`` (False for regular and failed ones).
    regular : bool, no relative motion beyond ``tolerance`` (a rigidly
        rotating cluster).
    period : tau, labelled period of the relative motion (every sphere back
        in its own role); NaN where not periodic.
    lag : section crossings per period (0 where not periodic).
    returns : number of consecutive matched returns in the periodic tail.
    onset : tau, first section crossing of the periodic tail.
    span : (E, 2) tau, the whole number of periods used for the averages.
    mean_frequency : ``<Omega> / Omega_1`` over ``span`` (exact for a periodic
        ``Phi``); for regular ensembles the least-squares slope over the
        second half of the window.
    velocity_range : (E, 2) min, max of the instantaneous mean angular
        velocity :func:`angular_velocity` over ``span`` (over the second half
        of the window for regular ensembles): the error bars of the paper's
        Fig. 10 (limit-cycle-velocity), if those are meant for the mean.
    sphere_velocity_range : (E, 2) the same for the single spheres' ``d phi_i / d tau``.
    transition_time : tau, see :func:`limit_cycle`; NaN where not periodic or
        no transition is seen.
    amplitude : largest peak-to-peak excursion of a relative coordinate over
        the second half of the window.
    mismatch : largest return mismatch in the periodic tail (max-norm, modulo
        laps); close to ``tolerance`` when the orbit converges slowly, since
        the tail reaches back to where the returns first matched.
    final_mismatch : largest mismatch of the last ``min_returns`` returns: how
        well converged the cycle is at the end of the window.
    section : index of the relative coordinate used as section (0..N-1 radial, N..2N-1 angular).
    omega_n : ``Omega_N / Omega_1`` used for the transition (NaN if not computed).
    tolerance : the tolerance used.
    """

    periodic: np.ndarray
    regular: np.ndarray
    period: np.ndarray
    lag: np.ndarray
    returns: np.ndarray
    onset: np.ndarray
    span: np.ndarray
    mean_frequency: np.ndarray
    velocity_range: np.ndarray
    sphere_velocity_range: np.ndarray
    transition_time: np.ndarray
    amplitude: np.ndarray
    mismatch: np.ndarray
    final_mismatch: np.ndarray
    section: np.ndarray
    omega_n: float
    tolerance: float


def limit_cycle(traj, start=None, stop=None, tolerance: float = 1e-3, omega_n: float | None = None,
                min_returns: int = 3, max_lag: int = 24) -> LimitCycle:
    """Detect and measure a periodic limit cycle of the relative motion, per ensemble.

    Relative coordinates ``q`` (2N per ensemble): ``r_i / R - 1`` and
    ``psi_i = phi_i - Phi`` (radians), invariant under the rigid rotation.

    Periodicity test (over the frames in ``[start, stop]``, reduced times tau, default the whole
    run; a transient at its beginning is allowed):

    1. Over the second half of the window, the coordinate with the largest
       standard deviation is the section coordinate ``s`` and its mean there
       the section level; angular offsets that drift by more than ``2 pi``
       there (a sphere lapping the others) are left out, so the section is
       then radial.  If no coordinate moves by more than ``tolerance`` (peak
       to peak) there, the ensemble is ``regular``.
    2. Poincare section: upward crossings ``s_k < level <= s_{k+1}`` between
       frames; crossing times and the full state ``q`` at them by linear
       interpolation between the two frames (error ``~ dtau^2 |q''| / 8``, so
       ``tolerance`` must exceed it; dense frames help).
    3. For ``L = 1 .. max_lag``: the return mismatch between crossings ``L``
       apart, the max-norm of ``q(c_{j+L}) - q(c_j)`` modulo whole laps: the
       radial parts ``|dr_i|`` and the angular parts ``|wrap(dpsi_i - mu)|``
       with ``mu`` the circular mean of the ``dpsi_i`` (this is ``|dpsi_i|``
       for small mismatches, and 0 when a sphere has lapped the others by a
       whole turn and everything else is back).  The smallest ``L`` whose last
       ``min_returns`` mismatches are all ``<= tolerance`` is the lag; the
       periodic tail is the longest run of matched returns ending at the last
       crossing, and ``onset`` its first crossing.
    4. ``period`` = time of a whole number of lags divided by their number,
       over the longest such ``span`` in the tail; ``mean_frequency`` =
       ``(Phi(end) - Phi(begin)) / (end - begin)`` over the span, and the
       velocity ranges are taken over the frames inside the span.

    Transition time: with ``P`` the period and ``<Omega>_P(tau) = (Phi(tau +
    P/2) - Phi(tau - P/2)) / P`` the centred sliding mean over one period
    (linear interpolation between frames), the first time over the *whole*
    run at which ``<Omega>_P`` passes ``(Omega_N + mean_frequency) / 2``,
    coming from the ``Omega_N`` side (interpolated between frames); NaN if
    it is already past that level where the sliding window first fits.
    ``omega_n`` (``Omega_N / Omega_1``) defaults to
    ``warp_vortex.regular_frequency(traj.scene)``, evaluated only if some
    ensemble is periodic.

    The labelled period: spheres must come back to their own relative
    positions, so a cycle that only permutes the spheres counts its period
    as the time until the permutation has run through.
    """
    return _limit_cycle(traj, start, stop, tolerance, omega_n, min_returns, max_lag, transition=True)


def _wrap(x):
    """Angles wrapped into [-pi, pi)."""
    return np.mod(x + math.pi, TWO_PI) - math.pi


def _return_mismatch(qa: np.ndarray, qb: np.ndarray, n: int) -> np.ndarray:
    """Max-norm distance (...,) of relative states qa, qb (..., 2N) modulo whole laps.

    Radial part: ``max_i |dr_i|``.  Angular part: ``max_i |wrap(dpsi_i - mu)|``
    with ``dpsi = psi_b - psi_a`` and ``mu`` its circular mean
    ``arg sum_i exp(i dpsi_i)``.  If sphere ``i`` has gained ``2 pi m_i`` on
    the others, ``dpsi_i = 2 pi (m_i - mean m)``: the mismatch is then 0, as
    for a return without laps (where ``mu ~ mean dpsi = 0``).
    """
    dr = np.abs(qb[..., :n] - qa[..., :n]).max(axis=-1)
    z = np.exp(1j * (qb[..., n:] - qa[..., n:]))
    mu = np.angle(z.sum(axis=-1))
    da = np.abs(np.angle(z * np.exp(-1j * mu)[..., None])).max(axis=-1)
    return np.maximum(dr, da)


def _window_gradient(y: np.ndarray, t: np.ndarray, sl: slice) -> np.ndarray:
    """``numpy.gradient(y, t, axis=0, edge_order=2)[sl]`` (y (T, ...)) from the frames of ``sl`` and their
    neighbours only: central differences inside the run, one-sided at its ends."""
    lo, hi = max(0, sl.start - 1), min(len(t), sl.stop + 1)
    return np.gradient(y[lo:hi], t[lo:hi], axis=0, edge_order=2)[sl.start - lo:sl.stop - lo]


def _trailing_true(ok: np.ndarray) -> np.ndarray:
    """Number of trailing True values along axis 1 of a (E, K) bool array."""
    rev = ~ok[:, ::-1]
    return np.where(rev.any(axis=1), np.argmax(rev, axis=1), ok.shape[1])


def _limit_cycle(traj, start, stop, tolerance, omega_n, min_returns, max_lag, transition,
                 polar=None) -> LimitCycle:
    positive_real("tolerance", tolerance)
    positive_integer("min_returns", min_returns)
    positive_integer("max_lag", max_lag)
    if omega_n is not None:
        positive_real("omega_n", omega_n, "Omega_N / Omega_1 must be a finite number > 0 (or None: computed)")
    t, step = _grid(traj)
    sl = _frames(traj, start, stop, min_frames=6)
    phi, rad = _polar(traj) if polar is None else polar
    big_phi = phi.mean(axis=-1)                                  # (T, E)
    tw = t[sl]
    qw = np.concatenate([rad[sl], phi[sl] - big_phi[sl, :, None]], axis=-1)  # (M, E, 2N)
    pw = big_phi[sl]
    mw, e, nq = qw.shape
    failed = _failed(traj)

    half = tw >= 0.5 * (tw[0] + tw[-1])
    qh = qw[half]
    amplitude = np.ptp(qh, axis=0).max(axis=-1)
    regular = (amplitude <= tolerance) & ~failed
    qmean = _colmean(qh)                                          # (E, 2N)
    spread = np.sqrt(_colmean((qh - qmean) ** 2))
    n = rad.shape[-1]
    laps = np.ptp(qh[..., n:], axis=0) > TWO_PI                   # (E, N) angular offsets that drift
    spread[:, n:][laps] = -1.0                                    # are no section coordinate
    section = np.argmax(spread, axis=-1)                          # (E,)
    level = np.take_along_axis(qmean, section[:, None], -1)[:, 0]
    s = np.take_along_axis(qw, section[None, :, None], -1)[..., 0]   # (M, E)
    up = (s[:-1] < level) & (s[1:] >= level)
    up[:, regular | failed] = False

    kk, ee = np.nonzero(up)
    order = np.lexsort((kk, ee))
    kk, ee = kk[order], ee[order]
    counts = np.bincount(ee, minlength=e)
    cmax = int(counts.max()) if counts.size else 0
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    col = cmax - counts[ee] + (np.arange(kk.size) - first[ee])      # right-aligned columns
    alpha = (level[ee] - s[kk, ee]) / (s[kk + 1, ee] - s[kk, ee])
    tc = np.full((e, cmax), np.nan)
    qc = np.full((e, cmax, nq), np.nan)
    pc = np.full((e, cmax), np.nan)
    tc[ee, col] = tw[kk] + alpha * step
    qc[ee, col] = qw[kk, ee] + alpha[:, None] * (qw[kk + 1, ee] - qw[kk, ee])
    pc[ee, col] = pw[kk, ee] + alpha * (pw[kk + 1, ee] - pw[kk, ee])

    lag = np.zeros(e, dtype=np.int64)
    n_ret = np.zeros(e, dtype=np.int64)
    mismatch = np.full(e, np.nan)
    final = np.full(e, np.nan)
    ja = np.zeros(e, dtype=np.int64)
    j0 = np.zeros(e, dtype=np.int64)
    for lg in range(1, max_lag + 1):
        if cmax - lg < min_returns:
            break
        mis = _return_mismatch(qc[:, :-lg], qc[:, lg:], n)          # (E, cmax - lg), NaN if missing
        ok = mis <= tolerance
        take = (lag == 0) & ok[:, -min_returns:].all(axis=1)
        if not take.any():
            continue
        nr = _trailing_true(ok)
        start_col = cmax - lg - nr                                   # first crossing of the tail
        jb = cmax - 1
        lag[take] = lg
        n_ret[take] = nr[take]
        j0[take] = start_col[take]
        ja[take] = (start_col + (jb - start_col) % lg)[take]
        tail = np.arange(mis.shape[1])[None, :] >= (cmax - lg - nr)[:, None]
        mismatch[take] = np.max(np.where(tail, mis, -np.inf), axis=1)[take]
        final[take] = mis[take, -min_returns:].max(axis=1)
    periodic = lag > 0
    rows = np.arange(e)
    jb = cmax - 1
    t_a = np.where(periodic, tc[rows, ja] if cmax else np.nan, np.nan)
    t_b = np.where(periodic, tc[rows, jb] if cmax else np.nan, np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        n_per = np.where(periodic, (jb - ja) // np.maximum(lag, 1), 0)
        period = np.where(periodic, (t_b - t_a) / n_per, np.nan)
        freq = np.where(periodic, (pc[rows, jb] - pc[rows, ja]) / (t_b - t_a) if cmax else np.nan, np.nan)
    onset = np.where(periodic, tc[rows, j0] if cmax else np.nan, np.nan)

    # regular ensembles: rigid rotation over the second half of the window
    th = tw[half]
    freq = np.where(regular, _slope(th, pw[half]), freq)
    lo_t = np.where(regular, th[0], t_a)
    hi_t = np.where(regular, th[-1], t_b)

    omega = _window_gradient(big_phi, t, sl)                         # (M, E)
    omega_i = _window_gradient(phi, t, sl)                           # (M, E, N)
    inside = (tw[:, None] >= lo_t[None, :] - 1e-9 * step) & (tw[:, None] <= hi_t[None, :] + 1e-9 * step)
    has = inside.any(axis=0)

    def span_range(v, mask):
        vmin = np.where(mask, v, np.inf).min(axis=0)
        vmax = np.where(mask, v, -np.inf).max(axis=0)
        return np.where(has[:, None], np.stack([vmin, vmax], axis=-1), np.nan)

    vel = span_range(omega, inside)
    vel_i = span_range(omega_i.min(axis=-1), inside)[:, 0], span_range(omega_i.max(axis=-1), inside)[:, 1]
    vel_i = np.stack(vel_i, axis=-1)

    trans = np.full(e, np.nan)
    om_n = np.nan
    if transition and periodic.any():
        if omega_n is None:
            from ..device.evaluate import regular_frequency

            omega_n = regular_frequency(traj.scene)
        om_n = float(omega_n)
        trans = _transition_time(t, step, big_phi, np.where(periodic, period, np.nan), freq, om_n)
    elif omega_n is not None:
        om_n = float(omega_n)

    span = np.stack([t_a, t_b], axis=-1)
    for arr in (period, onset, freq, trans, mismatch, final):
        arr[failed] = np.nan
    vel[failed] = np.nan
    vel_i[failed] = np.nan
    span[failed] = np.nan
    amplitude = np.where(failed, np.nan, amplitude)
    return LimitCycle(periodic=periodic & ~failed, regular=regular, period=period, lag=lag, returns=n_ret,
                      onset=onset, span=span, mean_frequency=freq, velocity_range=vel,
                      sphere_velocity_range=vel_i, transition_time=trans, amplitude=amplitude,
                      mismatch=mismatch, final_mismatch=final, section=section, omega_n=om_n,
                      tolerance=float(tolerance))


def _transition_time(t, step, big_phi, period, freq, omega_n) -> np.ndarray:
    """First time the centred one-period sliding mean of dPhi/dtau passes halfway to ``freq``."""
    tn, e = big_phi.shape
    p = np.where(np.isfinite(period), period, np.inf)
    target = 0.5 * (omega_n + freq)
    sign = np.sign(freq - omega_n)
    g = np.empty((tn, e))
    block = max(1, BLOCK_ELEMENTS // max(1, e))  # the interpolation's temporaries stay a few blocks
    for lo in range(0, tn, block):
        times = np.broadcast_to(t[lo:lo + block, None], (min(tn, lo + block) - lo, e))
        hi = _interp_frames(big_phi, t[0], step, times + 0.5 * p[None, :])
        low = _interp_frames(big_phi, t[0], step, times - 0.5 * p[None, :])
        with np.errstate(invalid="ignore"):
            g[lo:lo + block] = sign[None, :] * ((hi - low) / p[None, :] - target[None, :])
    valid = np.isfinite(g)
    cond = valid & (g >= 0)
    k = np.argmax(cond, axis=0)
    first_valid = np.argmax(valid, axis=0)
    ok = cond.any(axis=0) & (k > first_valid) & (sign != 0) & np.isfinite(period)
    rows = np.arange(e)
    km = np.maximum(k - 1, 0)
    g0, g1 = g[km, rows], g[k, rows]
    with np.errstate(invalid="ignore", divide="ignore"):
        tt = t[km] + step * (-g0) / (g1 - g0)
    return np.where(ok, tt, np.nan)


# --------------------------------------------------------------------------- order changes

def _passings(phi: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Crossings of equal polar angle between all pairs; phi (M, E, N), mask (M-1, E) of steps counted."""
    m, e, n = phi.shape
    count = np.zeros(e, dtype=np.int64)
    for i in range(n):
        for j in range(i + 1, n):
            f = np.floor((phi[..., i] - phi[..., j]) / TWO_PI)
            jumps = np.abs(np.diff(f, axis=0))
            if mask is not None:
                jumps = np.where(mask, jumps, 0.0)
            count += jumps.sum(axis=0).astype(np.int64)
    return count


def passings(traj, start=None, stop=None) -> np.ndarray:
    """Number of order changes along the ring per ensemble, (E,) int.

    An event is a time step between two frames over which the unwrapped
    angle difference ``phi_i - phi_j`` of some pair crosses a multiple of
    ``2 pi``: the two spheres are at the same polar angle (necessarily at
    different radii) and swap their angular order.  Every crossing counts,
    in either direction (no hysteresis: a pair that sits side by side and
    wobbles across equal angle counts every swap).  Only steps with both
    frames in ``[start, stop]`` count.  For failed ensembles the frozen tail
    adds nothing, so the count is the one up to the failure.
    """
    sl = _frames(traj, start, stop, min_frames=2)
    return _passings(angle(traj)[sl])


def _chain_ranks(phi: np.ndarray) -> np.ndarray:
    """Rank of each sphere along the chain from the front, (T, E, N) ints (0 = leader).

    At each frame the ring is cut in the middle of the largest angular gap;
    the sphere just behind the cut (largest angle past it) leads.
    """
    a = np.mod(phi, TWO_PI)
    key = np.mod(a - _largest_gap_middle(a), TWO_PI)
    return np.argsort(np.argsort(-key, axis=-1, kind="stable"), axis=-1, kind="stable")


def _worm(t, step, phi, rad, lc: LimitCycle, tolerance, samples: int = 16) -> np.ndarray:
    """(E,) bool: N = 4 cycles whose half-period relabelling swaps the first and third sphere; ``t`` (M,)
    the frames of the analysed window (``step`` apart), ``phi`` and ``rad`` (M, E, N) their polar coordinates."""
    e, n = phi.shape[1], phi.shape[2]
    out = np.zeros(e, dtype=bool)
    cand = lc.periodic & np.isfinite(lc.period)
    if n != 4 or not cand.any():
        return out
    psi = phi - phi.mean(axis=-1, keepdims=True)
    q = np.stack([rad, psi], axis=-1)                         # (M, E, N, 2)
    wrap_psi = np.array([0.0, 1.0])
    p = np.where(cand, lc.period, 0.0)
    ta = np.where(cand, lc.span[:, 0], t[0])
    ts = ta[None, :] + p[None, :] * (np.arange(samples)[:, None] / samples / 2.0)   # (S, E) in [ta, ta + P/2)
    now = _interp_frames(q, t[0], step, ts)                   # (S, E, N, 2)
    later = _interp_frames(q, t[0], step, ts + 0.5 * p[None, :])
    diff = later[:, :, :, None, :] - now[:, :, None, :, :]                        # (S, E, N, N, 2)
    diff = np.where(wrap_psi > 0, _wrap(diff), diff)          # a sphere's psi counts modulo 2 pi
    dist = np.abs(diff).max(axis=-1)                          # (S, E, N, N)
    with np.errstate(invalid="ignore"):
        perm = np.argmin(np.where(np.isfinite(dist), dist, np.inf), axis=-1)       # (S, E, N)
        close = np.all(np.min(dist, axis=-1) <= tolerance, axis=(0, 2))
    same = np.all(perm == perm[:1], axis=0).all(axis=-1)
    pm = perm[0]                                              # (E, N)
    is_perm = np.all(np.sort(pm, axis=-1) == np.arange(n), axis=-1)
    moved = pm != np.arange(n)
    swap = is_perm & (moved.sum(axis=-1) == 2)
    swap &= np.all(np.where(moved, pm[np.arange(e)[:, None], pm] == np.arange(n), True), axis=-1)
    i1 = np.argmax(moved, axis=-1)
    i2 = n - 1 - np.argmax(moved[:, ::-1], axis=-1)
    ranks = _chain_ranks(phi)                                 # (M, E, N), 0 = leader
    r1 = np.take_along_axis(ranks, np.broadcast_to(i1[None, :, None], (ranks.shape[0], e, 1)), -1)[..., 0]
    r2 = np.take_along_axis(ranks, np.broadcast_to(i2[None, :, None], (ranks.shape[0], e, 1)), -1)[..., 0]
    inside = (t[:, None] >= lc.span[None, :, 0]) & (t[:, None] <= lc.span[None, :, 1])
    first_third = inside & (np.minimum(r1, r2) == 0) & (np.maximum(r1, r2) == 2)
    out = cand & close & same & swap & first_third.any(axis=0)
    return out


def cycle_type(traj, start=None, stop=None, tolerance: float = 1e-3, min_returns: int = 3,
               max_lag: int = 24) -> np.ndarray:
    """Kind of long-time motion per ensemble, (E,) array of strings.

    * ``"failed"``: ``status != 0``.
    * ``"regular"``: no relative coordinate moves by more than ``tolerance``
      over the second half of the window (rigidly rotating cluster).
    * ``"irregular"``: relative motion that is not periodic by the test of
      :func:`limit_cycle` (same ``tolerance``, ``min_returns``, ``max_lag``).
    * ``"passing"``: periodic, with order changes (:func:`passings`) in the
      periodic tail (from ``onset`` to the end of the window), e.g. compact
      clusters that rotate in weak traps (``K ~ 1``).
    * ``"worm"``: a passing cycle of N = 4 spheres in which the relabelling
      after half the (labelled) period, ``q(tau + P/2) = q(tau)`` with two
      spheres exchanged, swaps two spheres that are at some time of the
      cycle the first and the third of the chain (ranked by
      ``psi = phi - Phi`` from the front), as in the paper's Fig. 8
      (worm-dynamics; figures counted in order of appearance).
    * ``"drafting"``: periodic without order changes (pairs forming and
      breaking up, the paper's Fig. 5, limit-cycle-mechanism).
    """
    phi, rad = _polar(traj)
    lc = _limit_cycle(traj, start, stop, tolerance, None, min_returns, max_lag, transition=False,
                      polar=(phi, rad))
    t, step = _grid(traj)
    sl = _frames(traj, start, stop)
    tw = t[sl]
    onset = np.where(np.isfinite(lc.onset), lc.onset, np.inf)
    mask = tw[:-1, None] >= onset[None, :] - 1e-12
    passes = _passings(phi[sl], mask)
    out = np.full(phi.shape[1], "irregular", dtype="<U9")
    out[lc.periodic] = "drafting"
    out[lc.periodic & (passes > 0)] = "passing"
    worm = _worm(tw, step, phi[sl], rad[sl], lc, tolerance) & (passes > 0)
    out[worm] = "worm"
    out[lc.regular] = "regular"
    out[_failed(traj)] = "failed"
    return out
