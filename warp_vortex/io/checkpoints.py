"""Checkpoints: a run so far kept in HDF5 files beside its output, so that an interrupted run goes on from
them (the segments themselves: :func:`warp_vortex.engine.continuation.simulate_in_segments`)."""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Callable

import numpy as np

from ..engine.trajectory import Trajectory
from ..model.scene import Scene
from .durable import describe_os_error, written_h5
from .resumable import other_code

CHECKPOINT_FIELDS = ("status", "fail_time", "min_distance", "steps", "rejected", "next_step")
"""The per-ensemble Trajectory arrays a checkpoint keeps in its main file (with ``dt``, ``integrator`` and
``provenance``); the frames (``t``, ``positions``) go into its part files."""


def _part(path: str, k: int) -> str:
    return f"{path}.frames-{k}"


def _open(path: str, checkpoint: str | None = None):
    """``path`` (the checkpoint ``checkpoint``'s file) open for reading; a ValueError naming it if unreadable."""
    import h5py

    try:
        return h5py.File(path, "r", locking=False)
    except OSError as err:
        raise ValueError(f"{path} cannot be read ({err.strerror or err}); it keeps the run so far of an interrupted "
                         f"run: remove {checkpoint or path} to start that run again") from None


def _saved(path: str, identity: str) -> tuple[int, list[int], float, float]:
    """(index of the first part file, frame counts of the part files, tau of the first and of the last frame
    saved) of the checkpoint ``path`` of the run ``identity``; no parts if there is none, or it is another
    run's."""
    if os.path.exists(path):
        with _open(path) as f:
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
    from ..provenance import source_provenance

    first, parts, tau_start, tau_end = _saved(path, identity)
    fresh = int(np.searchsorted(traj.t, tau_end, side="right"))
    obsolete = range(0)
    if not (parts and traj.t[0] <= tau_end <= traj.t[-1] and traj.t[fresh - 1] == tau_end):  # start afresh
        obsolete = range(first, first + len(parts))
        first, parts, fresh, tau_start = obsolete.stop, [], 0, float(traj.t[0])
    if fresh < len(traj.t):
        with written_h5(_part(path, first + len(parts))) as f:
            f.create_dataset("t", data=traj.t[fresh:])
            f.create_dataset("positions", data=traj.positions[fresh:])
        parts.append(len(traj.t) - fresh)
    with written_h5(path) as f:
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


def keeper(path: str, identity: str) -> Callable[[Trajectory], None]:
    """``traj -> save_checkpoint(path, traj, identity)``, for ``simulate_in_segments(checkpoint=...)``; a failed
    write (no space, an I/O error) is a ValueError naming the file, the cause and what is kept."""
    def keep(traj: Trajectory) -> None:
        try:
            save_checkpoint(path, traj, identity)
        except OSError as err:
            raise ValueError(f"keeping the run so far in {path} failed ({describe_os_error(err)}); the run up to "
                             "its checkpoint before is kept: run the same command again to go on") from None

    return keep


def load_checkpoint(path: str, identity: str, scene: Scene) -> Trajectory | None:
    """The trajectory that :func:`save_checkpoint` kept for the run named ``identity`` (None if ``path`` does
    not exist); a ValueError if it is another run's or a part file is missing, a warning if other code
    wrote it."""
    if not os.path.exists(path):
        return None
    with _open(path) as f:
        if f.attrs.get("checkpoint_of") != identity:
            raise ValueError(f"{path} holds the unfinished run of other options; remove it or choose another output")
        arrays = {name: f[name][()] if name in f else None for name in CHECKPOINT_FIELDS}
        attrs = {k: f.attrs[k] for k in f.attrs}
        frames = {name: [f[name][()]] if "parts" not in attrs else [] for name in ("t", "positions")}  # one file
    for k, count in enumerate(attrs.get("parts", []), start=int(attrs.get("first_part", 0))):
        part = _part(path, k)
        if not os.path.exists(part):
            raise ValueError(f"{path} lists the frames in {part}, which is missing; remove {path} to start again")
        with _open(part, path) as f:
            if len(f["t"]) != count:
                raise ValueError(f"{part} holds {len(f['t'])} frames, {path} lists {count}; remove {path} to "
                                 "start again")
            frames["t"].append(f["t"][()])
            frames["positions"].append(f["positions"][()])
    changed = other_code(attrs)
    if changed:
        warnings.warn(f"resuming {path}: other code wrote it ({'; '.join(changed)}); remove it to run "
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
