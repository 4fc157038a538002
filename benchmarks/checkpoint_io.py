"""Checkpoint I/O of a run kept in S segments: part files (``checkpoints.save_checkpoint``) against rewriting
the whole trajectory so far into one file at each checkpoint (what it did before 8c98697).

Run: python benchmarks/checkpoint_io.py [SEGMENTS FRAMES ENSEMBLES N]   (defaults 40 2000 16 3)
"""

import dataclasses
import os
import sys
import tempfile
import time

import h5py
import numpy as np

import warp_vortex as wv
from warp_vortex.io import checkpoints


def rewrite_whole(path, traj, identity):
    with h5py.File(path, "w") as f:
        f.attrs["checkpoint_of"] = identity
        for name in ("t", "positions", *checkpoints.CHECKPOINT_FIELDS):
            f.create_dataset(name, data=getattr(traj, name))


def _files(folder) -> dict:
    """{(name, inode, mtime): size} of the files in ``folder``: a rewritten file gets a new key."""
    return {(e.name, e.inode(), e.stat().st_mtime_ns): e.stat().st_size for e in os.scandir(folder)}


def main(s=40, frames_each=2000, ensembles=16, n=3):
    scene = wv.Scene(n, max(10.0, float(n)), 10.0)
    frames = s * frames_each + 1
    rng = np.random.default_rng(0)
    full = wv.Trajectory(scene=scene, t=np.arange(frames) * 0.1,
                         positions=rng.standard_normal((frames, ensembles, n, 3)),
                         status=np.zeros(ensembles, np.int32), fail_time=np.full(ensembles, np.nan),
                         min_distance=np.full(ensembles, 3.0), dt=0.01, integrator="rk45", provenance={},
                         steps=np.zeros(ensembles, np.int64), rejected=np.zeros(ensembles, np.int64),
                         next_step=np.full(ensembles, 0.01))
    for name, save in (("whole trajectory rewritten", rewrite_whole), ("part files", checkpoints.save_checkpoint)):
        folder = tempfile.mkdtemp()
        path = os.path.join(folder, "run.unfinished")
        wall, written = 0.0, 0
        for k in range(1, s + 1):
            upto = k * frames_each + 1
            before = _files(folder)
            start = time.perf_counter()
            save(path, dataclasses.replace(full, t=full.t[:upto], positions=full.positions[:upto]), "the run")
            wall += time.perf_counter() - start
            written += sum(size for key, size in _files(folder).items() if key not in before)
        size = sum(os.path.getsize(os.path.join(folder, f)) for f in os.listdir(folder))
        if save is checkpoints.save_checkpoint:
            assert np.array_equal(checkpoints.load_checkpoint(path, "the run", scene).positions, full.positions)
        print(f"{name}: {s} checkpoints of {frames_each} frames x {ensembles} ensembles x N = {n}: {wall:.2f} s, "
              f"{written / 1e6:.0f} MB written, files of {size / 1e6:.0f} MB at the end")


if __name__ == "__main__":
    main(*(int(v) for v in sys.argv[1:5]))
