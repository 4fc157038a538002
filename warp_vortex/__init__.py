"""warp_vortex: colloidal spheres circling in an optical vortex, coupled by Stokes flow.

Reproduces and extends Reichert & Stark, J. Phys.: Condens. Matter 16, S4085
(2004), with batched Warp kernels for many independent ring ensembles.
Units: sphere radius ``a = 1``, Stokes mobility ``mu_t = 1``, drive
``F_phi = 1``; reduced time ``tau = Omega_1 t = t / R``.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

from .analysis import (
    Stability,
    angle,
    angular_velocity,
    characteristic_frequency,
    cycle_type,
    fit_harmonics,
    harmonic_ratios,
    limit_cycle,
    mean_frequency,
    mode_perturbation,
    passings,
    spectrum,
    stability,
    stability_many,
)
from .device import runtime as _warp  # noqa: F401  (configures Warp before any kernel is defined)
from .device.evaluate import mobility_matrix, regular_frequency, velocities
from .engine.simulate import DEFAULT_DT, EnsembleFailureWarning, Status, Trajectory, simulate
from .engine.tableaus import TABLEAUS, Tableau
from .experiments.cycle_runs import CycleRun, limit_cycle_run
from .model.mobility import mobility_models
from .model.scene import Scene, TwoBodyWarning, default_repulsion_strength, perturbed_clusters, regular_cluster
from .version import __version__

if TYPE_CHECKING:
    from .io.results import Results

__all__ = [
    "__version__", "CycleRun", "limit_cycle_run", "DEFAULT_DT", "EnsembleFailureWarning", "Scene", "TwoBodyWarning",
    "Status", "TABLEAUS", "Tableau", "Trajectory",
    "default_repulsion_strength", "mobility_matrix", "mobility_models", "perturbed_clusters",
    "regular_cluster", "regular_frequency", "simulate", "velocities",
    "Stability", "mode_perturbation", "stability", "stability_many",
    "angle", "angular_velocity", "characteristic_frequency", "cycle_type", "fit_harmonics", "harmonic_ratios",
    "limit_cycle", "mean_frequency", "passings", "spectrum", "open_results",
]


def open_results(path: str | os.PathLike) -> Results:
    """Open a results file read-only for browsing (see :mod:`warp_vortex.io.results`; needs h5py).

    Parameters
    ----------
    path : str or os.PathLike
        A results file (of a sweep, ``warp-vortex run -o``, :meth:`CycleRun.write` or
        :func:`warp_vortex.io.results.create_results`).

    Returns
    -------
    warp_vortex.io.results.Results
        The browser; use it as a context manager.

    Examples
    --------
    >>> import warp_vortex as wv
    >>> from warp_vortex.io.results import create_results, write_point
    >>> scene = wv.Scene(3, 10.0, 10.0)
    >>> traj = wv.simulate(scene, wv.perturbed_clusters(scene, 2, 0.01), 10.0, dt=0.05, record_every=20)
    >>> create_results("out.h5", "a note in place of the sweep text")
    >>> write_point("out.h5", 0, scene, traj, {"mean_frequency": wv.mean_frequency(traj)})
    '000000'
    >>> with wv.open_results("out.h5") as res:
    ...     res.points(), res.scene(0).n, res.trajectory(0).shape
    ([0], 3, (11, 2, 3, 3))
    """
    from .io.results import open_results as _open

    return _open(path)
