"""Stokesian dynamics on the device: the torque-free mobility of :mod:`warp_vortex.model.stokesian` in Warp.

A transcription of the NumPy reference (same algorithm, same tables) into
``@wp.func`` blocks; one thread solves one ensemble.  Per evaluation:

1. the far-field grand mobility ``G`` (RPY level with stresslets, FTS) of the
   ensemble, symmetric positive definite, ordered stresslets first:
   ``[S_0 .. S_{N-1} | (F, T)_0 .. (F, T)_{N-1}]``;
2. one Cholesky factorisation of ``G``: its trailing block is then the
   Cholesky factor of the Schur complement ``M_ff = M_FT,FT - M_FT,S M_SS^-1 M_S,FT``
   (stresslets eliminated, rigid spheres);
3. that factor inverted in place (``L -> L^-1``) and ``R_ff = L^-T L^-1`` formed in
   place: the far-field resistance;
4. the pairwise lubrication corrections ``R2_exact - R2_ff`` (ten Chebyshev
   tables in ``log(s - 2)`` and ``1/s``, asymptotic forms below ``s - 2 = 1e-5``)
   added into ``R``;
5. a Cholesky factorisation of ``R`` and one solve with ``(F, T = 0)``: the
   translational velocities ``U`` of force-driven, torque-free spheres.

Layouts (static, one kernel each):

``"planar"``
    centres, forces and velocities in ``z = 0``.  By the reflection symmetry
    ``z -> -z`` only the even components couple: ``(F_x, F_y, T_z)`` and the
    stresslets ``xx - yy, xy, 2zz - xx - yy``, so ``G`` is ``6N x 6N``.  This is
    what the velocity kernels (``simulate``, ``stability``) use.
``"3d"``
    any configuration: ``(F, T)`` 6 and 5 stresslet components per sphere,
    ``G`` is ``11N x 11N``.  Used by :func:`warp_vortex.mobility_matrix`.

Workspace: the matrix lives in the caller's per-ensemble scratch array of
``vec2`` (two scalars per entry, after the N forces): ``(6N)^2 + 3N`` scalars
planar, ``(11N)^2 + 6N`` in 3D (:func:`scratch_columns`); planar N = 12 is
41.8 KB per ensemble in float64, linear in E.  There is no fixed upper N: the
cost is ``~(6N)^3 / 3 + 2 (3N)^3`` multiply-adds planar (Cholesky of ``G``,
triangular inverse and product, Cholesky of ``R``) plus ``~1.3 kflop`` per pair.

Failure: an overlapping or otherwise invalid configuration makes a pivot
non-positive; its square root is NaN, the velocities are NaN, and the
integrators flag the ensemble NONFINITE.  Pair distances ``s < 2 + 1e-12``
are clamped there for the lubrication tables.

Tables (``data/stokesian_tables.npz``, made by ``python -m
warp_vortex.device.stokesian`` from :func:`warp_vortex.model.stokesian.lubrication_tables`;
a test checks that the shipped file equals a fresh build).  Packed layout: the
:data:`SCALARS`, ``tail_regular`` (10), ``singular`` (10 x 3), ``coef``
``(NSEG + 1, 10, DEGREE + 1)``, all flattened C-order.
"""

import functools
import pathlib
import sys

import numpy as np
import warp as wp

from .twobody import chebyshev_sum

TABLE_FILE = pathlib.Path(__file__).resolve().parents[1] / "data" / "stokesian_tables.npz"
SCALARS = ("xi_min", "v0", "inv_dv", "s_join", "u_scale")
NSEG = 8
DEGREE = 20
ROWS = 10
TAIL = len(SCALARS)
SINGULAR = TAIL + ROWS
COEF = SINGULAR + 3 * ROWS
XI_FLOOR = 1.0e-12

LAYOUTS = {
    # per sphere: grand-mobility components (U 0-2, Omega 3-5, -E 6-10) of the (F, T) and S unknowns,
    # the (U, Omega) components of sphere 1 in a 12 x 12 pair resistance, and the translations kept.
    "planar": {"ft": (0, 1, 5), "s": (6, 7, 8), "pair": (0, 1, 5), "lubrication_rows": 8, "dims": 2},
    "3d": {"ft": (0, 1, 2, 3, 4, 5), "s": (6, 7, 8, 9, 10), "pair": (0, 1, 2, 3, 4, 5),
           "lubrication_rows": 10, "dims": 3},
}


@functools.cache
def packed_table() -> np.ndarray:
    """The packed float64 lubrication table (see the module docstring)."""
    with np.load(TABLE_FILE) as data:
        coef = data["coef"]
        if coef.shape != (NSEG + 1, ROWS, DEGREE + 1):
            raise RuntimeError(f"{TABLE_FILE} does not match NSEG = {NSEG}, DEGREE = {DEGREE}")
        scalars = [float(data[name]) for name in SCALARS]
        parts = [np.array(scalars), data["tail_regular"].ravel(), data["singular"].ravel(), coef.ravel()]
    return np.concatenate(parts)


def write_table(path=TABLE_FILE) -> None:
    """Build the tables from :mod:`warp_vortex.model.stokesian` (needs SciPy) and save them."""
    from ..model.stokesian import lubrication_tables

    t = lubrication_tables("FTS")
    if int(t["nseg_near"]) != NSEG or int(t["degree"]) != DEGREE:
        raise RuntimeError("stokesian.lubrication_tables does not match NSEG, DEGREE")
    np.savez(path, **{k: np.asarray(v) for k, v in t.items() if k != "level"})


def scratch_columns(n: int, layout: str = "planar") -> int:
    """``vec2`` columns of per-ensemble scratch needed after the N forces."""
    spec = LAYOUTS[layout]
    f, p = len(spec["ft"]), len(spec["s"])
    size = ((f + p) * n) ** 2 + f * n
    return (size + 1) // 2


@functools.cache
def functions(precision: str, layout: str):
    """Device code of one precision and layout: the function ``solve_velocity`` (planar layout, used by the
    velocity kernels), the one-thread kernel ``mobility`` and the types ``scalar``, ``vec2``, ``vec3``."""
    from .runtime import scalar_type

    scalar = scalar_type(precision)
    vec2 = wp.types.vector(2, dtype=scalar)
    vec3 = wp.types.vector(3, dtype=scalar)
    mat11 = wp.types.matrix((11, 11), dtype=scalar)
    mat12 = wp.types.matrix((12, 12), dtype=scalar)
    spec = LAYOUTS[layout]
    nf, n_s = len(spec["ft"]), len(spec["s"])
    ncomp = nf + n_s
    pos_type = vec2 if spec["dims"] == 2 else vec3
    grand_index = wp.types.vector(ncomp, dtype=wp.int32)(*(spec["ft"] + spec["s"]))
    pair_index = wp.types.vector(nf, dtype=wp.int32)(*spec["pair"])
    lubrication_rows = spec["lubrication_rows"]
    rows_type = wp.types.vector(ROWS, dtype=scalar)
    one = scalar(1.0)
    zero = scalar(0.0)

    @wp.func
    def get(w: wp.array2d(dtype=vec2), e: int, base: int, idx: int):
        v = w[e, base + (idx >> 1)]
        return v[idx & 1]

    @wp.func
    def put(w: wp.array2d(dtype=vec2), e: int, base: int, idx: int, value: scalar):
        v = w[e, base + (idx >> 1)]
        v[idx & 1] = value
        w[e, base + (idx >> 1)] = v

    @wp.func
    def stresslet_times_n(n: vec3, a: int):
        """``B_a . n`` for the orthonormal symmetric traceless basis of :mod:`warp_vortex.model.stokesian`."""
        h = wp.sqrt(scalar(0.5))
        q = one / wp.sqrt(scalar(6.0))
        if a == 0:
            return vec3(h * n[0], -h * n[1], zero)
        if a == 1:
            return vec3(h * n[1], h * n[0], zero)
        if a == 2:
            return vec3(-q * n[0], -q * n[1], scalar(2.0) * q * n[2])
        if a == 3:
            return vec3(h * n[2], zero, h * n[0])
        return vec3(zero, h * n[2], h * n[1])

    @wp.func
    def far_block(d: vec3):
        """11 x 11 far-field pair block, rows (U, Omega, -E) of sphere i, columns (F, T, S) of j, d = x_i - x_j."""
        r = wp.length(d)
        n = d / r
        inv_r = one / r
        inv_r2 = inv_r * inv_r
        inv_r3 = inv_r2 * inv_r
        inv_r4 = inv_r2 * inv_r2
        inv_r5 = inv_r4 * inv_r
        m = mat11()
        c_iso = scalar(0.75) * inv_r * (one + scalar(2.0) / scalar(3.0) * inv_r2)
        c_nn = scalar(0.75) * inv_r * (one - scalar(2.0) * inv_r2)
        c_rot = scalar(0.75) * inv_r2
        c_rr = scalar(0.375) * inv_r3
        for i in range(3):
            for j in range(3):
                nn = n[i] * n[j]
                m[i, j] = c_nn * nn
                m[3 + i, 3 + j] = scalar(3.0) * c_rr * nn
            m[i, i] = m[i, i] + c_iso
            m[3 + i, 3 + i] = m[3 + i, 3 + i] - c_rr
        # U <- T and Omega <- F: -(3 / 4r^2) [n]_x, [n]_x v = n x v
        for i in range(3):
            i1 = (i + 1) % 3
            i2 = (i + 2) % 3
            m[i, i1 + 3] = m[i, i1 + 3] + c_rot * n[i2]
            m[i, i2 + 3] = m[i, i2 + 3] - c_rot * n[i1]
            m[3 + i, i1] = m[3 + i, i1] + c_rot * n[i2]
            m[3 + i, i2] = m[3 + i, i2] - c_rot * n[i1]
        c_us = scalar(0.75) * (scalar(-3.0) * inv_r2 + scalar(8.0) * inv_r4)
        c_us_b = scalar(0.75) * scalar(16.0) / scalar(5.0) * inv_r4
        c_os = scalar(2.25) * inv_r3
        c_ss_1 = scalar(-1.5) * (scalar(-3.0) * inv_r3 + scalar(12.0) * inv_r5)
        c_ss_2 = scalar(-0.75) * (scalar(15.0) * inv_r3 - scalar(42.0) * inv_r5)
        c_ss_3 = scalar(0.75) * scalar(12.0) / scalar(5.0) * inv_r5
        for a in range(5):
            bn = stresslet_times_n(n, a)
            nbn = wp.dot(n, bn)
            us = c_us * nbn * n - c_us_b * bn
            os = c_os * wp.cross(n, bn)
            for i in range(3):
                m[i, 6 + a] = us[i]
                m[6 + a, i] = -us[i]
                m[3 + i, 6 + a] = os[i]
                m[6 + a, 3 + i] = os[i]
            for b in range(5):
                bm = stresslet_times_n(n, b)
                m[6 + a, 6 + b] = c_ss_1 * wp.dot(bn, bm) + c_ss_2 * nbn * wp.dot(n, bm)
            m[6 + a, 6 + a] = m[6 + a, 6 + a] + c_ss_3
        return m

    @wp.func
    def lubrication(s: scalar, table: wp.array(dtype=scalar)):
        """The ``ROWS`` combinations of ``R2_exact - R2_ff`` at centre distance ``s`` (JO normalisation)."""
        rows = rows_type()
        xi = wp.max(s - scalar(2.0), scalar(XI_FLOOR))
        if xi < table[0]:
            big_l = -wp.log(xi)
            for r in range(wp.static(lubrication_rows)):
                rows[r] = (table[TAIL + r] + table[SINGULAR + 3 * r] / xi + table[SINGULAR + 3 * r + 1] * big_l
                           + table[SINGULAR + 3 * r + 2] * xi * big_l)
            return rows
        seg = NSEG
        x = table[4] / s - one
        if s < table[3]:
            t = (wp.log(xi) - table[1]) * table[2]
            seg = wp.min(int(t), NSEG - 1)
            x = scalar(2.0) * (t - scalar(seg)) - one
        for r in range(wp.static(lubrication_rows)):
            rows[r] = chebyshev_sum(table, COEF + (seg * ROWS + r) * (DEGREE + 1), DEGREE, x)
        if seg < NSEG:
            rows[0] = rows[0] / xi
        return rows

    @wp.func
    def pair_correction(e_hat: vec3, s: scalar, table: wp.array(dtype=scalar)):
        """12 x 12 lubrication correction (U1, Omega1, U2, Omega2) -> (F1, T1, F2, T2); e_hat from 1 to 2."""
        rows = lubrication(s, table)
        half = scalar(0.5)
        xa11 = half * (rows[1] + rows[0])
        xa12 = half * (rows[1] - rows[0])
        ya11 = half * (rows[2] + rows[3])
        ya12 = half * (rows[2] - rows[3])
        yb11 = half * (rows[4] + rows[5]) * scalar(2.0) / scalar(3.0)
        yb12 = half * (rows[4] - rows[5]) * scalar(2.0) / scalar(3.0)
        yc11 = half * (rows[6] + rows[7]) * scalar(4.0) / scalar(3.0)
        yc12 = half * (rows[6] - rows[7]) * scalar(4.0) / scalar(3.0)
        xc11 = half * (rows[8] + rows[9]) * scalar(4.0) / scalar(3.0)
        xc12 = half * (rows[8] - rows[9]) * scalar(4.0) / scalar(3.0)
        m = mat12()
        for i in range(3):
            for j in range(3):
                ee = e_hat[i] * e_hat[j]
                a11 = (xa11 - ya11) * ee
                a12 = (xa12 - ya12) * ee
                c11 = (xc11 - yc11) * ee
                c12 = (xc12 - yc12) * ee
                if i == j:
                    a11 = a11 + ya11
                    a12 = a12 + ya12
                    c11 = c11 + yc11
                    c12 = c12 + yc12
                m[i, j] = a11
                m[6 + i, 6 + j] = a11
                m[i, 6 + j] = a12
                m[6 + i, j] = a12
                m[3 + i, 3 + j] = c11
                m[9 + i, 9 + j] = c11
                m[3 + i, 9 + j] = c12
                m[9 + i, 3 + j] = c12
        # T1 <- U1: yb11 (U x e), T1 <- U2: yb12 (U x e), T2 <- U1: -yb12, T2 <- U2: -yb11; F <- Omega: transposes
        for i in range(3):
            i1 = (i + 1) % 3
            i2 = (i + 2) % 3
            for c in range(2):
                col = i1
                sign = e_hat[i2]
                if c == 1:
                    col = i2
                    sign = -e_hat[i1]
                m[3 + i, col] = yb11 * sign
                m[3 + i, 6 + col] = yb12 * sign
                m[9 + i, col] = -yb12 * sign
                m[9 + i, 6 + col] = -yb11 * sign
                m[col, 3 + i] = yb11 * sign
                m[6 + col, 3 + i] = yb12 * sign
                m[col, 9 + i] = -yb12 * sign
                m[6 + col, 9 + i] = -yb11 * sign
        return m

    @wp.func
    def position(q: wp.array2d(dtype=pos_type), e: int, i: int):
        p = q[e, i]
        if wp.static(pos_type == vec2):
            return vec3(p[0], p[1], zero)
        return vec3(p[0], p[1], p[2])

    @wp.func
    def grand_slot(n: int, i: int, c: int):
        """Row of component c (0..ncomp-1, (F, T) first) of sphere i in G: stresslets first."""
        if c < nf:
            return n_s * n + nf * i + c
        return n_s * i + c - nf

    @wp.func
    def pair_slot(off: int, i: int, j: int, a: int):
        """(row in G, index in the 12 x 12 pair correction) of component a (0..2 nf-1, sphere i then j)."""
        if a < nf:
            return off + nf * i + a, wp.static(pair_index)[a]
        return off + nf * j + a - nf, 6 + wp.static(pair_index)[a - nf]

    @wp.func
    def resistance(q: wp.array2d(dtype=pos_type), e: int, n: int, w: wp.array2d(dtype=vec2), base: int,
                   table: wp.array(dtype=scalar)):
        """Lower triangle of the (F, T) resistance R in the trailing (nf n)^2 block of G (leading dim ncomp n)."""
        m = ncomp * n
        off = n_s * n
        size = nf * n
        for r in range(m):
            for c in range(r + 1):
                put(w, e, base, r * m + c, zero)
        for i in range(n):
            for a in range(wp.static(ncomp)):
                g = wp.static(grand_index)[a]
                value = scalar(0.9)
                if g < 3:
                    value = one
                elif g < 6:
                    value = scalar(0.75)
                slot = grand_slot(n, i, a)
                put(w, e, base, slot * m + slot, value)
        for i in range(n):
            for j in range(i + 1, n):
                blk = far_block(position(q, e, i) - position(q, e, j))
                for a in range(wp.static(ncomp)):
                    ra = grand_slot(n, i, a)
                    for b in range(wp.static(ncomp)):
                        rb = grand_slot(n, j, b)
                        value = blk[wp.static(grand_index)[a], wp.static(grand_index)[b]]
                        if ra >= rb:
                            put(w, e, base, ra * m + rb, value)
                        else:
                            put(w, e, base, rb * m + ra, value)
        cholesky(w, e, base, m, 0, m)
        triangular_inverse(w, e, base, m, off, size)
        gram(w, e, base, m, off, size)
        for i in range(n):
            for j in range(i + 1, n):
                d = position(q, e, j) - position(q, e, i)
                s = wp.length(d)
                corr = pair_correction(d / s, s, table)
                for a in range(wp.static(2 * nf)):
                    ra, ca = pair_slot(off, i, j, a)
                    for b in range(wp.static(2 * nf)):
                        rb, cb = pair_slot(off, i, j, b)
                        if ra >= rb:
                            idx = ra * m + rb
                            put(w, e, base, idx, get(w, e, base, idx) + corr[ca, cb])

    @wp.func
    def cholesky(w: wp.array2d(dtype=vec2), e: int, base: int, ld: int, off: int, size: int):
        """In place, lower: the block [off, off + size)^2 of the ld x ld matrix at base."""
        for k in range(size):
            kk = (off + k) * ld + off + k
            pivot = wp.sqrt(get(w, e, base, kk))
            put(w, e, base, kk, pivot)
            inv = one / pivot
            for r in range(k + 1, size):
                idx = (off + r) * ld + off + k
                put(w, e, base, idx, get(w, e, base, idx) * inv)
            for c in range(k + 1, size):
                lck = get(w, e, base, (off + c) * ld + off + k)
                for r in range(c, size):
                    idx = (off + r) * ld + off + c
                    put(w, e, base, idx, get(w, e, base, idx) - get(w, e, base, (off + r) * ld + off + k) * lck)

    @wp.func
    def triangular_inverse(w: wp.array2d(dtype=vec2), e: int, base: int, ld: int, off: int, size: int):
        """L -> L^-1 in place (lower triangle of the block)."""
        for jj in range(size):
            j = size - 1 - jj
            ljj = get(w, e, base, (off + j) * ld + off + j)
            for ii in range(size - 1 - j):
                i = size - 1 - ii
                acc = zero
                for k in range(j + 1, i + 1):
                    acc = acc + get(w, e, base, (off + i) * ld + off + k) * get(w, e, base, (off + k) * ld + off + j)
                put(w, e, base, (off + i) * ld + off + j, -acc / ljj)
            put(w, e, base, (off + j) * ld + off + j, one / ljj)

    @wp.func
    def gram(w: wp.array2d(dtype=vec2), e: int, base: int, ld: int, off: int, size: int):
        """X -> X^T X in place (lower triangles) for lower-triangular X: row by row, the diagonal last."""
        for i in range(size):
            for col in range(i + 1):
                acc = zero
                for k in range(i, size):
                    acc = acc + get(w, e, base, (off + k) * ld + off + i) * get(w, e, base, (off + k) * ld + off + col)
                put(w, e, base, (off + i) * ld + off + col, acc)

    @wp.func
    def solve_velocity(q: wp.array2d(dtype=vec2), force: wp.array2d(dtype=vec2), out: wp.array3d(dtype=vec2),
                       stage: int, e: int, table: wp.array(dtype=scalar)):
        """out[stage, e, i] = torque-free velocities of ensemble e under forces force[e, :n] (planar layout)."""
        n = q.shape[1]
        base = n
        m = ncomp * n
        off = n_s * n
        size = nf * n
        resistance(q, e, n, force, base, table)
        cholesky(force, e, base, m, off, size)
        rhs = m * m
        # forward: L y = b with b = (F_x, F_y, T_z = 0) per sphere
        for r in range(size):
            acc = zero
            c = r % nf
            if c < 2:
                acc = force[e, r // nf][c]
            for k in range(r):
                acc = acc - get(force, e, base, (off + r) * m + off + k) * get(force, e, base, rhs + k)
            put(force, e, base, rhs + r, acc / get(force, e, base, (off + r) * m + off + r))
        for rr in range(size):
            r = size - 1 - rr
            acc = get(force, e, base, rhs + r)
            for k in range(r + 1, size):
                acc = acc - get(force, e, base, (off + k) * m + off + r) * get(force, e, base, rhs + k)
            put(force, e, base, rhs + r, acc / get(force, e, base, (off + r) * m + off + r))
        for i in range(n):
            out[stage, e, i] = vec2(get(force, e, base, rhs + nf * i), get(force, e, base, rhs + nf * i + 1))

    @wp.kernel(enable_backward=False, module="unique")
    def mobility(q: wp.array2d(dtype=pos_type), w: wp.array2d(dtype=vec2), table: wp.array(dtype=scalar),
                 out: wp.array2d(dtype=scalar)):
        """out = translational block of R^-1 for the configuration q[0] (one thread), (dims n, dims n)."""
        n = q.shape[1]
        m = ncomp * n
        off = n_s * n
        size = nf * n
        resistance(q, 0, n, w, 0, table)
        cholesky(w, 0, 0, m, off, size)
        triangular_inverse(w, 0, 0, m, off, size)
        gram(w, 0, 0, m, off, size)
        dims = wp.static(spec["dims"])
        for i in range(n):
            for a in range(dims):
                for j in range(n):
                    for b in range(dims):
                        r = nf * i + a
                        c = nf * j + b
                        if r < c:
                            r = nf * j + b
                            c = nf * i + a
                        out[dims * i + a, dims * j + b] = get(w, 0, 0, (off + r) * m + off + c)

    class Functions:
        pass

    fn = Functions()
    fn.solve_velocity, fn.mobility = solve_velocity, mobility
    fn.scalar, fn.vec2, fn.vec3 = scalar, vec2, vec3
    return fn


if __name__ == "__main__":
    write_table(sys.argv[1] if len(sys.argv) > 1 else TABLE_FILE)
    print(f"wrote {TABLE_FILE if len(sys.argv) < 2 else sys.argv[1]}")
