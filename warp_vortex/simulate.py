"""The simulation driver: E ensembles integrated on the device, sampled frames back on the host."""

from __future__ import annotations

import concurrent.futures
import dataclasses
import datetime
import enum
import math
import os
import sys
import time
import warnings

import numpy as np
import warp as wp

from . import _warp
from . import kernels as kmod
from .evaluate import planar, scene_arguments, scene_kernels
from .integrators import tableau
from .scene import Scene

DEFAULT_DT = math.pi / 180.0
"""Default reduced step ``dtau``: one degree of a lone sphere's orbit per step (as in the paper)."""


class Status(enum.IntEnum):
    """Per-ensemble outcome of a run (stored as int32 codes)."""

    OK = kmod.STATUS_OK
    OVERLAP = kmod.STATUS_OVERLAP
    NONFINITE = kmod.STATUS_NONFINITE


class EnsembleFailureWarning(RuntimeWarning):
    """Some ensembles of a run failed and were frozen; see ``Trajectory.status``."""


@dataclasses.dataclass
class Trajectory:
    """Sampled frames of E ensembles.

    Attributes
    ----------
    scene : Scene
    t : (T,) reduced times ``tau = Omega_1 t`` of the frames.
    positions : (T, E, N, 3) sphere centres in units of ``a`` (z = 0).
    status : (E,) int32 :class:`Status` codes.
    fail_time : (E,) reduced time of the step that failed (NaN where OK).
        A failed ensemble keeps its last valid state in all later frames.
    min_distance : (E,) smallest centre distance reached (units ``a``);
        ``min_distance - 2`` is the smallest gap.
    dt : the reduced step used.
    integrator : name of the method.
    provenance : versions, device, date, wall time.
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

    @property
    def ok(self) -> np.ndarray:
        """(E,) bool: ensembles that ran to the end."""
        return self.status == Status.OK

    def failures(self) -> dict[str, int]:
        """Count of failed ensembles by status name."""
        codes, counts = np.unique(self.status[self.status != Status.OK], return_counts=True)
        return {Status(c).name: int(m) for c, m in zip(codes, counts)}


def _step_plan(t_end: float, dt: float | None, record_every: int) -> tuple[int, float]:
    if not (isinstance(t_end, (int, float)) and math.isfinite(t_end) and t_end > 0):
        raise ValueError(f"t_end = {t_end!r} is invalid: must be a finite reduced time > 0")
    dt = DEFAULT_DT if dt is None else dt
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise ValueError(f"dt = {dt!r} is invalid: must be a finite reduced step > 0")
    if isinstance(record_every, bool) or not isinstance(record_every, int) or record_every < 1:
        raise ValueError(f"record_every = {record_every!r} is invalid: must be an integer >= 1")
    frames = max(1, math.ceil(t_end / (dt * record_every) - 1e-9))
    return frames, t_end / (frames * record_every)


class _Progress:
    """A one-line progress bar on stderr, redrawn at most every ``interval`` seconds."""

    def __init__(self, total: int, enabled: bool, interval: float = 0.25):
        self.total, self.enabled, self.interval = total, enabled, interval
        self.start = self.last = time.perf_counter()
        self.drawn = False

    def update(self, done: int):
        now = time.perf_counter()
        if not self.enabled or (done < self.total and now - self.last < self.interval):
            return
        if done >= self.total and not self.drawn:
            return
        self.last, self.drawn = now, True
        frac = done / self.total
        bar = "#" * int(30 * frac)
        elapsed = now - self.start
        eta = elapsed / frac - elapsed if frac > 0 else float("nan")
        sys.stderr.write(f"\r  [{bar:<30}] {100 * frac:5.1f}%  {elapsed:6.1f}s elapsed, ~{eta:5.1f}s left")
        if done >= self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()


class _Workspace:
    """Device arrays for one slice of ensembles, allocated once per run."""

    def __init__(self, k, xy: np.ndarray, stages: int, frames_per_launch: int, dev, np_dtype):
        e, n = xy.shape[:2]
        self.q = wp.array(xy.astype(np_dtype), dtype=k.vec2, device=dev)
        self.stage_q = wp.empty((e, n), dtype=k.vec2, device=dev)
        self.force = wp.empty((e, n), dtype=k.vec2, device=dev)
        self.k = wp.empty((stages, e, n), dtype=k.vec2, device=dev)
        self.frames = wp.empty((frames_per_launch, e, n), dtype=k.vec2, device=dev)
        self.status = wp.zeros(e, dtype=wp.int32, device=dev)
        self.fail_step = wp.full(e, -1, dtype=wp.int32, device=dev)
        self.min_distance = wp.zeros(e, dtype=k.scalar, device=dev)


def simulate(
    scene: Scene,
    initial,
    t_end: float,
    dt: float | None = None,
    integrator: str = "rk4",
    record_every: int = 1,
    device=None,
    threads: int | None = None,
    progress: bool | None = None,
) -> Trajectory:
    """Integrate E independent ensembles of ``scene`` from ``initial`` to ``t_end``.

    Parameters
    ----------
    scene : Scene
    initial : (E, N, 3) or (N, 3) starting positions in units of ``a``, z = 0.
    t_end : reduced end time ``tau = Omega_1 t``.
    dt : reduced step; default :data:`DEFAULT_DT` (one degree of orbit).
        It is shortened slightly where needed so that a whole number of
        records of ``record_every`` steps ends exactly at ``t_end``.
    integrator : a fixed-step method of :mod:`warp_vortex.integrators`.
    record_every : steps between recorded frames; frame 0 is ``initial``.
    device : Warp device name, ``"cpu"`` (default) or ``"cuda:0"``.
    threads : on the CPU, ensembles are split over this many host threads
        (default: the number of cores); ignored on CUDA devices.
    progress : show a progress bar on stderr (default: when stderr is a tty).

    Returns
    -------
    Trajectory
        Ensembles that overlap or go non-finite are frozen at their last
        valid state with a :class:`Status` code; an
        :class:`EnsembleFailureWarning` gives the counts.
    """
    method = tableau(integrator)
    p = np.asarray(initial, dtype=np.float64)
    xy = planar(p[None] if p.ndim == 2 else p, scene.n)
    frames, dtau = _step_plan(t_end, dt, record_every)
    dev = _warp.device(device)
    k = scene_kernels(scene)
    np_dtype = _warp.numpy_dtype(scene.precision)
    e_total, n = xy.shape[:2]

    if dev.is_cpu:
        threads = max(1, min(threads or os.cpu_count() or 1, e_total))
    else:
        threads = 1
    bounds = np.linspace(0, e_total, threads + 1).astype(int)
    pair_steps = max(1, n * n) * record_every * max(1, e_total // threads)
    frames_per_launch = int(min(frames, max(1, 2.0e6 // pair_steps), max(1, math.ceil(frames / 100))))
    slices = [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
    spaces = [_Workspace(k, xy[s], method.stages, frames_per_launch, dev, np_dtype) for s in slices]
    a = wp.array(method.a.astype(np_dtype), dtype=k.scalar, device=dev)
    b = wp.array(method.b.astype(np_dtype), dtype=k.scalar, device=dev)
    args = scene_arguments(scene, k)
    for ws in spaces:
        wp.launch(k.initial_check, dim=ws.q.shape[0],
                  inputs=[ws.q, ws.status, ws.fail_step, ws.min_distance], device=dev)

    out = np.empty((frames + 1, e_total, n, 3))
    out[0, ..., :2] = xy
    out[..., 2] = 0.0
    bar = _Progress(frames, sys.stderr.isatty() if progress is None else progress)
    dt_phys = k.scalar(dtau * scene.radius)
    start = time.perf_counter()

    def advance(ws: _Workspace, count: int, first_step: int) -> np.ndarray:
        view = ws.frames[:count]
        wp.launch(k.explicit_rk, dim=ws.q.shape[0], device=dev, inputs=[
            ws.q, ws.stage_q, ws.force, ws.k, a, b, dt_phys, record_every, first_step,
            view, ws.status, ws.fail_step, ws.min_distance, *args])
        return view.numpy()

    _warp.preload(k.explicit_rk, dev)
    done = 0
    with concurrent.futures.ThreadPoolExecutor(max_workers=len(spaces)) as pool:
        while done < frames:
            count = min(frames_per_launch, frames - done)
            results = pool.map(lambda ws: advance(ws, count, done * record_every), spaces)
            for s, chunk in zip(slices, results):
                out[1 + done:1 + done + count, s, :, :2] = chunk
            done += count
            bar.update(done)
    wall = time.perf_counter() - start

    status = np.concatenate([ws.status.numpy() for ws in spaces])
    fail_step = np.concatenate([ws.fail_step.numpy() for ws in spaces])
    min_distance = np.concatenate([ws.min_distance.numpy() for ws in spaces]).astype(np.float64)
    fail_time = np.where(status != Status.OK, fail_step * dtau, np.nan)
    traj = Trajectory(
        scene=scene,
        t=np.arange(frames + 1) * (dtau * record_every),
        positions=out,
        status=status,
        fail_time=fail_time,
        min_distance=min_distance,
        dt=dtau,
        integrator=method.name,
        provenance=provenance(dev, wall_time=wall, steps=frames * record_every, threads=len(spaces)),
    )
    failed = traj.failures()
    if failed:
        summary = ", ".join(f"{count} {name}" for name, count in failed.items())
        warnings.warn(f"{sum(failed.values())} of {e_total} ensembles failed and were frozen: {summary}",
                      EnsembleFailureWarning, stacklevel=2)
    return traj


def provenance(dev, **extra) -> dict:
    """Versions, device and date of a run."""
    from . import __version__

    return {
        "warp_vortex_version": __version__,
        "warp_version": wp.__version__,
        "device": str(dev),
        "device_name": dev.name,
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        **extra,
    }
