"""Host-side analysis of trajectories: angles, mean frequencies, spectra, limit cycles, passings, and the
linear stability of regular clusters.

* :mod:`.frames`: the frame window, failed ensembles, polar coordinates (shared groundwork);
* :mod:`.phases`: angles, angular velocities, mean orbital frequencies;
* :mod:`.spectra`: Fourier spectra and the harmonic fit of the oscillation;
* :mod:`.cycles`: limit cycles, passings, cycle types;
* :mod:`.linear_stability`: Jacobians, eigenvalues and modes of regular clusters.

Everything here is NumPy (SciPy only where a function says so, imported
inside it) and works on a :class:`~warp_vortex.engine.trajectory.Trajectory` of any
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

from .cycles import LimitCycle, cycle_type, limit_cycle, passings
from .frames import frames_in_window
from .linear_stability import Stability, mode_perturbation, stability, stability_many
from .phases import angle, angular_velocity, mean_frequency, radial_displacement
from .spectra import HarmonicFit, characteristic_frequency, fit_harmonics, harmonic_ratios, spectrum

__all__ = [
    "HarmonicFit", "LimitCycle", "Stability", "angle", "angular_velocity", "characteristic_frequency",
    "cycle_type", "fit_harmonics", "frames_in_window", "harmonic_ratios", "limit_cycle", "mean_frequency",
    "mode_perturbation", "passings", "radial_displacement", "spectrum", "stability", "stability_many",
]
