"""Register-resident RK4 on the CPU with several ensembles per thread, one in each SIMD lane.

Warp's CPU kernels run one thread's code after the other, so the register kernel of
:mod:`warp_vortex.device.layouts.registers` (one ensemble a thread) computes in scalar instructions.  Here thread t
integrates the :data:`PACK` ensembles ``t P .. t P + P - 1``; every operation of the RK4 step is
written as a loop over those lanes, innermost, so that the compiler's vectoriser turns the P copies
into one SIMD instruction.  Two things it cannot vectorise are kept out of the step: a branch in
the pair mobility (the RPY overlap form is chosen with a select, not an ``if``) and an early exit of
the state check (a failing lane is frozen by selects and its status and failure time are written
at the end).  The loops over spheres, pairs and coordinates are unrolled where their count is at
most the lanes' (:func:`loop_unroll_limit`; the state stays in registers) and run-time loops above
(the state in memory, and code that does not grow with N: any N compiles in seconds).  The
arithmetic of each ensemble is that of :func:`warp_vortex.device.layouts.registers.register_rk4` operation for
operation, so the results are the same bit for bit (tested).  CPU only: on a GPU one thread per
ensemble is the better layout.
"""

import functools

import warp as wp

from .. import physics
from .. import runtime as _warp
from ..kernels import STATUS_NONFINITE, STATUS_OK, STATUS_OVERLAP, kernels
from . import KernelLayout
from .registers import ensemble_functions

PACK = {"float64": 4, "float32": 8}
"""Ensembles per thread: the lanes of a 256-bit (AVX2) register."""
MODELS = ("none", "oseen", "rpy")
"""Mobility models with a packed kernel (those whose pair mobility is a closed form)."""


def loop_unroll_limit(precision: str) -> int:
    """Warp's ``max_unroll`` for the packed kernel: the lanes, :data:`PACK`.  Warp unrolls a loop of constant
    count up to this (the lane loops always, those over spheres and pairs for N <= PACK, over the 2N
    coordinates for 2N <= PACK) and runs a larger one as a run-time loop."""
    return PACK[precision]


def _pair_velocities(f, model: str):
    """``pair_velocities(d, r, inv_r, fi, fj, table)`` of :func:`warp_vortex.device.kernels.kernels` for the
    packed kernel: the same, but for RPY with :func:`warp_vortex.device.physics.rpy_pair_selected` (no branch
    between the far and the overlap form)."""
    if model != "rpy":
        return f.pair_velocities
    scalar, vec2 = f.scalar, f.vec2

    @wp.func
    def rpy_velocities(d: vec2, r: scalar, inv_r: scalar, fi: vec2, fj: vec2, table: wp.array(dtype=scalar)):
        u = inv_r * d
        a, b, unused_as, unused_bs = physics.rpy_pair_selected(r, inv_r, table)
        return a * fj + (b * wp.dot(u, fj)) * u, a * fi + (b * wp.dot(u, fi)) * u

    return rpy_velocities


@functools.cache
def packed_rk4(precision: str, model: str, repulsion: bool, n: int, exponent: int):
    """The packed RK4 kernel for N = ``n``, repulsion exponent ``exponent`` compiled in; the arguments of
    :func:`warp_vortex.device.layouts.registers.register_rk4`, launched over ``ceil(E / PACK[precision])`` threads
    (:func:`launch_dim`)."""
    if model not in MODELS:
        raise ValueError(f"model = {model!r} has no packed kernel; those of {', '.join(MODELS)} have")
    f = ensemble_functions(precision, model, repulsion, n, exponent)
    scalar, vec2, repel, hydro = f.scalar, f.vec2, f.repel, f.hydro
    family = kernels(precision, model, repulsion)
    SceneArguments, physical_time = family.SceneArguments, family.physical_time
    pair_velocities = _pair_velocities(f, model)
    pack = PACK[precision]
    coords = 2 * n
    # plain ``range`` over closure constants, no wp.static (which would force every enclosing loop to unroll)
    lanes = wp.types.matrix(shape=(coords, pack), dtype=scalar)   # coordinate c of lane l at [c, l]
    lane_ints = wp.types.vector(length=pack, dtype=wp.int32)
    lane_scalars = wp.types.vector(length=pack, dtype=scalar)

    @wp.func
    def velocity(q: lanes, ring_radius: lane_scalars, trap_constant: lane_scalars, strength: lane_scalars,
                 exponent: int, table: wp.array(dtype=scalar)):
        """The velocities of the P lanes, each with its ensemble's R, K_r and W."""
        force = lanes()
        for i in range(n):
            for l in range(pack):
                fi = physics.trap_force(vec2(q[2 * i, l], q[2 * i + 1, l]), ring_radius[l], trap_constant[l])
                force[2 * i, l] = fi[0]
                force[2 * i + 1, l] = fi[1]
        if wp.static(repulsion):
            for i in range(n):
                for j in range(n):
                    if j > i:
                        for l in range(pack):
                            fr = repel(vec2(q[2 * i, l] - q[2 * j, l], q[2 * i + 1, l] - q[2 * j + 1, l]),
                                       strength[l], exponent)
                            force[2 * i, l] = force[2 * i, l] + fr[0]
                            force[2 * i + 1, l] = force[2 * i + 1, l] + fr[1]
                            force[2 * j, l] = force[2 * j, l] - fr[0]
                            force[2 * j + 1, l] = force[2 * j + 1, l] - fr[1]
        v = force
        if wp.static(hydro):
            for i in range(n):
                for j in range(n):
                    if j > i:
                        for l in range(pack):
                            d = vec2(q[2 * i, l] - q[2 * j, l], q[2 * i + 1, l] - q[2 * j + 1, l])
                            r, inv_r = physics.separation(d)
                            vi, vj = pair_velocities(d, r, inv_r, vec2(force[2 * i, l], force[2 * i + 1, l]),
                                                     vec2(force[2 * j, l], force[2 * j + 1, l]), table)
                            v[2 * i, l] = v[2 * i, l] + vi[0]
                            v[2 * i + 1, l] = v[2 * i + 1, l] + vi[1]
                            v[2 * j, l] = v[2 * j, l] + vj[0]
                            v[2 * j + 1, l] = v[2 * j + 1, l] + vj[1]
        return v

    @wp.kernel(enable_backward=False, module="unique",
               module_options={"cpu_compiler_flags": _warp.cpu_flags_without_slp_cap(),
                               "max_unroll": loop_unroll_limit(precision)})
    def rk4(
        q_io: wp.array2d(dtype=vec2),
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
        t = wp.tid()
        exponent = scene.exponent
        count = q_io.shape[0]
        q = lanes()
        code = lane_ints()
        closest = lane_scalars()
        fail_step = lane_ints()
        ring_radius = lane_scalars()
        trap_constant = lane_scalars()
        strength = lane_scalars()
        dt = lanes()  # each lane's physical step (and its half and sixth) in every coordinate
        half = lanes()
        sixth = lanes()
        for l in range(pack):
            e = wp.min(t * pack + l, count - 1)  # lanes past the last ensemble repeat it and write nothing
            ring_radius[l] = scene.ring_radius[e]
            trap_constant[l] = scene.trap_constant[e]
            strength[l] = scene.strength[e]
            step = physical_time(dtau, scene, e)
            for c in range(coords):
                dt[c, l] = step
                half[c, l] = step * scalar(0.5)
                sixth[c, l] = step / scalar(6.0)
            for i in range(n):
                p = q_io[e, i]
                q[2 * i, l] = p[0]
                q[2 * i + 1, l] = p[1]
            code[l] = status[e]
            closest[l] = min_distance[e]
            fail_step[l] = -1
        for frame in range(frames.shape[0]):
            for s in range(steps_per_frame):
                k = velocity(q, ring_radius, trap_constant, strength, exponent, table)
                total = k
                k = velocity(q + wp.cw_mul(half, k), ring_radius, trap_constant, strength, exponent, table)
                total = total + scalar(2.0) * k
                k = velocity(q + wp.cw_mul(half, k), ring_radius, trap_constant, strength, exponent, table)
                total = total + scalar(2.0) * k
                k = velocity(q + wp.cw_mul(dt, k), ring_radius, trap_constant, strength, exponent, table)
                trial = q + wp.cw_mul(sixth, total + k)
                # fast.register_rk4's check, as selects, lanes innermost
                bad = lane_ints()
                for c in range(coords):
                    for l in range(pack):
                        bad[l] = bad[l] + wp.where(wp.isfinite(trial[c, l]), 0, 1)
                r2_min = lane_scalars()
                for l in range(pack):
                    r2_min[l] = scalar(1.0e30)
                for i in range(n):
                    for j in range(n):
                        if j > i:
                            for l in range(pack):
                                d = vec2(trial[2 * i, l] - trial[2 * j, l], trial[2 * i + 1, l] - trial[2 * j + 1, l])
                                r2_min[l] = wp.min(r2_min[l], wp.dot(d, d))
                accept = lane_ints()
                for l in range(pack):
                    r_min = wp.sqrt(r2_min[l])
                    verdict = wp.where(bad[l] == 0, wp.where(r_min < scalar(2.0), STATUS_OVERLAP, STATUS_OK),
                                       STATUS_NONFINITE)
                    running = code[l] == STATUS_OK
                    failing = wp.where(running, wp.where(verdict == STATUS_OK, 0, 1), 0)  # no && : it branches
                    accept[l] = wp.where(running, wp.where(verdict == STATUS_OK, 1, 0), 0)
                    fail_step[l] = wp.where(failing == 1, frame * steps_per_frame + s, fail_step[l])
                    code[l] = wp.where(running, verdict, code[l])
                    closest[l] = wp.where(accept[l] == 1, wp.min(closest[l], r_min), closest[l])
                for c in range(coords):
                    for l in range(pack):
                        q[c, l] = wp.where(accept[l] == 1, trial[c, l], q[c, l])
            for l in range(pack):
                e = t * pack + l
                if e < count:
                    for i in range(n):
                        frames[frame, e, i] = vec2(q[2 * i, l], q[2 * i + 1, l])
        for l in range(pack):
            e = t * pack + l
            if e < count:
                for i in range(n):
                    q_io[e, i] = vec2(q[2 * i, l], q[2 * i + 1, l])
                status[e] = code[l]
                min_distance[e] = closest[l]
                if fail_step[l] >= 0:
                    fail_time[e] = physical_time(start_tau, scene, e) + scalar(fail_step[l]) * dt[0, l]

    return rk4


def launch_dim(ensembles: int, precision: str) -> int:
    """Threads of a packed launch over ``ensembles``."""
    return -(-ensembles // PACK[precision])


def build(scene, method, n: int, dev, ensembles: int):
    """:func:`packed_rk4` for ``scene`` (the CPU and the models of :data:`MODELS` only)."""
    if not dev.is_cpu or scene.mobility not in MODELS:
        raise ValueError(f"kernel_layout = 'packed' is invalid for mobility {scene.mobility!r} on {dev}: it runs "
                         f"RK4 on the CPU with the mobility models {', '.join(MODELS)}")
    return packed_rk4(scene.precision, scene.mobility, scene.repulsion_strength > 0.0, n, scene.repulsion_exponent)


def launch(kernel, state, a, b, dtau, steps_per_frame: int, start_tau, frames, args: list, dev) -> None:
    """:data:`PACK` ensembles of ``state`` a thread; the arguments of the register kernel."""
    e = state.q.shape[0]
    wp.launch(kernel, dim=launch_dim(e, state.precision), device=dev, block_dim=_warp.ensemble_block_dim(e, dev),
              inputs=[state.q, dtau, steps_per_frame, start_tau, frames, state.status, state.fail_time,
                      state.min_distance, *args])


LAYOUT = KernelLayout("packed", scratch=False, build=build, launch=launch, preload=_warp.preload)
