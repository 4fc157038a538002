"""Limit cycles, passings and the type of the relative motion of E ensembles (conventions:
:mod:`warp_vortex.analysis`)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..checks import positive_integer, positive_real
from ..display import compact_repr
from ..engine.trajectory import Trajectory
from . import frames
from .frames import (
    TWO_PI,
    column_mean,
    failed_ensembles,
    interpolate_frames,
    largest_gap_middle,
    line_slope,
    polar_coordinates,
    time_grid,
    window_slice,
)
from .phases import angle


@dataclasses.dataclass
class LimitCycle:
    """Per-ensemble limit-cycle analysis; see :func:`limit_cycle`.

    What :func:`limit_cycle` returns; each parameter is kept as the attribute of the same name.  Arrays
    are (E,) unless noted.

    Parameters
    ----------
    periodic : numpy.ndarray
        Bool, the relative coordinates return to themselves on the
        Poincare section within ``tolerance`` (False for regular and failed ones).
    regular : numpy.ndarray
        Bool, no relative motion beyond ``tolerance`` (a rigidly rotating cluster).
    period : numpy.ndarray
        Labelled period of the relative motion (every sphere back in its own role), reduced time tau;
        NaN where not periodic.
    lag : numpy.ndarray
        Int, section crossings per period (0 where not periodic).
    returns : numpy.ndarray
        Int, number of consecutive matched returns in the periodic tail.
    onset : numpy.ndarray
        First section crossing of the periodic tail, reduced time tau.
    span : numpy.ndarray
        (E, 2) reduced times tau: the whole number of periods used for the averages.
    mean_frequency : numpy.ndarray
        ``<Omega> / Omega_1`` over ``span`` (exact for a periodic
        ``Phi``); for regular ensembles the least-squares slope over the
        second half of the window.
    velocity_range : numpy.ndarray
        (E, 2) min, max of the instantaneous mean angular
        velocity :func:`angular_velocity` (units ``Omega_1``) over ``span`` (over the second half
        of the window for regular ensembles): the error bars of the paper's
        Fig. 10 (limit-cycle-velocity), if those are meant for the mean.
    sphere_velocity_range : numpy.ndarray
        (E, 2) the same for the single spheres' ``d phi_i / d tau``.
    transition_time : numpy.ndarray
        Reduced time tau, see :func:`limit_cycle`; NaN where not periodic or no transition is seen.
    amplitude : numpy.ndarray
        Largest peak-to-peak excursion of a relative coordinate (dimensionless / radians) over
        the second half of the window.
    mismatch : numpy.ndarray
        Largest return mismatch in the periodic tail (max-norm, modulo
        laps); close to ``tolerance`` when the orbit converges slowly, since
        the tail reaches back to where the returns first matched.
    final_mismatch : numpy.ndarray
        Largest mismatch of the last ``min_returns`` returns: how
        well converged the cycle is at the end of the window.
    section : numpy.ndarray
        Int, index of the relative coordinate used as section (0..N-1 radial, N..2N-1 angular).
    omega_n : float
        ``Omega_N / Omega_1`` used for the transition (NaN if not computed).
    tolerance : float
        The tolerance used.
    """

    __repr__ = compact_repr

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

def limit_cycle(traj: Trajectory, start: float | None = None, stop: float | None = None,
                tolerance: float = 1e-3, omega_n: float | None = None, min_returns: int = 3,
                max_lag: int = 24) -> LimitCycle:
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

    Parameters
    ----------
    traj : Trajectory
        E ensembles of N spheres (``positions`` (T, E, N, 3) in ``a`` at the uniform reduced times ``t``
        (T,)), from :func:`~warp_vortex.simulate` or :meth:`~warp_vortex.io.results.Results.trajectory`.
    start : float or None, default None
        Reduced time tau where the window begins (None: the first frame).
    stop : float or None, default None
        Reduced time tau where the window ends (None: the last frame).
    tolerance : float, default 1e-3
        Largest return mismatch of the relative coordinates (dimensionless / radians) that counts as
        periodic, and smallest motion that is not regular.
    omega_n : float or None, default None
        ``Omega_N / Omega_1`` for the transition time (None: :func:`~warp_vortex.regular_frequency`).
    min_returns : int, default 3
        Consecutive matched returns needed.
    max_lag : int, default 24
        Most section crossings per period tried.

    Returns
    -------
    LimitCycle
        (E,) arrays per ensemble.

    Examples
    --------
    Two perturbed three-sphere clusters pass the transition (tau ~ 290-400) into the drafting cycle:

    >>> import warp_vortex as wv
    >>> scene = wv.Scene(3, 10.0, 10.0)
    >>> x0 = wv.perturbed_clusters(scene, 2, 0.01, seed=0)
    >>> traj = wv.simulate(scene, x0, 900.0, dt=0.05, integrator="rk45", record_every=2, rtol=1e-8)
    >>> lc = wv.limit_cycle(traj, start=600.0)
    >>> lc.periodic, lc.period.round(2), lc.mean_frequency.round(4)
    (array([ True,  True]), array([32.85, 32.85]), array([1.4741, 1.4741]))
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
    t, step = time_grid(traj)
    sl = window_slice(traj, start, stop, min_frames=6)
    phi, rad = polar_coordinates(traj) if polar is None else polar
    big_phi = phi.mean(axis=-1)                                  # (T, E)
    tw = t[sl]
    qw = np.concatenate([rad[sl], phi[sl] - big_phi[sl, :, None]], axis=-1)  # (M, E, 2N)
    pw = big_phi[sl]
    mw, e, nq = qw.shape
    failed = failed_ensembles(traj)

    half = tw >= 0.5 * (tw[0] + tw[-1])
    qh = qw[half]
    amplitude = np.ptp(qh, axis=0).max(axis=-1)
    regular = (amplitude <= tolerance) & ~failed
    qmean = column_mean(qh)                                          # (E, 2N)
    spread = np.sqrt(column_mean((qh - qmean) ** 2))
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
    freq = np.where(regular, line_slope(th, pw[half]), freq)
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
    block = max(1, frames.BLOCK_ELEMENTS // max(1, e))  # the interpolation's temporaries stay a few blocks
    for lo in range(0, tn, block):
        times = np.broadcast_to(t[lo:lo + block, None], (min(tn, lo + block) - lo, e))
        hi = interpolate_frames(big_phi, t[0], step, times + 0.5 * p[None, :])
        low = interpolate_frames(big_phi, t[0], step, times - 0.5 * p[None, :])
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

def passings(traj: Trajectory, start: float | None = None, stop: float | None = None) -> np.ndarray:
    """Count the order changes along the ring of each ensemble.

    An event is a time step between two frames over which the unwrapped
    angle difference ``phi_i - phi_j`` of some pair crosses a multiple of
    ``2 pi``: the two spheres are at the same polar angle (necessarily at
    different radii) and swap their angular order.  Every crossing counts,
    in either direction (no hysteresis: a pair that sits side by side and
    wobbles across equal angle counts every swap).  Only steps with both
    frames in ``[start, stop]`` count.  For failed ensembles the frozen tail
    adds nothing, so the count is the one up to the failure.

    Parameters
    ----------
    traj : Trajectory
        E ensembles of N spheres (``positions`` (T, E, N, 3) in ``a`` at the uniform reduced times ``t``
        (T,)), from :func:`~warp_vortex.simulate` or :meth:`~warp_vortex.io.results.Results.trajectory`.
    start : float or None, default None
        Reduced time tau where the window begins (None: the first frame).
    stop : float or None, default None
        Reduced time tau where the window ends (None: the last frame).

    Returns
    -------
    numpy.ndarray
        (E,) int counts.

    Examples
    --------
    In the drafting cycle the spheres keep their order:

    >>> import warp_vortex as wv
    >>> scene = wv.Scene(3, 10.0, 10.0)
    >>> x0 = wv.perturbed_clusters(scene, 2, 0.01, seed=0)
    >>> traj = wv.simulate(scene, x0, 900.0, dt=0.05, integrator="rk45", record_every=2, rtol=1e-8)
    >>> wv.passings(traj)
    array([0, 0])
    """
    sl = window_slice(traj, start, stop, min_frames=2)
    return _passings(angle(traj)[sl])

def _chain_ranks(phi: np.ndarray) -> np.ndarray:
    """Rank of each sphere along the chain from the front, (T, E, N) ints (0 = leader).

    At each frame the ring is cut in the middle of the largest angular gap;
    the sphere just behind the cut (largest angle past it) leads.
    """
    a = np.mod(phi, TWO_PI)
    key = np.mod(a - largest_gap_middle(a), TWO_PI)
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
    now = interpolate_frames(q, t[0], step, ts)                   # (S, E, N, 2)
    later = interpolate_frames(q, t[0], step, ts + 0.5 * p[None, :])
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

def cycle_type(traj: Trajectory, start: float | None = None, stop: float | None = None,
               tolerance: float = 1e-3, min_returns: int = 3, max_lag: int = 24) -> np.ndarray:
    """Classify the long-time motion of each ensemble.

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

    Parameters
    ----------
    traj : Trajectory
        E ensembles of N spheres (``positions`` (T, E, N, 3) in ``a`` at the uniform reduced times ``t``
        (T,)), from :func:`~warp_vortex.simulate` or :meth:`~warp_vortex.io.results.Results.trajectory`.
    start : float or None, default None
        Reduced time tau where the window begins (None: the first frame).
    stop : float or None, default None
        Reduced time tau where the window ends (None: the last frame).
    tolerance : float, default 1e-3
        As in :func:`limit_cycle`.
    min_returns : int, default 3
        As in :func:`limit_cycle`.
    max_lag : int, default 24
        As in :func:`limit_cycle`.

    Returns
    -------
    numpy.ndarray
        (E,) strings: ``"failed"``, ``"regular"``, ``"irregular"``, ``"passing"``, ``"worm"`` or
        ``"drafting"``.

    Examples
    --------
    >>> import warp_vortex as wv
    >>> scene = wv.Scene(3, 10.0, 10.0)
    >>> x0 = wv.perturbed_clusters(scene, 2, 0.01, seed=0)
    >>> traj = wv.simulate(scene, x0, 900.0, dt=0.05, integrator="rk45", record_every=2, rtol=1e-8)
    >>> wv.cycle_type(traj, start=600.0)
    array(['drafting', 'drafting'], dtype='<U9')
    """
    phi, rad = polar_coordinates(traj)
    lc = _limit_cycle(traj, start, stop, tolerance, None, min_returns, max_lag, transition=False,
                      polar=(phi, rad))
    t, step = time_grid(traj)
    sl = window_slice(traj, start, stop)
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
    out[failed_ensembles(traj)] = "failed"
    return out
