"""Timing the device work of a stepper: E ensembles in host slices, and calibrated repeated samples.

The benchmark (:mod:`warp_vortex.bench.harness`) and the model-accuracy study time through this module;
its numbers are rates, so nothing here is asserted on in a test.
"""

from __future__ import annotations

import concurrent.futures
import time

import numpy as np
import warp as wp

from ..device import runtime
from ..device.kernels import STATUS_OK
from ..model.scene import Scene, perturbed_clusters
from .stepper import DEFAULT_DT, Stepper, host_slices


class TimedEnsembles:
    """E perturbed regular clusters of ``scene`` on a device, in the slices of
    :func:`~warp_vortex.engine.stepper.host_slices` run by ``threads`` host threads (CPU) or one (GPU).

    Parameters
    ----------
    scene : Scene
    ensembles : int
        E; the clusters are ``perturbed_clusters(scene, E, 0.01, seed=0)``.
    dev : warp.context.Device
    threads : int
        Host threads (CPU).
    layout : str
        The kernel layout request of the RK4 stepper.
    """

    def __init__(self, scene: Scene, ensembles: int, dev, threads: int, layout: str = "auto"):
        self.dev = dev
        self.precision = scene.precision
        self.xy = perturbed_clusters(scene, ensembles, 0.01, seed=0)[..., :2]
        self.slices = host_slices(ensembles, threads, dev)
        self.threads = threads
        largest = max(s.stop - s.start for s in self.slices)
        self.stepper = Stepper(scene, "rk4", dev, layout, largest)
        self.states = [self.stepper.state(self.xy[s], scratch=True) for s in self.slices]
        self.pool = concurrent.futures.ThreadPoolExecutor(max_workers=threads)
        self.stepper.preload(largest)
        runtime.preload(self.stepper.family.velocity, dev)

    @property
    def layout(self) -> str:
        """The kernel layout that runs."""
        return self.stepper.layout

    @property
    def kernel(self):
        """The compiled RK4 kernel."""
        return self.stepper.kernel

    def _each(self, fn) -> None:
        list(self.pool.map(fn, self.states))
        wp.synchronize_device(self.dev)

    def rk4(self, steps: int) -> None:
        """``steps`` RK4 steps of :data:`~warp_vortex.engine.stepper.DEFAULT_DT` in one frame, every ensemble."""
        self._each(lambda state: self.stepper.advance(state, state.frames, DEFAULT_DT, steps, 0))

    def velocity(self) -> None:
        """One velocity evaluation of every ensemble."""
        self._each(self.stepper.velocities)

    def reset(self) -> None:
        """Back to the initial states, every ensemble running (before a sample that must not freeze)."""
        for state, part in zip(self.states, self.slices):
            state.q.assign(self.xy[part].astype(runtime.numpy_dtype(self.precision)))
            state.status.zero_()
        wp.synchronize_device(self.dev)

    def running_fraction(self) -> float:
        """Fraction of the ensembles not frozen by a failed step (a frozen ensemble costs nothing)."""
        status = np.concatenate([state.status.numpy() for state in self.states])
        return float(np.mean(status == STATUS_OK))

    def positions(self) -> np.ndarray:
        """(E, N, 2) positions now, float64."""
        return np.concatenate([state.q.numpy() for state in self.states]).astype(np.float64)


def calibrated_times(fn, repeats: int, target: float = 0.05, reset=None, max_count: int = 10**7):
    """Calibrate a repetition count ``m <= max_count`` so one sample ``fn(m)`` lasts ~``target`` seconds;
    return ``(m, times)``, the ``repeats`` sample times in seconds.

    ``fn(1)`` runs once untimed first, so a compile on the first call (JAX, CuPy, Warp modules) stays
    out of the calibration: it would end the calibration at m = 1 and leave samples of one step, mostly
    call overhead.  ``m`` then grows tenfold until a call lasts a tenth of ``target`` (one call of one
    step is mostly launch overhead and would give short, noisy samples), then scales to ``target``.
    ``reset`` (untimed) runs before each sample: the RK4 samples start from the initial states."""
    if reset is not None:
        reset()
    fn(1)
    m = 1
    while True:
        if reset is not None:
            reset()
        start = time.perf_counter()
        fn(m)
        once = time.perf_counter() - start
        if once >= 0.1 * target or m >= max_count:
            break
        m = min(10 * m, max_count)
    m = max(1, min(max_count, int(m * target / max(once, 1e-9))))
    times = []
    for _ in range(repeats):
        if reset is not None:
            reset()
        start = time.perf_counter()
        fn(m)
        times.append(time.perf_counter() - start)
    return m, times
