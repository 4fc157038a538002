"""Runs that survive an interruption: a trajectory continued from its last frame as one longer run would go
on, run in segments with a checkpoint after each, kept in an HDF5 file and resumed from it.

A fixed-step run continued for whole frames repeats the same steps; an adaptive one is continued with the
controller's next trial step (``Trajectory.next_step`` -> ``simulate(..., first_step=...)``), which passes
through reduced units and back, so a segmented run agrees with one unsegmented run to rounding (1e-14 in
the positions), and a resumed segmented run with the uninterrupted segmented run bit for bit.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import warnings
import weakref

import numpy as np

from .files import written_beside
from ..model.scene import Scene
from ..engine.simulate import Trajectory, first_kept, simulate, step_plan, warn_shortened

CHECKPOINT_FIELDS = ("status", "fail_time", "min_distance", "steps", "rejected", "next_step")
"""The per-ensemble Trajectory arrays a checkpoint keeps in its main file (with ``dt``, ``integrator`` and
``provenance``); the frames (``t``, ``positions``) go into its part files."""


def _part(path: str, k: int) -> str:
    return f"{path}.frames-{k}"


def _saved(path: str, identity: str) -> tuple[int, list[int], float, float]:
    """(index of the first part file, frame counts of the part files, tau of the first and of the last frame
    saved) of the checkpoint ``path`` of the run ``identity``; no parts if there is none, or it is another
    run's."""
    import h5py

    if os.path.exists(path):
        with h5py.File(path, "r") as f:
            a = f.attrs
            if a.get("checkpoint_of") == identity and "parts" in a:
                return (int(a.get("first_part", 0)), [int(c) for c in a["parts"]], float(a.get("tau_start", 0.0)),
                        float(a["tau_end"]))
    return 0, [], 0.0, 0.0


def save_checkpoint(path: str, traj: Trajectory, identity: str) -> None:
    """Keep ``traj`` (the run so far) for the run named ``identity`` (the text that names the run, e.g. its
    options) in the HDF5 file ``path`` and its part files ``path.frames-K``.

    Only the frames since the last checkpoint are written (into a new part file), so a run of S segments
    writes each frame once, not S / 2 times; ``path`` (per-ensemble state, the list of parts) is rewritten
    each time.  Where ``traj`` does not go on from the frames saved (another start, or frames before
    ``record_from`` dropped since), the parts start afresh under new file names and the old ones are deleted
    once ``path`` no longer lists them.  Every file replaces its predecessor only once it is whole, so an
    interruption at any point leaves the previous checkpoint readable."""
    import h5py

    from ..provenance import source_provenance

    first, parts, tau_start, tau_end = _saved(path, identity)
    fresh = int(np.searchsorted(traj.t, tau_end, side="right"))
    obsolete = range(0)
    if not (parts and traj.t[0] <= tau_end <= traj.t[-1] and traj.t[fresh - 1] == tau_end):  # start afresh
        obsolete = range(first, first + len(parts))
        first, parts, fresh, tau_start = obsolete.stop, [], 0, float(traj.t[0])
    if fresh < len(traj.t):
        with written_beside(_part(path, first + len(parts))) as partial, h5py.File(partial, "w") as f:
            f.create_dataset("t", data=traj.t[fresh:])
            f.create_dataset("positions", data=traj.positions[fresh:])
        parts.append(len(traj.t) - fresh)
    with written_beside(path) as partial, h5py.File(partial, "w") as f:
        f.attrs.update({"checkpoint_of": identity, "dt": traj.dt, "integrator": traj.integrator,
                        "provenance": json.dumps(traj.provenance, default=str), **source_provenance(),
                        "first_part": first, "parts": np.asarray(parts, dtype=np.int64), "frames": sum(parts),
                        "tau_start": tau_start, "tau_end": float(traj.t[-1]), "ensembles": traj.positions.shape[1],
                        "n": traj.positions.shape[2],
                        "unfinished": "a run so far: the same command again goes on from it"})
        for name in CHECKPOINT_FIELDS:
            value = getattr(traj, name)
            if value is not None:
                f.create_dataset(name, data=value)
    for k in obsolete:
        if os.path.exists(_part(path, k)):
            os.remove(_part(path, k))


def load_checkpoint(path: str, identity: str, scene: Scene) -> Trajectory | None:
    """The trajectory that :func:`save_checkpoint` kept for the run named ``identity`` (None if ``path`` does
    not exist); a ValueError if it is another run's or a part file is missing, a warning if other code
    wrote it."""
    import h5py

    from ..provenance import source_provenance

    if not os.path.exists(path):
        return None
    with h5py.File(path, "r") as f:
        if f.attrs.get("checkpoint_of") != identity:
            raise ValueError(f"{path} holds the unfinished run of other options; remove it or choose another output")
        arrays = {name: f[name][()] if name in f else None for name in CHECKPOINT_FIELDS}
        attrs = {k: f.attrs[k] for k in f.attrs}
        frames = {name: [f[name][()]] if "parts" not in attrs else [] for name in ("t", "positions")}  # one file
    for k, count in enumerate(attrs.get("parts", []), start=int(attrs.get("first_part", 0))):
        part = _part(path, k)
        if not os.path.exists(part):
            raise ValueError(f"{path} lists the frames in {part}, which is missing; remove {path} to start again")
        with h5py.File(part, "r") as f:
            if len(f["t"]) != count:
                raise ValueError(f"{part} holds {len(f['t'])} frames, {path} lists {count}; remove {path} to "
                                 "start again")
            frames["t"].append(f["t"][()])
            frames["positions"].append(f["positions"][()])
    changed = [k for k, v in source_provenance().items() if str(attrs.get(k, "")) != str(v)]
    if changed:
        warnings.warn(f"resuming {path}: other code wrote it ({', '.join(changed)} differ); remove it to run "
                      "everything with this code", stacklevel=2)
    return Trajectory(scene=scene, t=np.concatenate(frames["t"]), positions=np.concatenate(frames["positions"]),
                      dt=float(attrs["dt"]), integrator=str(attrs["integrator"]),
                      provenance=json.loads(attrs["provenance"]), **arrays)


def checkpoint_extent(f) -> dict:
    """How far the checkpoint open as h5py file ``f`` got: ``tau_start`` and ``tau_end`` (of the frames it
    keeps), ``frames``, ``ensembles``, ``n``, ``parts`` (how many part files; 0 for a checkpoint of the
    one-file layout, which holds its frames itself) and ``first_part`` (the index of the first)."""
    a = f.attrs
    if "parts" not in a:
        shape = f["positions"].shape
        return {"tau_start": float(f["t"][0]), "tau_end": float(f["t"][-1]), "frames": shape[0],
                "ensembles": shape[1], "n": shape[2], "parts": 0, "first_part": 0}
    return {"tau_start": float(a.get("tau_start", 0.0)), "tau_end": float(a["tau_end"]), "frames": int(a["frames"]),
            "ensembles": int(a["ensembles"]), "n": int(a["n"]), "parts": len(a["parts"]),
            "first_part": int(a.get("first_part", 0))}


def remove_checkpoint(path: str) -> None:
    """Delete the checkpoint ``path`` and its part files (those it lists and any left by an interruption)."""
    import glob

    for part in glob.glob(glob.escape(path) + ".frames-*"):
        os.remove(part)
    if os.path.exists(path):
        os.remove(path)


def frames_done(traj: Trajectory, frame: float) -> int:
    """How many frames of ``frame`` tau after the start ``traj`` reaches (its first frames may be dropped)."""
    return round(float(traj.t[-1]) / frame)


def resumable(traj, x0, most_frames: int, frame: float) -> Trajectory:
    """``traj`` if it can be the checkpoint of this run (same start where it keeps its first frame, frames
    every ``frame`` tau, at most ``most_frames`` after the start), else a ValueError saying what differs."""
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
    """The simulate keyword that continues ``traj`` from its last frame as one longer run would."""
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
    """``first`` continued by ``more`` (which started from its last frame); failed ensembles stay frozen.
    Frames before ``record_from`` (reduced time; :func:`~warp_vortex.engine.simulate.first_kept`) are dropped.

    The frames of the result may share memory with ``first``'s (the frames ``first`` has are not changed)."""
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
    """``traj`` without its frames before ``record_from`` (:func:`~warp_vortex.engine.simulate.first_kept`; a view,
    no copy); its last frame is always kept."""
    frame = traj.t[1] - traj.t[0] if len(traj.t) > 1 else 1.0
    skip = min(len(traj.t) - 1, max(0, int(np.searchsorted(traj.t, record_from + 1e-9 * frame, side="right")) - 1))
    return traj if skip == 0 else dataclasses.replace(traj, t=traj.t[skip:], positions=traj.positions[skip:])


def compacted(traj: Trajectory) -> Trajectory:
    """``traj`` with its frames copied out where they are a view into a buffer of joined segments that
    begins before them: the frames dropped there (``record_from``) would otherwise stay in memory."""
    def own(frames: np.ndarray) -> np.ndarray:
        buffer = frames.base
        held = isinstance(buffer, np.ndarray) and id(buffer) in _CLAIMED and frames.ctypes.data != buffer.ctypes.data
        return frames.copy() if held else frames

    t, positions = own(traj.t), own(traj.positions)
    return traj if t is traj.t and positions is traj.positions else dataclasses.replace(traj, t=t, positions=positions)


def extended(scene: Scene, traj: Trajectory, span: float, dt: float, record_every: int = 1, first_step=None,
             record_from: float = 0.0, **options) -> Trajectory:
    """``traj`` continued from its last frame for ``span`` tau (whole frames of ``dt`` and ``record_every``)
    by :func:`~warp_vortex.engine.simulate.simulate` with ``options``; only the ensembles still running are
    simulated, the failed ones stay frozen (and warn no more).  ``first_step`` (E,): adaptive methods'
    first trial step per ensemble (``traj.next_step`` goes on as one longer run would); None: simulate's.
    ``record_from``: frames before this reduced time (of the whole run) are dropped."""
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


def simulate_in_segments(scene: Scene, initial, t_end: float, segment_time: float, checkpoint=None,
                         resume: Trajectory | None = None, dt: float | None = None, record_every: int = 1,
                         record_from: float = 0.0, **options) -> Trajectory:
    """:func:`~warp_vortex.engine.simulate.simulate` to ``t_end`` in segments of about ``segment_time`` (whole
    frames), each continued from the last frame with the adaptive controller's next step (:func:`extended`).

    ``checkpoint(traj)`` is called with the run so far after each segment; ``resume`` is such a trajectory
    of the same call, from which the run goes on.  ``dt``, ``record_every`` and ``options`` are
    simulate's, on one frame grid for the whole run (``max_steps`` is refused: it would count per segment);
    ``record_from`` too: only the frames from it on are kept (and checkpointed) beyond the current segment.
    """
    if "max_steps" in options:
        raise ValueError("max_steps is invalid for a run in segments: the step budget counts per simulate call")
    frames, dtau = step_plan(t_end, dt, record_every)
    frame = record_every * dtau
    first_kept(record_from, frame, frames, t_end)  # refuses a bad record_from
    segment = max(1, round(segment_time / frame))
    traj = None if resume is None else resumable(resume, initial, frames, frame)
    if traj is None:
        from ..engine.tableaus import tableau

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
