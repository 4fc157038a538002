"""warp_vortex: colloidal spheres circling in an optical vortex, coupled by Stokes flow.

Reproduces and extends Reichert & Stark, J. Phys.: Condens. Matter 16, S4085
(2004), with batched Warp kernels for many independent ring ensembles.
Units: sphere radius ``a = 1``, Stokes mobility ``mu_t = 1``, drive
``F_phi = 1``; reduced time ``tau = Omega_1 t = t / R``.
"""

from __future__ import annotations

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
from .model.batch import SceneBatch
from .model.mobility import mobility_models
from .model.scene import Scene, TwoBodyWarning, default_repulsion_strength, perturbed_clusters, regular_cluster
from .version import __version__

__all__ = [
    "__version__", "CycleRun", "limit_cycle_run", "DEFAULT_DT", "EnsembleFailureWarning", "Scene", "SceneBatch",
    "TwoBodyWarning",
    "Status", "TABLEAUS", "Tableau", "Trajectory",
    "default_repulsion_strength", "mobility_matrix", "mobility_models", "perturbed_clusters",
    "regular_cluster", "regular_frequency", "simulate", "velocities",
    "Stability", "mode_perturbation", "stability", "stability_many",
    "angle", "angular_velocity", "characteristic_frequency", "cycle_type", "fit_harmonics", "harmonic_ratios",
    "limit_cycle", "mean_frequency", "passings", "spectrum", "open_results",
]


def __getattr__(name: str):
    """``open_results`` is :func:`warp_vortex.io.results.open_results`, imported on first use: it needs h5py,
    which ``import warp_vortex`` does not load."""
    if name == "open_results":
        from .io.results import open_results

        return open_results
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
