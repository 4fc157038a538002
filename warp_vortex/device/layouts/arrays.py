"""The arrays layout: one thread an ensemble, positions, forces and stages in global arrays.

One compiled kernel serves every N and every explicit tableau (the tableau is a kernel argument); it is the
layout every other one is checked against.
"""

import functools

import warp as wp

from .. import runtime
from ..kernels import STATUS_OK, kernels
from . import KernelLayout


@functools.cache
def tableau_kernel(precision: str, model: str, repulsion: bool):
    """The fused explicit Runge-Kutta kernel of one (precision, model, repulsion) choice, driven by a Butcher
    tableau ``(a, b)`` on the device; its stages live in the scratch arrays ``stage_q``, ``force`` and ``k``."""
    f = kernels(precision, model, repulsion)
    scalar, vec2, rk_stages, check_state, physical_time = (f.scalar, f.vec2, f.rk_stages, f.check_state,
                                                             f.physical_time)
    SceneArguments = f.SceneArguments

    @wp.kernel(enable_backward=False, module="unique")
    def explicit_rk(
        q: wp.array2d(dtype=vec2),
        stage_q: wp.array2d(dtype=vec2),
        force: wp.array2d(dtype=vec2),
        k: wp.array3d(dtype=vec2),
        a: wp.array2d(dtype=scalar),
        b: wp.array(dtype=scalar),
        dtau: wp.float64,
        steps_per_frame: int,
        start_tau: wp.float64,
        frames: wp.array3d(dtype=vec2),
        status: wp.array(dtype=wp.int32),
        fail_time: wp.array(dtype=scalar),
        min_distance: wp.array(dtype=scalar),
        scene: SceneArguments,
        table: wp.array(dtype=scalar),
    ):
        """Advance ensemble e by frames.shape[0] * steps_per_frame steps of reduced size dtau (physical
        ``dt = R_e dtau``), the first at reduced time ``start_tau``.

        Writes the state after each ``steps_per_frame`` steps to ``frames``.
        A step whose result overlaps or is not finite is not taken: the
        ensemble keeps its last valid state, its status and the (physical)
        time of the failing step are set, and it stays frozen.
        """
        e = wp.tid()
        ring_radius = scene.ring_radius[e]
        trap_constant = scene.trap_constant[e]
        strength = scene.strength[e]
        exponent = scene.exponent
        dt = physical_time(dtau, scene, e)
        start_time = physical_time(start_tau, scene, e)
        n = q.shape[1]
        stages = b.shape[0]
        for frame in range(frames.shape[0]):
            if status[e] == STATUS_OK:
                for s in range(steps_per_frame):
                    rk_stages(q, stage_q, force, k, a, dt, stages, e, ring_radius, trap_constant, strength,
                              exponent, table)
                    for i in range(n):
                        x = q[e, i]
                        for l in range(stages):
                            x = x + (dt * b[l]) * k[l, e, i]
                        stage_q[e, i] = x
                    code, r_min = check_state(stage_q, e)
                    if code != STATUS_OK:
                        status[e] = code
                        fail_time[e] = start_time + scalar(frame * steps_per_frame + s) * dt
                        break
                    min_distance[e] = wp.min(min_distance[e], r_min)
                    for i in range(n):
                        q[e, i] = stage_q[e, i]
            for i in range(n):
                frames[frame, e, i] = q[e, i]

    return explicit_rk


def build(scene, method, n: int, dev, ensembles: int):
    """:func:`tableau_kernel` of ``scene``'s precision, model and repulsion (any ``method``, any ``n``)."""
    return tableau_kernel(scene.precision, scene.mobility, scene.repulsion_strength > 0.0)


def launch(kernel, state, a, b, dtau, steps_per_frame: int, start_tau, frames, args: list, dev) -> None:
    """One thread an ensemble of ``state``; the stages in its scratch arrays."""
    e = state.q.shape[0]
    wp.launch(kernel, dim=e, device=dev, block_dim=runtime.ensemble_block_dim(e, dev),
              inputs=[state.q, state.stage_q, state.force, state.k, a, b, dtau, steps_per_frame, start_tau, frames,
                      state.status, state.fail_time, state.min_distance, *args])


LAYOUT = KernelLayout("arrays", scratch=True, build=build, launch=launch, preload=runtime.preload)
