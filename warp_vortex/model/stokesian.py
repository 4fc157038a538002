"""Stokesian-dynamics mobility of N equal spheres: far-field many-body + exact pair lubrication.

NumPy reference implementation (dense small matrices, explicit loops over pairs,
no SciPy on the evaluation path) of the method of Durlofsky, Brady & Bossis
(1987) and Brady & Bossis (1988), for rigid, torque-free spheres with no imposed
flow.  The device kernels (:mod:`warp_vortex.device.stokesian`) port it, FTS
level, following the plan of "Porting to Warp" below.

Units
-----
Sphere radius ``a = 1`` and viscosity ``eta = 1 / (6 pi)``, so that the Stokes
mobility of a lone sphere is ``mu_t = 1 / (6 pi eta a) = 1`` (the project's
units).  Then ``1 / (8 pi eta) = 3/4`` and the single-sphere mobilities are::

    U = F                        (translation, 1 / (6 pi eta a))
    Omega = (3/4) T              (rotation, 1 / (8 pi eta a^3) = 6/8)
    S = (10/9) E                 (stresslet of a rigid sphere in a strain E:
                                  (20/3) pi eta a^3 = (20/3) / 6 = 10/9)

Torques are in units of ``F a``, stresslets of ``F a``, angular velocities and
strain rates of ``mu_t F / a``.  The JO resistance functions are normalised by
``6 pi eta a = 1`` (A), ``4 pi eta a^2 = 2/3`` (B) and ``8 pi eta a^3 = 4/3`` (C).

Algorithm
---------
1. Far-field grand mobility (``grand_far_mobility``), RPY level with the
   stresslet ("FTS", the choice of DBB 1987): rows ``(U_i, Omega_i, -E_i)``,
   columns ``(F_j, T_j, S_j)``; ``S`` is written in an orthonormal basis of
   symmetric traceless tensors (5 components, ``S : E = s . e``), so that the
   matrix is symmetric.  For a pair, ``r = x_i - x_j``, ``n = r / |r|``::

     U<-F   3/(4r) [(1 + 2/(3r^2)) 1 + (1 - 2/r^2) nn]                  (RPY)
     U<-T   (3/(4r^2)) T x n                  Omega<-F  (3/(4r^2)) F x n
     Omega<-T  (3/(8r^3)) (3 nn - 1)
     U<-S   (3/4) [(-3/r^2 + 8/r^4) n (n.S.n) - (16/(5r^4)) S.n]
     Omega<-S  (9/(4r^3)) n x (S.n)
     E<-F   (3/4) [(1 (n.F) - 3 nn (n.F))/r^2
                   + (4/15)(30 nn (n.F) - 6 (1 (n.F) + nF + Fn))/r^4]
     E<-T   -(9/(8r^3)) [n (T x n) + (T x n) n]
     E<-S   (3/4) [(n.S.n) 1 (-3/r^3 + 6/r^5) + (n S.n + S.n n)(-3/r^3 + 12/r^5)
                   + nn (n.S.n)(15/r^3 - 42/r^5) - (12/5) S / r^5]

   i.e. the Stokeslet, rotlet and stresslet fields of sphere ``j`` with their
   finite-size terms ``(1 + a^2/6 lap)`` (force), ``(1 + a^2/10 lap)``
   (stresslet), read at sphere ``i`` through the Faxen laws ``(1 + a^2/6 lap)``
   (U), ``curl / 2`` (Omega) and ``(1 + a^2/10 lap) sym grad`` (E); derived
   symbolically (sympy) and checked in the tests against finite differences
   of the singular fields.  Self blocks ``1, (3/4) 1, (9/10) 1``.  The strain
   row carries ``-E`` so that the matrix is symmetric (reciprocal theorem).
2. Rigid spheres in a quiescent fluid have ``E = 0``: eliminating the stresslets
   (Schur complement) gives the far-field F-T mobility
   ``M_ff = M_FT,FT - M_FT,S M_SS^-1 M_S,FT`` (6N x 6N, ``ft_far_mobility``),
   and ``R_ff = M_ff^-1``.  ``level="FT"`` skips the stresslets (plain RPY
   F-T mobility, the literal step 1 of the brief): it is 4-5 % off for close
   chains (table below), which is why FTS is the default.
3. Lubrication: for every pair, add ``R2_exact - R2_ff`` (12 x 12, force-torque),
   the exact two-sphere resistance (Jeffrey & Onishi's ``X11A .. Y12C``) minus
   the two-sphere resistance of step 2 (``M_ff`` of the isolated pair,
   inverted).  The ten scalar corrections ``Delta(s)`` are tabulated once
   (``lubrication_tables``) as piecewise Chebyshev series in ``log(s - 2)``
   (near) and ``1/s`` (far), in the decoupled combinations ``11 +- 12``; below
   ``XI_MIN`` the lubrication asymptotes of JO (1984) take over.
4. ``R = R_ff + sum_pairs Delta_pair`` (6N x 6N); forces with zero torques:
   ``(U, Omega) = R^-1 (F, 0)``, so the torque-free mobility is the ``UU`` block
   of ``R^-1`` (``mobility_matrix``, 3N x 3N).

For N = 2 step 3 cancels step 2 exactly, so the result is the exact two-sphere
mobility at every separation (to the table accuracy, ~1e-12).

Planar motion (``planar_mobility``): with all centres, forces in ``z = 0`` and
torques along ``z``, the reflection ``z -> -z`` decouples ``(F_x, F_y, T_z,
S_xx - S_yy, S_xy, S_zz)`` from ``(F_z, T_x, T_y, S_xz, S_yz)``; the planar
problem is the exact restriction to the even set: far field 6N x 6N (3N after
the stresslets are eliminated), resistance 3N x 3N, result 2N x 2N.  Same code
path, with component selections.

Exact two-sphere resistance functions (``resistance_functions``)
----------------------------------------------------------------
From the machinery of ``twobody`` (imported, not copied): Jeffrey & Onishi's
series (``twobody._resistance_series``, 64 terms) for ``s >= 4`` and the
bispherical solutions (``twobody._bispherical_resistance``: Stimson-Jeffery,
Maude, Goldman-Cox-Brenner, O'Neill) for ``s < 4``; ``X11C +- X12C`` (rotation
about the line of centres, not in ``twobody``) from Jeffery's (1915) closed form
``X11C -+ X12C = sinh^3(alpha) sum_n (+-1)^(n+1) csch^3(n alpha)``,
``cosh alpha = s/2`` (checked against the method of images, which is exact
for this axisymmetric swirl, and the contact values ``(7/8) zeta(3)``,
``-(1/8) zeta(3)`` of JO 1984).

Accuracy (float64; reference = multipole-converged values of the brief)
-----------------------------------------------------------------------
Three spheres in a line, equal gaps ``g``, all pushed with ``F = 1`` along the
line; speeds of the end (= other end) and middle sphere::

    g      reference       stokesian FTS    stokesian FT     twobody pairwise   RPY
           end    middle   end    middle    end    middle    end    middle      end    middle
    0.01   1.9421 1.9485   1.9440 1.9491    1.8499 1.8600    1.8945 2.0973      1.9809 2.2463
    0.1    1.9092 1.9571   1.9121 1.9516    1.8238 1.8947    1.8698 2.0727      1.9500 2.2126
    1      1.6899 1.8381   1.6915 1.8358    1.6539 1.8312    1.6747 1.8641      1.7083 1.9259
    largest error          0.28 %           4.7 %            7.6 %              15 %

("twobody pairwise": cross blocks of ``twobody`` and its self corrections summed
over partners.)  Touching doublet along its axis: 1.55005 per sphere at gaps
1e-5 .. 1e-8 (both levels; exact for N = 2), Stimson & Jeffery 1.550; RPY
1.625.  N = 2: equal to ``twobody.mobility_functions`` to 3e-12 (gap 1e-5) and
1e-15 (s >= 2.1) at every separation tried, 3D and planar, any orientation.
SPD: random planar and 3D configurations of 2..12 spheres with gaps down to
1e-5: symmetric to ~1e-12 relative (nothing is symmetrised) and positive
definite; the smallest eigenvalue is the relative approach of the closest
pair, ``~2 (s - 2)`` (2.0e-5 at gap 1e-5), as it must be.  Exact resistance
tables: within 5e-12 (``(s - 2) Delta`` for the 1/xi row) of the exact
corrections on ``[2 + 1e-5, infinity)``.

Cost (measured: NumPy, one BLAS thread, best of 5 x 20 calls, on a shared
2-core machine; the times are dominated by Python overhead)::

    N                   3        8        12
    planar_mobility     0.65 ms  1.4 ms   2.2 ms
    mobility_matrix     1.0 ms   1.3 ms   2.4 ms

Flops: ``O(N^3)`` dense linear algebra plus ``O(N^2)`` pair work.  With ``f``
force-torque and ``p`` stresslet components per sphere (planar 3 + 3, 3D 6 + 5),
``n1 = f N``, ``n2 = p N``: Cholesky of ``M_SS`` ``n2^3/3``, the solve for
``M_SS^-1 M_S,FT`` ``2 n2^2 n1``, the product ``2 n1^2 n2``, inverse of ``M_ff``
``~2 n1^3``, inverse of ``R`` ``~2 n1^3`` (a Cholesky solve ``n1^3/3`` if only
``U = M F`` is needed): planar ``~225 N^3`` (0.39 Mflop at N = 12), 3D
``~1570 N^3`` (2.7 Mflop at N = 12).  Pair work ``~1.5 kflop`` per pair (far-field
blocks ~600, ten Chebyshev evaluations ~650 + one log, lubrication block ~300).

Porting to Warp (one thread block or one thread per ensemble)
-------------------------------------------------------------
Per-ensemble scratch (float64): ``M`` ``(n1 + n2)^2``, ``R`` ``n1^2``, output
``(3N)^2`` or ``(2N)^2``: planar N = 12 ``72^2 + 36^2 + 24^2 = 7056`` doubles
(56 KB), 3D N = 12 ``132^2 + 72^2 + 36^2 = 23904`` (191 KB); less if ``M_ff`` is
formed in place and only ``U = M F`` is returned (then ``R`` is factored and
solved once per force evaluation).  Steps:

1. pair loop (i < j): far-field blocks ``_far_pair_blocks`` (closed forms above;
   the planar ones are the rows/columns ``(x, y, Omega_z, S_0, S_1, S_2)``)
   written into ``M`` at ``(i, j)`` and, with ``n -> -n``, at ``(j, i)``;
   self blocks ``1, 3/4, 9/10``;
2. dense: Cholesky ``M_SS``, ``M_ff = M_FT,FT - M_FT,S M_SS^-1 M_S,FT``, Cholesky
   and inverse ``R = M_ff^-1`` (or ``K = 1 + L^T Delta L`` with ``M_ff = L L^T``, which
   avoids the explicit inverse: ``x = L K^-1 L^T b``);
3. pair loop: ``evaluate_lubrication`` (one log or one division, ten Clenshaw
   sums of degree 20) and ``pair_resistance`` (tensor forms in the unit vector
   ``e_ij``), added into ``R`` at the four ``(i, j)`` blocks;
4. Cholesky of ``R`` (it is SPD; a failed factorisation flags overlap), solve
   with ``(F, T = 0)``, read ``U`` (or invert and take the ``UU`` block).

Tables that must ship (``lubrication_tables(level)``, one set per level):
``coef`` float64 ``(NSEG_NEAR + 1, 10, DEGREE + 1) = (9, 10, 21)`` (1890 values,
15 KB), ``tail_regular`` (10), ``singular`` (10 x 3) and the scalars ``xi_min,
v0, inv_dv, s_join, u_scale``.  No other function of ``s`` is needed: the far
field is in closed form.  For ``s <= 2`` (overlap) the reference raises; a
device should clamp ``xi`` (e.g. to 1e-12) and rely on the repulsion.

Sources
-------
L. Durlofsky, J. F. Brady & G. Bossis, J. Fluid Mech. 180, 21 (1987);
J. F. Brady & G. Bossis, Annu. Rev. Fluid Mech. 20, 111 (1988);
D. J. Jeffrey & Y. Onishi, J. Fluid Mech. 139, 261 (1984);
S. Kim & S. J. Karrila, *Microhydrodynamics* (1991), ch. 7, 11;
G. B. Jeffery, Proc. Lond. Math. Soc. 14, 327 (1915);
A. K. Townsend, arXiv:1802.08226 (lubrication asymptotes for all functions);
J. W. Swan & J. F. Brady, Phys. Fluids 19, 113306 (2007) (Schur complement).
"""

from __future__ import annotations

import functools

import numpy as np

from . import twobody as _tb

__all__ = [
    "DEGREE", "LEVELS", "NSEG_NEAR", "ROWS", "S_JOIN", "XI_MIN",
    "evaluate_lubrication", "ft_far_mobility", "grand_far_mobility", "lubrication_tables",
    "mobility_matrix", "pair_resistance", "planar_mobility", "resistance_functions",
    "resistance_matrix", "two_sphere_far_resistance",
]

# ---------------------------------------------------------------------------
# Constants (units: a = 1, 6 pi eta a = 1)
# ---------------------------------------------------------------------------

MU_T, MU_R, MU_S = 1.0, 0.75, 0.9   # self mobilities: translation, rotation, stresslet (E = 0.9 S)
B_NORM, C_NORM = 2.0 / 3.0, 4.0 / 3.0   # 4 pi eta a^2 and 8 pi eta a^3 (JO normalisation of B and C)
LEVELS = ("FTS", "FT")

S_JOIN = 4.0        # tables: near segments (log(s - 2)) below, far segment (1/s) above
XI_MIN = 1e-5       # lower end of the near segments; asymptotic forms below
NSEG_NEAR = 8       # equal segments in v = log(s - 2) on [log XI_MIN, log(S_JOIN - 2)]
DEGREE = 20         # Chebyshev degree of every segment

# Rows of the correction tables: the decoupled two-sphere combinations ``11 + 12`` (p)
# and ``11 - 12`` (m) of Jeffrey & Onishi's resistance functions.  Row 0 is stored as
# (s - 2) * Delta(X11A - X12A) in the near segments (it diverges like 1 / (2 (s - 2))).
ROWS = ("XAm", "XAp", "YAp", "YAm", "YBp", "YBm", "YCp", "YCm", "XCp", "XCm")

# Lubrication singularities of the combinations for equal spheres (JO 1984 with
# lambda = 1; Townsend 2018): coefficients of (1/xi, log(1/xi), xi log(1/xi)).
_SINGULAR = {
    "XAm": (0.5, 9.0 / 20.0, 3.0 / 56.0), "XAp": (0.0, 0.0, 0.0),
    "YAp": (0.0, 0.0, 0.0), "YAm": (0.0, 1.0 / 3.0, 0.0),
    "YBp": (0.0, 0.0, 0.0), "YBm": (0.0, -0.5, -0.25),
    "YCp": (0.0, 0.25, 0.25), "YCm": (0.0, 3.0 / 20.0, 63.0 / 500.0),
    "XCp": (0.0, 0.0, 0.0), "XCm": (0.0, 0.0, -0.25),
}
_SING = np.array([_SINGULAR[k] for k in ROWS])          # (10, 3)


def _stresslet_basis():
    """Orthonormal basis ``B_a`` (``B_a : B_b = delta_ab``) of symmetric traceless 3 x 3 tensors.

    ``B_0, B_1, B_2`` are even under ``z -> -z`` (``xx - yy``, ``xy``, ``2zz - xx - yy``),
    ``B_3, B_4`` odd (``xz``, ``yz``).
    """
    B = np.zeros((5, 3, 3))
    h, q = np.sqrt(0.5), 1.0 / np.sqrt(6.0)
    B[0] = np.diag([h, -h, 0.0])
    B[1, 0, 1] = B[1, 1, 0] = h
    B[2] = np.diag([-q, -q, 2.0 * q])
    B[3, 0, 2] = B[3, 2, 0] = h
    B[4, 1, 2] = B[4, 2, 1] = h
    return B


_BASIS = _stresslet_basis()

# Component selections: per sphere (U or F) xyz, (Omega or T) xyz -> FT indices 0..5,
# stresslet basis 0..4.  Planar: (x, y, Omega_z) and the even stresslets.
_SEL = {
    "3d": (np.arange(6), np.arange(5), np.arange(3)),
    "planar": (np.array([0, 1, 5]), np.array([0, 1, 2]), np.array([0, 1])),
}


def _cross_matrix(n):
    """``[n]_x`` with ``[n]_x v = n x v``; ``n`` (..., 3) -> (..., 3, 3)."""
    z = np.zeros(n.shape[:-1])
    return np.stack([np.stack([z, -n[..., 2], n[..., 1]], -1),
                     np.stack([n[..., 2], z, -n[..., 0]], -1),
                     np.stack([-n[..., 1], n[..., 0], z], -1)], -2)


# ---------------------------------------------------------------------------
# Step 1-2: far-field grand mobility and its F-T reduction
# ---------------------------------------------------------------------------

def _far_pair_blocks(d):
    """Far-field pair blocks for separations ``d = x_i - x_j`` (P, 3) -> (P, 11, 11).

    Rows ``(U_i[3], Omega_i[3], -E_i[5])``, columns ``(F_j[3], T_j[3], S_j[5])``
    (stresslet in ``_BASIS``).  The formulas are those of the module docstring.
    """
    d = np.asarray(d, dtype=float)
    r = np.sqrt(np.einsum("pi,pi->p", d, d))
    n = d / r[:, None]
    P = len(r)
    r_ = r[:, None, None]
    eye = np.eye(3)
    nn = n[:, :, None] * n[:, None, :]
    nx = _cross_matrix(n)
    Bn = np.einsum("aij,pj->pai", _BASIS, n)                 # B_a . n        (P, 5, 3)
    nBn = np.einsum("pai,pi->pa", Bn, n)                     # n . B_a . n    (P, 5)
    nBBn = np.einsum("pai,pbi->pab", Bn, Bn)                 # n B_a B_b n    (P, 5, 5)
    nxBn = np.cross(n[:, None, :], Bn)                       # n x (B_a n)    (P, 5, 3)
    M = np.empty((P, 11, 11))
    M[:, 0:3, 0:3] = 0.75 / r_ * ((1 + 2 / (3 * r_ ** 2)) * eye + (1 - 2 / r_ ** 2) * nn)
    M[:, 0:3, 3:6] = -0.75 / r_ ** 2 * nx                     # U = (3/4r^2) T x n
    M[:, 3:6, 0:3] = -0.75 / r_ ** 2 * nx                     # Omega = (3/4r^2) F x n
    M[:, 3:6, 3:6] = 0.375 / r_ ** 3 * (3 * nn - eye)
    c1 = (-3 / r ** 2 + 8 / r ** 4)[:, None, None]
    US = 0.75 * (c1 * n[:, None, :] * nBn[:, :, None] - 3.2 / r_ ** 4 * Bn)       # (P, a, i)
    M[:, 0:3, 6:11] = US.transpose(0, 2, 1)
    M[:, 6:11, 0:3] = -US                                     # reciprocity: S-row = -E(F) = U(S) with n -> -n
    OS = 2.25 / r_ ** 3 * nxBn                                # (P, a, i), even in n
    M[:, 3:6, 6:11] = OS.transpose(0, 2, 1)
    M[:, 6:11, 3:6] = OS
    a3, a5 = (1 / r ** 3)[:, None, None], (1 / r ** 5)[:, None, None]
    M[:, 6:11, 6:11] = -0.75 * (2 * (-3 * a3 + 12 * a5) * nBBn
                                + (15 * a3 - 42 * a5) * nBn[:, :, None] * nBn[:, None, :]
                                - 2.4 * a5 * np.eye(5))
    return M


def _pairs(N):
    i, j = np.triu_indices(N, 1)
    return i, j


def grand_far_mobility(positions, planar=False):
    """Far-field grand mobility (RPY level with stresslets), symmetric.

    Parameters
    ----------
    positions : (N, 3) array (``planar=True``: (N, 2) or (N, 3) with z = 0)

    Returns
    -------
    (N*(f+p), N*(f+p)) array with ``f = 6, p = 5`` (3D) or ``f = 3, p = 3`` (planar):
    the first ``f N`` rows/columns are ``(U_i, Omega_i)`` / ``(F_i, T_i)`` sphere by
    sphere (3D: x, y, z, Omega_x, Omega_y, Omega_z; planar: x, y, Omega_z), the last
    ``p N`` the strain rows ``-E_i`` / stresslets ``S_i`` (basis ``_BASIS``).
    """
    pos = _as_positions(positions, planar)
    N = len(pos)
    ft, st, _ = _SEL["planar" if planar else "3d"]
    f, p = len(ft), len(st)
    sel = np.concatenate([ft, 6 + st])
    M = np.zeros((N * (f + p), N * (f + p)))
    idx = [np.concatenate([f * k + np.arange(f), f * N + p * k + np.arange(p)]) for k in range(N)]
    self_block = np.diag(np.concatenate([[MU_T] * 3, [MU_R] * 3, [MU_S] * 5]))[np.ix_(sel, sel)]
    for k in range(N):
        M[np.ix_(idx[k], idx[k])] = self_block
    i, j = _pairs(N)
    if len(i):
        blk = _far_pair_blocks(pos[i] - pos[j])[:, sel][:, :, sel]      # (P, f+p, f+p), d = x_i - x_j
        blk_t = _far_pair_blocks(pos[j] - pos[i])[:, sel][:, :, sel]
        for q, (a, b) in enumerate(zip(i, j)):
            M[np.ix_(idx[a], idx[b])] = blk[q]
            M[np.ix_(idx[b], idx[a])] = blk_t[q]
    return M


def ft_far_mobility(positions, planar=False, level="FTS"):
    """Far-field force-torque mobility ``M_ff`` (step 2): (fN, fN), f = 6 (3D) or 3 (planar).

    ``level="FTS"``: stresslets eliminated for rigid spheres (``E = 0``),
    ``M_FT,FT - M_FT,S M_SS^-1 M_S,FT``; ``level="FT"``: the RPY F-T block alone.
    """
    _check_level(level)
    M = grand_far_mobility(positions, planar)
    n_ft = len(_as_positions(positions, planar)) * (3 if planar else 6)
    A = M[:n_ft, :n_ft]
    if level == "FT":
        return A
    Bm, C = M[:n_ft, n_ft:], M[n_ft:, n_ft:]
    return A - Bm @ np.linalg.solve(C, Bm.T)


# ---------------------------------------------------------------------------
# Exact two-sphere resistance functions
# ---------------------------------------------------------------------------

def _xc_exact(s):
    """``(X11C + X12C, X11C - X12C)`` (units 8 pi eta a^3) of Jeffery (1915), one ``s > 2``.

    Both spheres rotating about the line of centres: with ``cosh(alpha) = s/2``,
    equal rotations ``sinh^3(alpha) sum_{n>=1} (-1)^(n+1) csch^3(n alpha)``, opposite
    rotations (the sphere-wall problem) ``sinh^3(alpha) sum_{n>=1} csch^3(n alpha)``.
    """
    al = float(_tb._alpha(float(s)))
    nmax = int(np.ceil(14.0 / al)) + 4                       # csch^3 (n alpha) < exp(-40)
    n = np.arange(1, nmax + 1, dtype=float)
    x = n * al
    # sinh^3(alpha) / sinh^3(n alpha), written to avoid overflow at large n alpha
    ratio = (np.sinh(al) * 2.0 * np.exp(-x) / -np.expm1(-2.0 * x)) ** 3
    sign = np.where(n % 2 == 1, 1.0, -1.0)
    return float(np.sum((sign * ratio)[::-1])), float(np.sum(ratio[::-1]))


def resistance_functions(s):
    """Exact two-sphere resistance functions of equal spheres, JO normalisation.

    Parameters
    ----------
    s : float or array_like, centre distance / radius, ``s - 2 >= 1e-9``

    Returns
    -------
    dict with keys ``X11A X12A Y11A Y12A Y11B Y12B X11C X12C Y11C Y12C`` (arrays of
    the shape of ``s``).  A by ``6 pi eta a``, B by ``4 pi eta a^2``, C by
    ``8 pi eta a^3``; forces and torques exerted on the fluid by the spheres.
    Tensor forms (``d`` the unit vector from sphere 1 to sphere 2)::

        A_ab = XabA dd + YabA (1 - dd),   C_ab = XabC dd + YabC (1 - dd),
        T_1 = Y11B U_1 x d + Y12B U_2 x d (times 4 pi eta a^2), and 1 <-> 2, d -> -d.

    ``s >= 4``: Jeffrey-Onishi series; ``s < 4``: bispherical solutions (both from
    ``twobody``); X-C: Jeffery's closed form.
    """
    s_arr = np.asarray(s, dtype=float)
    flat = s_arr.ravel()
    if not np.all(np.isfinite(flat)) or np.any(flat - 2.0 < _tb.XI_REFERENCE_MIN):
        raise ValueError(f"need finite s with s - 2 >= {_tb.XI_REFERENCE_MIN:g}")
    out = np.empty((10, flat.size))     # order X11A X12A Y11A Y12A Y11B Y12B X11C X12C Y11C Y12C
    far = flat >= _tb.S_SERIES
    if far.any():
        xa11, xa12, ya11, ya12, yb11, yb12, yc11, yc12 = _tb._resistance_series(flat[far])
        out[0, far], out[1, far], out[2, far], out[3, far] = xa11, xa12, ya11, ya12
        out[4, far], out[5, far], out[8, far], out[9, far] = yb11, yb12, yc11, yc12
    for k in np.flatnonzero(~far):
        r = _tb._bispherical_resistance(flat[k])
        ft, tt, fr, tr = (float(v) for v in r["same"])          # U1 = U2 (perp.), Omega1 = -Omega2
        fo, to, fro, tro = (float(v) for v in r["opposite"])   # U1 = -U2, Omega1 = Omega2
        xp, xm = float(r["xa_p"]), float(r["xa_m"])
        ybp, ybm = 2.0 * tt, -2.0 * to                          # Y11B +- Y12B (see twobody)
        out[0, k], out[1, k] = 0.5 * (xp + xm), 0.5 * (xp - xm)
        out[2, k], out[3, k] = 0.5 * (ft + fo), 0.5 * (ft - fo)
        out[4, k], out[5, k] = 0.5 * (ybp + ybm), 0.5 * (ybp - ybm)
        out[8, k], out[9, k] = 0.5 * (tro + tr), 0.5 * (tro - tr)   # Y11C + Y12C = tro, Y11C - Y12C = tr
    for k, sk in enumerate(flat):
        cp, cm = _xc_exact(sk)
        out[6, k], out[7, k] = 0.5 * (cp + cm), 0.5 * (cp - cm)
    keys = ("X11A", "X12A", "Y11A", "Y12A", "Y11B", "Y12B", "X11C", "X12C", "Y11C", "Y12C")
    return {key: out[q].reshape(s_arr.shape) for q, key in enumerate(keys)}


def _functions_to_rows(fx):
    """JO functions (dict or (10, ...) in the key order above) -> the ten ``ROWS`` combinations."""
    if isinstance(fx, dict):
        fx = np.array([fx[k] for k in ("X11A", "X12A", "Y11A", "Y12A", "Y11B", "Y12B",
                                       "X11C", "X12C", "Y11C", "Y12C")])
    xa11, xa12, ya11, ya12, yb11, yb12, xc11, xc12, yc11, yc12 = fx
    return np.array([xa11 - xa12, xa11 + xa12, ya11 + ya12, ya11 - ya12, yb11 + yb12, yb11 - yb12,
                     yc11 + yc12, yc11 - yc12, xc11 + xc12, xc11 - xc12])


def _rows_to_functions(rows):
    """Inverse of ``_functions_to_rows``: (10, ...) rows -> (10, ...) functions in JO key order."""
    xam, xap, yap, yam, ybp, ybm, ycp, ycm, xcp, xcm = rows
    h = 0.5
    return np.array([h * (xap + xam), h * (xap - xam), h * (yap + yam), h * (yap - yam),
                     h * (ybp + ybm), h * (ybp - ybm), h * (xcp + xcm), h * (xcp - xcm),
                     h * (ycp + ycm), h * (ycp - ycm)])


def two_sphere_far_resistance(s, level="FTS"):
    """The ten resistance functions of the far-field model for an isolated pair (JO normalisation).

    ``R2_ff = M_ff(pair)^-1`` read off at ``d = e_z``; returns (10, len(s)) in the key
    order of ``resistance_functions``.  Used for the lubrication correction.
    """
    _check_level(level)
    s = np.atleast_1d(np.asarray(s, dtype=float))
    out = np.empty((10, s.size))
    for k, sk in enumerate(s):
        R = np.linalg.inv(ft_far_mobility(np.array([[0.0, 0.0, 0.0], [0.0, 0.0, sk]]), level=level))
        # sphere 1: F 0..2, T 3..5; sphere 2: F 6..8, T 9..11; d = +z; T_1 = (2/3) Y11B U_1 x d
        out[:, k] = (R[2, 2], R[2, 8], R[0, 0], R[0, 6], -R[4, 0] / B_NORM, -R[4, 6] / B_NORM,
                     R[5, 5] / C_NORM, R[5, 11] / C_NORM, R[3, 3] / C_NORM, R[3, 9] / C_NORM)
    return out


# ---------------------------------------------------------------------------
# Step 3: tables of the lubrication corrections Delta = R2_exact - R2_ff
# ---------------------------------------------------------------------------

def _cheb_nodes(deg):
    return _tb._cheb_points(deg)


def _singular_part(xi):
    """(10, ...) lubrication singular parts ``a / xi + b L + c xi L`` of the ROWS, ``L = log(1/xi)``."""
    xi = np.asarray(xi, dtype=float)
    L = -np.log(xi)
    a, b, c = (_SING[:, k].reshape((10,) + (1,) * xi.ndim) for k in range(3))
    return a / xi + b * L + c * xi * L


@functools.cache
def _exact_rows_at(s_tuple):
    s = np.array(s_tuple)
    return _functions_to_rows(resistance_functions(s))


@functools.lru_cache(maxsize=4)
def _build_tables(level="FTS", xi_min=XI_MIN, nseg=NSEG_NEAR, deg=DEGREE, s_join=S_JOIN):
    x = _cheb_nodes(deg)
    v0, v1 = np.log(xi_min), np.log(s_join - 2.0)
    dv = (v1 - v0) / nseg
    xi_near = np.exp(v0 + dv * (np.arange(nseg)[:, None] + 0.5 * (x[None, :] + 1.0)))   # (nseg, deg+1)
    s_far = 2.0 * s_join / (x + 1.0)                       # u = 1/s = (x + 1) / (2 s_join)
    s_all = np.concatenate([2.0 + xi_near.ravel(), s_far, [2.0 + xi_min]])
    exact = _exact_rows_at(tuple(s_all))
    ff = _functions_to_rows(two_sphere_far_resistance(s_all, level))
    delta = exact - ff                                     # (10, n)
    coef = np.zeros((nseg + 1, 10, deg + 1))
    nn = nseg * (deg + 1)
    near = delta[:, :nn].reshape(10, nseg, deg + 1).copy()
    near[0] *= xi_near                                     # row 0: xi * Delta(X11A - X12A)
    for i in range(nseg):
        coef[i] = _tb._cheb_coefficients(near[:, i], deg)
    coef[nseg] = _tb._cheb_coefficients(delta[:, nn:nn + deg + 1], deg)
    # tail below xi_min: Delta(xi) = Delta(xi_min) + sing(xi) - sing(xi_min)
    tail0 = delta[:, -1] - _singular_part(np.array(xi_min))
    coef.setflags(write=False)
    tail0.setflags(write=False)
    return {"coef": coef, "tail_regular": tail0, "singular": _SING.copy(), "level": level,
            "xi_min": float(xi_min), "v0": float(v0), "inv_dv": float(1.0 / dv), "nseg_near": int(nseg),
            "degree": int(deg), "s_join": float(s_join), "u_scale": float(2.0 * s_join)}


def lubrication_tables(level="FTS") -> dict:
    """Coefficient tables of the ten lubrication corrections (for a device port; a fresh copy).

    Keys: ``coef`` (nseg_near + 1, 10, degree + 1) Chebyshev coefficients, rows ``ROWS``
    (``Delta`` of ``X11A - X12A, X11A + X12A, Y11A + Y12A, Y11A - Y12A, Y11B + Y12B,
    Y11B - Y12B, Y11C + Y12C, Y11C - Y12C, X11C + X12C, X11C - X12C``); near segment
    ``k < nseg_near`` covers ``v = log(s - 2)`` in ``v0 + [k, k + 1] / inv_dv``, and
    stores row 0 times ``(s - 2)``; the far segment covers ``u = 1/s`` in
    ``[0, 1/s_join]`` with ``x = u * u_scale - 1``.  Below ``xi_min``:
    ``Delta = tail_regular + a / xi + b L + c xi L`` with ``(a, b, c) = singular``
    (10, 3), ``L = log(1 / xi)``.  See ``evaluate_lubrication``.
    """
    _check_level(level)
    t = _build_tables(level)
    return {k: (np.array(v) if isinstance(v, np.ndarray) else v) for k, v in t.items()}


def evaluate_lubrication(s, level="FTS", tables=None):
    """The ten corrections ``Delta(s)`` (JO key order X11A .. Y12C, JO normalisation), (10, P).

    Scalar recipe per pair (what a Warp function does)::

        xi = s - 2
        if s >= s_join:   seg = nseg; x = u_scale / s - 1;  mult0 = 1
        elif xi >= xi_min: t = (log(xi) - v0) inv_dv; seg = min(int(t), nseg - 1)
                          x = 2 (t - seg) - 1;          mult0 = 1 / xi
        else:             rows = tail_regular + a/xi + b L + c xi L   (L = -log xi)
        rows[r] = Clenshaw(coef[seg, r], x)  (r = 0..9);  rows[0] *= mult0
        X11A = (rows[1] + rows[0]) / 2, X12A = (rows[1] - rows[0]) / 2, ...
    """
    tb = _build_tables(level) if tables is None else tables
    s = np.atleast_1d(np.asarray(s, dtype=float))
    if np.any(~np.isfinite(s)) or np.any(s <= 2.0):
        raise ValueError("overlapping or invalid pair (need s > 2)")
    coef = tb["coef"]
    nseg, deg = tb["nseg_near"], tb["degree"]
    xi = s - 2.0
    far = s >= tb["s_join"]
    tail = ~far & (xi < tb["xi_min"])
    t = np.where(far | tail, 0.0, (np.log(np.maximum(xi, tb["xi_min"])) - tb["v0"]) * tb["inv_dv"])
    seg = np.where(far, nseg, np.minimum(t.astype(np.int64), nseg - 1))
    x = np.where(far, tb["u_scale"] / s - 1.0, 2.0 * (t - seg) - 1.0)
    c = coef[seg]                                           # (P, 10, deg + 1)
    b1 = np.zeros((10, s.size))
    b2 = np.zeros((10, s.size))
    x2 = 2.0 * x
    for k in range(deg, 0, -1):
        b1, b2 = c[:, :, k].T + x2 * b1 - b2, b1
    rows = c[:, :, 0].T + x * b1 - b2
    rows[0] = np.where(far, rows[0], rows[0] / xi)
    if tail.any():
        rt = tb["tail_regular"][:, None] + _singular_part(xi[tail])
        rows[:, tail] = rt
    return _rows_to_functions(rows)


# ---------------------------------------------------------------------------
# Pair resistance blocks (exact, far-field or corrections) from the ten scalars
# ---------------------------------------------------------------------------

def pair_resistance(e, fx):
    """12 x 12 force-torque resistance of pairs from JO scalars, in project units.

    ``e`` (P, 3): unit vectors from sphere 1 to sphere 2; ``fx`` (10, P) scalars in JO
    key order and normalisation.  Returns (P, 12, 12) mapping ``(U1, Omega1, U2,
    Omega2)`` to ``(F1, T1, F2, T2)``.
    """
    e = np.asarray(e, dtype=float)
    xa11, xa12, ya11, ya12, yb11, yb12, xc11, xc12, yc11, yc12 = (np.asarray(v)[:, None, None] for v in fx)
    ee = e[:, :, None] * e[:, None, :]
    perp = np.eye(3) - ee
    eps = -_cross_matrix(e)                     # (eps . e) U = U x e
    A11, A12 = xa11 * ee + ya11 * perp, xa12 * ee + ya12 * perp
    C11 = C_NORM * (xc11 * ee + yc11 * perp)
    C12 = C_NORM * (xc12 * ee + yc12 * perp)
    B11, B12 = B_NORM * yb11 * eps, B_NORM * yb12 * eps          # T1 <- U1, T1 <- U2
    B22, B21 = -B11, -B12                                         # d -> -d for sphere 2
    P = len(e)
    R = np.zeros((P, 12, 12))
    sl = [slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)]   # F1/U1, T1/Om1, F2/U2, T2/Om2
    blocks = {(0, 0): A11, (0, 2): A12, (2, 0): A12, (2, 2): A11,
              (1, 0): B11, (1, 2): B12, (3, 0): B21, (3, 2): B22,
              (1, 1): C11, (1, 3): C12, (3, 1): C12, (3, 3): C11}
    for (a, b), blk in blocks.items():
        R[:, sl[a], sl[b]] = blk
        if a in (1, 3) and b in (0, 2):
            R[:, sl[b], sl[a]] = blk.transpose(0, 2, 1)          # F <- Omega: B~ = B^T
    return R


# ---------------------------------------------------------------------------
# Step 4: total resistance and torque-free mobility
# ---------------------------------------------------------------------------

def resistance_matrix(positions, planar=False, level="FTS", lubrication=True):
    """Force-torque resistance ``R = M_ff^-1 + sum_pairs (R2_exact - R2_ff)``: (fN, fN).

    Layout sphere by sphere: 3D ``(x, y, z, Omega_x, Omega_y, Omega_z)``, planar
    ``(x, y, Omega_z)``.  ``lubrication=False`` returns ``R_ff`` alone.
    """
    pos = _as_positions(positions, planar)
    N = len(pos)
    ft, _, _ = _SEL["planar" if planar else "3d"]
    f = len(ft)
    R = np.linalg.inv(ft_far_mobility(pos, planar, level))
    if not lubrication:
        return R
    i, j = _pairs(N)
    if len(i) == 0:
        return R
    d = pos[j] - pos[i]
    s = np.sqrt(np.einsum("pi,pi->p", d, d))
    blocks = pair_resistance(d / s[:, None], evaluate_lubrication(s, level))
    sel = np.concatenate([ft, 6 + ft])
    blocks = blocks[:, sel][:, :, sel]
    for q, (a, b) in enumerate(zip(i, j)):
        ix = np.concatenate([f * a + np.arange(f), f * b + np.arange(f)])
        R[np.ix_(ix, ix)] += blocks[q]
    return R


def _torque_free(R, N, f, t):
    """UU block of R^-1 (forces with zero torques): (tN, tN)."""
    Minv = np.linalg.inv(R)
    u = (f * np.arange(N)[:, None] + np.arange(t)[None, :]).ravel()
    return Minv[np.ix_(u, u)]


def mobility_matrix(positions, level="FTS", lubrication=True):
    """Torque-free translational mobility of N spheres, (3N, 3N), units of ``mu_t``.

    ``positions`` (N, 3), any 3D configuration with all gaps ``s - 2 > 0`` (accurate
    for gaps down to 1e-5 a; asymptotic lubrication forms below).  ``U = M F``
    sphere by sphere (x, y, z).
    """
    pos = _as_positions(positions, False)
    return _torque_free(resistance_matrix(pos, False, level, lubrication), len(pos), 6, 3)


def planar_mobility(positions_xy, level="FTS", lubrication=True):
    """Torque-free in-plane mobility of N spheres with centres in z = 0, (2N, 2N).

    ``positions_xy`` (N, 2) (or (N, 3) with z = 0).  Equal to the in-plane rows and
    columns of ``mobility_matrix`` (the reduced problem is exact by symmetry).
    """
    pos = _as_positions(positions_xy, True)
    return _torque_free(resistance_matrix(pos, True, level, lubrication), len(pos), 3, 2)


# ---------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------

def _check_level(level):
    if level not in LEVELS:
        raise ValueError(f"level must be one of {LEVELS}, got {level!r}")


def _as_positions(positions, planar):
    pos = np.asarray(positions, dtype=float)
    if pos.ndim != 2 or pos.shape[1] not in (2, 3):
        raise ValueError("positions must have shape (N, 2) or (N, 3)")
    if pos.shape[1] == 2:
        pos = np.concatenate([pos, np.zeros((len(pos), 1))], axis=1)
    if planar and np.any(pos[:, 2] != 0.0):
        raise ValueError("planar positions must lie in z = 0")
    return pos
