"""The arrays layout: one thread an ensemble, positions, forces and stages in global arrays.

One compiled kernel (``explicit_rk`` of :func:`warp_vortex.device.kernels.kernels`) serves every N and
every explicit tableau; it is the layout every other one is checked against.
"""

import warp as wp

from ..evaluate import scene_kernels
from .. import runtime
from . import KernelLayout


def build(scene, method, n: int, dev, ensembles: int):
    """The tableau kernel of ``scene``'s precision, model and repulsion (any ``method``, any ``n``)."""
    return scene_kernels(scene).explicit_rk


def launch(kernel, state, a, b, dt, steps_per_frame: int, start_time, frames, args: list, dev) -> None:
    """One thread an ensemble of ``state``; the stages in its scratch arrays."""
    e = state.q.shape[0]
    wp.launch(kernel, dim=e, device=dev, block_dim=runtime.ensemble_block_dim(e, dev),
              inputs=[state.q, state.stage_q, state.force, state.k, a, b, dt, steps_per_frame, start_time, frames,
                      state.status, state.fail_time, state.min_distance, *args])


def preload(kernel, dev, ensembles: int) -> None:
    """Compile or load the kernel's module for launches of ``ensembles`` threads."""
    wp.load_module(kernel.module, device=dev, block_dim=runtime.ensemble_block_dim(ensembles, dev))


LAYOUT = KernelLayout("arrays", scratch=True, build=build, launch=launch, preload=preload)
