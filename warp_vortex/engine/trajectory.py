"""What a run returns: the sampled frames of E ensembles and each ensemble's outcome."""

from __future__ import annotations

import dataclasses
import enum

import numpy as np

from ..device import kernels as kmod
from ..model.batch import SceneBatch
from ..model.scene import Scene


class Status(enum.IntEnum):
    """Per-ensemble outcome of a run (stored as int32 codes in ``Trajectory.status``).

    ``OK``: ran to the end; ``OVERLAP``: two spheres came closer than ``2a``; ``NONFINITE``: a velocity or
    position went non-finite; ``STEP_TOO_SMALL``: an adaptive step fell below ``h_min``; ``MAX_STEPS``: an
    adaptive run exhausted ``max_steps``.  A failed ensemble is frozen at its last valid state.

    Examples
    --------
    >>> import warp_vortex as wv
    >>> int(wv.Status.OK), wv.Status(1).name
    (0, 'OVERLAP')
    """

    OK = kmod.STATUS_OK
    OVERLAP = kmod.STATUS_OVERLAP
    NONFINITE = kmod.STATUS_NONFINITE
    STEP_TOO_SMALL = kmod.STATUS_STEP_TOO_SMALL
    MAX_STEPS = kmod.STATUS_MAX_STEPS


class EnsembleFailureWarning(RuntimeWarning):
    """Warn that some ensembles of a run failed and were frozen; see ``Trajectory.status``.

    Examples
    --------
    Two spheres that start inside each other fail at ``tau = 0``:

    >>> import warnings
    >>> import numpy as np
    >>> import warp_vortex as wv
    >>> scene = wv.Scene(2, 10.0, 10.0)
    >>> x = np.stack([wv.regular_cluster(scene), [[10.0, 0.0, 0.0], [10.0, 1.0, 0.0]]])
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     traj = wv.simulate(scene, x, 1.0, record_every=10)
    >>> [str(w.message) for w in caught if w.category is wv.EnsembleFailureWarning]
    ['1 of 2 ensembles failed and were frozen: 1 OVERLAP at tau = 0 (starting positions overlap)']
    """


@dataclasses.dataclass
class Trajectory:
    """Sampled frames of E ensembles.

    Made by :func:`~warp_vortex.engine.simulate.simulate` (and read back by
    :meth:`~warp_vortex.io.results.Results.trajectory`); each parameter is kept as the attribute of the
    same name.  The ``repr`` shows the shapes, not the arrays.

    Parameters
    ----------
    scene : Scene or SceneBatch
        The ring that was integrated (a batch of rings: :meth:`split` gives each its trajectory).
    t : numpy.ndarray
        (T,) reduced times ``tau = Omega_1 t`` of the frames; ``t[0] = 0`` (the initial state) unless
        ``simulate(..., record_from=...)`` dropped the first frames.
    positions : numpy.ndarray
        (T, E, N, 3) sphere centres in units of ``a`` (z = 0).
    status : numpy.ndarray
        (E,) int32 :class:`Status` codes.
    fail_time : numpy.ndarray
        (E,) reduced time tau of the step that failed (NaN where OK).
        A failed ensemble keeps its last valid state in all later frames.
    min_distance : numpy.ndarray
        (E,) smallest centre distance reached (units ``a``); ``min_distance - 2`` is the smallest gap.
    dt : float
        The reduced step used (adaptive methods: the first trial step), units tau.
    integrator : str
        Name of the method (``" (fixed step)"`` appended where an adaptive method ran at a fixed step).
    provenance : dict
        Versions, device, date, wall time, total steps.
    steps : numpy.ndarray or None, default None
        (E,) steps taken (accepted steps for adaptive methods).
    rejected : numpy.ndarray or None, default None
        (E,) rejected trial steps (0 for fixed-step methods).
    next_step : numpy.ndarray or None, default None
        (E,) adaptive methods: the reduced trial step the controller would take next (pass it as
        ``simulate(..., first_step=traj.next_step)`` from the last frame to continue the run exactly as one
        longer run would have gone on); None for a fixed step.

    Examples
    --------
    >>> import warp_vortex as wv
    >>> scene = wv.Scene(3, 10.0, 10.0)
    >>> traj = wv.simulate(scene, wv.perturbed_clusters(scene, 2, 0.01), 12.0, record_every=60)
    >>> traj
    Trajectory(scene=Scene(n=3, R/a=10, K=10, rpy, float64), ensembles=2, frames=13, tau 0..12, rk4, 2 OK)
    >>> traj.positions.shape, traj.ok.tolist(), traj.failures()
    ((13, 2, 3, 3), [True, True], {})
    """

    scene: Scene | SceneBatch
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

    def __repr__(self) -> str:
        s = self.scene
        if isinstance(s, SceneBatch):
            scene = repr(s)
        else:
            scene = f"Scene(n={s.n}, R/a={s.radius:g}, K={s.stiffness:g}, {s.mobility}, {s.precision})"
        t = np.asarray(self.t)
        span = f"tau {t[0]:g}..{t[-1]:g}" if t.size else "no frames"
        ok = int(np.count_nonzero(np.asarray(self.status) == Status.OK))
        outcome = ", ".join([f"{ok} OK"] + [f"{count} {name}" for name, count in self.failures().items()])
        return (f"Trajectory(scene={scene}, ensembles={np.shape(self.status)[0]}, frames={t.size}, {span}, "
                f"{self.integrator}, {outcome})")

    def split(self) -> list[Trajectory]:
        """Split a batch's trajectory into one trajectory a scene.

        Each part holds its scene's ensembles (views of this trajectory's arrays) and the provenance of the
        batch, with its own step count and at most as many host threads as it has ensembles; it equals a run
        of that scene alone bit for bit (on the CPU, where the counts of the batch's scenes are equal).

        Returns
        -------
        list of Trajectory
            One a scene of the batch, in its order; ``[self]`` for the trajectory of one scene.
        """
        batch = self.scene
        if not isinstance(batch, SceneBatch):
            return [self]
        parts = []
        for scene, part, count in zip(batch.scenes, batch.slices, batch.counts):
            steps = None if self.steps is None else self.steps[part]
            prov = dict(self.provenance)
            if steps is not None and "steps" in prov:
                prov["steps"] = int(steps.sum())
            if isinstance(prov.get("threads"), int):
                prov["threads"] = min(prov["threads"], count)
            parts.append(Trajectory(
                scene=scene, t=self.t, positions=self.positions[:, part], status=self.status[part],
                fail_time=self.fail_time[part], min_distance=self.min_distance[part], dt=self.dt,
                integrator=self.integrator, provenance=prov, steps=steps,
                rejected=None if self.rejected is None else self.rejected[part],
                next_step=None if self.next_step is None else self.next_step[part]))
        return parts

    @property
    def ok(self) -> np.ndarray:
        """(E,) bool: ensembles that ran to the end."""
        return self.status == Status.OK

    def failures(self) -> dict[str, int]:
        """Count the failed ensembles by status name.

        Returns
        -------
        dict of str to int
            :class:`Status` name -> number of ensembles that ended with it (OK left out; empty if none
            failed).
        """
        codes, counts = np.unique(self.status[self.status != Status.OK], return_counts=True)
        return {Status(c).name: int(m) for c, m in zip(codes, counts)}
