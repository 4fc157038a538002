"""What a run returns: the sampled frames of E ensembles and each ensemble's outcome."""

from __future__ import annotations

import dataclasses
import enum

import numpy as np

from ..device import kernels as kmod
from ..model.scene import Scene


class Status(enum.IntEnum):
    """Per-ensemble outcome of a run (stored as int32 codes)."""

    OK = kmod.STATUS_OK
    OVERLAP = kmod.STATUS_OVERLAP
    NONFINITE = kmod.STATUS_NONFINITE
    STEP_TOO_SMALL = kmod.STATUS_STEP_TOO_SMALL
    MAX_STEPS = kmod.STATUS_MAX_STEPS


class EnsembleFailureWarning(RuntimeWarning):
    """Some ensembles of a run failed and were frozen; see ``Trajectory.status``."""


@dataclasses.dataclass
class Trajectory:
    """Sampled frames of E ensembles.

    Attributes
    ----------
    scene : Scene
    t : (T,) reduced times ``tau = Omega_1 t`` of the frames; ``t[0] = 0`` (the initial state) unless
        ``simulate(..., record_from=...)`` dropped the first frames.
    positions : (T, E, N, 3) sphere centres in units of ``a`` (z = 0).
    status : (E,) int32 :class:`Status` codes.
    fail_time : (E,) reduced time of the step that failed (NaN where OK).
        A failed ensemble keeps its last valid state in all later frames.
    min_distance : (E,) smallest centre distance reached (units ``a``);
        ``min_distance - 2`` is the smallest gap.
    dt : the reduced step used (adaptive methods: the first trial step).
    integrator : name of the method.
    provenance : versions, device, date, wall time, total steps.
    steps : (E,) steps taken (accepted steps for adaptive methods).
    rejected : (E,) rejected trial steps (0 for fixed-step methods).
    next_step : (E,) adaptive methods: the reduced trial step the controller would take next (pass it as
        ``simulate(..., first_step=traj.next_step)`` from the last frame to continue the run exactly as one
        longer run would have gone on); None for a fixed step.
    """

    scene: Scene
    t: np.ndarray
    positions: np.ndarray
    status: np.ndarray
    fail_time: np.ndarray
    min_distance: np.ndarray
    dt: float
    integrator: str
    provenance: dict
    steps: np.ndarray | None = None
    rejected: np.ndarray | None = None
    next_step: np.ndarray | None = None

    @property
    def ok(self) -> np.ndarray:
        """(E,) bool: ensembles that ran to the end."""
        return self.status == Status.OK

    def failures(self) -> dict[str, int]:
        """Count of failed ensembles by status name."""
        codes, counts = np.unique(self.status[self.status != Status.OK], return_counts=True)
        return {Status(c).name: int(m) for c, m in zip(codes, counts)}
