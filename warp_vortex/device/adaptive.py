"""Adaptive device integrators: embedded explicit pairs and a linearly implicit Rosenbrock method.

Each ensemble has its own step size.  Frames are recorded on a common time
grid: the step that would cross a record time is clipped to end on it.
Step control (as scipy.integrate's ``_ivp``): the error of a trial step is
the RMS over all 2N coordinates of ``err / (atol + rtol * max(|y|, |y_new|))``;
a step with error <= 1 is accepted, and the next step is
``h * clip(0.9 * err^(-1/(p+1)), 0.2, 5)`` with ``p`` the order of the
error estimator.  A trial step whose result overlaps or is not finite counts
as an error of 1e30 (rejected, step shrunk by 5).  A step size below
``h_min`` or more than ``max_steps`` attempted steps freezes the ensemble
with ``STEP_TOO_SMALL`` or ``MAX_STEPS``.  With ``fixed = 1`` the same
kernels take fixed steps (no control; an overlapping or non-finite step
ends the run with that status), which is how ``ros2`` runs at a fixed step.

``ros2``: the two-stage Rosenbrock W-method of Verwer, Spee, Blom and
Hundsdorfer (SIAM J. Sci. Comput. 20, 1456, 1999), gamma = 1 + 1/sqrt(2) (the tableau's ``gamma``,
passed to the kernel; an explicit pair's kernel ignores it),

    (1 - gamma h A) k1 = f(y),   (1 - gamma h A) k2 = f(y + h k1) - 2 k1,
    y_new = y + h (3 k1 + k2) / 2,   error = h (k1 + k2) / 2,

second order for any matrix ``A``.  Here ``A = M J_rep`` is the stiff part
only: the mobility matrix times the Jacobian of the longitudinal pair
repulsion, ``J_rep = sum_pairs f'(r) (e_i - e_j)(e_i - e_j)^T (x) u u^T``.
Since ``M`` is positive definite and ``J_rep`` negative semidefinite the
linear systems are always solvable (the self corrections of ``twobody`` are
left out of ``M`` here: any ``A`` keeps the order of a W-method); they are solved per ensemble by
Gaussian elimination with partial pivoting on (2N, 2N) scratch matrices.
"""

import functools

import warp as wp

from . import physics
from .kernels import STATUS_MAX_STEPS, STATUS_OK, STATUS_STEP_TOO_SMALL, kernels


@functools.cache
def adaptive_kernels(precision: str, model: str, repulsion: bool):
    """``explicit`` (embedded tableau pair) and ``ros2`` adaptive kernels for one model choice."""
    base = kernels(precision, model, repulsion)
    scalar, vec2, SceneArguments = base.scalar, base.vec2, base.SceneArguments
    velocity_into, check_state, pair_mobility = base.velocity_into, base.check_state, base.pair_mobility
    rk_stages, physical_time = base.rk_stages, base.physical_time
    hydro = base.hydro

    @wp.func
    def error_norm(q: wp.array2d(dtype=vec2), y: wp.array2d(dtype=vec2), err: wp.array2d(dtype=vec2),
                   e: int, rtol: scalar, atol: scalar):
        n = q.shape[1]
        total = scalar(0.0)
        for i in range(n):
            for c in range(2):
                sc = atol + rtol * wp.max(wp.abs(q[e, i][c]), wp.abs(y[e, i][c]))
                total += (err[e, i][c] / sc) * (err[e, i][c] / sc)
        return wp.sqrt(total / scalar(2 * n))

    @wp.func
    def explicit_trial(q: wp.array2d(dtype=vec2), y: wp.array2d(dtype=vec2), force: wp.array2d(dtype=vec2),
                       k: wp.array3d(dtype=vec2), work: wp.array2d(dtype=vec2), mat: wp.array3d(dtype=scalar),
                       piv: wp.array2d(dtype=wp.int32), a: wp.array2d(dtype=scalar), b: wp.array(dtype=scalar),
                       b_err: wp.array(dtype=scalar), gamma: scalar, h: scalar, e: int, rtol: scalar,
                       atol: scalar,
                       ring_radius: scalar, trap_constant: scalar, strength: scalar, exponent: int,
                       table: wp.array(dtype=scalar)):
        """One trial step of an explicit embedded pair: y = candidate, returns the error norm."""
        n = q.shape[1]
        stages = b.shape[0]
        rk_stages(q, y, force, k, a, h, stages, e, ring_radius, trap_constant, strength, exponent, table)
        for i in range(n):
            x = q[e, i]
            d = vec2(scalar(0.0), scalar(0.0))
            for l in range(stages):
                x = x + (h * b[l]) * k[l, e, i]
                d = d + (h * b_err[l]) * k[l, e, i]
            y[e, i] = x
            work[e, i] = d
        return error_norm(q, y, work, e, rtol, atol)

    @wp.func
    def stiff_matrix(q: wp.array2d(dtype=vec2), mat: wp.array3d(dtype=scalar), e: int, g: scalar,
                     strength: scalar, exponent: int, table: wp.array(dtype=scalar)):
        """mat[e] = 1 - g M J_rep (see the module docstring)."""
        n = q.shape[1]
        m = 2 * n
        for r in range(m):
            for c in range(m):
                mat[e, r, c] = scalar(0.0)
            mat[e, r, r] = scalar(1.0)
        for i in range(n):
            for j in range(i + 1, n):
                d = q[e, i] - q[e, j]
                r_ij = wp.length(d)
                u = d / r_ij
                w = physics.repulsion_slope(r_ij, strength, exponent)
                for s in range(n):
                    # z_s = (M_si - M_sj) u
                    z = vec2(scalar(0.0), scalar(0.0))
                    if s == i:
                        z = z + u
                    elif wp.static(hydro):
                        ds = q[e, s] - q[e, i]
                        rs, inv_rs = physics.separation(ds)
                        us = inv_rs * ds
                        A, B, As, Bs = pair_mobility(rs, inv_rs, table)
                        z = z + A * u + (B * wp.dot(us, u)) * us
                    if s == j:
                        z = z - u
                    elif wp.static(hydro):
                        ds = q[e, s] - q[e, j]
                        rs, inv_rs = physics.separation(ds)
                        us = inv_rs * ds
                        A, B, As, Bs = pair_mobility(rs, inv_rs, table)
                        z = z - A * u - (B * wp.dot(us, u)) * us
                    for c1 in range(2):
                        for c2 in range(2):
                            val = g * w * z[c1] * u[c2]
                            mat[e, 2 * s + c1, 2 * i + c2] = mat[e, 2 * s + c1, 2 * i + c2] - val
                            mat[e, 2 * s + c1, 2 * j + c2] = mat[e, 2 * s + c1, 2 * j + c2] + val

    @wp.func
    def lu_factor(mat: wp.array3d(dtype=scalar), piv: wp.array2d(dtype=wp.int32), e: int, m: int):
        for col in range(m):
            best = col
            big = wp.abs(mat[e, col, col])
            for r in range(col + 1, m):
                if wp.abs(mat[e, r, col]) > big:
                    big = wp.abs(mat[e, r, col])
                    best = r
            piv[e, col] = best
            if best != col:
                for c in range(m):
                    tmp = mat[e, col, c]
                    mat[e, col, c] = mat[e, best, c]
                    mat[e, best, c] = tmp
            inv = scalar(1.0) / mat[e, col, col]
            for r in range(col + 1, m):
                f = mat[e, r, col] * inv
                mat[e, r, col] = f
                for c in range(col + 1, m):
                    mat[e, r, c] = mat[e, r, c] - f * mat[e, col, c]

    @wp.func
    def lu_solve(mat: wp.array3d(dtype=scalar), piv: wp.array2d(dtype=wp.int32), k: wp.array3d(dtype=vec2),
                 stage: int, e: int, n: int):
        """Solve in place for k[stage, e, :] (flattened to 2N)."""
        m = 2 * n
        for col in range(m):
            p = piv[e, col]
            if p != col:
                a_ = k[stage, e, col // 2][col % 2]
                b_ = k[stage, e, p // 2][p % 2]
                va = k[stage, e, col // 2]
                va[col % 2] = b_
                k[stage, e, col // 2] = va
                vb = k[stage, e, p // 2]
                vb[p % 2] = a_
                k[stage, e, p // 2] = vb
        for r in range(m):
            acc = k[stage, e, r // 2][r % 2]
            for c in range(r):
                acc = acc - mat[e, r, c] * k[stage, e, c // 2][c % 2]
            v = k[stage, e, r // 2]
            v[r % 2] = acc
            k[stage, e, r // 2] = v
        for rr in range(m):
            r = m - 1 - rr
            acc = k[stage, e, r // 2][r % 2]
            for c in range(r + 1, m):
                acc = acc - mat[e, r, c] * k[stage, e, c // 2][c % 2]
            v = k[stage, e, r // 2]
            v[r % 2] = acc / mat[e, r, r]
            k[stage, e, r // 2] = v

    @wp.func
    def ros2_trial(q: wp.array2d(dtype=vec2), y: wp.array2d(dtype=vec2), force: wp.array2d(dtype=vec2),
                   k: wp.array3d(dtype=vec2), work: wp.array2d(dtype=vec2), mat: wp.array3d(dtype=scalar),
                   piv: wp.array2d(dtype=wp.int32), a: wp.array2d(dtype=scalar), b: wp.array(dtype=scalar),
                   b_err: wp.array(dtype=scalar), gamma: scalar, h: scalar, e: int, rtol: scalar,
                       atol: scalar,
                   ring_radius: scalar, trap_constant: scalar, strength: scalar, exponent: int,
                       table: wp.array(dtype=scalar)):
        n = q.shape[1]
        if wp.static(repulsion):
            stiff_matrix(q, mat, e, gamma * h, strength, exponent, table)
        else:
            stiff_matrix(q, mat, e, scalar(0.0), strength, exponent, table)
        lu_factor(mat, piv, e, 2 * n)
        velocity_into(q, force, k, 0, e, ring_radius, trap_constant, strength, exponent, table)
        lu_solve(mat, piv, k, 0, e, n)
        for i in range(n):
            y[e, i] = q[e, i] + h * k[0, e, i]
        velocity_into(y, force, k, 1, e, ring_radius, trap_constant, strength, exponent, table)
        for i in range(n):
            k[1, e, i] = k[1, e, i] - scalar(2.0) * k[0, e, i]
        lu_solve(mat, piv, k, 1, e, n)
        for i in range(n):
            y[e, i] = q[e, i] + (h * scalar(0.5)) * (scalar(3.0) * k[0, e, i] + k[1, e, i])
            work[e, i] = (h * scalar(0.5)) * (k[0, e, i] + k[1, e, i])
        return error_norm(q, y, work, e, rtol, atol)

    def make(trial):
        @wp.kernel(enable_backward=False, module="unique")
        def adaptive(
            q: wp.array2d(dtype=vec2), y: wp.array2d(dtype=vec2), force: wp.array2d(dtype=vec2),
            k: wp.array3d(dtype=vec2), work: wp.array2d(dtype=vec2), mat: wp.array3d(dtype=scalar),
            piv: wp.array2d(dtype=wp.int32), a: wp.array2d(dtype=scalar), b: wp.array(dtype=scalar),
            b_err: wp.array(dtype=scalar), gamma: scalar, error_exponent: scalar,
            frame_tau: wp.float64, start_tau: wp.float64, step: wp.array(dtype=scalar),
            frames: wp.array3d(dtype=vec2), status: wp.array(dtype=wp.int32),
            fail_time: wp.array(dtype=scalar), min_distance: wp.array(dtype=scalar),
            accepted: wp.array(dtype=wp.int32), rejected: wp.array(dtype=wp.int32),
            rtol: scalar, atol: scalar, h_min_tau: wp.float64, max_steps: int, fixed: int,
            scene: SceneArguments, table: wp.array(dtype=scalar),
        ):
            e = wp.tid()
            ring_radius = scene.ring_radius[e]
            trap_constant = scene.trap_constant[e]
            strength = scene.strength[e]
            exponent = scene.exponent
            frame_time = physical_time(frame_tau, scene, e)
            start_time = physical_time(start_tau, scene, e)
            h_min = physical_time(h_min_tau, scene, e)
            n = q.shape[1]
            for frame in range(frames.shape[0]):
                t = scalar(0.0)
                running = status[e] == STATUS_OK
                while running:
                    h = step[e]
                    remaining = frame_time - t
                    clipped = False
                    if h >= remaining * scalar(0.999999):
                        h = remaining
                        clipped = True
                    err = wp.static(trial)(q, y, force, k, work, mat, piv, a, b, b_err, gamma, h, e, rtol, atol,
                                           ring_radius, trap_constant, strength, exponent, table)
                    code, r_min = check_state(y, e)
                    if fixed != 0:
                        status[e] = code  # a fixed step cannot retreat: overlap or non-finite ends the run
                        if code == STATUS_OK:
                            err = scalar(0.0)
                    elif code != STATUS_OK or not (err <= scalar(1.0e30)):
                        err = scalar(1.0e30)
                    if status[e] != STATUS_OK:
                        running = False
                    elif err <= scalar(1.0):
                        for i in range(n):
                            q[e, i] = y[e, i]
                        t = t + h
                        accepted[e] = accepted[e] + 1
                        min_distance[e] = wp.min(min_distance[e], r_min)
                        factor = scalar(5.0)
                        if err > scalar(0.0):
                            factor = wp.min(scalar(5.0), scalar(0.9) * wp.pow(err, error_exponent))
                        h_next = h * factor
                        if clipped:
                            running = False
                            h_next = wp.max(h_next, step[e])
                        if fixed == 0:
                            step[e] = h_next
                    else:
                        rejected[e] = rejected[e] + 1
                        step[e] = h * wp.max(scalar(0.2), scalar(0.9) * wp.pow(err, error_exponent))
                    # also after the step that ends a frame: with one step a frame, every step does
                    if status[e] == STATUS_OK and step[e] < h_min:
                        status[e] = STATUS_STEP_TOO_SMALL
                    if status[e] == STATUS_OK and accepted[e] + rejected[e] >= max_steps:
                        status[e] = STATUS_MAX_STEPS
                    if status[e] != STATUS_OK:
                        fail_time[e] = start_time + scalar(frame) * frame_time + t
                        running = False
                for i in range(n):
                    frames[frame, e, i] = q[e, i]

        return adaptive

    class Adaptive:
        pass

    ns = Adaptive()
    ns.explicit = make(explicit_trial)
    ns.ros2 = make(ros2_trial)
    return ns
