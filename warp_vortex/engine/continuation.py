"""A trajectory continued from its last frame as one longer run would go on, and runs in segments.

A fixed-step run continued for whole frames repeats the same steps; an adaptive one is continued with the
controller's next trial step (``Trajectory.next_step`` -> ``simulate(..., first_step=...)``), which passes
through reduced units and back, so a segmented run agrees with one unsegmented run to rounding (1e-14 in
the positions), and a resumed segmented run with the uninterrupted segmented run bit for bit.  Where the
segments are kept on disk: :mod:`warp_vortex.io.checkpoints`.
"""

from __future__ import annotations

import dataclasses
import math
import weakref
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from ..model.scene import Scene
from .simulate import first_kept, simulate, step_plan, warn_shortened
from .trajectory import Trajectory


def frames_done(traj: Trajectory, frame: float) -> int:
    """Count the frames after the start of the run that ``traj`` reaches (its first frames may be dropped).

    Parameters
    ----------
    traj : Trajectory
        A run (or its kept tail) with frames every ``frame``.
    frame : float
        The frame interval, reduced time tau.

    Returns
    -------
    int
        ``round(traj.t[-1] / frame)``.
    """
    return round(float(traj.t[-1]) / frame)


def resumable(traj: Trajectory, x0: ArrayLike, most_frames: int, frame: float) -> Trajectory:
    """Check that ``traj`` can be the checkpoint of this run, and return it.

    It must start at ``x0`` where it keeps its first frame, have frames every ``frame`` tau, and at most
    ``most_frames`` after the start; a ValueError says what differs (a TypeError if it is no Trajectory).

    Parameters
    ----------
    traj : Trajectory
        The checkpointed run.
    x0 : array_like
        (E, N, 3) or (N, 3) starting positions of this run, units ``a``.
    most_frames : int
        The most frames this run may have after its start.
    frame : float
        Its frame interval, reduced time tau.

    Returns
    -------
    Trajectory
        ``traj`` itself.
    """
    if not isinstance(traj, Trajectory):
        raise TypeError(f"resume must be a Trajectory from a checkpoint, not {type(traj).__name__}")
    start = np.asarray(x0, dtype=np.float64)
    start = start[None] if start.ndim == 2 else start
    if start.shape != traj.positions.shape[1:] or (traj.t[0] == 0.0 and not np.array_equal(
            traj.positions[0, ..., :2], start[..., :2])):
        raise ValueError("resume does not start where this run starts (other scene, count, amplitude, seed or "
                         "initial): it is the checkpoint of another run")
    steps = np.diff(traj.t) / frame
    if frames_done(traj, frame) > most_frames or not (np.allclose(steps, 1.0, rtol=0, atol=1e-9) and math.isclose(
            traj.t[-1] / frame, frames_done(traj, frame), rel_tol=1e-9, abs_tol=1e-9)):
        raise ValueError(f"resume has {len(traj.t)} frames to tau = {traj.t[-1]:g}, every "
                         f"{traj.t[1] - traj.t[0] if len(traj.t) > 1 else 0:g} tau; this run records every "
                         f"{frame:g} tau to at most {most_frames} frames: it is the checkpoint of another run")
    return traj


def continued(traj: Trajectory) -> dict:
    """Give the simulate keyword that continues ``traj`` from its last frame as one longer run would.

    Parameters
    ----------
    traj : Trajectory
        A run.

    Returns
    -------
    dict
        ``{"first_step": traj.next_step}`` (reduced steps, (E,)) for an adaptive run, ``{}`` otherwise.
    """
    return {} if traj.next_step is None else {"first_step": traj.next_step}


_CLAIMED: dict[int, int] = {}
"""id of a frame buffer made by :func:`_appended` -> where its used part ends (frames before it written)."""


def _appended(head: np.ndarray, tail: np.ndarray) -> np.ndarray:
    """``head`` followed by ``tail`` along axis 0, as a view of a buffer with room to spare after it.

    If ``head`` ends where the used part of such a buffer ends (it may begin later: leading frames
    dropped) and the buffer has room, ``tail`` is written after it and nothing else is copied; otherwise
    ``head`` and ``tail`` go to the start of a new buffer twice the size needed.  A run joined from S
    segments so copies each frame about twice in all, where concatenating copies it S / 2 times on average.
    Room that is never written costs no memory on systems that commit pages on first touch.
    """
    buffer = head.base
    if isinstance(buffer, np.ndarray) and buffer.shape[1:] == head.shape[1:] and buffer.dtype == head.dtype \
            == tail.dtype and head.flags.c_contiguous and id(buffer) in _CLAIMED:
        row = head.strides[0]
        begin = (head.ctypes.data - buffer.ctypes.data) // row if row else -1
        if begin >= 0 and begin + len(head) == _CLAIMED[id(buffer)] and begin + len(head) + len(tail) <= len(buffer):
            used = begin + len(head)
            buffer[used:used + len(tail)] = tail
            _CLAIMED[id(buffer)] = used + len(tail)
            return buffer[begin:used + len(tail)]
    need = len(head) + len(tail)
    buffer = np.empty((2 * need, *head.shape[1:]), dtype=np.result_type(head, tail))
    buffer[:len(head)] = head
    buffer[len(head):need] = tail
    _CLAIMED[id(buffer)] = need
    weakref.finalize(buffer, _CLAIMED.pop, id(buffer), None)
    return buffer[:need]


def join(first: Trajectory, more: Trajectory, record_from: float = 0.0) -> Trajectory:
    """Continue ``first`` by ``more``, which started from its last frame; failed ensembles stay frozen.

    The frames of the result may share memory with ``first``'s (the frames ``first`` has are not changed).

    Parameters
    ----------
    first : Trajectory
        The run so far.
    more : Trajectory
        Its continuation, of the same E ensembles, with its times counted from ``first.t[-1]``.
    record_from : float, default 0.0
        Frames before this reduced time are dropped (:func:`~warp_vortex.engine.simulate.first_kept`).

    Returns
    -------
    Trajectory
        One run: the frames, outcomes and step counts of both.
    """
    first = kept_from(first, record_from)
    frozen = ~first.ok
    t = _appended(first.t, more.t[1:] + first.t[-1])
    positions = _appended(first.positions, more.positions[1:])
    positions[len(first.t):, frozen] = first.positions[-1, frozen]
    status = np.where(frozen, first.status, more.status)
    fail_time = np.where(frozen, first.fail_time, more.fail_time + first.t[-1])
    provenance = dict(first.provenance, wall_time=first.provenance.get("wall_time", 0.0)
                      + more.provenance.get("wall_time", 0.0))
    return kept_from(dataclasses.replace(
        first, t=t, positions=positions, status=status, fail_time=fail_time,
        min_distance=np.minimum(first.min_distance, np.where(frozen, np.inf, more.min_distance)),
        steps=first.steps + np.where(frozen, 0, more.steps),
        rejected=first.rejected + np.where(frozen, 0, more.rejected), provenance=provenance,
        next_step=more.next_step), record_from)


def kept_from(traj: Trajectory, record_from: float) -> Trajectory:
    """Drop the frames of ``traj`` before ``record_from``; its last frame is always kept.

    Parameters
    ----------
    traj : Trajectory
        A run.
    record_from : float
        Reduced time tau from which frames are kept (:func:`~warp_vortex.engine.simulate.first_kept`).

    Returns
    -------
    Trajectory
        ``traj`` itself if nothing is dropped, else a copy whose ``t`` and ``positions`` are views (no copy).
    """
    frame = traj.t[1] - traj.t[0] if len(traj.t) > 1 else 1.0
    skip = min(len(traj.t) - 1, max(0, int(np.searchsorted(traj.t, record_from + 1e-9 * frame, side="right")) - 1))
    return traj if skip == 0 else dataclasses.replace(traj, t=traj.t[skip:], positions=traj.positions[skip:])


def compacted(traj: Trajectory) -> Trajectory:
    """Copy the frames of ``traj`` out of a buffer of joined segments that begins before them.

    The frames dropped there (``record_from``) would otherwise stay in memory.

    Parameters
    ----------
    traj : Trajectory
        A run, possibly made by :func:`join`.

    Returns
    -------
    Trajectory
        ``traj`` itself where its frames own their memory, else a copy with copied ``t`` and ``positions``.
    """
    def own(frames: np.ndarray) -> np.ndarray:
        buffer = frames.base
        held = isinstance(buffer, np.ndarray) and id(buffer) in _CLAIMED and frames.ctypes.data != buffer.ctypes.data
        return frames.copy() if held else frames

    t, positions = own(traj.t), own(traj.positions)
    return traj if t is traj.t and positions is traj.positions else dataclasses.replace(traj, t=t, positions=positions)


def extended(scene: Scene, traj: Trajectory, span: float, dt: float, record_every: int = 1,
             first_step: ArrayLike | None = None, record_from: float = 0.0, **options) -> Trajectory:
    """Continue ``traj`` from its last frame for ``span`` tau.

    By :func:`~warp_vortex.engine.simulate.simulate` with ``options``; only the ensembles still running are
    simulated, the failed ones stay frozen (and warn no more).

    Parameters
    ----------
    scene : Scene
        The ring of ``traj``.
    traj : Trajectory
        The run so far.
    span : float
        Reduced time tau to add (whole frames of ``dt`` and ``record_every``).
    dt : float
        Reduced step ``dtau`` (adaptive: the first trial step where ``first_step`` is None).
    record_every : int, default 1
        Steps between recorded frames.
    first_step : array_like or None, default None
        (E,) adaptive methods' first reduced trial step per ensemble (``traj.next_step`` goes on as one
        longer run would); None: simulate's.
    record_from : float, default 0.0
        Frames before this reduced time (of the whole run) are dropped.
    **options
        Other keywords of :func:`~warp_vortex.engine.simulate.simulate`.

    Returns
    -------
    Trajectory
        The whole run, ``traj`` and its continuation (:func:`join`).
    """
    running, ensembles = traj.ok, len(traj.ok)
    frames, dtau = step_plan(span, dt, record_every)
    more = dataclasses.replace(
        traj, t=np.arange(frames + 1) * (dtau * record_every),
        positions=np.repeat(traj.positions[-1:], frames + 1, axis=0), status=traj.status.copy(),
        fail_time=np.full(ensembles, np.nan), min_distance=np.full(ensembles, np.inf),
        steps=np.zeros(ensembles, np.int64), rejected=np.zeros(ensembles, np.int64),
        provenance=dict(traj.provenance, wall_time=0.0))
    if running.any():
        first = {} if first_step is None else {"first_step": np.asarray(first_step)[running]}
        some = simulate(scene, traj.positions[-1][running], span, dt=dtau, record_every=record_every, **options,
                        **first)
        if some.next_step is not None:
            more.next_step = np.full(ensembles, np.nan) if traj.next_step is None else \
                np.array(traj.next_step, dtype=np.float64)
        more.t, more.provenance = some.t, some.provenance
        more.positions[:, running] = some.positions
        for name in ("status", "fail_time", "min_distance", "steps", "rejected", "next_step"):
            if getattr(some, name) is not None:
                getattr(more, name)[running] = getattr(some, name)
    return join(traj, more, record_from)


def simulate_in_segments(scene: Scene, initial: ArrayLike, t_end: float, segment_time: float,
                         checkpoint: Callable[[Trajectory], None] | None = None, resume: Trajectory | None = None,
                         dt: float | None = None, record_every: int = 1, record_from: float = 0.0,
                         **options) -> Trajectory:
    """Simulate to ``t_end`` in segments, each continued from the last frame of the one before.

    :func:`~warp_vortex.engine.simulate.simulate` runs each segment of about ``segment_time`` (whole
    frames), continued with the adaptive controller's next step (:func:`extended`), on one frame grid for
    the whole run: the result agrees with one unsegmented run to rounding.

    Parameters
    ----------
    scene : Scene
        The ring.
    initial : array_like
        (E, N, 3) or (N, 3) starting positions in units of ``a``.
    t_end : float
        Reduced end time tau.
    segment_time : float
        Reduced time tau of a segment (rounded to whole frames).
    checkpoint : callable or None, default None
        Called as ``checkpoint(traj)`` with the run so far after each segment.
    resume : Trajectory or None, default None
        Such a trajectory of the same call, from which the run goes on.
    dt : float or None, default None
        Simulate's reduced step.
    record_every : int, default 1
        Simulate's steps between frames.
    record_from : float, default 0.0
        Reduced time from which frames are kept (and checkpointed) beyond the current segment.
    **options
        Other keywords of simulate (``max_steps`` is refused: it would count per segment).

    Returns
    -------
    Trajectory
        The whole run, frames from ``record_from`` on.
    """
    if "max_steps" in options:
        raise ValueError("max_steps is invalid for a run in segments: the step budget counts per simulate call")
    frames, dtau = step_plan(t_end, dt, record_every)
    frame = record_every * dtau
    first_kept(record_from, frame, frames, t_end)  # refuses a bad record_from
    segment = max(1, round(segment_time / frame))
    traj = None if resume is None else resumable(resume, initial, frames, frame)
    if traj is None:
        from .tableaus import tableau

        warn_shortened(dt, dtau, frames, record_every, t_end,
                       tableau(options.get("integrator", "rk4")).adaptive and options.get("adaptive") is not False)
    while traj is None or frames_done(traj, frame) < frames:
        span = min(segment, frames - (0 if traj is None else frames_done(traj, frame))) * frame
        traj = kept_from(simulate(scene, initial, span, dt=dtau, record_every=record_every, **options),
                         record_from) if traj is None \
            else extended(scene, traj, span, dtau, record_every, traj.next_step, record_from, **options)
        if checkpoint is not None:
            checkpoint(traj)
    return compacted(kept_from(traj, record_from))
