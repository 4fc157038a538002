"""Stokesian-dynamics mobility (warp_vortex.model.stokesian) against independent yardsticks.

Yardsticks: the exact two-sphere functions of ``twobody`` (N = 2 and the far-field
series), multipole-converged three-sphere speeds and Stimson & Jeffery's doublet
(published values), the method of images (rotation about the line of centres),
Jeffrey & Onishi's lubrication asymptotes, the Stokeslet / rotlet / stresslet
fields differentiated numerically (far-field blocks), RPY at large separations,
and structure (symmetry, positive definiteness).  Units: a = 1, 6 pi eta a = 1.
"""

import numpy as np
import pytest

import warp_vortex as wv
from warp_vortex.model import stokesian as sd
from warp_vortex.model import twobody as tb

from . import reference as ref

# Three spheres in a line, equal gaps g, equal forces along the line:
# multipole-converged speeds (end sphere, middle sphere), from the brief.
TRIPLET = {0.01: (1.9421, 1.9485), 0.1: (1.9092, 1.9571), 1.0: (1.6899, 1.8381)}


def two_sphere_reference(e, s, dim=3):
    """Exact torque-free mobility of a pair from twobody.  Not an independent path for the pair functions:
    ``stokesian`` builds its lubrication from the same resistance functions of ``twobody``, which
    test_twobody.py checks against published values; what this checks is how ``stokesian`` assembles
    and inverts them into the pair's mobility."""
    x11, x12, y11, y12 = tb.mobility_functions(s)
    e = np.asarray(e, dtype=float)[:dim]
    e = e / np.linalg.norm(e)
    ee = np.outer(e, e)
    P = np.eye(dim) - ee
    m11, m12 = x11 * ee + y11 * P, x12 * ee + y12 * P
    return np.block([[m11, m12], [m12, m11]])


def triplet(g):
    x = np.array([0.0, 2.0 + g, 4.0 + 2.0 * g])
    return np.c_[x, 0 * x, 0 * x]


# ---------------------------------------------------------------------------
# Far field
# ---------------------------------------------------------------------------

def _fields(x, F, T, S):
    """Raw singular fields of sphere j at x (relative position), times 1/(8 pi eta) = 3/4."""
    r = np.linalg.norm(x)
    return (0.75 * (F / r + x * (x @ F) / r ** 3),                # Stokeslet
            0.75 * np.cross(T, x) / r ** 3,                       # rotlet
            0.75 * (-3.0 * x * (x @ S @ x) / r ** 5))             # stresslet (exerted on the fluid)


def _lap(f, x, h=2e-3):
    out = -6.0 * f(x)
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        out = out + f(x + e) + f(x - e)
    return out / h ** 2


def _grad(f, x, h=1e-3):
    """G[k] = d f / d x_k, fourth-order central differences."""
    rows = []
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        rows.append((-f(x + 2 * e) + 8 * f(x + e) - 8 * f(x - e) + f(x - 2 * e)) / (12 * h))
    return np.array(rows)


def test_far_field_blocks_are_the_faxen_images_of_the_singular_fields():
    # Field of sphere j: Stokeslet (1 + lap/6), rotlet, stresslet (1 + lap/10); read at
    # sphere i with Faxen: U (1 + lap/6), Omega = curl/2, E = (1 + lap/10) sym grad.
    # The fields are biharmonic, so (1 + a lap)(1 + b lap) = 1 + (a + b) lap here.
    rng = np.random.default_rng(7)
    for _ in range(3):
        d = rng.normal(size=3)
        d *= rng.uniform(2.2, 4.0) / np.linalg.norm(d)
        M = sd._far_pair_blocks(d[None])[0]
        sources = [("F", k) for k in range(3)] + [("T", k) for k in range(3)] + [("S", a) for a in range(5)]
        for col, (kind, k) in enumerate(sources):
            F, T, S = np.zeros(3), np.zeros(3), np.zeros((3, 3))
            if kind == "F":
                F[k] = 1.0
            elif kind == "T":
                T[k] = 1.0
            else:
                S = sd._BASIS[k]
            c_src = {"F": 1 / 6, "T": 0.0, "S": 1 / 10}[kind]
            raw = lambda x: sum(_fields(x, F, T, S))                                   # noqa: E731
            def g(x, c):
                return raw(x) + c * _lap(raw, x)
            U = g(d, c_src + 1 / 6)
            G = _grad(lambda x: g(x, 0.0), d)
            omega = 0.5 * np.array([G[1, 2] - G[2, 1], G[2, 0] - G[0, 2], G[0, 1] - G[1, 0]])
            Gs = _grad(lambda x: g(x, c_src + 1 / 10), d)
            E = 0.5 * (Gs + Gs.T)
            s_row = -np.einsum("aij,ij->a", sd._BASIS, E)
            np.testing.assert_allclose(M[0:3, col], U, atol=2e-6, err_msg=f"U <- {kind}{k}")
            np.testing.assert_allclose(M[3:6, col], omega, atol=2e-6, err_msg=f"Omega <- {kind}{k}")
            np.testing.assert_allclose(M[6:11, col], s_row, atol=2e-6, err_msg=f"-E <- {kind}{k}")


def test_stresslet_basis_is_orthonormal_and_traceless():
    B = sd._BASIS
    np.testing.assert_allclose(np.einsum("aij,bij->ab", B, B), np.eye(5), atol=1e-15)
    np.testing.assert_allclose(np.einsum("aii->a", B), 0.0, atol=1e-15)
    np.testing.assert_allclose(B, B.transpose(0, 2, 1))


def test_grand_far_mobility_symmetric_positive_definite():
    rng = np.random.default_rng(11)
    for n, planar in [(2, False), (5, True), (9, False), (12, True)]:
        pos = ref.random_spheres(rng, n, 1e-5, planar=planar)
        M = sd.grand_far_mobility(pos, planar=planar)
        np.testing.assert_allclose(M, M.T, atol=1e-14)
        assert np.linalg.eigvalsh(M).min() > 0.05
        assert np.linalg.eigvalsh(sd.ft_far_mobility(pos, planar=planar)).min() > 0.05


def test_two_sphere_far_field_agrees_with_exact_expansion():
    # The FTS far field reproduces the exact two-sphere mobility (twobody) to
    # x11a: 1 - 15/4 s^-4 (+ O(s^-6)), x12a, y12a: RPY (+ O(s^-7)), y11a: 1 (+ O(s^-6));
    # the F-T level (no stresslet) misses the s^-4 term.
    for s in (10.0, 20.0, 40.0):
        M = sd.ft_far_mobility(np.array([[0, 0, 0], [0, 0, s]]), level="FTS")
        x11, x12, y11, y12 = tb.mobility_functions(s)
        assert abs(M[2, 2] - x11) * s ** 6 < 25
        assert abs(M[0, 0] - y11) * s ** 6 < 5
        assert abs(M[2, 8] - x12) * s ** 7 < 80
        assert abs(M[0, 6] - y12) * s ** 7 < 80
        assert abs((1 - M[2, 2]) * s ** 4 - 15 / 4) < 40 / s ** 2
        MFT = sd.ft_far_mobility(np.array([[0, 0, 0], [0, 0, s]]), level="FT")
        assert MFT[2, 2] == 1.0


def test_rotation_couplings_agree_with_exact_two_sphere_mobility():
    # Exact F-T mobility of a pair = inverse of the exact resistance (JO functions);
    # the far field must match it to leading order in every rotational block.
    for s in (15.0, 30.0):
        fx = sd.resistance_functions(s)
        Rex = sd.pair_resistance(np.array([[0.0, 0.0, 1.0]]),
                                 np.array([[fx[k]] for k in fx]))[0]
        Mex = np.linalg.inv(Rex)
        Mff = sd.ft_far_mobility(np.array([[0, 0, 0], [0, 0, s]]))
        for (i, j), lead in [((3, 3), 0.75), ((5, 11), 0.75 / s ** 3), ((3, 9), -0.375 / s ** 3),
                             ((4, 6), 0.75 / s ** 2), ((3, 1), 0.0)]:
            assert abs(Mex[i, j] - lead) < 2.0 / s ** 4 + 1e-15, (s, i, j, Mex[i, j], lead)
            assert abs(Mff[i, j] - Mex[i, j]) < 2.0 / s ** 4 + 1e-15, (s, i, j)


# ---------------------------------------------------------------------------
# Exact two-sphere resistance functions and the lubrication tables
# ---------------------------------------------------------------------------

def test_bispherical_and_series_resistance_agree():
    # Mapping of the bispherical "same"/"opposite" problems onto JO's X, Y functions
    # (signs of B, pairing of C) checked against the independent far-field series.
    keys = ("X11A", "X12A", "Y11A", "Y12A", "Y11B", "Y12B", "Y11C", "Y12C")
    for s in (3.2, 3.7, 3.999):
        exact = sd.resistance_functions(s)           # bispherical below s = 4
        series = tb._resistance_series(s, 150)
        for k, v in zip(keys, series):
            assert abs(exact[k] - float(v)) < 1e-10, (s, k)


def _xc_images(s, w1, w2):
    """Torque on sphere 1 (units 8 pi eta a^3) by rotlet images, spheres rotating about the axis."""
    centre = (0.0, s)
    new = [[(0.0, w1)], [(s, w2)]]
    torque = w1
    for _ in range(2000):
        nxt = [[], []]
        for src in (0, 1):
            dst = 1 - src
            for z, q in new[src]:
                D = abs(z - centre[dst])
                nxt[dst].append((centre[dst] + (z - centre[dst]) / D ** 2, -q / D ** 3))
        new = nxt
        torque += sum(q for _, q in new[0])
        if max(abs(q) for lst in new for _, q in lst) < 1e-18:
            break
    return torque


def test_xc_closed_form_against_images_and_contact_values():
    for s in (2.2, 2.5, 3.0, 5.0, 12.0):
        fx = sd.resistance_functions(s)
        assert abs(fx["X11C"] - _xc_images(s, 1.0, 0.0)) < 1e-13
        assert abs(fx["X12C"] - _xc_images(s, 0.0, 1.0)) < 1e-13
    zeta3 = 1.2020569031595942
    xi = 1e-6
    fx = sd.resistance_functions(2 + xi)
    L = np.log(1 / xi)
    assert abs(fx["X11C"] - (7 / 8 * zeta3 - xi * L / 8)) < 5 * xi       # JO 1984 / Townsend (26)
    assert abs(fx["X12C"] - (-zeta3 / 8 + xi * L / 8)) < 5 * xi


def test_lubrication_singularities_of_exact_functions():
    # exact - (a/xi + b L + c xi L) with JO's coefficients must tend to a constant
    xis = np.array([1e-4, 1e-5, 1e-6])
    rows = sd._functions_to_rows(sd.resistance_functions(2 + xis))
    reg = rows - sd._singular_part(xis)
    spread = np.abs(reg[:, 0] - reg[:, 2])
    assert np.all(spread < 3e-4), spread
    # and the tables' tail agrees with the exact functions below XI_MIN
    d_exact = rows[:, 2] - sd._functions_to_rows(sd.two_sphere_far_resistance(2 + 1e-6))[:, 0]
    d_tab = sd._functions_to_rows(sd.evaluate_lubrication(np.array([2 + 1e-6])))[:, 0]
    scale = np.maximum(1.0, np.abs(d_exact))
    assert np.all(np.abs(d_tab - d_exact) / scale < 3e-5)


@pytest.mark.parametrize("level", sd.LEVELS)
def test_tables_reproduce_exact_corrections(level):
    s = np.concatenate([2 + np.geomspace(1.3e-5, 1.97, 23), [3.3, 4.0, 4.7, 7.0, 13.0, 55.0, 400.0]])
    exact = (sd._functions_to_rows(sd.resistance_functions(s))
             - sd._functions_to_rows(sd.two_sphere_far_resistance(s, level)))
    tab = sd._functions_to_rows(sd.evaluate_lubrication(s, level))
    weight = np.ones_like(exact)
    weight[0] = np.where(s < 4, s - 2, 1.0)          # 1/xi divergence of Delta(X11A - X12A)
    assert np.max(np.abs(tab - exact) * weight) < 1e-10
    # continuity across XI_MIN (table -> asymptotic tail)
    a = sd.evaluate_lubrication(np.array([2 + sd.XI_MIN * (1 + 1e-9), 2 + sd.XI_MIN * (1 - 1e-9)]), level)
    np.testing.assert_allclose(a[:, 0], a[:, 1], rtol=1e-6, atol=1e-9)


def test_pair_resistance_assembly_matches_far_field_inverse():
    # the ten scalars + tensor forms rebuild the full 12 x 12 pair resistance at any orientation
    rng = np.random.default_rng(5)
    for s in (2.3, 5.0):
        e = rng.normal(size=3)
        e /= np.linalg.norm(e)
        R = np.linalg.inv(sd.ft_far_mobility(np.array([np.zeros(3), s * e])))
        Ra = sd.pair_resistance(e[None], sd.two_sphere_far_resistance(s))[0]
        np.testing.assert_allclose(Ra, R, atol=1e-13)


# ---------------------------------------------------------------------------
# Many-body mobility
# ---------------------------------------------------------------------------

@pytest.mark.parametrize("level", sd.LEVELS)
def test_two_spheres_exact_at_every_separation(level):
    rng = np.random.default_rng(2)
    for s in (2 + 1e-5, 2 + 1e-4, 2.003, 2.1, 2.7, 3.9999, 4.0, 6.5, 50.0):
        e = rng.normal(size=3)
        e /= np.linalg.norm(e)
        M = sd.mobility_matrix(np.array([[0.4, -1.0, 2.0], [0.4, -1.0, 2.0] + s * e]), level=level)
        np.testing.assert_allclose(M, two_sphere_reference(e, s), rtol=0, atol=1e-8, err_msg=f"s={s}")
        ep = np.array([e[0], e[1], 0.0])
        ep /= np.linalg.norm(ep)
        Mp = sd.planar_mobility(np.array([[1.0, 2.0], [1.0, 2.0] + s * ep[:2]]), level=level)
        np.testing.assert_allclose(Mp, two_sphere_reference(ep, s, 2), rtol=0, atol=1e-8, err_msg=f"s={s}")


def test_two_spheres_below_table_range():
    s = 2 + 1e-7              # asymptotic tail of the tables
    M = sd.mobility_matrix(np.array([[0, 0, 0], [s, 0, 0]]))
    np.testing.assert_allclose(M, two_sphere_reference([1, 0, 0], s), atol=2e-5)


@pytest.mark.parametrize("g", sorted(TRIPLET))
def test_triplet_multipole_reference(g):
    want_end, want_mid = TRIPLET[g]
    F = np.zeros(9)
    F[0::3] = 1.0
    U = sd.mobility_matrix(triplet(g)) @ F
    assert abs(U[0] / want_end - 1) < 0.004 and abs(U[6] / want_end - 1) < 0.004  # largest measured: 0.28 %
    assert abs(U[3] / want_mid - 1) < 0.004
    assert np.allclose(U[[1, 2, 4, 5, 7, 8]], 0.0, atol=1e-12)
    Up = sd.planar_mobility(triplet(g)[:, :2]) @ np.tile([1.0, 0.0], 3)
    np.testing.assert_allclose(Up[0::2], U[0::3], rtol=1e-12)


def test_triplet_needs_stresslets_and_beats_pairwise():
    # documents the choice of the FTS level: F-T alone and pairwise superposition are off
    g = 0.01
    F = np.zeros(9)
    F[0::3] = 1.0
    want = np.array(TRIPLET[g])
    ft = (sd.mobility_matrix(triplet(g), level="FT") @ F)[[0, 3]]
    fts = (sd.mobility_matrix(triplet(g)) @ F)[[0, 3]]
    pairwise = (wv.mobility_matrix(triplet(g), "twobody") @ F)[[0, 3]]  # exact pairs, superposed
    assert np.max(np.abs(ft / want - 1)) > 0.03
    assert np.max(np.abs(pairwise / want - 1)) > 0.05  # measured 7.6 % (the middle sphere)
    assert np.max(np.abs(fts / want - 1)) < 0.002


def test_touching_doublet_stimson_jeffery():
    for xi in (1e-5, 1e-6):
        M = sd.mobility_matrix(np.array([[0, 0, 0], [0, 0, 2 + xi]]))
        u = (M @ np.array([0, 0, 1.0, 0, 0, 1.0]))[2]
        assert abs(u - 1.550) < 5e-4


@pytest.mark.parametrize("planar", [False, True])
def test_symmetric_positive_definite_random_configurations(planar):
    rng = np.random.default_rng(2024 + planar)
    for n in (2, 3, 5, 8, 12, 12):
        for min_gap in (1e-5, 1e-2):
            pos = ref.random_spheres(rng, n, min_gap, planar=planar)
            M = sd.planar_mobility(pos[:, :2]) if planar else sd.mobility_matrix(pos)
            scale = np.abs(M).max()
            assert np.abs(M - M.T).max() < 1e-10 * scale
            ev = np.linalg.eigvalsh(0.5 * (M + M.T))
            # smallest mode: relative approach of the closest pair, ~ 2 (s - 2)
            assert ev.min() > 0.5 * min_gap, (n, min_gap, ev.min())
            np.linalg.cholesky(sd.resistance_matrix(pos, planar=planar))


def test_far_apart_reduces_to_rpy():
    rng = np.random.default_rng(9)
    pos = rng.normal(size=(5, 3))
    pos *= 40.0 / np.min([np.linalg.norm(a - b) for i, a in enumerate(pos) for b in pos[:i]])
    M = sd.mobility_matrix(pos)
    rpy = ref.mobility_matrix(pos, "rpy")
    err = np.abs(M - rpy).max()
    # first corrections O(s^-4) (-15/4 s^-4 in the self block, three-body stresslet terms)
    assert 0.5 / 40.0 ** 4 < err < 4 / 40.0 ** 4


def test_planar_is_restriction_of_3d():
    rng = np.random.default_rng(4)
    pos = ref.random_spheres(rng, 7, 1e-3, planar=True)
    M3 = sd.mobility_matrix(pos)
    keep = (3 * np.arange(7)[:, None] + np.arange(2)[None, :]).ravel()
    np.testing.assert_allclose(sd.planar_mobility(pos[:, :2]), M3[np.ix_(keep, keep)], atol=1e-11)
    assert np.abs(M3[np.ix_(keep, 3 * np.arange(7) + 2)]).max() < 1e-12     # z decouples


def test_overlap_is_rejected():
    with pytest.raises(ValueError):
        sd.mobility_matrix(np.array([[0, 0, 0], [1.9, 0, 0]]))
