"""The memory a run will need, estimated before anything large is allocated, and the refusal of a run that
would not fit.

:func:`memory_estimate` plans a run as :func:`~warp_vortex.engine.simulate.simulate` would (frames, host
slices, frames per launch, the kernel layout's arrays) without running it and adds up its parts: the
starting positions, the kept trajectory, the device workspace, the per-ensemble outcomes, the host
temporaries and the analyses that read the trajectory afterwards.  :func:`require_memory` compares the
estimate with what is free (host: ``MemAvailable`` of ``/proc/meminfo`` and the cgroup's limit; a CUDA
device: its free memory) and raises :class:`InsufficientMemoryError` with a one-line message.  On the CPU
device the workspace is host memory and is counted once, in the host bytes.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence

from ..device import runtime
from ..device import stokesian as stokesian_device
from ..device.layouts.choice import choose
from ..model.mobility import MODELS
from ..model.scene import Scene
from .plan import first_kept, launch_frames, step_plan
from .stepper import host_slices, host_threads
from .tableaus import tableau

GIB = 2**30

POSITION_BYTES = 3 * 8
"""Host bytes of one sphere in one frame: (x, y, z) in float64."""

OUTCOME_BYTES = 96
"""Host bytes per ensemble of the outcomes that ``simulate`` gathers (status, failure time, smallest distance,
step counts, next step, the first steps) with their temporaries."""

ANALYSIS_FACTORS = {
    "mean_frequency": (0.35, 0.5), "limit_cycle": (2.35, 1.6), "characteristic_frequency": (0.0, 3.7),
    "harmonic_ratios": (0.0, 3.3), "cycle_type": (2.45, 1.0), "passings": (0.3, 1.2), "spectrum": (0.0, 1.0),
    "stability": (0.0, 0.0),
}
"""Peak host memory an analysis of :mod:`warp_vortex.analysis` adds, ``(a, b)``: ``a + b / N`` times the kept
trajectory's bytes (T E N 3 float64).  Fitted to the peak resident memory measured on runs of N = 3 (a
limit cycle) and N = 6 (a rotating cluster), E = 192, 11461 frames, with the window over the whole run
and over its last 600 tau (the larger of the two), rounded up: the analyses hold unwrapped angles and
their derivatives, (T, E, N) and (T, E) float64 arrays, several at a time.  An analysis not named here
counts :data:`UNKNOWN_ANALYSIS_FACTOR`."""

UNKNOWN_ANALYSIS_FACTOR = (2.5, 4.0)
"""The ``(a, b)`` of :data:`ANALYSIS_FACTORS` counted for an analysis not named there (above each)."""


class InsufficientMemoryError(ValueError, MemoryError):
    """A run refused before it starts: its estimated memory exceeds what is free.

    A ValueError (the command line shows it as a one-line error) and a MemoryError.
    """


@dataclasses.dataclass(frozen=True)
class MemoryEstimate:
    """The estimated peak memory of a run, in bytes.

    What :func:`memory_estimate` returns; each parameter is kept as the attribute of the same name.

    Parameters
    ----------
    host_bytes : int
        Peak host memory: the largest of the run itself and of the analyses after it.
    device_bytes : int
        Peak memory of a CUDA device (0 on the CPU device, whose arrays are counted in ``host_bytes``).
    parts : dict
        Name -> bytes of each part (``"initial positions"``, ``"trajectory"``, ``"workspace"``,
        ``"outcomes"``, ``"temporaries"``, ``"analyses"``, ``"joined segments"``).
    device : str
        The Warp device the run is planned on.
    ensembles : int
        E.
    frames : int
        The frames kept in the trajectory.
    """

    host_bytes: int
    device_bytes: int
    parts: dict
    device: str
    ensembles: int
    frames: int

    def __str__(self) -> str:
        """Format the peak host (and device) memory in GiB with the parts that make it up.

        Returns
        -------
        str
            One line.
        """
        parts = ", ".join(f"{name} {_gib(value)}" for name, value in self.parts.items() if value)
        device = f" + {_gib(self.device_bytes)} on {self.device}" if self.device_bytes else ""
        return (f"{_gib(self.host_bytes)} host{device} for {self.ensembles} ensembles and {self.frames} kept "
                f"frames ({parts})")

    def per_ensemble(self) -> tuple[float, float]:
        """Divide the estimate by E, which it is linear in to rounding.

        Returns
        -------
        tuple of float
            (host, device) bytes an ensemble adds.
        """
        return self.host_bytes / self.ensembles, self.device_bytes / self.ensembles


def _factor(ab: tuple[float, float], n: int) -> float:
    return ab[0] + ab[1] / n


def _gib(value: float) -> str:
    gib = value / GIB
    return f"{gib:,.0f} GiB" if gib >= 1000 else f"{gib:.3g} GiB"


def _workspace(scene: Scene, method, scratch: bool, ensembles: int, frames_per_launch: int) -> int:
    """Device bytes of one :class:`~warp_vortex.engine.stepper.EnsembleState` of ``ensembles`` ensembles."""
    e, n = ensembles, scene.n
    s = 4 if scene.precision == "float32" else 8
    vec = 2 * s
    columns = n + (stokesian_device.scratch_columns(n) if MODELS[scene.mobility].manybody else 0)
    total = e * n * vec + frames_per_launch * e * n * vec + e * (4 + 2 * s)  # q, frames, status and scalars
    if scratch or method.adaptive:
        total += e * n * vec + e * columns * vec + method.stages * e * n * vec  # stage_q, force, k
    if method.adaptive:
        implicit = method.family == "rosenbrock"
        total += e * n * vec + e * (4 + 4 + s)  # work, accepted, rejected, step
        total += e * (2 * n) ** 2 * s if implicit else s  # mat
        total += e * 2 * n * 4 if implicit else 4  # piv
    return total


def memory_estimate(scene: Scene, ensembles: int, t_end: float, dt: float | None = None, integrator: str = "rk4",
                    record_every: int = 1, record_from: float = 0.0, device: str | None = None,
                    threads: int | None = None, adaptive: bool | None = None, kernel_layout: str = "auto",
                    analyses: Sequence[str] = (), segment_time: float | None = None,
                    frames_per_launch: int | None = None) -> MemoryEstimate:
    """Estimate the peak host and device memory of a run of ``simulate`` and the analyses after it.

    Nothing large is allocated and nothing is compiled: the run is planned as
    :func:`~warp_vortex.engine.simulate.simulate` plans it.  Measured peaks agree to within 30 %
    (``tests/test_memory.py``).

    Parameters
    ----------
    scene : Scene
        The ring (N, the mobility model and the precision size the arrays).
    ensembles : int
        E, the ensembles run together.
    t_end : float
        Reduced end time tau.
    dt : float or None, default None
        The reduced step (None: ``DEFAULT_DT``), as for ``simulate``.
    integrator : str, default "rk4"
        The method.
    record_every : int, default 1
        Steps between frames.
    record_from : float, default 0.0
        Reduced time from which frames are kept.
    device : str or None, default None
        Warp device name (None: ``"cpu"``).
    threads : int or None, default None
        CPU host threads (None: every core).
    adaptive : bool or None, default None
        ``False`` runs an adaptive method at a fixed step.
    kernel_layout : str, default "auto"
        The kernel layout asked for (it decides whether the stage arrays are allocated).
    analyses : sequence of str, default ()
        Analyses run on the trajectory afterwards (names of :data:`ANALYSIS_FACTORS`, e.g.
        ``"mean_frequency"``); they count with the trajectory, after the workspace is freed.
    segment_time : float or None, default None
        The run goes in segments of this reduced time, joined on the host (checkpoints, the extensions of a
        limit-cycle run): a join copies the kept frames once more.
    frames_per_launch : int or None, default None
        Frames one launch records (None: as ``simulate`` plans them for E ensembles of one scene; a
        batch of scenes passes its own, :func:`~warp_vortex.engine.simulate.batch_launch_frames`).

    Returns
    -------
    MemoryEstimate
        Peak host and device bytes with their parts.

    Examples
    --------
    >>> import warp_vortex as wv
    >>> from warp_vortex.engine.memory import memory_estimate
    >>> est = memory_estimate(wv.Scene(3, 10.0, 10.0), 10**6, 20.0, record_every=10)
    >>> est.frames, est.parts["trajectory"] == est.frames * 10**6 * 3 * 3 * 8
    (116, True)
    >>> print(est)  # doctest: +ELLIPSIS
    8.05 GiB host for 1000000 ensembles and 116 kept frames (initial positions 0.0671 GiB, trajectory 7.78 GiB, ...)
    """
    e, n = int(ensembles), scene.n
    method = tableau(integrator)
    frames, dtau = step_plan(t_end, dt, record_every)
    kept = frames + 1 - first_kept(record_from, dtau * record_every, frames, t_end)
    dev = runtime.device(device)
    threads = host_threads(threads, e, dev)
    per_launch = launch_frames(frames, n, record_every, e, threads) if frames_per_launch is None \
        else int(frames_per_launch)
    slices = host_slices(e, threads, dev)
    largest = max(s.stop - s.start for s in slices)
    scratch = method.adaptive or choose(scene, method, n, kernel_layout, dev, largest).scratch
    workspace = sum(_workspace(scene, method, scratch, s.stop - s.start, per_launch) for s in slices)
    itemsize = 4 if scene.precision == "float32" else 8
    temporaries = largest * n * 2 * itemsize + largest * itemsize  # a slice's positions and steps cast for Warp
    if dev.is_cuda:
        temporaries = max(temporaries, per_launch * e * n * 2 * itemsize)  # a launch's frames copied back
    trajectory = kept * e * n * POSITION_BYTES
    parts = {"initial positions": e * n * POSITION_BYTES, "trajectory": trajectory,
             "workspace": workspace, "outcomes": e * OUTCOME_BYTES, "temporaries": temporaries,
             "analyses": int(trajectory * max([_factor(ANALYSIS_FACTORS.get(a, UNKNOWN_ANALYSIS_FACTOR), n)
                                               for a in analyses], default=0.0))}
    if segment_time is not None:
        segment = max(1, round(segment_time / (dtau * record_every)))
        parts["joined segments"] = trajectory + 3 * min(segment, kept) * e * n * POSITION_BYTES
    parts = {name: int(value) for name, value in parts.items()}
    held = parts["initial positions"] + trajectory + parts["outcomes"]
    running = held + parts["temporaries"] + (0 if dev.is_cuda else workspace)
    host = max(running, held + parts["analyses"], held + parts.get("joined segments", 0))
    return MemoryEstimate(host_bytes=int(host), device_bytes=int(workspace if dev.is_cuda else 0), parts=parts,
                          device=str(dev), ensembles=e, frames=kept)


def _cgroup_free() -> int | None:
    """Bytes the process's cgroup (v2) may still take, None where it sets no limit."""
    try:
        with open("/proc/self/cgroup") as f:
            path = next(line.split(":", 2)[2].strip() for line in f if line.startswith("0::"))
        base = os.path.join("/sys/fs/cgroup", path.lstrip("/"))
        with open(os.path.join(base, "memory.max")) as f:
            limit = f.read().strip()
        if limit == "max":
            return None
        with open(os.path.join(base, "memory.current")) as f:
            return max(0, int(limit) - int(f.read()))
    except (OSError, StopIteration, ValueError):
        return None


def available_host_memory() -> int:
    """Bytes of host memory a run may take now: ``MemAvailable`` (Linux), else the physical memory, and at
    most what the cgroup's limit leaves; 0 where unknown."""
    free = 0
    try:
        with open("/proc/meminfo") as f:
            free = next(int(line.split()[1]) * 1024 for line in f if line.startswith("MemAvailable:"))
    except (OSError, StopIteration, ValueError):
        try:
            free = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
        except (AttributeError, ValueError, OSError):
            free = 0
    limit = _cgroup_free()
    return free if limit is None else min(free, limit) if free else limit


def require_memory(estimate: MemoryEstimate, what: str = "the run", allocated: int = 0) -> None:
    """Refuse a run whose estimate exceeds the free host or device memory.

    Parameters
    ----------
    estimate : MemoryEstimate
        From :func:`memory_estimate`.
    what : str, default "the run"
        What is refused, for the message (e.g. ``"point 3 (n=8)"``).
    allocated : int, default 0
        Host bytes of the estimate that are allocated already (the starting positions given to ``simulate``),
        which the free memory no longer holds.

    Raises
    ------
    InsufficientMemoryError
        One line: the estimate, what is free, and how to reduce it.
    """
    host = available_host_memory()
    short = []
    if host and estimate.host_bytes - allocated > host:
        short.append(("host", estimate.host_bytes, host, estimate.per_ensemble()[0]))
    if estimate.device_bytes:
        free = runtime.device(estimate.device).free_memory
        if free and estimate.device_bytes > free:
            short.append((estimate.device, estimate.device_bytes, free, estimate.per_ensemble()[1]))
    if not short:
        return
    need = "; ".join(f"{_gib(bytes_)} of {where} memory where {_gib(free)} is free" for where, bytes_, free, _ in short)
    parts = ", ".join(f"{name} {_gib(value)}" for name, value in estimate.parts.items() if value)
    fit = min(int(free // per) for _, _, free, per in short if per)
    raise InsufficientMemoryError(
        f"{what} would need about {need} ({estimate.ensembles} ensembles, {estimate.frames} kept frames: {parts}); "
        f"reduce it: fewer ensembles (about {max(fit, 0)} fit), fewer kept frames (record_from, a larger "
        "record_every or dt, a shorter t_end; --window-only for cycle), or the ensembles in chunks of several runs")
