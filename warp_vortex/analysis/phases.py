"""Angles and mean orbital frequencies of the spheres of E ensembles (conventions: :mod:`warp_vortex.analysis`)."""

from __future__ import annotations

import numpy as np

from ..engine.trajectory import Trajectory
from .frames import failed_ensembles, line_slope, polar_coordinates, time_grid, window_slice


def angle(traj: Trajectory) -> np.ndarray:
    """Compute the unwrapped polar angles ``phi_i(tau)`` of every sphere.

    Each sphere's angle is continuous in time (``numpy.unwrap`` along the
    frame axis).  The branch at frame 0 is the same for all spheres of an
    ensemble and is cut in the middle of the largest angular gap between
    neighbours, so that a compact cluster starts contiguous: all
    ``phi_i(0)`` lie within one turn ``[c, c + 2 pi)``, ``c`` in ``(-pi, pi]``.
    Differences ``phi_i - phi_j`` then measure the position along the ring
    without jumps of ``2 pi``.

    Parameters
    ----------
    traj : Trajectory
        E ensembles of N spheres (``positions`` (T, E, N, 3) in ``a`` at the uniform reduced times ``t``
        (T,)), from :func:`~warp_vortex.simulate` or :meth:`~warp_vortex.io.results.Results.trajectory`.

    Returns
    -------
    numpy.ndarray
        (T, E, N) angles in radians.

    Examples
    --------
    >>> import warp_vortex as wv
    >>> scene = wv.Scene(3, 10.0, 10.0)
    >>> traj = wv.simulate(scene, wv.perturbed_clusters(scene, 2, 0.01, seed=0), 20.0, dt=0.05,
    ...                    record_every=20)
    >>> phi = wv.angle(traj)
    >>> phi.shape
    (21, 2, 3)
    >>> bool((phi[-1] > phi[0]).all())
    True
    """
    return polar_coordinates(traj, radial=False)[0]

def radial_displacement(traj: Trajectory) -> np.ndarray:
    """Compute the relative radial displacements ``r_i / R - 1`` of every sphere.

    Parameters
    ----------
    traj : Trajectory
        E ensembles of N spheres (``positions`` (T, E, N, 3) in ``a`` at the uniform reduced times ``t``
        (T,)), from :func:`~warp_vortex.simulate` or :meth:`~warp_vortex.io.results.Results.trajectory`.

    Returns
    -------
    numpy.ndarray
        (T, E, N) displacements, dimensionless (in units of the ring radius ``R``).
    """
    return polar_coordinates(traj)[1]

def angular_velocity(traj: Trajectory) -> np.ndarray:
    """Compute the instantaneous mean angular velocity ``d Phi / d tau`` of each ensemble.

    ``Phi(tau)`` is the mean over spheres of the unwrapped angles
    (:func:`angle`); the derivative is ``numpy.gradient`` on the time grid:
    second-order central differences inside, second-order one-sided at the
    two ends (error ``~ step^2 |Phi'''| / 6``).

    Parameters
    ----------
    traj : Trajectory
        E ensembles of N spheres (``positions`` (T, E, N, 3) in ``a`` at the uniform reduced times ``t``
        (T,)), from :func:`~warp_vortex.simulate` or :meth:`~warp_vortex.io.results.Results.trajectory`.
        At least three frames.

    Returns
    -------
    numpy.ndarray
        (T, E) angular velocities in units of ``Omega_1``.

    Examples
    --------
    >>> import warp_vortex as wv
    >>> scene = wv.Scene(3, 10.0, 10.0)
    >>> traj = wv.simulate(scene, wv.perturbed_clusters(scene, 2, 0.01, seed=0), 20.0, dt=0.05,
    ...                    record_every=20)
    >>> w = wv.angular_velocity(traj)
    >>> w.shape
    (21, 2)
    >>> bool(abs(w - wv.regular_frequency(scene)).max() < 0.01)
    True
    """
    t, _ = time_grid(traj)
    if t.size < 3:
        raise ValueError("angular_velocity needs at least three frames")
    return np.gradient(angle(traj).mean(axis=-1), t, axis=0, edge_order=2)

def mean_frequency(traj: Trajectory, start: float | None = None, stop: float | None = None) -> np.ndarray:
    """Compute the mean orbital frequency ``<Omega> / Omega_1`` of each ensemble.

    The least-squares slope of the mean unwrapped angle ``Phi(tau)`` over the
    frames with ``start <= tau <= stop``.  For a rigid rotation it is exact to rounding.  For an
    oscillating ``Phi`` a window that is not a whole number of oscillation periods biases
    the slope by at most ``~12 A / (nu L^2)`` (amplitude ``A``, frequency
    ``nu``, window length ``L``); :func:`limit_cycle` gives the bias-free
    mean over whole periods.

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
        (E,) mean angular velocities in units of ``Omega_1``; NaN for failed ensembles.

    Examples
    --------
    The regular cluster rotates rigidly at ``Omega_N`` (:func:`~warp_vortex.regular_frequency`):

    >>> import numpy as np
    >>> import warp_vortex as wv
    >>> scene = wv.Scene(3, 10.0, 10.0)
    >>> x0 = np.stack([wv.regular_cluster(scene)] * 2)
    >>> traj = wv.simulate(scene, x0, 20.0, dt=0.05, record_every=20)
    >>> wv.mean_frequency(traj).round(6), round(wv.regular_frequency(scene), 6)
    (array([0.978109, 0.978109]), 0.978109)
    """
    sl = window_slice(traj, start, stop, min_frames=2)
    t, _ = time_grid(traj)
    out = line_slope(t[sl], angle(traj)[sl].mean(axis=-1))
    out[failed_ensembles(traj)] = np.nan
    return out
