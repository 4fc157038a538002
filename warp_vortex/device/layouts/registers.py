"""Register-resident RK4 for small N: the whole ensemble state lives in one thread's registers.

The general kernel (:mod:`warp_vortex.device.kernels`) keeps positions, forces and
stages in global arrays so that one compiled kernel serves any N and any
tableau.  For the common case -- classical RK4 and N <= :data:`MAX_N` -- this
module compiles one kernel per N in which the state of an ensemble is a
vector of 2N scalars, the pair loops are unrolled, and global memory is
touched only to load the state once per launch and to write recorded frames.
Same physics, same status semantics, same result to rounding.
"""

import functools
import types

import warp as wp

from .. import physics
from .. import runtime as _warp
from ..kernels import STATUS_NONFINITE, STATUS_OK, STATUS_OVERLAP, kernels
from . import KernelLayout, rk4_stages

MAX_N = 16
"""Largest N compiled with register-resident state (pair loops unrolled up to Warp's max_unroll)."""
UNROLLED_STAGES_MAX_N = 6
"""Largest N whose four RK4 stages are inlined one after the other.  Up to here the straight-line
code needs fewer registers (float64 sm_90, N = 3: 120 against 151 rolled; no spills to N = 6) and
runs faster (H200, N = 3, E = 1e6: 1.05e10 against 6.9e9 ensemble-steps/s); beyond, both spill
and the rolled loop, with a quarter of the code, is faster (N = 8, E = 1e5: 8.1e8 against 6.8e8).  On the
CPU, built without Warp's SLP cap, rolled is faster too (inlined / rolled 0.65 at N = 8, 0.81 at N = 10,
but 1.14 at N = 12; ``benchmarks/cpu.md``)."""


@functools.cache
def ensemble_functions(precision: str, model: str, repulsion: bool, n: int, exponent: int | None = None):
    """The functions of one ensemble held in registers, N = ``n`` static, as a namespace: ``scalar``,
    ``vec2``, ``state`` (the vector type of the 2N coordinates), ``velocity(q, ring_radius, trap_constant,
    strength, exponent, table)`` (the velocities), ``check(q)`` (status, closest distance), and the
    parts of ``velocity``: ``repel(d, strength, exponent)``, ``pair_velocities`` and ``hydro``.
    ``exponent`` as in :func:`register_rk4`."""
    base = kernels(precision, model, repulsion)
    if base.manybody:
        raise ValueError(f"model = {model!r} is many-body: it has no register-resident kernel (use the arrays layout)")
    scalar, vec2 = base.scalar, base.vec2
    pair_repulsion, pair_velocities, hydro = base.pair_repulsion, base.pair_velocities, base.hydro
    if exponent is None:
        repel = pair_repulsion
    else:
        over_r = physics.static_repulsion_over_r(exponent)

        @wp.func
        def repel(d: vec2, strength: scalar, unused_exponent: int):
            r, inv_r = physics.separation(d)
            return wp.static(over_r)(r, strength) * d
    state = wp.types.vector(length=2 * n, dtype=scalar)

    @wp.func
    def velocity(q: state, ring_radius: scalar, trap_constant: scalar, strength: scalar, exponent: int,
                 table: wp.array(dtype=scalar)):
        f = state()
        for i in range(wp.static(n)):
            fi = physics.trap_force(vec2(q[2 * i], q[2 * i + 1]), ring_radius, trap_constant)
            f[2 * i] = fi[0]
            f[2 * i + 1] = fi[1]
        if wp.static(repulsion):
            for i in range(wp.static(n)):
                for j in range(wp.static(n)):
                    if j > i:
                        fr = repel(vec2(q[2 * i] - q[2 * j], q[2 * i + 1] - q[2 * j + 1]), strength, exponent)
                        f[2 * i] = f[2 * i] + fr[0]
                        f[2 * i + 1] = f[2 * i + 1] + fr[1]
                        f[2 * j] = f[2 * j] - fr[0]
                        f[2 * j + 1] = f[2 * j + 1] - fr[1]
        v = f
        if wp.static(hydro):
            for i in range(wp.static(n)):
                for j in range(wp.static(n)):
                    if j > i:
                        d = vec2(q[2 * i] - q[2 * j], q[2 * i + 1] - q[2 * j + 1])
                        r, inv_r = physics.separation(d)
                        vi, vj = pair_velocities(d, r, inv_r, vec2(f[2 * i], f[2 * i + 1]),
                                                 vec2(f[2 * j], f[2 * j + 1]), table)
                        v[2 * i] = v[2 * i] + vi[0]
                        v[2 * i + 1] = v[2 * i + 1] + vi[1]
                        v[2 * j] = v[2 * j] + vj[0]
                        v[2 * j + 1] = v[2 * j + 1] + vj[1]
        return v

    @wp.func
    def check(q: state):
        for c in range(wp.static(2 * n)):
            if not wp.isfinite(q[c]):
                return STATUS_NONFINITE, scalar(0.0)
        r2_min = scalar(1.0e30)
        for i in range(wp.static(n)):
            for j in range(wp.static(n)):
                if j > i:
                    d = vec2(q[2 * i] - q[2 * j], q[2 * i + 1] - q[2 * j + 1])
                    r2_min = wp.min(r2_min, wp.dot(d, d))
        r_min = wp.sqrt(r2_min)
        if r_min < scalar(2.0):
            return STATUS_OVERLAP, r_min
        return STATUS_OK, r_min

    return types.SimpleNamespace(scalar=scalar, vec2=vec2, state=state, velocity=velocity, check=check, repel=repel,
                                 pair_velocities=pair_velocities, hydro=hydro)


@functools.cache
def register_rk4(precision: str, model: str, repulsion: bool, n: int, exponent: int | None = None):
    """The fused RK4 kernel with static N; same arguments as
    :func:`warp_vortex.device.layouts.arrays.tableau_kernel` less the scratch and the tableau.

    ``exponent``: the repulsion exponent m compiled in (x^(m-1) unrolled:
    no loop and no branch in the pair chain); the kernel then ignores its
    run-time ``exponent`` argument, so launch it only for scenes with this m.
    None: m is read at run time.
    """
    f = ensemble_functions(precision, model, repulsion, n, exponent)
    scalar, vec2, state, velocity, check = f.scalar, f.vec2, f.state, f.velocity, f.check
    family = kernels(precision, model, repulsion)
    SceneArguments, physical_time = family.SceneArguments, family.physical_time

    @wp.kernel(enable_backward=False, module="unique",
               module_options={"cpu_compiler_flags": _warp.cpu_flags_without_slp_cap()})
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
        e = wp.tid()
        ring_radius = scene.ring_radius[e]
        trap_constant = scene.trap_constant[e]
        strength = scene.strength[e]
        exponent = scene.exponent
        dt = physical_time(dtau, scene, e)
        start_time = physical_time(start_tau, scene, e)
        q = state()
        for i in range(wp.static(n)):
            p = q_io[e, i]
            q[2 * i] = p[0]
            q[2 * i + 1] = p[1]
        code = status[e]
        closest = min_distance[e]
        half = dt * scalar(0.5)
        sixth = dt / scalar(6.0)
        stages = int(4)  # a run-time bound: Warp keeps the stage loop rolled
        for frame in range(frames.shape[0]):
            if code == STATUS_OK:
                for s in range(steps_per_frame):
                    # the stage sum accumulates as it goes: three state vectors live, not five
                    if wp.static(n <= UNROLLED_STAGES_MAX_N):
                        k = velocity(q, ring_radius, trap_constant, strength, exponent, table)
                        total = k
                        k = velocity(q + half * k, ring_radius, trap_constant, strength, exponent, table)
                        total = total + scalar(2.0) * k
                        k = velocity(q + half * k, ring_radius, trap_constant, strength, exponent, table)
                        total = total + scalar(2.0) * k
                        k = velocity(q + dt * k, ring_radius, trap_constant, strength, exponent, table)
                    else:  # rolled: one inlined copy of the pair loops, not four
                        k = state()
                        total = state()
                        for st in range(stages):
                            k = velocity(rk4_stages.rk4_stage_input(q, k, st, half, dt), ring_radius, trap_constant,
                                         strength, exponent, table)
                            total = rk4_stages.rk4_stage_sum(total, k, st)
                    trial = q + sixth * (total + k)
                    c, r_min = check(trial)
                    if c != STATUS_OK:
                        code = c
                        fail_time[e] = start_time + scalar(frame * steps_per_frame + s) * dt
                        break
                    closest = wp.min(closest, r_min)
                    q = trial
            for i in range(wp.static(n)):
                frames[frame, e, i] = vec2(q[2 * i], q[2 * i + 1])
        for i in range(wp.static(n)):
            q_io[e, i] = vec2(q[2 * i], q[2 * i + 1])
        status[e] = code
        min_distance[e] = closest

    return rk4


def build(scene, method, n: int, dev, ensembles: int):
    """:func:`register_rk4` for ``scene``: the repulsion exponent is compiled in where the stages are inlined
    (N <= :data:`UNROLLED_STAGES_MAX_N`); in the rolled kernels it would grow the float64 spill stack
    (sm_90, N = 8: 568 -> 808 B, ``benchmarks/cubin_stats.py``)."""
    repulsion = scene.repulsion_strength > 0.0
    compiled_in = repulsion and n <= UNROLLED_STAGES_MAX_N
    return register_rk4(scene.precision, scene.mobility, repulsion, n,
                        scene.repulsion_exponent if compiled_in else None)


def launch(kernel, state, a, b, dtau, steps_per_frame: int, start_tau, frames, args: list, dev) -> None:
    """One thread an ensemble of ``state``; no scratch (``a``, ``b`` unused: RK4 is compiled in)."""
    e = state.q.shape[0]
    wp.launch(kernel, dim=e, device=dev, block_dim=_warp.ensemble_block_dim(e, dev),
              inputs=[state.q, dtau, steps_per_frame, start_tau, frames, state.status, state.fail_time,
                      state.min_distance, *args])


LAYOUT = KernelLayout("registers", scratch=False, build=build, launch=launch, preload=_warp.preload)
