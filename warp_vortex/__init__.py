"""warp_vortex: colloidal spheres circling in an optical vortex, coupled by Stokes flow.

Reproduces and extends Reichert & Stark, J. Phys.: Condens. Matter 16, S4085
(2004), with batched Warp kernels for many independent ring ensembles.
Units: sphere radius ``a = 1``, Stokes mobility ``mu_t = 1``, drive
``F_phi = 1``; reduced time ``tau = Omega_1 t = t / R``.
"""

__version__ = "0.1.0"

from . import _warp  # noqa: F401  (configures Warp before any kernel is defined)
from .evaluate import mobility_matrix, regular_frequency, velocities
from .integrators import TABLEAUS, Tableau
from .physics import mobility_models
from .scene import Scene, TwoBodyWarning, default_repulsion_strength, perturbed_clusters, regular_cluster
from .analysis import (angle, angular_velocity, characteristic_frequency, cycle_type, fit_harmonics,
                       harmonic_ratios, limit_cycle, mean_frequency, passings, spectrum)
from .linear import Stability, mode_perturbation, stability, stability_many
from .simulate import DEFAULT_DT, EnsembleFailureWarning, Status, Trajectory, simulate
from . import runs  # noqa: E402  (limit-cycle runs; needs the names above)

__all__ = [
    "DEFAULT_DT", "EnsembleFailureWarning", "Scene", "TwoBodyWarning", "Status", "TABLEAUS", "Tableau", "Trajectory",
    "default_repulsion_strength", "mobility_matrix", "mobility_models", "perturbed_clusters",
    "regular_cluster", "regular_frequency", "simulate", "velocities",
    "Stability", "mode_perturbation", "stability", "stability_many",
    "angle", "angular_velocity", "characteristic_frequency", "cycle_type", "fit_harmonics", "harmonic_ratios",
    "limit_cycle", "mean_frequency", "passings", "spectrum", "open_results",
]


def open_results(path):
    """Open a results file read-only (see :mod:`warp_vortex.results`; needs h5py)."""
    from .results import open_results as _open

    return _open(path)
