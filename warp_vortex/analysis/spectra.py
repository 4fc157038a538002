"""Fourier spectra of the spheres' angles and the harmonic fit of their oscillation about the mean rotation
(conventions: :mod:`warp_vortex.analysis`)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import ArrayLike

from ..checks import positive_integer, positive_real
from ..display import compact_repr
from ..engine.trajectory import Trajectory
from .frames import (
    TWO_PI,
    detrend,
    failed_ensembles,
    frequency_array,
    particle_index,
    polar_coordinates,
    taper,
    time_grid,
    window_slice,
)


def spectrum(traj: Trajectory, particle: int = 0, start: float | None = None, stop: float | None = None,
             window: str | tuple | ArrayLike | None = "hann", pad: int = 1,
             omega_mean: float | ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Compute the Fourier cosine / sine coefficients of ``phi_particle(tau) - <Omega> tau``.

    Parameters
    ----------
    traj : Trajectory
        E ensembles of N spheres (``positions`` (T, E, N, 3) in ``a`` at the uniform reduced times ``t``
        (T,)), from :func:`~warp_vortex.simulate` or :meth:`~warp_vortex.io.results.Results.trajectory`.
    particle : int, default 0
        Index of the sphere whose angle is analysed, in ``[0, N)``.
    start : float or None, default None
        Reduced time tau where the window begins (None: the first frame); the window holds ``M``
        frames at the step ``dtau`` of ``traj.t``.
    stop : float or None, default None
        Reduced time tau where the window ends (None: the last frame).
    window : str, tuple, array_like or None, default "hann"
        Taper; ``"hann"`` (periodic/DFT-even Hann from
        ``scipy.signal.get_window``), ``None`` or ``"boxcar"`` (none), any
        other ``scipy.signal.get_window`` name, or an (M,) array.
    pad : int, default 1
        Zero-padding factor (``>= 1``): the tapered signal is padded to
        ``n = pad * M`` samples.  Padding interpolates the spectrum on a finer
        grid (bin ``pad * k`` equals bin ``k`` of the unpadded transform) but
        does not sharpen it.
    omega_mean : float, array_like or None, default None
        None removes the least-squares straight line of
        ``phi_particle`` over the window; a number or (E,) array (units ``Omega_1``) removes
        ``omega_mean * tau`` and the mean instead.  The least-squares slope of
        an oscillating signal over a window of ``L`` is biased by up to
        ``~12 A / (omega L^2)``; the left-over ramp leaks into the low bins,
        weakly with the Hann taper (``~ k^-3``), strongly with none (``~ 1/k``).

    Returns
    -------
    omega : numpy.ndarray
        (F,) angular frequencies in units of ``Omega_1`` (per unit tau),
        ``omega_k = 2 pi k / (n dtau)``, ``F = n // 2 + 1``.  The resolution
        (main-lobe scale) is ``2 pi / (M dtau)``, i.e. ``2 pi / duration``;
        the Hann main lobe is two resolution bins wide on each side.
    a : numpy.ndarray
        (F, E) cosine coefficients (radians) such that, for a component on the grid,
        ``phi - <Omega> tau ~ sum_k a_k cos(omega_k tau) + b_k sin(omega_k tau)``
        with the phase referred to ``tau = 0`` (not to the window start).
        Amplitude correction: the transform is divided by the coherent gain
        ``sum(w) / 2`` of the taper (``sum(w)`` for ``k = 0`` and the
        Nyquist bin), so a sinusoid exactly on a bin gets its true ``a, b``.
        Off the bins, the Hann peak is low by up to 15 % (scalloping, at half
        a bin) and spread over neighbouring bins; use :func:`fit_harmonics`
        for accurate frequencies and amplitudes.  Failed ensembles are NaN.
    b : numpy.ndarray
        (F, E) sine coefficients (radians), likewise.

    Examples
    --------
    The strongest line of the three-sphere drafting cycle (``omega*``, to a bin of ``2 pi / 300``):

    >>> import numpy as np
    >>> import warp_vortex as wv
    >>> scene = wv.Scene(3, 10.0, 10.0)
    >>> x0 = wv.perturbed_clusters(scene, 2, 0.01, seed=0)
    >>> traj = wv.simulate(scene, x0, 900.0, dt=0.05, integrator="rk45", record_every=2, rtol=1e-8)
    >>> omega, a, b = wv.spectrum(traj, start=600.0)
    >>> omega.shape, a.shape
    ((1501,), (1501, 2))
    >>> round(float(omega[np.argmax(np.hypot(a, b)[1:, 0]) + 1]), 3)
    0.188
    """
    sl = window_slice(traj, start, stop)
    t, step = time_grid(traj)
    tw = t[sl]
    m = tw.size
    pad = positive_integer("pad", pad)
    phi = polar_coordinates(traj, particle_index(traj, particle), radial=False)[0][sl]
    if omega_mean is not None:
        omega_mean = frequency_array("omega_mean", omega_mean, phi.shape[1])
    x, _, _ = detrend(tw, phi, omega_mean)
    w = taper(window, m)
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
    bad = failed_ensembles(traj)
    a[:, bad] = np.nan
    b[:, bad] = np.nan
    return omega, a, b

@dataclasses.dataclass
class HarmonicFit:
    """Least-squares fit ``phi_p(tau) ~ c + s tau + sum_h a_h cos(h w tau) + b_h sin(h w tau)``.

    What :func:`fit_harmonics` returns (E = ensembles, H = harmonics); each parameter is kept as the
    attribute of the same name.

    Parameters
    ----------
    omega : numpy.ndarray
        (E,) fundamental ``w = omega*`` in units of ``Omega_1``.
    a : numpy.ndarray
        (H, E) cosine coefficients (radians) of harmonic ``h = 1..H``, phase referred to ``tau = 0``.
    b : numpy.ndarray
        (H, E) sine coefficients (radians), likewise.
    amplitude : numpy.ndarray
        (H, E) ``hypot(a, b)`` (radians).
    phase : numpy.ndarray
        (H, E) ``theta_h`` (radians) with ``a cos + b sin = amplitude cos(h w tau - theta_h)``.
    slope : numpy.ndarray
        (E,) fitted trend ``s`` (the sphere's mean angular velocity, units ``Omega_1``).
    intercept : numpy.ndarray
        (E,) ``c`` (radians).
    rms : numpy.ndarray
        (E,) root-mean-square residual (radians).
    omega_guess : numpy.ndarray
        (E,) the spectral estimate the fit started from (units ``Omega_1``).
    converged : numpy.ndarray
        (E,) bool, the last Gauss-Newton step moved ``w`` by less than ``1e-6`` of a resolution bin.
    particle : int
        The sphere analysed.
    start : float
        Reduced time tau of the window's first frame.
    stop : float
        Reduced time tau of the window's last frame.
    """

    __repr__ = compact_repr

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
    w = taper(window, m)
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

def fit_harmonics(traj: Trajectory, particle: int = 0, start: float | None = None, stop: float | None = None,
                  harmonics: int = 5, omega: float | ArrayLike | None = None,
                  window: str | tuple | ArrayLike | None = "hann", pad: int = 4, min_cycles: float = 3.0,
                  peak_threshold: float = 0.1, max_multiple: int = 6, peak_tolerance: float = 0.25,
                  min_amplitude: float = 1e-9, iterations: int = 8) -> HarmonicFit:
    """Fit the fundamental frequency and harmonics of ``phi_particle(tau) - <Omega> tau``.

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
    traj : Trajectory
        E ensembles of N spheres (``positions`` (T, E, N, 3) in ``a`` at the uniform reduced times ``t``
        (T,)), from :func:`~warp_vortex.simulate` or :meth:`~warp_vortex.io.results.Results.trajectory`.
    particle : int, default 0
        The sphere analysed, in ``[0, N)``.
    start : float or None, default None
        Reduced time tau where the window begins (None: the first frame).
    stop : float or None, default None
        Reduced time tau where the window ends (None: the last frame).
    harmonics : int, default 5
        Number ``H`` of harmonics fitted (``>= 1``).
    omega : float, array_like or None, default None
        None, or a starting value of ``w`` (scalar or (E,), units ``Omega_1``, below the frames'
        Nyquist frequency ``pi / dtau``) that skips step 1.
    window : str, tuple, array_like or None, default "hann"
        Taper of the spectral guess (as in :func:`spectrum`).
    pad : int, default 4
        Zero-padding factor of the spectral guess (as in :func:`spectrum`).
    min_cycles : float, default 3.0
        Fewest periods of a fundamental in the window.
    peak_threshold : float, default 0.1
        Main peaks are those above this fraction of the highest.
    max_multiple : int, default 6
        Largest divisor ``m`` of a peak frequency tried as the fundamental.
    peak_tolerance : float, default 0.25
        Resolution bins ``2 pi / L`` (times ``1 + n/m``) within which a peak is a harmonic.
    min_amplitude : float, default 1e-9
        Where the largest fitted amplitude is below this (radians),
        there is no relative motion to speak of and ``omega`` is NaN.
    iterations : int, default 8
        Gauss-Newton steps (``>= 1``).

    Returns
    -------
    HarmonicFit
        (E,) / (H, E) arrays; NaN for failed ensembles and where no fundamental is found.

    Examples
    --------
    The three-sphere drafting cycle of ``R = 10a``, ``K = 10`` (``omega* = 0.19129 Omega_1``,
    docs/paper.md):

    >>> import warp_vortex as wv
    >>> scene = wv.Scene(3, 10.0, 10.0)
    >>> x0 = wv.perturbed_clusters(scene, 2, 0.01, seed=0)
    >>> traj = wv.simulate(scene, x0, 900.0, dt=0.05, integrator="rk45", record_every=2, rtol=1e-8)
    >>> fit = wv.fit_harmonics(traj, start=600.0)
    >>> fit.omega.round(3), fit.converged
    (array([0.191, 0.191]), array([ True,  True]))
    >>> fit.amplitude.shape
    (5, 2)
    """
    harmonics = positive_integer("harmonics", harmonics)
    iterations = positive_integer("iterations", iterations)
    pad = positive_integer("pad", pad)
    max_multiple = positive_integer("max_multiple", max_multiple)
    for name, value in (("min_cycles", min_cycles), ("peak_threshold", peak_threshold),
                        ("peak_tolerance", peak_tolerance), ("min_amplitude", min_amplitude)):
        positive_real(name, value)
    particle = particle_index(traj, particle)
    sl = window_slice(traj, start, stop, min_frames=2 * harmonics + 4)
    t, step = time_grid(traj)
    tw = t[sl]
    phi = polar_coordinates(traj, particle, radial=False)[0][sl]
    e = phi.shape[1]
    x, slope0, icpt0 = detrend(tw, phi)
    if omega is None:
        guess = _fundamental_guess(tw, x, step, window, pad, min_cycles, peak_threshold, max_multiple,
                                   peak_tolerance)
    else:
        guess = frequency_array("omega", omega, e)
        nyquist = math.pi / step
        if not np.all(np.isnan(guess) | ((guess > 0) & (guess < nyquist))):
            raise ValueError(f"omega = {omega!r} is invalid: a starting fundamental must lie in (0, {nyquist:.4g}) "
                             f"Omega_1 (below the Nyquist frequency pi / dtau of the frames)")
    bad = failed_ensembles(traj) | ~np.isfinite(guess) | ~np.all(np.isfinite(x), axis=0)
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
                       intercept=out[6], rms=out[7], omega_guess=np.where(failed_ensembles(traj), np.nan, guess),
                       converged=converged, particle=particle, start=float(tw[0]), stop=float(tw[-1]))

def characteristic_frequency(traj: Trajectory, start: float | None = None, stop: float | None = None,
                             particle: int = 0, **kwargs) -> np.ndarray:
    """Compute the characteristic frequency ``omega*`` of the relative motion of each ensemble.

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

    Parameters
    ----------
    traj : Trajectory
        E ensembles of N spheres (``positions`` (T, E, N, 3) in ``a`` at the uniform reduced times ``t``
        (T,)), from :func:`~warp_vortex.simulate` or :meth:`~warp_vortex.io.results.Results.trajectory`.
    start : float or None, default None
        Reduced time tau where the window begins (None: the first frame).
    stop : float or None, default None
        Reduced time tau where the window ends (None: the last frame).
    particle : int, default 0
        The sphere whose angle is analysed, in ``[0, N)``.
    **kwargs
        Passed to :func:`fit_harmonics`.

    Returns
    -------
    numpy.ndarray
        (E,) ``omega*`` in units of ``Omega_1``; NaN for failed ensembles and where no relative motion
        or fundamental is found.

    Examples
    --------
    >>> import numpy as np
    >>> import warp_vortex as wv
    >>> scene = wv.Scene(3, 10.0, 10.0)
    >>> x0 = wv.perturbed_clusters(scene, 2, 0.01, seed=0)
    >>> traj = wv.simulate(scene, x0, 900.0, dt=0.05, integrator="rk45", record_every=2, rtol=1e-8)
    >>> wv.characteristic_frequency(traj, start=600.0).round(3)
    array([0.191, 0.191])
    >>> (2 * np.pi / wv.limit_cycle(traj, start=600.0).period).round(3)
    array([0.191, 0.191])
    """
    return fit_harmonics(traj, particle=particle, start=start, stop=stop, **kwargs).omega

def harmonic_ratios(traj: Trajectory, start: float | None = None, stop: float | None = None,
                    particle: int = 0, **kwargs) -> np.ndarray:
    """Compute the amplitudes of the 2nd and 3rd harmonic over that of the fundamental.

    From the least-squares fit of :func:`fit_harmonics` (``harmonics >= 3``,
    default 5); amplitude = ``hypot(a_h, b_h)`` in radians.

    Parameters
    ----------
    traj : Trajectory
        E ensembles of N spheres (``positions`` (T, E, N, 3) in ``a`` at the uniform reduced times ``t``
        (T,)), from :func:`~warp_vortex.simulate` or :meth:`~warp_vortex.io.results.Results.trajectory`.
    start : float or None, default None
        Reduced time tau where the window begins (None: the first frame).
    stop : float or None, default None
        Reduced time tau where the window ends (None: the last frame).
    particle : int, default 0
        The sphere whose angle is analysed, in ``[0, N)``.
    **kwargs
        Passed to :func:`fit_harmonics` (``harmonics`` at least 3).

    Returns
    -------
    numpy.ndarray
        (E, 2) ratios (dimensionless): 2nd / 1st and 3rd / 1st; NaN where the fit is NaN.

    Examples
    --------
    >>> import warp_vortex as wv
    >>> scene = wv.Scene(3, 10.0, 10.0)
    >>> x0 = wv.perturbed_clusters(scene, 2, 0.01, seed=0)
    >>> traj = wv.simulate(scene, x0, 900.0, dt=0.05, integrator="rk45", record_every=2, rtol=1e-8)
    >>> wv.harmonic_ratios(traj, start=600.0).round(2)
    array([[0.29, 0.2 ],
           [0.29, 0.2 ]])
    """
    kwargs["harmonics"] = positive_integer("harmonics", kwargs.get("harmonics", 5))
    if kwargs["harmonics"] < 3:
        raise ValueError(f"harmonics = {kwargs['harmonics']} is invalid: harmonic_ratios needs harmonics >= 3")
    amp = fit_harmonics(traj, particle=particle, start=start, stop=stop, **kwargs).amplitude
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.stack([amp[1] / amp[0], amp[2] / amp[0]], axis=-1)
