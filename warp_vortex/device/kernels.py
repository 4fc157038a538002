"""The device functions every kernel layout shares, and the one-shot kernels, of one (precision, model,
repulsion) choice.

The state of E ensembles of N spheres lives in ``wp.array2d(dtype=vec2)`` of
shape (E, N): the motion stays in the plane z = 0, so only (x, y) is stored
and computed.  One thread integrates one ensemble.  N is a run-time value,
so one compiled kernel serves every N.

Kernels compute *physical* velocities ``dr/dt = sum_j mu_ij F_j`` in units
``mu_t F_phi``; the integrators receive the step in physical time
``dt = R * dtau``.
"""


import functools

import warp as wp

from ..model.mobility import MODELS
from . import physics
from . import stokesian as stokesian_device
from .runtime import scalar_type

STATUS_OK = 0
STATUS_OVERLAP = 1
STATUS_NONFINITE = 2
STATUS_STEP_TOO_SMALL = 3
STATUS_MAX_STEPS = 4


@functools.cache
def kernels(precision: str, model: str, repulsion: bool):
    """Kernels for one choice of precision, mobility model and repulsion on/off.

    Returns a namespace with the kernels ``velocity`` (one evaluation for E
    ensembles), ``velocity_varying`` (the same with scene parameters per
    ensemble), ``initial_check`` and
    ``mobility_blocks`` (3x3 blocks of the mobility matrix of one 3D
    configuration); the device functions shared with :mod:`warp_vortex.device.layouts.registers`
    and :mod:`warp_vortex.device.adaptive` and the tableau kernel of :mod:`warp_vortex.device.layouts.arrays`
    (``velocity_into``, ``rk_stages``, ``check_state``, ``pair_mobility(r, inv_r, table)``,
    ``pair_repulsion(d, W, m)``, ``pair_velocities(d, r, inv_r, f_i, f_j, table)``, with
    ``(r, inv_r) = physics.separation(d)``); the types ``scalar``, ``vec2``, ``vec3``, ``mat33`` and the struct
    ``SceneArguments``.  Every kernel that evaluates velocities takes the scene as ``(scene, table)``,
    ``scene`` a ``SceneArguments`` of (R, K_r, W, R as the time scale) per ensemble and the shared m
    (:func:`warp_vortex.device.binding.scene_arguments`); the fused kernels take their step and start time
    in reduced time (float64) and convert them per ensemble with :func:`physical_time`.
    """
    scalar = scalar_type(precision)
    vec2 = wp.types.vector(2, dtype=scalar)
    vec3 = wp.types.vector(3, dtype=scalar)
    mat33 = wp.types.matrix((3, 3), dtype=scalar)
    pair = physics.PAIR_FUNCTIONS[model]
    hydro = pair is not None
    self_terms = MODELS[model].has_self
    manybody = MODELS[model].manybody
    solve_velocity = stokesian_device.functions(precision, "planar").solve_velocity if manybody else None

    @wp.struct
    class SceneArguments:
        """The scene parameters that every velocity-evaluating kernel takes (scene_arguments): per ensemble
        e of the launch R (``ring_radius[e]``), K_r, W in the kernel's scalar type and the physical time per
        reduced time (``time_scale[e]`` = R, float64); the repulsion exponent m, shared."""

        ring_radius: wp.array(dtype=scalar)
        trap_constant: wp.array(dtype=scalar)
        strength: wp.array(dtype=scalar)
        time_scale: wp.array(dtype=wp.float64)
        exponent: int

    def force_columns(n: int) -> int:
        """Second dimension of the ``force`` array: N forces, then the model's scratch."""
        return n + (stokesian_device.scratch_columns(n) if manybody else 0)

    @wp.func
    def pair_mobility(r: scalar, inv_r: scalar, table: wp.array(dtype=scalar)):
        if wp.static(hydro):
            return wp.static(pair)(r, inv_r, table)
        return scalar(0.0), scalar(0.0), scalar(0.0), scalar(0.0)

    @wp.func
    def pair_repulsion(d: vec2, strength: scalar, exponent: int):
        """Repulsive force on sphere i from sphere j, d = r_i - r_j."""
        r, inv_r = physics.separation(d)
        return physics.repulsion_over_r(r, strength, exponent) * d

    @wp.func
    def pair_velocities(d: vec2, r: scalar, inv_r: scalar, fi: vec2, fj: vec2, table: wp.array(dtype=scalar)):
        """Velocity contributions (v_i, v_j) of one pair, d = r_i - r_j, (r, inv_r) = separation(d):
        cross blocks and self corrections."""
        u = inv_r * d
        A, B, As, Bs = pair_mobility(r, inv_r, table)
        vi = A * fj + (B * wp.dot(u, fj)) * u
        vj = A * fi + (B * wp.dot(u, fi)) * u
        if wp.static(self_terms):
            vi = vi + As * fi + (Bs * wp.dot(u, fi)) * u
            vj = vj + As * fj + (Bs * wp.dot(u, fj)) * u
        return vi, vj

    @wp.func
    def velocity_into(
        q: wp.array2d(dtype=vec2),
        force: wp.array2d(dtype=vec2),
        out: wp.array3d(dtype=vec2),
        stage: int,
        e: int,
        ring_radius: scalar,
        trap_constant: scalar,
        strength: scalar,
        exponent: int,
        table: wp.array(dtype=scalar),
    ):
        """out[stage, e, :] = velocities of ensemble e at positions q[e, :]; ``force`` is (E, force_columns(N))."""
        n = q.shape[1]
        for i in range(n):
            force[e, i] = physics.trap_force(q[e, i], ring_radius, trap_constant)
        if wp.static(repulsion):
            for i in range(n):
                for j in range(i + 1, n):
                    fr = pair_repulsion(q[e, i] - q[e, j], strength, exponent)
                    force[e, i] = force[e, i] + fr
                    force[e, j] = force[e, j] - fr
        if wp.static(manybody):
            solve_velocity(q, force, out, stage, e, table)
        else:
            for i in range(n):
                out[stage, e, i] = force[e, i]
            if wp.static(hydro):
                for i in range(n):
                    for j in range(i + 1, n):
                        d = q[e, i] - q[e, j]
                        r, inv_r = physics.separation(d)
                        vi, vj = pair_velocities(d, r, inv_r, force[e, i], force[e, j], table)
                        out[stage, e, i] = out[stage, e, i] + vi
                        out[stage, e, j] = out[stage, e, j] + vj

    @wp.func
    def rk_stages(q: wp.array2d(dtype=vec2), stage_q: wp.array2d(dtype=vec2), force: wp.array2d(dtype=vec2),
                  k: wp.array3d(dtype=vec2), a: wp.array2d(dtype=scalar), h: scalar, stages: int, e: int,
                  ring_radius: scalar, trap_constant: scalar, strength: scalar, exponent: int,
                  table: wp.array(dtype=scalar)):
        """k[s, e, :] = f(q + h sum_l a[s, l] k[l]) for the stages s of an explicit tableau."""
        n = q.shape[1]
        for st in range(stages):
            for i in range(n):
                x = q[e, i]
                for l in range(st):
                    x = x + (h * a[st, l]) * k[l, e, i]
                stage_q[e, i] = x
            velocity_into(stage_q, force, k, st, e, ring_radius, trap_constant, strength, exponent, table)

    @wp.func
    def physical_time(tau: wp.float64, scene: SceneArguments, e: int):
        """The reduced time ``tau`` of ensemble e in physical time ``R tau``, in the kernel's scalar type (the
        product in float64, rounded once: the host's ``scalar(tau * R)``)."""
        return scalar(tau * scene.time_scale[e])

    @wp.func
    def check_state(q: wp.array2d(dtype=vec2), e: int):
        """(status code, smallest centre distance) of ensemble e."""
        n = q.shape[1]
        for i in range(n):
            p = q[e, i]
            if not (wp.isfinite(p[0]) and wp.isfinite(p[1])):
                return STATUS_NONFINITE, scalar(0.0)
        r2_min = scalar(1.0e30)
        for i in range(n):
            for j in range(i + 1, n):
                d = q[e, i] - q[e, j]
                r2_min = wp.min(r2_min, wp.dot(d, d))
        r_min = wp.sqrt(r2_min)
        if r_min < scalar(2.0):
            return STATUS_OVERLAP, r_min
        return STATUS_OK, r_min

    @wp.kernel(enable_backward=False, module="unique")
    def velocity(
        q: wp.array2d(dtype=vec2),
        force: wp.array2d(dtype=vec2),
        out: wp.array3d(dtype=vec2),
        scene: SceneArguments,
        table: wp.array(dtype=scalar),
    ):
        e = wp.tid()
        ring_radius = scene.ring_radius[e]
        trap_constant = scene.trap_constant[e]
        strength = scene.strength[e]
        exponent = scene.exponent
        velocity_into(q, force, out, 0, e, ring_radius, trap_constant, strength, exponent, table)

    @wp.kernel(enable_backward=False, module="unique")
    def velocity_varying(
        q: wp.array2d(dtype=vec2),
        force: wp.array2d(dtype=vec2),
        out: wp.array3d(dtype=vec2),
        params: wp.array(dtype=vec3),
        exponent: int,
        table: wp.array(dtype=scalar),
    ):
        """Like ``velocity``, with (R, K_r, W) of each ensemble in ``params[e]``."""
        e = wp.tid()
        p = params[e]
        velocity_into(q, force, out, 0, e, p[0], p[1], p[2], exponent, table)

    @wp.kernel(enable_backward=False, module="unique")
    def initial_check(
        q: wp.array2d(dtype=vec2),
        status: wp.array(dtype=wp.int32),
        fail_time: wp.array(dtype=scalar),
        min_distance: wp.array(dtype=scalar),
    ):
        e = wp.tid()
        code, r_min = check_state(q, e)
        status[e] = code
        min_distance[e] = r_min
        if code != STATUS_OK:
            fail_time[e] = scalar(0.0)

    @wp.kernel(enable_backward=False, module="unique")
    def mobility_blocks(p: wp.array(dtype=vec3), out: wp.array2d(dtype=mat33), table: wp.array(dtype=scalar)):
        i, j = wp.tid()
        if i == j:
            block = wp.identity(n=3, dtype=scalar)
            if wp.static(self_terms):
                for k in range(p.shape[0]):
                    if k != i:
                        d = p[i] - p[k]
                        r, inv_r = physics.separation(d)
                        A, B, As, Bs = pair_mobility(r, inv_r, table)
                        u = inv_r * d
                        block = block + As * wp.identity(n=3, dtype=scalar) + Bs * wp.outer(u, u)
            out[i, j] = block
        else:
            d = p[i] - p[j]
            r, inv_r = physics.separation(d)
            A, B, As, Bs = pair_mobility(r, inv_r, table)
            u = inv_r * d
            out[i, j] = A * wp.identity(n=3, dtype=scalar) + B * wp.outer(u, u)

    class Kernels:
        pass

    ns = Kernels()
    ns.scalar, ns.vec2, ns.vec3, ns.mat33, ns.SceneArguments = scalar, vec2, vec3, mat33, SceneArguments
    ns.velocity_into, ns.check_state, ns.pair_mobility = velocity_into, check_state, pair_mobility
    ns.pair_repulsion, ns.pair_velocities, ns.rk_stages = pair_repulsion, pair_velocities, rk_stages
    ns.physical_time = physical_time
    ns.hydro, ns.manybody, ns.force_columns = hydro, manybody, force_columns
    ns.velocity, ns.velocity_varying, ns.initial_check, ns.mobility_blocks = (
        velocity, velocity_varying, initial_check, mobility_blocks)
    return ns
