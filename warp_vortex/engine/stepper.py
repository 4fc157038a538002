"""The public stepper: the device state of E ensembles and one method that advances it.

A :class:`Stepper` is built for one (scene, method, kernel layout, device); it owns the compiled kernel, the
tableau and the scene's arguments on the device.  An :class:`EnsembleState` holds the device arrays of some
ensembles (positions, outcome, stage scratch and step-size control).  ``simulate``, the benchmark and the
studies all step through these two::

    stepper = Stepper(scene, "rk4", device="cpu", ensembles=len(xy))
    state = stepper.state(xy)
    stepper.check(state)
    stepper.advance(state, state.frames, dt=DEFAULT_DT, steps_per_frame=10, steps_done=0)

Times given to a stepper are reduced (``tau = Omega_1 t``); it converts them to the physical time of the
kernels, ``t = R tau``, the one way every caller did before.
"""

from __future__ import annotations

import math
import numbers
import os
from typing import Any

import numpy as np
import warp as wp
from numpy.typing import ArrayLike

from ..checks import checked
from ..device import runtime
from ..device.binding import scene_arguments, scene_kernels
from ..device.layouts.choice import choose
from ..model.batch import SceneBatch
from ..model.scene import Scene
from .tableaus import Tableau, tableau

DEFAULT_DT = math.pi / 180.0
"""Default reduced step ``dtau``: one degree of a lone sphere's orbit per step (as in the paper)."""


class EnsembleState:
    """Device arrays of E ensembles of N spheres, allocated once per run.

    Parameters
    ----------
    k : object
        The kernel family of the scene (:attr:`Stepper.family`: vector and scalar types, force columns).
    xy : numpy.ndarray
        (E, N, 2) positions in units of ``a``.
    method : Tableau
        The method (its stages and whether it is adaptive size the arrays).
    frames_per_launch : int
        Frames one launch records (the first axis of ``frames``).
    dev : warp.context.Device
        The Warp device of the arrays.
    np_dtype : numpy.dtype
        ``numpy.float64`` or ``numpy.float32``, the scene's precision.
    first_step : float or array_like, default 0.0
        Adaptive: the first trial step in physical time ``t = R tau``, a number or (E,).
    scratch : bool, default True
        Allocate the stage arrays (always for adaptive methods).
    arguments : list or None, default None
        The kernel arguments ``[scene, table]`` of these ensembles (:func:`~warp_vortex.device.binding.scene_arguments`:
        their R, K_r, W per ensemble); :meth:`Stepper.state` passes them.

    Attributes
    ----------
    q : wp.array, (E, N) vec2
        Positions in units of ``a`` (the plane z = 0).
    status, fail_time, min_distance : wp.array, (E,)
        :class:`~warp_vortex.engine.trajectory.Status` codes, physical time of a failed step, smallest
        centre distance reached (units ``a``).
    frames : wp.array, (F, E, N) vec2
        The frames one launch records.
    stage_q, force, k : wp.array or None
        The stage arrays of the arrays layout and the adaptive kernels (12 N scalars per ensemble for RK4,
        plus a many-body model's solver scratch); None for the register, packed and lane kernels, which keep
        their stages on chip.
    step, accepted, rejected, work, mat, piv : wp.array
        Adaptive methods only: the next trial step (physical time), step counts and the Rosenbrock solver's
        scratch.
    arguments : list or None
        The kernel arguments of these ensembles.
    time_scale : numpy.ndarray or None
        (E,) physical time per reduced time (each ensemble's R), with ``arguments``.

    See Also
    --------
    Stepper.state : Builds a state for a stepper.
    """

    def __init__(self, k: Any, xy: np.ndarray, method: Tableau, frames_per_launch: int,
                 dev: wp.context.Device, np_dtype: np.dtype | type, first_step: float | ArrayLike = 0.0,
                 scratch: bool = True, arguments: list | None = None):
        e, n = xy.shape[:2]
        self.arguments = arguments
        self.time_scale = None if arguments is None else arguments[0].time_scale.numpy()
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
    def ensembles(self) -> int:
        """E, the ensembles of this state."""
        return self.q.shape[0]

    @property
    def nbytes(self) -> int:
        """Device bytes of every array of this state (all of them per ensemble: linear in E)."""
        return sum(a.capacity for a in vars(self).values() if isinstance(a, wp.array))


class Stepper:
    """Advance ensembles of one scene with one method and kernel layout on one device.

    Parameters
    ----------
    scene : Scene or SceneBatch
        The ring: its precision, mobility model and repulsion pick the kernels.  A
        :class:`~warp_vortex.model.batch.SceneBatch`: several rings that share those, their ensembles in the
        batch's order (a state takes its part of them, :meth:`state`).
    integrator : str or Tableau, default "rk4"
        A method of :data:`warp_vortex.engine.tableaus.TABLEAUS`.
    device : str or None, default None
        Warp device name (None: ``"cpu"``).
    kernel_layout : str, default "auto"
        A fixed-step method's layout request (:func:`warp_vortex.device.layouts.choice.choose`); adaptive
        methods run in their own kernels.
    ensembles : int, default 1
        The most ensembles one state will hold (picks the layout and the lanes' split; ``simulate`` passes a
        batch the number of its scenes run alone, so that each runs in the kernel it would run in alone).
    fixed : bool, default False
        Run an adaptive method at a fixed step (no error control).
    rtol : float, default 1e-6
        Adaptive only: the relative tolerance of the local error.
    atol : float, default 1e-9
        Adaptive only: the absolute tolerance of the local error, units ``a``.
    h_min : float or None, default None
        Adaptive only: smallest reduced step before ``STEP_TOO_SMALL`` (None: ``1e-10 dt``).
    max_steps : int, default 2**31 - 1
        Adaptive only: attempted steps per ensemble before ``MAX_STEPS``.

    Attributes
    ----------
    method : Tableau
    layout : str
        The kernel layout that runs (``"arrays"`` for the adaptive kernels).
    dev : warp.context.Device
    family : namespace
        The kernels of the scene's precision, model and repulsion (:func:`warp_vortex.device.kernels.kernels`).

    Examples
    --------
    Two ensembles, one frame of 10 RK4 steps of one degree each:

    >>> from warp_vortex import Scene, perturbed_clusters
    >>> from warp_vortex.engine.stepper import DEFAULT_DT, Stepper
    >>> scene = Scene(3, 10.0, 10.0)
    >>> xy = perturbed_clusters(scene, 2, 0.01, seed=0)[..., :2]
    >>> stepper = Stepper(scene, "rk4", ensembles=2)
    >>> stepper.layout
    'packed'
    >>> state = stepper.state(xy)
    >>> stepper.check(state); stepper.advance(state, state.frames, DEFAULT_DT, 10, 0)
    >>> state.frames.numpy().shape, state.status.numpy().tolist()
    ((1, 2, 3, 2), [0, 0])
    """

    def __init__(self, scene: Scene | SceneBatch, integrator: str | Tableau = "rk4", device: str | None = None,
                 kernel_layout: str = "auto",
                 ensembles: int = 1, fixed: bool = False, rtol: float = 1e-6, atol: float = 1e-9,
                 h_min: float | None = None, max_steps: int = 2**31 - 1):
        self.batch = scene if isinstance(scene, SceneBatch) else None
        scene = scene.template if self.batch is not None else scene
        self.scene = scene
        self.method = integrator if isinstance(integrator, Tableau) else tableau(integrator)
        self.dev = runtime.device(device)
        self.family = scene_kernels(scene)
        self.fixed = bool(fixed)
        self.rtol, self.atol, self.h_min, self.max_steps = rtol, atol, h_min, max_steps
        k = self.family
        self.np_dtype = runtime.numpy_dtype(scene.precision)
        if self.method.adaptive:
            from ..device.adaptive import adaptive_kernels

            kernels = adaptive_kernels(scene.precision, scene.mobility, scene.repulsion_strength > 0.0)
            self.kernel = kernels.ros2 if self.method.family == "rosenbrock" else kernels.explicit
            self._layout = None
            self.layout = "arrays"
        else:
            self._layout = choose(scene, self.method, scene.n, kernel_layout, self.dev, ensembles)
            self.kernel = self._layout.build(scene, self.method, scene.n, self.dev, ensembles)
            self.layout = self._layout.name
        self.a = wp.array(self.method.a.astype(self.np_dtype), dtype=k.scalar, device=self.dev)
        self.b = wp.array(self.method.b.astype(self.np_dtype), dtype=k.scalar, device=self.dev)
        self.b_err = (wp.array(self.method.b_err.astype(self.np_dtype), dtype=k.scalar, device=self.dev)
                      if self.method.adaptive else None)

    @property
    def scratch(self) -> bool:
        """Whether states need the stage arrays (the arrays layout and the adaptive kernels)."""
        return self._layout is None or self._layout.scratch

    def state(self, xy: np.ndarray, frames_per_launch: int = 1, first_step: float | ArrayLike | None = None,
              scratch: bool | None = None, part: slice | None = None) -> EnsembleState:
        """Allocate a new device state of ensembles.

        Parameters
        ----------
        xy : numpy.ndarray
            (E, N, 2) positions in units of ``a`` (the plane z = 0), E at most the stepper's ``ensembles``.
        frames_per_launch : int, default 1
            Frames one :meth:`advance` records.
        first_step : float, array_like or None, default None
            Adaptive: the first reduced trial step, a number or (E,).
        scratch : bool or None, default None
            Allocate the stage arrays (None: where the kernel needs them; True also for :meth:`velocities`).
        part : slice or None, default None
            A batch's ensembles that ``xy`` holds (None: all of them); ignored for a single scene.

        Returns
        -------
        EnsembleState
            The arrays on the stepper's device.
        """
        if self.batch is not None:
            arguments = scene_arguments(self.batch, self.family, self.dev, part=slice(None) if part is None else part)
        else:
            arguments = scene_arguments(self.scene, self.family, self.dev, len(xy))
        if arguments[0].time_scale.shape[0] != len(xy):
            raise ValueError(f"xy has {len(xy)} ensembles, the part of the batch {arguments[0].time_scale.shape[0]}")
        first = 0.0 if first_step is None else np.asarray(first_step) * arguments[0].time_scale.numpy()
        return EnsembleState(self.family, xy, self.method, frames_per_launch, self.dev, self.np_dtype, first,
                             scratch=self.scratch if scratch is None else scratch, arguments=arguments)

    def check(self, state: EnsembleState) -> None:
        """Flag the ensembles that start overlapping or non-finite, and set their smallest distance.

        Parameters
        ----------
        state : EnsembleState
            A fresh state of this stepper (its ``status`` and ``min_distance`` are written).
        """
        wp.launch(self.family.initial_check, dim=state.ensembles,
                  inputs=[state.q, state.status, state.fail_time, state.min_distance], device=self.dev)

    def preload(self, ensembles: int) -> None:
        """Compile or load the kernel before host threads launch it.

        Parameters
        ----------
        ensembles : int
            Ensembles a launch takes (sets the block size).
        """
        (runtime.preload if self._layout is None else self._layout.preload)(self.kernel, self.dev, ensembles)

    def advance(self, state: EnsembleState, frames: wp.array, dt: float, steps_per_frame: int,
                steps_done: int) -> None:
        """Advance ``state`` by ``frames.shape[0]`` frames of ``steps_per_frame`` steps, writing each frame.

        Parameters
        ----------
        state : EnsembleState
            The ensembles, advanced in place (failed ones are frozen with their status).
        frames : wp.array
            (F, E, N) vec2: where the frames go (``state.frames`` or a view of its first F), units ``a``.
        dt : float
            Reduced step ``dtau`` (adaptive: the frame interval is ``steps_per_frame * dt``).
        steps_per_frame : int
            Steps (adaptive: reduced time ``steps_per_frame * dt``) between two frames.
        steps_done : int
            Steps (adaptive: frame intervals times ``steps_per_frame``) before this launch, for the time
            stamps of failures.
        """
        k, dev = self.family, self.dev
        start = float(steps_done * dt)  # reduced times: each ensemble's kernel thread scales them by its R
        if self.method.adaptive:
            m = self.method
            h_min = float(1e-10 * dt if self.h_min is None else self.h_min)
            frame_time = float(dt * steps_per_frame)
            e = state.ensembles
            wp.launch(self.kernel, dim=e, device=dev, block_dim=runtime.ensemble_block_dim(e, dev), inputs=[
                state.q, state.stage_q, state.force, state.k, state.work, state.mat, state.piv, self.a, self.b,
                self.b_err, k.scalar(m.gamma), k.scalar(-1.0 / (m.error_order + 1)), frame_time, start,
                state.step, frames, state.status, state.fail_time, state.min_distance, state.accepted,
                state.rejected, k.scalar(self.rtol), k.scalar(self.atol), h_min,
                int(min(self.max_steps, 2**31 - 1)), int(self.fixed), *state.arguments])
        else:
            self._layout.launch(self.kernel, state, self.a, self.b, float(dt), steps_per_frame, start, frames,
                                state.arguments, dev)

    def velocities(self, state: EnsembleState) -> None:
        """Evaluate the velocities of every ensemble once, into ``state.k[0]``.

        Physical velocities, units ``mu_t F_phi``, (E, N) vec2.

        Parameters
        ----------
        state : EnsembleState
            A state with stage arrays (``self.state(xy, scratch=True)``).
        """
        wp.launch(self.family.velocity, dim=state.ensembles, device=self.dev,
                  inputs=[state.q, state.force, state.k, *state.arguments])


def _slices(count: int, parts: int) -> list[slice]:
    """``count`` ensembles split into at most ``parts`` contiguous, non-empty slices."""
    bounds = np.linspace(0, count, parts + 1).astype(int)
    return [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]


SLICES_PER_HOST_THREAD = 4
"""CPU: ensembles are cut into this many slices per host thread, which take the slices from a queue, so a
core that runs slower than the others (a shared machine) finishes fewer slices instead of holding up the
rest (one slice per thread gave 1.71-1.87x on 2 cores where two one-thread processes together reach
1.91-2.26x, ``benchmarks/cpu_processes.py``)."""


def host_threads(threads: int | None, ensembles: int, dev: wp.context.Device) -> int:
    """Count the host threads that run ``ensembles`` ensembles on ``dev``.

    Parameters
    ----------
    threads : int or None
        On the CPU, the threads asked for (None: every core); refused unless an integer ``>= 1``.
    ensembles : int
        The ensembles to run.
    dev : warp.context.Device
        The Warp device.

    Returns
    -------
    int
        On the CPU ``threads``, at most one an ensemble; one on CUDA.
    """
    if threads is not None:
        checked("threads", threads, numbers.Integral, lambda v: v >= 1,
                "host threads must be an integer >= 1 (None: all cores)")
    return max(1, min(threads or os.cpu_count() or 1, ensembles)) if dev.is_cpu else 1


def host_slices(count: int, threads: int, dev: wp.context.Device) -> list[slice]:
    """Cut ``count`` ensembles into the state slices that ``threads`` host threads run on ``dev``.

    Parameters
    ----------
    count : int
        The ensembles.
    threads : int
        Host threads (:func:`host_threads`).
    dev : warp.context.Device
        The Warp device.

    Returns
    -------
    list of slice
        Contiguous, non-empty slices: :data:`SLICES_PER_HOST_THREAD` per thread on the CPU (at most
        ``count``), one on CUDA.
    """
    return _slices(count, threads * SLICES_PER_HOST_THREAD if dev.is_cpu else 1)
