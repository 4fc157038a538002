"""Two-sphere mobility functions (warp_vortex.model.twobody) against independent yardsticks.

Every check compares with something the code does not produce itself: published
values, coefficients derivable by hand (Rotne-Prager, lubrication theory), a
second independent method (JO twin-multipole series vs. bispherical exact
solutions), two truncation orders, or structural properties (positivity).
Units: radius a = 1, mobility 1/(6 pi eta a).
"""

from fractions import Fraction

import numpy as np
import pytest

from warp_vortex.model import twobody as tb

from . import reference as ref

# Values of x11a, y11a, x12a, y12a for equal spheres from H. J. Wilson's two-sphere
# Lamb-solution (method of reflections) code, as tabulated to 9 digits in
# A. K. Townsend's stokesian-dynamics repository (scalars_general_mobility_midfield.txt).
WILSON = {
    2.025: (0.795011110, 0.957108360, 0.751561478, 0.445729721),
    2.05: (0.810899612, 0.965055444, 0.732229252, 0.434719331),
    2.1: (0.835613376, 0.974064522, 0.700720594, 0.417673571),
    2.2: (0.869646947, 0.983461672, 0.653456103, 0.390844352),
    2.5: (0.923383272, 0.993896272, 0.562687387, 0.332483820),
    3.0: (0.961279741, 0.998236742, 0.470760170, 0.268565327),
    3.5: (0.978139706, 0.999344943, 0.407984513, 0.225954700),
    4.0: (0.986769359, 0.999716298, 0.360470571, 0.195313979),
    4.5: (0.991553922, 0.999863085, 0.322845514, 0.172154011),
}


def combos(s):
    x11, x12, y11, y12 = (np.asarray(v) for v in tb.mobility_functions(s))
    return x11 + x12, x11 - x12, y11 + y12, y11 - y12


def test_published_reference_values():
    # six-decimal values quoted for s = 3 and s = 2.1 (x11a, y11a, x12a, y12a)
    for s, want in [(3.0, (0.961280, 0.998237, 0.470760, 0.268565)),
                    (2.1, (0.835613, 0.974065, 0.700721, 0.417674))]:
        x11, x12, y11, y12 = tb.mobility_functions(s)
        np.testing.assert_allclose((x11, y11, x12, y12), want, rtol=0, atol=6e-7)  # rounding: 5e-7


def test_agrees_with_independent_lamb_solution_code():
    for s, want in WILSON.items():
        x11, x12, y11, y12 = tb.mobility_functions(s)
        tol = 2e-7 if s < 2.1 else 4e-8        # that code's own accuracy degrades near contact
        np.testing.assert_allclose((x11, y11, x12, y12), want, rtol=0, atol=tol, err_msg=f"s = {s}")


def test_touching_doublet_is_stimson_jeffery():
    # Stimson & Jeffery (1926): drag on each sphere of a touching doublet moving along
    # its axis is 0.645 (0.6451-0.6453 in later evaluations) of the lone-sphere drag.
    xp, _, _, _ = combos(2.0 + 1e-7)
    assert abs(1.0 / xp - 0.6452) < 3e-4
    assert abs(xp - 1.5497) < 8e-4


def test_jo_coefficients_equal_published_values():
    # Jeffrey & Onishi (1984) / Kim & Karrila tabulated f_k(lambda), evaluated at lambda = 1,
    # e.g. f_3^XA = -4 l + 27 l^2 - 4 l^3, f_6^YC = 27 l^2 + 256 l^3.
    exact = tb._jo_coefficients_exact(8)
    want = {"XA": [1, 3, 9, 19, 93, 387, 1197, 5331, 19821],
            "YA": [1, Fraction(3, 2), Fraction(9, 4), Fraction(59, 8), Fraction(465, 16)],
            "YB": [0, 0, -6, -9, Fraction(-27, 2), Fraction(-273, 4)],
            "YC": [1, 0, 0, 4, 12, 18, 283, Fraction(369, 2)]}
    for key, vals in want.items():
        assert exact[key][:len(vals)] == vals, key
    flt = tb.jo_coefficients(tb.K_SERIES)
    exact14 = tb._jo_coefficients_exact(14)
    for key in want:
        np.testing.assert_allclose(flt[key][:15], [float(v) for v in exact14[key]], rtol=1e-13, atol=0)


def test_far_field_series_is_rotne_prager_plus_jeffrey_onishi():
    ser = tb.mobility_series(12)
    assert ser["x12a"][:8] == [0, Fraction(3, 2), 0, -1, 0, 0, 0, Fraction(75, 4)]   # 1200 l^3/(1+l)^6
    assert ser["y12a"][:10] == [0, Fraction(3, 4), 0, Fraction(1, 2), 0, 0, 0, 0, 0, 0]
    assert ser["x11a"][:7] == [1, 0, 0, 0, Fraction(-15, 4), 0, Fraction(11, 2)]   # -60 l^3/(1+l)^4 ...
    assert ser["y11a"][:7] == [1, 0, 0, 0, 0, 0, Fraction(-17, 16)]                # -68 l^5/(1+l)^6
    # the numerical functions follow the exact series where it has converged
    s = np.geomspace(30.0, 1e6, 25)
    got = tb.mobility_functions(s)
    for name, g in zip(("x11a", "x12a", "y11a", "y12a"), got):
        c = [float(v) for v in ser[name]]
        want = sum(ck * s ** -k for k, ck in enumerate(c))
        np.testing.assert_allclose(g, want, rtol=0, atol=2e-15, err_msg=name)


def test_two_truncation_orders_of_the_series_agree():
    s = np.geomspace(5.0, 1e6, 40)
    a = np.array(tb._mobility_series_numeric(s, 32))
    b = np.array(tb._mobility_series_numeric(s, tb.K_SERIES))
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-13)
    # ... while at s = 2.2 sixteen more terms still change the answer: the series is
    # useless near contact, which is why the bispherical solution is used there
    c = np.array(tb._mobility_series_numeric(2.2, 32)) - np.array(tb._mobility_series_numeric(2.2, 48))
    assert np.abs(c).max() > 1e-6


def test_bispherical_solution_agrees_with_the_multipole_series():
    for s in np.linspace(3.5, 8.0, 10):
        bis = np.array(tb._mobility_bispherical(s))
        ser = np.array(tb._mobility_series_numeric(s))
        np.testing.assert_allclose(bis, ser, rtol=0, atol=1e-13, err_msg=f"s = {s}")


def test_lubrication_coefficients_of_the_bispherical_resistances():
    # JO (1984) near-contact forms at lambda = 1, L = log(1/xi):
    #   X11A - X12A = 2 g1/xi + 2 g2 L + O(1) with g1 = 1/4, g2 = 9/40;  X11A + X12A finite;
    #   Y11A -+ Y12A = (1/6 -+ -1/6) L,  Y11B -+ Y12B = (-1/4 -+ 1/4) L,  Y11C +- Y12C = (1/5 +- 1/20) L.
    # Slopes in L measured between xi = 1e-5 and 1e-6.
    xi_lo, xi_hi = 1e-5, 1e-6
    lo, hi = tb._bispherical_resistance(2 + xi_lo), tb._bispherical_resistance(2 + xi_hi)
    dL = np.log(xi_lo / xi_hi)

    def slope(get):
        return float(get(hi) - get(lo)) / dL

    assert abs(float(hi["xa_m"]) * xi_hi - 0.5) < 1e-5
    assert abs((float(hi["xa_m"]) - 0.5 / xi_hi - float(lo["xa_m"]) + 0.5 / xi_lo) / dL - 9 / 20) < 1e-3
    assert abs(slope(lambda r: r["xa_p"])) < 1e-4                    # finite at contact
    assert abs(slope(lambda r: r["opposite"][0]) - 1 / 3) < 1e-3     # Y11A - Y12A
    assert abs(slope(lambda r: r["opposite"][1]) - 1 / 4) < 1e-3     # -(Y11B - Y12B)/2
    assert abs(slope(lambda r: r["opposite"][2]) - 1 / 3) < 1e-3     # -2(Y11B - Y12B)/3
    assert abs(slope(lambda r: r["opposite"][3]) - 1 / 4) < 1e-3     # Y11C + Y12C
    assert abs(slope(lambda r: r["same"][0])) < 1e-3                 # Y11A + Y12A: finite
    assert abs(slope(lambda r: r["same"][3]) - 3 / 20) < 1e-3        # Y11C - Y12C
    # so the L of Y11A - Y12A is cancelled exactly by the free rotation,
    # 1/3 - (1/2)^2 / (3 * 1/4) = 0: the torque-free y11a - y12a stays finite at contact
    _, _, _, ym_lo = combos(2 + xi_lo)
    _, _, _, ym_hi = combos(2 + xi_hi)
    assert abs((1 / ym_hi - 1 / ym_lo) / dL) < 0.03
    assert 0.4 < ym_hi < 0.45


def test_relative_motion_vanishes_linearly_with_the_lubrication_log():
    # x11a - x12a = 1/(X11A - X12A) = 2 xi (1 - 9/10 xi log(1/xi) + O(xi))
    xi = np.geomspace(1e-5, 1e-3, 7)
    _, xm, _, _ = combos(2 + xi)
    resid = xm / xi - 2 + 1.8 * xi * np.log(1 / xi)
    assert np.all(np.abs(resid) < 10 * xi)
    assert np.all(xm > 0) and np.all(np.diff(xm) > 0)


def test_two_sphere_mobility_is_positive_definite():
    s = np.concatenate([2 + np.geomspace(1e-6, 2.0, 80), np.geomspace(4.0, 1e6, 40)])
    for f in (tb.mobility_functions, tb.evaluate_tables):
        x11, x12, y11, y12 = (np.asarray(v) for v in f(s))
        assert np.all(x11 - np.abs(x12) > 0) and np.all(y11 - np.abs(y12) > 0), f.__name__
        assert np.all((x11 <= 1 + 1e-14) & (y11 <= 1 + 1e-14)), f.__name__   # hindered self-mobility
    s = np.array([0.5, 1.9, 2.0, 2 + 1e-12, 2 + 1e-9])                      # tables: overlap / contact
    x11, x12, y11, y12 = tb.evaluate_tables(s)
    assert np.all(x11 - np.abs(x12) >= 0) and np.all(y11 - np.abs(y12) > 0)


def test_device_tables_reproduce_the_reference():
    t = tb.device_tables()
    assert t["coef"].dtype == np.float64 and t["coef"].shape == (t["nseg_near"] + 1, 4, t["degree"] + 1)
    assert all(isinstance(v, (float, int)) for k, v in t.items() if k != "coef")
    edges = 2 + np.exp(t["v0"] + np.arange(t["nseg_near"] + 1) / t["inv_dv"])
    s = np.concatenate([2 + np.geomspace(1e-5, 2.0, 150), np.geomspace(4.0, 1e4, 60),
                        edges * (1 - 1e-13), edges * (1 + 1e-13), [2.00001, 1e4]])
    s = s[(s >= 2.00001) & (s <= 1e4)]
    got = np.array(tb.evaluate_tables(s, t))
    want = np.array(tb.mobility_functions(s))
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)   # measured: 2e-13
    # scalar path, and the tables are a copy: scribbling on them changes nothing cached
    np.testing.assert_allclose(tb.evaluate_tables(2.5), tb.mobility_functions(2.5), atol=1e-12)
    t["coef"][:] = 0.0
    np.testing.assert_allclose(tb.evaluate_tables(3.0), tb.mobility_functions(3.0), atol=1e-12)


def test_device_tail_below_the_table():
    s = 2 + np.array([3e-7, 1e-8])
    np.testing.assert_allclose(np.array(tb.evaluate_tables(s)), np.array(tb.mobility_functions(s)),
                               rtol=0, atol=2e-6)


def test_pair_blocks_follow_the_kernel_convention_and_approach_rpy():
    rng = np.random.default_rng(7)
    for s in (2.05, 3.0, 6.0, 20.0):
        d = rng.normal(size=3)
        d *= s / np.linalg.norm(d)
        u = d / s
        x11, x12, y11, y12 = tb.mobility_functions(s)
        ac, bc, as_, bs = tb.pair_blocks(s)
        mu12 = x12 * np.outer(u, u) + y12 * (np.eye(3) - np.outer(u, u))
        mu11 = x11 * np.outer(u, u) + y11 * (np.eye(3) - np.outer(u, u))
        np.testing.assert_allclose(ac * np.eye(3) + bc * np.outer(u, u), mu12, atol=1e-15)
        np.testing.assert_allclose(np.eye(3) + as_ * np.eye(3) + bs * np.outer(u, u), mu11, atol=1e-15)
        if s >= 6:
            # exact cross block = RPY + 75/4 s^-7 rr + O(s^-9); self correction O(s^-4)
            np.testing.assert_allclose(mu12, ref.rpy_block(d), rtol=0, atol=25.0 * s ** -7)
            assert abs(as_) < 2 * s ** -6 and abs(bs) < 4 * s ** -4


def test_rejects_contact_and_overlap():
    for s in (2.0, 1.5, 2 + 1e-12, np.nan):
        with pytest.raises(ValueError):
            tb.mobility_functions(s)
