"""The simulation driver: E ensembles integrated on the device, sampled frames back on the host."""

from __future__ import annotations

import concurrent.futures
import dataclasses
import datetime
import enum
import math
import numbers
import os
import sys
import time
import warnings

import numpy as np
import warp as wp

from . import _warp, lanes, packed
from .arguments import checked, positive_integer, positive_real
from . import kernels as kmod
from .evaluate import planar, scene_arguments, scene_kernels
from .fast import MAX_N, UNROLLED_STAGES_MAX_N, register_rk4
from .integrators import tableau
from .lanes import launch_lanes, lanes_rk4, preload_lanes
from .physics import MODELS
from .scene import Scene

DEFAULT_DT = math.pi / 180.0
"""Default reduced step ``dtau``: one degree of a lone sphere's orbit per step (as in the paper)."""
KERNEL_LAYOUTS = ("auto", "arrays", "lanes")
"""Values of ``simulate(kernel_layout=...)``."""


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


def _step_plan(t_end: float, dt: float | None, record_every: int) -> tuple[int, float]:
    """(frames after the first, reduced step): whole frames of ``record_every`` steps end at ``t_end``.

    A ``t_end`` that is a whole number of frames to rounding (1e-12) keeps ``dt`` exactly, so that a run
    continued for whole frames steps as one longer run would."""
    t_end = positive_real("t_end", t_end, "must be a finite reduced time > 0")
    dt = positive_real("dt", DEFAULT_DT if dt is None else dt, "must be a finite reduced step > 0")
    record_every = positive_integer("record_every", record_every)
    ratio = t_end / (dt * record_every)
    if ratio >= 0.5 and abs(ratio - round(ratio)) <= 1e-12 * ratio:
        return round(ratio), dt
    frames = max(1, math.ceil(ratio - 1e-9))
    return frames, t_end / (frames * record_every)


def first_kept(record_from: float, frame: float, frames: int, t_end: float) -> int:
    """Index of the first frame kept from ``record_from`` on, of the frames ``k * frame`` (k = 0 ..
    ``frames``) of a run to ``t_end``: the last at or before it (to 1e-9 of a frame), so that the kept frames
    cover ``[record_from, t_end]``.  A ValueError unless ``0 <= record_from <= t_end``."""
    if isinstance(record_from, (bool, np.bool_)) or not isinstance(record_from, (int, float, np.integer, np.floating)) \
            or not 0.0 <= record_from <= t_end:
        raise ValueError(f"record_from = {record_from!r} is invalid: frames are kept from a reduced time in "
                         f"[0, t_end = {t_end:g}]")
    return min(frames, math.floor(record_from / frame + 1e-9))


SHORTENED_STEP_WARNING = 0.1
"""``simulate`` warns when whole frames shorten the step (or an adaptive method's frame interval) by more
than this fraction."""


def warn_shortened(dt, dtau: float, frames: int, record_every: int, t_end: float, adaptive: bool,
                   stacklevel: int = 2) -> None:
    """Warn where :func:`_step_plan` shortened the asked ``dt`` (None: the default) to ``dtau`` by more than
    :data:`SHORTENED_STEP_WARNING`."""
    asked = DEFAULT_DT if dt is None else float(dt)
    if dtau < (1.0 - SHORTENED_STEP_WARNING) * asked:
        what = "frame interval record_every * dt" if adaptive else "step dt"
        warnings.warn(f"the {what} is shortened from {asked * record_every:.6g} to {dtau * record_every:.6g} tau "
                      f"(dt {asked:.6g} -> {dtau:.6g}) so that {frames} whole frames of record_every = "
                      f"{record_every} steps end at t_end = {t_end:g}; a t_end that is a multiple of record_every * dt "
                      "keeps dt", stacklevel=stacklevel)


def _first_steps(first_step, ensembles: int) -> np.ndarray:
    """``first_step`` (a number or (E,)) as (E,) reduced steps, or a ValueError naming it."""
    steps = np.asarray(first_step, dtype=np.float64) if not isinstance(first_step, (bool, str)) else None
    if steps is None or steps.shape not in ((), (ensembles,)) or not np.all(np.isfinite(steps) & (steps > 0)):
        raise ValueError(f"first_step = {first_step!r} is invalid: the first trial steps must be finite reduced "
                         f"steps > 0, a number or one per ensemble, shape ({ensembles},)")
    return np.broadcast_to(steps, (ensembles,)).copy()


def _physical_memory() -> int:
    """Bytes of physical memory, 0 where unknown."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        return 0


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
    """Device arrays for one slice of ensembles, allocated once per run.

    ``scratch``: the stage arrays ``stage_q``, ``force`` and ``k`` of the general
    tableau and adaptive kernels (12 N scalars per ensemble for RK4, plus a
    many-body model's solver scratch); the register and lane kernels keep their
    stages on chip and run without them (None).
    """

    def __init__(self, k, xy: np.ndarray, method, frames_per_launch: int, dev, np_dtype, first_step=0.0,
                 scratch: bool = True):
        e, n = xy.shape[:2]
        self.precision = np.dtype(np_dtype).name
        self.q = wp.array(xy.astype(np_dtype), dtype=k.vec2, device=dev)
        self.stage_q = self.force = self.k = None
        if scratch or method.adaptive:
            self.stage_q = wp.empty((e, n), dtype=k.vec2, device=dev)
            self.force = wp.empty((e, k.force_columns(n)), dtype=k.vec2, device=dev)
            self.k = wp.empty((method.stages, e, n), dtype=k.vec2, device=dev)
        self.frames = wp.empty((frames_per_launch, e, n), dtype=k.vec2, device=dev)
        self.status = wp.zeros(e, dtype=wp.int32, device=dev)
        self.fail_time = wp.zeros(e, dtype=k.scalar, device=dev)
        self.min_distance = wp.zeros(e, dtype=k.scalar, device=dev)
        if method.adaptive:
            implicit = method.family == "rosenbrock"
            self.work = wp.empty((e, n), dtype=k.vec2, device=dev)
            self.mat = wp.empty((e, 2 * n, 2 * n) if implicit else (1, 1, 1), dtype=k.scalar, device=dev)
            self.piv = wp.empty((e, 2 * n) if implicit else (1, 1), dtype=wp.int32, device=dev)
            self.step = wp.array(np.broadcast_to(first_step, (e,)).astype(np_dtype), dtype=k.scalar, device=dev)
            self.accepted = wp.zeros(e, dtype=wp.int32, device=dev)
            self.rejected = wp.zeros(e, dtype=wp.int32, device=dev)

    @property
    def nbytes(self) -> int:
        """Device bytes of every array of this workspace (all of them per ensemble: linear in E)."""
        return sum(a.capacity for a in vars(self).values() if isinstance(a, wp.array))


def _slices(count: int, parts: int) -> list[slice]:
    """``count`` ensembles split into at most ``parts`` contiguous, non-empty slices."""
    bounds = np.linspace(0, count, parts + 1).astype(int)
    return [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


SLICES_PER_HOST_THREAD = 4
"""CPU: ensembles are cut into this many slices per host thread, which take the slices from a queue, so a
core that runs slower than the others (a shared machine) finishes fewer slices instead of holding up the
rest (one slice per thread gave 1.71-1.87x on 2 cores where two one-thread processes together reach
1.91-2.26x, ``benchmarks/cpu_processes.py``)."""


def host_threads(threads: int | None, ensembles: int, dev) -> int:
    """Host threads that run ``ensembles`` ensembles on ``dev``: on the CPU ``threads`` (None: every core),
    at most one an ensemble; one on CUDA.  Refuses a ``threads`` that is not an integer >= 1."""
    if threads is not None:
        checked("threads", threads, numbers.Integral, lambda v: v >= 1,
                "host threads must be an integer >= 1 (None: all cores)")
    return max(1, min(threads or os.cpu_count() or 1, ensembles)) if dev.is_cpu else 1


def host_slices(count: int, threads: int, dev) -> list[slice]:
    """The workspace slices of ``count`` ensembles run by ``threads`` host threads on ``dev`` (one on CUDA)."""
    return _slices(count, threads * SLICES_PER_HOST_THREAD if dev.is_cpu else 1)


LANES_MIN_N = {"float64": 3, "float32": 8}
"""Smallest N from which :func:`lanes_preferred` takes the lanes for E <= 1e4 (measured faster there)."""


def lanes_preferred(n: int, ensembles: int, precision: str = "float64") -> bool:
    """Whether ``kernel_layout="auto"`` picks the lane layout for RK4 on a CUDA device.

    Measured on an H100 (2026-12-14, RPY, the lanes of one-warp blocks exchanging by warp shuffles,
    each pair once; ``benchmarks/bench_gpu_h100_auto_2026-12-14.jsonl``, lanes and registers in the
    same run), ensemble-steps/s at E = 1e3 / 1e4:

    * float64 N = 3: lanes 2.93e8 / 2.81e9, registers 2.49e8 / 2.52e9; N = 8: lanes 9.7e7 / 4.5e8,
      registers 2.8e7 / 2.8e8;
    * float32 N = 3: lanes 3.7e8 / 4.3e9, registers 5.5e8 / 4.9e9 (registers ahead); N = 8: lanes
      1.45e8 / 1.02e9, registers 4.6e7 / 4.6e8.

    From E = 1e5 the register kernel is ahead at N <= 8 (``ab_h100_exchange_2026-12-14.jsonl``,
    float64: N = 3 1.06e10 against 5.4e9, N = 8 8.6e8 against 6.6e8).  N = 4..7 follow the smallest
    N measured faster (:data:`LANES_MIN_N`).  Above N = 8 lanes win at every E (H100, 2026-12-13:
    1.2-7.8x the register kernel at N = 16, 4.5-130x the arrays kernel at N = 32, 64).
    """
    return n > 8 or (n >= LANES_MIN_N[precision] and ensembles <= 10_000)


def cpu_packed_preferred(mobility: str) -> bool:
    """Whether ``kernel_layout="auto"`` runs RK4 in the packed kernel on the CPU (:mod:`warp_vortex.packed`,
    several ensembles a thread in SIMD lanes): for its models (``packed.MODELS``), at every N; the register
    kernel for the others up to N = 16, the tableau kernel above.  Measured on one core of an AMD EPYC (AVX2),
    E = 1024, N = 3..64, the kernels in the same run, two runs (``benchmarks/bench_cpu1_crossover_2026-12-18.json``,
    ``-18b``, and ``bench_cpu1_crossover_large_2026-12-18.json``, ``-18b``, above N = 16; ``benchmarks/cpu.md``)."""
    return mobility in packed.MODELS


def _fixed_step_kernel(scene: Scene, method, n: int, kernel_layout: str = "auto", dev=None,
                       ensembles: int | None = None):
    """(kernel, layout name) that runs a fixed-step explicit ``method`` for N = ``n``.

    ``auto`` on a CUDA device ``dev`` with ``ensembles`` per launch picks lanes where
    :func:`lanes_preferred`, else registers for N <= 16, else the tableau kernel; on the CPU, the packed
    kernel where :func:`cpu_packed_preferred`, else the same; ``registers`` (N <= 16) and ``packed``
    force them (benchmarks); lanes take
    :func:`warp_vortex.lanes.split_for` lanes a sphere (one on the CPU).
    """
    repulsion = scene.repulsion_strength > 0.0
    pairwise = not MODELS[scene.mobility].manybody
    if kernel_layout == "auto" and method.name == "rk4" and pairwise and dev is not None:
        if dev.is_cuda and ensembles is not None and lanes_preferred(n, ensembles, scene.precision):
            kernel_layout = "lanes"
        elif dev.is_cpu and cpu_packed_preferred(scene.mobility):
            kernel_layout = "packed"
    if kernel_layout == "packed":
        if method.name != "rk4" or scene.mobility not in packed.MODELS or dev is None or not dev.is_cpu:
            raise ValueError(f"kernel_layout = 'packed' is invalid for integrator {method.name!r}, mobility "
                             f"{scene.mobility!r} on {dev}: it runs RK4 on the CPU with the mobility models "
                             f"{', '.join(packed.MODELS)}")
        return packed.packed_rk4(scene.precision, scene.mobility, repulsion, n, scene.repulsion_exponent), "packed"
    if kernel_layout == "lanes":
        if method.name != "rk4" or not pairwise:
            raise ValueError(f"kernel_layout = 'lanes' is invalid for integrator {method.name!r} with mobility "
                             f"{scene.mobility!r}: it runs RK4 with a pairwise model only")
        split = lanes.split_for(n, ensembles or 1, dev.sm_count if dev is not None and dev.is_cuda else 0)
        return lanes_rk4(scene.precision, scene.mobility, repulsion, n, split), "lanes"
    if method.name == "rk4" and n <= MAX_N and kernel_layout != "arrays" and pairwise:
        # the exponent is compiled in where the stages are inlined; in the rolled kernels it would grow
        # the float64 spill stack (sm_90, N = 8: 568 -> 808 B, benchmarks/cubin_stats.py)
        compiled_in = repulsion and n <= UNROLLED_STAGES_MAX_N
        return register_rk4(scene.precision, scene.mobility, repulsion, n,
                            scene.repulsion_exponent if compiled_in else None), "registers"
    return scene_kernels(scene).explicit_rk, "arrays"


THREAD_BLOCKS = (32, 64, 128, 256)
"""Threads per block of the one-thread-per-ensemble kernels on CUDA (a compiled variant each)."""


def ensemble_block_dim(ensembles: int, dev) -> int:
    """Threads per block for a one-thread-per-ensemble launch of ``ensembles`` threads on ``dev``.

    A small batch in blocks of 256 would sit on a few SMs (E = 1e3: 4 of the
    H100's 132); the largest of :data:`THREAD_BLOCKS` that still gives every
    SM a block spreads it over the whole card.  256 (Warp's default) on the CPU.
    """
    if not dev.is_cuda:
        return THREAD_BLOCKS[-1]
    fits = [b for b in THREAD_BLOCKS if ensembles >= b * dev.sm_count]
    return fits[-1] if fits else THREAD_BLOCKS[0]


def _preload(kernel, layout: str, dev, ensembles: int) -> None:
    """Compile or load a simulate kernel (``layout`` of :func:`_fixed_step_kernel`, or ``"arrays"``
    for the adaptive ones) for launches over ``ensembles``, before host threads launch it."""
    if layout == "lanes":
        preload_lanes(kernel, dev)
    else:
        wp.load_module(kernel.module, device=dev, block_dim=ensemble_block_dim(ensembles, dev))


def _launch_fixed_step(kernel, layout: str, ws: "_Workspace", a, b, dt, steps_per_frame: int, start_time,
                       frames, args: list, dev) -> None:
    """Launch a kernel of :func:`_fixed_step_kernel` on one workspace, writing ``frames``."""
    if layout == "lanes":
        launch_lanes(kernel, ws.q, dt, steps_per_frame, start_time, frames, ws.status, ws.fail_time,
                     ws.min_distance, args, dev)
        return
    if layout in ("registers", "packed"):
        inputs = [ws.q, dt, steps_per_frame, start_time, frames, ws.status, ws.fail_time, ws.min_distance, *args]
    else:
        inputs = [ws.q, ws.stage_q, ws.force, ws.k, a, b, dt, steps_per_frame, start_time, frames,
                  ws.status, ws.fail_time, ws.min_distance, *args]
    e = ws.q.shape[0]
    threads = packed.launch_dim(e, ws.precision) if layout == "packed" else e
    wp.launch(kernel, dim=threads, device=dev, inputs=inputs, block_dim=ensemble_block_dim(e, dev))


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
    rtol: float | None = None,
    atol: float | None = None,
    h_min: float | None = None,
    max_steps: int | None = None,
    adaptive: bool | None = None,
    kernel_layout: str = "auto",
    first_step=None,
    record_from: float = 0.0,
) -> Trajectory:
    """Integrate E independent ensembles of ``scene`` from ``initial`` to ``t_end``.

    Parameters
    ----------
    scene : Scene
    initial : (E, N, 3) or (N, 3) starting positions in units of ``a``, z = 0.
    t_end : reduced end time ``tau = Omega_1 t``.
    dt : reduced step; default :data:`DEFAULT_DT` (one degree of orbit).
        It is shortened slightly where needed so that a whole number of
        records of ``record_every`` steps ends exactly at ``t_end``.  For
        adaptive methods ``dt`` is the first trial step and frames are
        recorded every ``record_every * dt``.
    integrator : a method of :mod:`warp_vortex.integrators`: fixed-step
        ``"euler"``, ``"rk4"``; adaptive ``"rk23"``, ``"rk45"``, ``"ros2"``.
    record_every : steps between recorded frames; frame 0 is ``initial``.
    record_from : reduced time from which frames are kept (default 0: all).  The trajectory starts at the
        last frame at or before it (:func:`first_kept`), so a window that begins at ``record_from`` is
        whole; the earlier frames are computed but never copied to the host.  For long transients of
        many ensembles, whose frames would not fit in memory.
    device : Warp device name, ``"cpu"`` (default) or ``"cuda:0"``.
    threads : on the CPU, ensembles are split over this many host threads
        (default: the number of cores); ignored on CUDA devices.
    progress : show a progress bar on stderr (default: when stderr is a tty).
    rtol, atol : adaptive methods only: relative and absolute (units ``a``)
        tolerances of the local error (default 1e-6 and 1e-9).
    h_min : adaptive only: smallest reduced step before the ensemble fails
        with ``STEP_TOO_SMALL`` (default ``1e-10 * dt``).
    max_steps : adaptive only: attempted steps per ensemble before ``MAX_STEPS``
        (default 2^31 - 1).
    first_step : adaptive only: the first trial step, reduced, a number or (E,) per ensemble (default
        ``dt``); ``traj.next_step`` of a run that ended at ``initial`` continues it step for step.  These
        five are refused for a fixed step (``"euler"``, ``"rk4"``, or ``adaptive=False``), which would
        ignore them.
    adaptive : ``False`` runs an adaptive method (``rk23``, ``rk45``, ``ros2``)
        at the fixed step ``dt`` instead; default: adaptive where the method
        has an error estimate.
    kernel_layout : ``"auto"`` (default) runs RK4 with a pairwise model
        in the lane-parallel kernel of :mod:`warp_vortex.lanes` on CUDA
        where it is faster (:func:`lanes_preferred`: N > 8, or E <= 1e4 with
        3 <= N <= 8 in float64 and N = 8 in float32), else with N <= 16 in the register-resident
        kernel of :mod:`warp_vortex.fast`; on the CPU the models none, oseen and rpy
        (:func:`cpu_packed_preferred`) run at every N in the packed kernel, several ensembles a thread
        in SIMD lanes (:mod:`warp_vortex.packed`, the register kernel's results bit for bit), the
        others in the register kernel to N = 16; ``"arrays"`` forces the general tableau
        kernel, ``"lanes"`` the lane kernel (one thread per sphere; on CUDA a
        batch too small to fill the card gives each sphere several,
        :func:`warp_vortex.lanes.split_for`).  Same result to rounding.

    Returns
    -------
    Trajectory
        Ensembles that overlap, go non-finite or (adaptive) exhaust their
        step budget are frozen at their last valid state with a
        :class:`Status` code; an :class:`EnsembleFailureWarning` gives the counts.
    """
    method = tableau(integrator)
    if adaptive and not method.adaptive:
        raise ValueError(f"adaptive = True is invalid for integrator {integrator!r}: it has no error estimate")
    if adaptive is not None and not isinstance(adaptive, (bool, np.bool_)):
        raise ValueError(f"adaptive = {adaptive!r} is invalid: must be True, False or None (the method's default)")
    adaptive = None if adaptive is None else bool(adaptive)
    fixed = method.adaptive and adaptive is False
    controls = [name for name, value in (("rtol", rtol), ("atol", atol), ("h_min", h_min), ("max_steps", max_steps),
                                         ("first_step", first_step)) if value is not None]
    if controls and not (method.adaptive and not fixed):
        raise ValueError(f"{', '.join(controls)} {'is' if len(controls) == 1 else 'are'} only for adaptive steps; "
                         f"integrator {integrator!r} "
                         + ("runs at the fixed step dt here (adaptive = False)" if fixed else "has a fixed step"))
    rtol = 1e-6 if rtol is None else rtol
    atol = 1e-9 if atol is None else atol
    max_steps = 2**31 - 1 if max_steps is None else positive_integer("max_steps", max_steps)
    if h_min is not None:
        h_min = positive_real("h_min", h_min, "the smallest reduced step must be a finite number > 0")
    if kernel_layout not in KERNEL_LAYOUTS:
        raise ValueError(f"kernel_layout = {kernel_layout!r} is invalid: allowed are "
                         + ", ".join(repr(k) for k in KERNEL_LAYOUTS))
    p = np.asarray(initial, dtype=np.float64)
    if p.ndim not in (2, 3) or p.shape[0] == 0:
        raise ValueError(f"initial has shape {p.shape}; expected (E, {scene.n}, 3) with E >= 1, or ({scene.n}, 3)")
    xy = planar(p, scene.n)
    xy = xy[None] if p.ndim == 2 else xy
    frames, dtau = _step_plan(t_end, dt, record_every)
    skipped = first_kept(record_from, dtau * record_every, frames, t_end)
    first_step = np.full(xy.shape[0], dtau) if first_step is None else _first_steps(first_step, xy.shape[0])
    for name, value in (("rtol", rtol), ("atol", atol)):
        positive_real(name, value)
    warn_shortened(dt, dtau, frames, record_every, t_end, method.adaptive and not fixed, stacklevel=3)
    kept = frames + 1 - skipped
    trajectory_bytes = kept * xy.shape[0] * scene.n * 3 * 8
    memory = _physical_memory()
    if memory and trajectory_bytes > memory:
        raise ValueError(f"the trajectory would hold {kept} frames of {xy.shape[0]} ensembles "
                         f"({trajectory_bytes / 2**30:.3g} GiB), more than this machine's {memory / 2**30:.3g} GiB; "
                         f"raise record_every or dt, shorten t_end, or keep only the last frames (record_from)")
    dev = _warp.device(device)
    k = scene_kernels(scene)
    np_dtype = _warp.numpy_dtype(scene.precision)
    e_total, n = xy.shape[:2]
    time_scale = scene.radius  # physical time per unit tau

    threads = host_threads(threads, e_total, dev)
    pair_steps = max(1, n * n) * record_every * max(1, e_total // threads)
    frames_per_launch = int(min(frames, max(1, 2.0e6 // pair_steps), max(1, math.ceil(frames / 100))))
    slices = host_slices(e_total, threads, dev)
    largest = max(s.stop - s.start for s in slices)
    kernel, layout = (None, "arrays") if method.adaptive else _fixed_step_kernel(scene, method, n, kernel_layout,
                                                                                  dev, largest)
    spaces = [_Workspace(k, xy[s], method, frames_per_launch, dev, np_dtype, first_step[s] * time_scale,
                         scratch=layout == "arrays") for s in slices]
    a = wp.array(method.a.astype(np_dtype), dtype=k.scalar, device=dev)
    b = wp.array(method.b.astype(np_dtype), dtype=k.scalar, device=dev)
    args = scene_arguments(scene, k, dev)
    for ws in spaces:
        wp.launch(k.initial_check, dim=ws.q.shape[0],
                  inputs=[ws.q, ws.status, ws.fail_time, ws.min_distance], device=dev)

    dt_phys = k.scalar(dtau * time_scale)
    if method.adaptive:
        from .adaptive import adaptive_kernels

        family = adaptive_kernels(scene.precision, scene.mobility, scene.repulsion_strength > 0.0)
        kernel = family.ros2 if method.family == "rosenbrock" else family.explicit
        b_err = wp.array(method.b_err.astype(np_dtype), dtype=k.scalar, device=dev)
        h_min_phys = k.scalar((1e-10 * dtau if h_min is None else h_min) * time_scale)
        frame_time = k.scalar(dtau * record_every * time_scale)
        control = [k.scalar(rtol), k.scalar(atol), h_min_phys, int(min(max_steps, 2**31 - 1)), int(fixed)]

        def launch(ws, view, steps_done):
            e = ws.q.shape[0]
            wp.launch(kernel, dim=e, device=dev, block_dim=ensemble_block_dim(e, dev), inputs=[
                ws.q, ws.stage_q, ws.force, ws.k, ws.work, ws.mat, ws.piv, a, b, b_err,
                k.scalar(-1.0 / (method.error_order + 1)), frame_time, k.scalar(steps_done * dtau * time_scale),
                ws.step, view, ws.status, ws.fail_time, ws.min_distance, ws.accepted, ws.rejected,
                *control, *args])
    else:
        def launch(ws, view, steps_done):
            _launch_fixed_step(kernel, layout, ws, a, b, dt_phys, record_every,
                               k.scalar(steps_done * dtau * time_scale), view, args, dev)

    out = np.empty((kept, e_total, n, 3))
    if skipped == 0:
        out[0, ..., :2] = xy
    out[..., 2] = 0.0
    bar = _Progress(frames, sys.stderr.isatty() if progress is None else progress)
    start = time.perf_counter()

    def advance(ws: _Workspace, count: int, steps_done: int, wanted: slice) -> np.ndarray:
        view = ws.frames[:count]
        launch(ws, view, steps_done)
        return view[wanted].numpy() if wanted.start < wanted.stop else None

    _preload(kernel, layout, dev, largest)
    done = 0
    with concurrent.futures.ThreadPoolExecutor(max_workers=threads) as pool:
        while done < frames:
            count = min(frames_per_launch, frames - done)
            wanted = slice(min(count, max(0, skipped - 1 - done)), count)  # frames 1 + done + k, k in wanted
            results = pool.map(lambda ws, w=wanted: advance(ws, count, done * record_every, w), spaces)
            for s, chunk in zip(slices, results):
                if chunk is not None:
                    out[1 + done + wanted.start - skipped:1 + done + count - skipped, s, :, :2] = chunk
            done += count
            bar.update(done)
    wall = time.perf_counter() - start

    def gather(name, dtype=None):
        arr = np.concatenate([getattr(ws, name).numpy() for ws in spaces])
        return arr if dtype is None else arr.astype(dtype)

    status = gather("status")
    fail_time = np.where(status != Status.OK, gather("fail_time", np.float64) / time_scale, np.nan)
    if method.adaptive and not fixed:
        steps, rejected = gather("accepted", np.int64), gather("rejected", np.int64)
    else:
        steps = np.where(status == Status.OK, frames * record_every,
                         np.nan_to_num(np.round(fail_time / dtau), nan=0)).astype(np.int64)
        rejected = np.zeros(e_total, dtype=np.int64)
    traj = Trajectory(
        scene=scene,
        t=np.arange(skipped, frames + 1) * (dtau * record_every),
        positions=out,
        status=status,
        fail_time=fail_time,
        min_distance=gather("min_distance", np.float64),
        dt=dtau,
        integrator=method.name + (" (fixed step)" if fixed else ""),
        provenance=provenance(dev, wall_time=wall, steps=int(steps.sum()), threads=threads, kernel_layout=layout,
                              device_bytes_per_ensemble=sum(ws.nbytes for ws in spaces) / e_total,
                              rtol=rtol if method.adaptive and not fixed else None,
                              atol=atol if method.adaptive and not fixed else None),
        steps=steps,
        rejected=rejected,
        next_step=gather("step", np.float64) / time_scale if method.adaptive and not fixed else None,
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
