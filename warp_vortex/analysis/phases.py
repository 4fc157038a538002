"""Angles and mean orbital frequencies of the spheres of E ensembles (conventions: :mod:`warp_vortex.analysis`)."""

from __future__ import annotations

import numpy as np

from .frames import failed_ensembles, line_slope, polar_coordinates, time_grid, window_slice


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
    return polar_coordinates(traj, radial=False)[0]

def radial_displacement(traj) -> np.ndarray:
    """Relative radial displacements ``r_i / R - 1``, shape (T, E, N), dimensionless."""
    return polar_coordinates(traj)[1]

def angular_velocity(traj) -> np.ndarray:
    """Instantaneous mean angular velocity ``d Phi / d tau`` over ``Omega_1``, shape (T, E).

    ``Phi(tau)`` is the mean over spheres of the unwrapped angles
    (:func:`angle`); the derivative is ``numpy.gradient`` on the time grid:
    second-order central differences inside, second-order one-sided at the
    two ends (error ``~ step^2 |Phi'''| / 6``).
    """
    t, _ = time_grid(traj)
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
    sl = window_slice(traj, start, stop, min_frames=2)
    t, _ = time_grid(traj)
    out = line_slope(t[sl], angle(traj)[sl].mean(axis=-1))
    out[failed_ensembles(traj)] = np.nan
    return out
