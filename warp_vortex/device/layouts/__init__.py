"""Kernel layouts: where the state of an ensemble lives while a fused fixed-step kernel advances it.

Every layout module defines one :class:`KernelLayout`: how it builds its kernel for a scene, a method and N,
how it launches that kernel on the arrays of an ensemble state, and how it compiles it ahead of the host
threads.  :func:`warp_vortex.device.layouts.choice.choose` is the one place that picks a layout
(``"auto"``) from the recorded measurements.

* ``arrays`` (:mod:`.arrays`): positions, forces and stages in global arrays; any N, any tableau.
* ``registers`` (:mod:`.registers`): RK4 with one ensemble in one thread's registers, N <= 16.
* ``packed`` (:mod:`.packed`): the register kernel with several ensembles a CPU thread, one a SIMD lane.
* ``lanes`` (:mod:`.lanes`): RK4 with one thread (or several) a sphere, exchanging through the warp.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any


@dataclasses.dataclass(frozen=True)
class KernelLayout:
    """How one layout builds, compiles and launches a fused fixed-step kernel.

    Each layout module's ``LAYOUT``; each parameter is kept as the attribute of the same name.

    Parameters
    ----------
    name : str
        The value of ``simulate(kernel_layout=...)`` or of a bench's ``--layout``.
    scratch : bool
        Whether the kernel needs the stage arrays ``stage_q``, ``force`` and ``k`` of the ensemble state.
    build : callable
        ``build(scene, method, n, dev, ensembles) -> kernel``: the kernel advancing ``n`` spheres of
        ``scene`` with the tableau ``method`` on ``dev`` in launches of ``ensembles`` ensembles.
    launch : callable
        ``launch(kernel, state, a, b, dtau, steps_per_frame, start_tau, frames, args, dev)``: advance the
        ensembles of ``state`` by ``frames.shape[0] * steps_per_frame`` steps of the reduced step ``dtau``
        (float; each ensemble steps by its physical ``R dtau``), the first at the reduced time ``start_tau``,
        writing each frame; ``a``, ``b`` are the tableau on the device, ``args`` the kernel arguments of the
        state's ensembles (``state.arguments``: R, K_r, W per ensemble).
    preload : callable
        ``preload(kernel, dev, ensembles)``: compile or load the kernel before host threads launch it.
    """

    name: str
    scratch: bool
    build: Callable[..., Any]
    launch: Callable[..., None]
    preload: Callable[..., None]
