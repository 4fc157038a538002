"""The simulation driver: E ensembles integrated on the device, sampled frames back on the host."""

from __future__ import annotations

import concurrent.futures
import time
import warnings

import numpy as np
import warp as wp
from numpy.typing import ArrayLike

from ..checks import positive_integer, positive_real
from ..device import runtime
from ..device.binding import planar
from ..model.batch import SceneBatch, as_batch
from ..model.scene import Scene
from ..provenance import provenance
from .memory import memory_estimate, require_memory
from .plan import first_kept, launch_frames, step_plan
from .progress import Progress
from .stepper import DEFAULT_DT, Stepper, host_slices, host_threads
from .tableaus import tableau
from .trajectory import EnsembleFailureWarning, Status, Trajectory

KERNEL_LAYOUTS = ("auto", "arrays", "lanes")
"""Values of ``simulate(kernel_layout=...)``."""


SHORTENED_STEP_WARNING = 0.1
"""``simulate`` warns when whole frames shorten the step (or an adaptive method's frame interval) by more
than this fraction."""


def warn_shortened(dt, dtau: float, frames: int, record_every: int, t_end: float, adaptive: bool,
                   stacklevel: int = 2) -> None:
    """Warn where :func:`step_plan` shortened the asked ``dt`` (None: the default) to ``dtau`` by more than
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


def batch_launch_frames(batch: SceneBatch, frames: int, record_every: int, threads: int | None,
                        dev: wp.context.Device) -> int:
    """Count the frames one launch of a batch records.

    The fewest that any of its scenes would launch alone (:func:`launch_frames` of its count of ensembles),
    so that a batch of scenes with equal counts (a sweep's points) launches as each of them alone: the
    failure times, counted from a launch's start, are the same bit for bit.

    Parameters
    ----------
    batch : SceneBatch
        The scenes and their counts of ensembles (a single scene: the batch of one).
    frames : int
        Frames of the run after the first (:func:`step_plan`).
    record_every : int
        Steps between frames.
    threads : int or None
        CPU host threads asked for (None: every core).
    dev : warp.context.Device
        The Warp device.

    Returns
    -------
    int
        Frames a launch records, at least one.
    """
    n = batch.template.n
    return min(launch_frames(frames, n, record_every, c, host_threads(threads, c, dev)) for c in set(batch.counts))


def simulate(
    scene: Scene | SceneBatch,
    initial: ArrayLike,
    t_end: float,
    dt: float | None = None,
    integrator: str = "rk4",
    record_every: int = 1,
    device: str | None = None,
    threads: int | None = None,
    progress: bool | str | None = None,
    rtol: float | None = None,
    atol: float | None = None,
    h_min: float | None = None,
    max_steps: int | None = None,
    adaptive: bool | None = None,
    kernel_layout: str = "auto",
    first_step: float | ArrayLike | None = None,
    record_from: float = 0.0,
) -> Trajectory:
    """Integrate E independent ensembles of ``scene`` from ``initial`` to ``t_end``.

    Parameters
    ----------
    scene : Scene or SceneBatch
        The ring: N spheres, ``R / a``, ``K``, the mobility model and the precision.  A
        :class:`~warp_vortex.model.batch.SceneBatch` runs several rings that share N, the model, the
        precision and the repulsion exponent in one launch, ``counts[i]`` ensembles of ``scenes[i]``
        after each other; :meth:`Trajectory.split` gives each ring's trajectory, bit for bit the one of a
        run of that ring alone (on the CPU; on CUDA where the kernel layout is the same).
    initial : array_like
        (E, N, 3) or (N, 3) starting positions in units of ``a``, z = 0 (a batch: E = ``batch.ensembles``,
        each scene's ensembles in the batch's order).
    t_end : float
        Reduced end time ``tau = Omega_1 t``.
    dt : float or None, default None
        Reduced step ``dtau``; None: :data:`DEFAULT_DT` (one degree of orbit).
        It is shortened slightly where needed so that a whole number of
        records of ``record_every`` steps ends exactly at ``t_end``.  For
        adaptive methods ``dt`` is the first trial step and frames are
        recorded every ``record_every * dt``.
    integrator : str, default "rk4"
        A method of :mod:`warp_vortex.engine.tableaus`: fixed-step
        ``"euler"``, ``"rk4"``; adaptive ``"rk23"``, ``"rk45"``, ``"ros2"``.  The default is the paper's
        fixed-step RK4: the cheapest for rings that stay apart and the same steps on every device.  Near
        contact (the drafting limit cycle, gaps ~1e-4 a) a fixed step of one degree can step spheres into
        each other; use ``"rk45"`` there, as ``warp-vortex cycle`` does (the failure warning says so).
    record_every : int, default 1
        Steps between recorded frames; frame 0 is ``initial``.
    device : str or None, default None
        Warp device name, ``"cpu"`` (None) or ``"cuda:0"``.
    threads : int or None, default None
        On the CPU, ensembles are split over this many host threads
        (None: the number of cores); ignored on CUDA devices.
    progress : bool, "always" or None, default None
        A progress bar (tqdm) where someone watches: stderr is a terminal or the code runs in Jupyter (True
        or None); False: none; ``"always"``: also into a file (:mod:`warp_vortex.engine.progress`).
    rtol : float or None, default None
        Adaptive methods only: relative tolerance of the local error (None: 1e-6).
    atol : float or None, default None
        Adaptive methods only: absolute tolerance of the local error, units ``a`` (None: 1e-9).
    h_min : float or None, default None
        Adaptive only: smallest reduced step before the ensemble fails
        with ``STEP_TOO_SMALL`` (None: ``1e-10 * dt``).
    max_steps : int or None, default None
        Adaptive only: attempted steps per ensemble before ``MAX_STEPS``
        (None: 2^31 - 1).
    adaptive : bool or None, default None
        ``False`` runs an adaptive method (``rk23``, ``rk45``, ``ros2``)
        at the fixed step ``dt`` instead; None: adaptive where the method
        has an error estimate.
    kernel_layout : {"auto", "arrays", "lanes"}, default "auto"
        ``"auto"`` runs RK4 with a pairwise model
        in the lane-parallel kernel of :mod:`warp_vortex.device.layouts.lanes` on CUDA
        where it is faster (:func:`lanes_preferred`: N > 8, or E <= 1e4 with
        3 <= N <= 8 in float64 and N = 8 in float32), else with N <= 16 in the register-resident
        kernel of :mod:`warp_vortex.device.layouts.registers`; on the CPU the models none, oseen and rpy
        (:func:`cpu_packed_preferred`) run at every N in the packed kernel, several ensembles a thread
        in SIMD lanes (:mod:`warp_vortex.device.layouts.packed`, the register kernel's results bit for bit), the
        others in the register kernel to N = 16; ``"arrays"`` forces the general tableau
        kernel, ``"lanes"`` the lane kernel (one thread per sphere; on CUDA a
        batch too small to fill the card gives each sphere several,
        :func:`warp_vortex.device.layouts.lanes.split_for`).  Same result to rounding.
    first_step : float, array_like or None, default None
        Adaptive only: the first trial step, reduced, a number or (E,) per ensemble (None: ``dt``);
        ``traj.next_step`` of a run that ended at ``initial`` continues it step for step.  This and
        ``rtol``, ``atol``, ``h_min``, ``max_steps`` are refused for a fixed step (``"euler"``, ``"rk4"``,
        or ``adaptive=False``), which would ignore them.
    record_from : float, default 0.0
        Reduced time from which frames are kept (0: all).  The trajectory starts at the
        last frame at or before it (:func:`first_kept`), so a window that begins at ``record_from`` is
        whole; the earlier frames are computed but never copied to the host.  For long transients of
        many ensembles, whose frames would not fit in memory.

    Returns
    -------
    Trajectory
        The frames (T, E, N, 3) at the reduced times (T,).  Ensembles that overlap, go non-finite or
        (adaptive) exhaust their step budget are frozen at their last valid state with a
        :class:`Status` code; an :class:`EnsembleFailureWarning` gives the counts.

    Examples
    --------
    Two perturbed three-sphere clusters, adaptive Dormand-Prince to tau = 20, a frame every tau:

    >>> import warp_vortex as wv
    >>> scene = wv.Scene(3, 10.0, 10.0)
    >>> x0 = wv.perturbed_clusters(scene, 2, 0.01, seed=0)
    >>> traj = wv.simulate(scene, x0, 20.0, dt=0.05, integrator="rk45", record_every=20)
    >>> traj
    Trajectory(scene=Scene(n=3, R/a=10, K=10, rpy, float64), ensembles=2, frames=21, tau 0..20, rk45, 2 OK)
    >>> traj.t[:3].tolist(), traj.positions.shape
    ([0.0, 1.0, 2.0], (21, 2, 3, 3))
    """
    method = tableau(integrator)
    if adaptive and not method.adaptive:
        raise ValueError(f"adaptive = True is invalid for integrator {integrator!r}: it has no error estimate")
    if adaptive is not None and not isinstance(adaptive, (bool, np.bool_)):
        raise ValueError(f"adaptive = {adaptive!r} is invalid: must be True, False or None (the method's default)")
    adaptive = None if adaptive is None else bool(adaptive)
    fixed = method.adaptive and adaptive is False
    controlled = method.adaptive and not fixed  # an adaptive method with its error control
    controls = [name for name, value in (("rtol", rtol), ("atol", atol), ("h_min", h_min), ("max_steps", max_steps),
                                         ("first_step", first_step)) if value is not None]
    if controls and not controlled:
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
    given = scene
    template = scene.template if isinstance(scene, SceneBatch) else scene
    p = np.asarray(initial, dtype=np.float64)
    if p.ndim not in (2, 3) or p.shape[0] == 0:
        raise ValueError(f"initial has shape {p.shape}; expected (E, {template.n}, 3) with E >= 1, "
                         f"or ({template.n}, 3)")
    batch = as_batch(scene, p.shape[0] if p.ndim == 3 else 1)
    scene = template
    frames, dtau = step_plan(t_end, dt, record_every)
    skipped = first_kept(record_from, dtau * record_every, frames, t_end)
    for name, value in (("rtol", rtol), ("atol", atol)):
        positive_real(name, value)
    dev = runtime.device(device)
    frames_per_launch = batch_launch_frames(batch, frames, record_every, threads, dev)
    estimate = memory_estimate(scene, p.shape[0] if p.ndim == 3 else 1, t_end, dt, integrator, record_every,
                               record_from, device, threads, adaptive, kernel_layout,
                               frames_per_launch=frames_per_launch)
    require_memory(estimate, "simulate", allocated=estimate.parts["initial positions"])
    xy = planar(p, scene.n)
    xy = xy[None] if p.ndim == 2 else xy
    first_step = np.full(xy.shape[0], dtau) if first_step is None else _first_steps(first_step, xy.shape[0])
    warn_shortened(dt, dtau, frames, record_every, t_end, controlled, stacklevel=3)
    kept = frames + 1 - skipped
    e_total, n = xy.shape[:2]
    given_threads = threads
    threads = host_threads(threads, e_total, dev)
    slices = host_slices(e_total, threads, dev)
    largest = max(s.stop - s.start for s in slices)
    # the layout (and the lanes' split) of the scenes run alone: on CUDA it depends on E, and another kernel
    # would give other roundings; for one scene this is ``largest``
    alone = min(max(s.stop - s.start for s in host_slices(c, host_threads(given_threads, c, dev), dev))
                for c in set(batch.counts))
    stepper = Stepper(batch, method, dev, kernel_layout, alone, fixed=fixed, rtol=rtol, atol=atol, h_min=h_min,
                      max_steps=max_steps)
    spaces = [stepper.state(xy[s], frames_per_launch, first_step[s], part=s) for s in slices]
    for ws in spaces:
        stepper.check(ws)

    out = np.empty((kept, e_total, n, 3))
    if skipped == 0:
        out[0, ..., :2] = xy
    out[..., 2] = 0.0
    bar = Progress(frames, progress, "frames")
    start = time.perf_counter()

    def advance(ws, count: int, steps_done: int, wanted: slice) -> np.ndarray:
        view = ws.frames[:count]
        stepper.advance(ws, view, dtau, record_every, steps_done)
        return view[wanted].numpy() if wanted.start < wanted.stop else None

    stepper.preload(largest)
    bar.restart()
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
            bar.update_to(done)
    bar.close()
    wall = time.perf_counter() - start

    def gather(name, dtype=None):
        arr = np.concatenate([np.asarray(a if isinstance(a := getattr(ws, name), np.ndarray) else a.numpy())
                              for ws in spaces])
        return arr if dtype is None else arr.astype(dtype)

    status = gather("status")
    time_scale = gather("time_scale")  # each ensemble's R: physical time per reduced time
    fail_time = np.where(status != Status.OK, gather("fail_time", np.float64) / time_scale, np.nan)
    if controlled:
        steps, rejected = gather("accepted", np.int64), gather("rejected", np.int64)
    else:
        steps = np.where(status == Status.OK, frames * record_every,
                         np.nan_to_num(np.round(fail_time / dtau), nan=0)).astype(np.int64)
        rejected = np.zeros(e_total, dtype=np.int64)
    traj = Trajectory(
        scene=given,
        t=np.arange(skipped, frames + 1) * (dtau * record_every),
        positions=out,
        status=status,
        fail_time=fail_time,
        min_distance=gather("min_distance", np.float64),
        dt=dtau,
        integrator=method.name + (" (fixed step)" if fixed else ""),
        provenance=provenance(dev, wall_time=wall, steps=int(steps.sum()), threads=threads,
                              kernel_layout=stepper.layout,
                              device_bytes_per_ensemble=sum(ws.nbytes for ws in spaces) / e_total,
                              rtol=rtol if controlled else None, atol=atol if controlled else None),
        steps=steps,
        rejected=rejected,
        next_step=gather("step", np.float64) / time_scale if controlled else None,
    )
    failed = traj.failures()
    if failed:
        summary = ", ".join(f"{count} {name}" for name, count in failed.items())
        warnings.warn(f"{sum(failed.values())} of {e_total} ensembles failed and were frozen: {summary}"
                      + _remedy(traj, controlled, dtau, rtol), EnsembleFailureWarning,
                      stacklevel=2)
    return traj


def _remedy(traj: Trajectory, controlled: bool, dtau: float, rtol: float | None) -> str:
    """What would have kept the failed ensembles of ``traj`` running, as the end of the failure warning."""
    failed = traj.status != Status.OK
    at_start = failed & (traj.fail_time == 0.0) & np.isin(traj.status, (Status.OVERLAP, Status.NONFINITE))
    if not (failed & ~at_start).any():
        return " at tau = 0 (starting positions overlap)"
    codes = set(traj.status[failed & ~at_start].tolist())
    if codes & {int(Status.OVERLAP), int(Status.NONFINITE)}:
        if controlled:
            return (f"; the spheres came into contact: a tighter rtol than {rtol:g} (or integrator='ros2') "
                    "resolves the contact")
        return (f"; a fixed step of {dtau:.4g} tau stepped spheres into each other near contact: "
                "integrator='rk45' (adaptive, as `warp-vortex cycle` runs) resolves the contact")
    if int(Status.STEP_TOO_SMALL) in codes:
        return "; the stiff contact forced steps below h_min: integrator='ros2' (implicit) takes larger ones"
    if int(Status.MAX_STEPS) in codes:
        return "; raise max_steps, or run in segments (simulate_in_segments)"
    return ""
