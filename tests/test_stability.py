"""Linear stability: analytic vs numeric Jacobians, the mode table, N = 3 asymptotics, growth in simulation."""

import numpy as np
import pytest

import warp_vortex as wv
from warp_vortex.analysis import linear_stability as st


def paper_table(n):
    """Reichert & Stark, Table 1: counts of types (i)..(v)."""
    return {"i": 1, "ii": 1, "iii": 0, "iv": n - 1, "v": n - 1} if n % 2 else \
        {"i": 1, "ii": 2, "iii": 1, "iv": n - 2, "v": n - 2}


@pytest.mark.parametrize("n", range(2, 9))
def test_analytic_oseen_jacobian_equals_numeric_jacobian_of_the_kernel(n):
    scenes = [wv.Scene(n, r, k, mobility="oseen", repulsion_strength=0.0)
              for r in (5.0, 10.0, 37.0) for k in (0.5, 10.0, 100.0) if 2 * r * np.sin(np.pi / n) > 2]
    for scene, numeric in zip(scenes, st.jacobians(scenes)):
        analytic = st.oseen_jacobian(scene)
        assert np.abs(numeric - analytic).max() <= 1e-7 * np.abs(analytic).max()


def test_numeric_jacobian_equals_finite_differences_of_an_independent_velocity_field():
    """RPY with repulsion, neighbours 0.3 a apart (where the repulsion shapes the Jacobian), two strengths
    in one batch: the kernel's Jacobians vs central differences of tests/reference.py."""
    from warp_vortex.experiments.studies import ring_radius_for_gap

    from . import reference as ref

    n, h = 3, 1e-5
    radius = ring_radius_for_gap(n, 0.3)
    strengths = (1e-3, 3e-3)
    scenes = [wv.Scene(n, radius, 10.0, mobility="rpy", repulsion_strength=w) for w in strengths]

    def rates(x, w):
        rho, phi = 1 + x[:n], 2 * np.pi * np.arange(n) / n + x[n:]
        pos = np.stack([radius * rho * np.cos(phi), radius * rho * np.sin(phi), 0 * rho], axis=-1)
        v = ref.velocities(pos, radius, 10.0, w, "rpy")
        e_r = pos / np.linalg.norm(pos, axis=1)[:, None]
        e_phi = np.stack([-e_r[:, 1], e_r[:, 0], 0 * rho], axis=-1)
        return np.concatenate([np.sum(v * e_r, 1), np.sum(v * e_phi, 1) / rho])

    def differences(w):
        return np.stack([(rates(h * e, w) - rates(-h * e, w)) / (2 * h) for e in np.eye(2 * n)], axis=1)

    no_repulsion = differences(0.0)
    for jac, w in zip(st.jacobians(scenes), strengths):
        fd = differences(w)
        atol = 1e-9 * np.abs(fd).max()  # measured: 1.2e-11 and 1.9e-11 of max|fd|
        assert np.abs(fd - no_repulsion).max() > 1e3 * atol  # the repulsion is resolved, not lost in atol
        np.testing.assert_allclose(jac, fd, atol=atol)


@pytest.mark.parametrize("model", ["oseen", "rpy"])
def test_mode_table_matches_the_paper_for_n_2_to_12(model):
    scenes = [wv.Scene(n, r, k, mobility=model) for n in range(2, 13)
              for r in (5.0, 10.0, 20.0) for k in (1.0, 10.0, 100.0)]
    for scene, result in zip(scenes, st.stability_many(scenes)):
        assert result.counts == paper_table(scene.n), scene


def test_n3_eigenvalues_approach_first_order_forms_with_error_of_order_eps_squared():
    errors = []
    radii = np.array([10.0, 100.0, 1000.0])
    for radius in radii:
        for k in (10.0, 100.0):
            scene = wv.Scene(3, radius, k, mobility="oseen", repulsion_strength=0.0)
            lam = st.stability(scene).eigenvalues
            errors.append(np.abs(lam - st.n3_first_order(k, radius)).max())
    errors = np.array(errors).reshape(3, 2)
    slope = np.diff(np.log(errors), axis=0) / np.diff(np.log(radii))[:, None]
    assert np.all(np.abs(slope + 2) < 0.1), slope
    assert errors[-1].max() < 1e-5


def test_printed_n3_real_parts_are_refuted_by_the_numbers():
    """The paper prints Re l5,6 = 27 sqrt3 / (2K) eps; the numeric Jacobian gives 27 sqrt3 / (32K) eps."""
    scene = wv.Scene(3, 1000.0, 10.0, mobility="oseen", repulsion_strength=0.0)
    lam = st.stability(scene).eigenvalues
    growth = lam[st.stability(scene).types == "v"].real[0]
    eps = 1e-3
    assert growth == pytest.approx(27 * np.sqrt(3) / 320 * eps, rel=1e-2)
    assert abs(growth - 27 * np.sqrt(3) / 20 * eps) > 0.5 * growth


def test_eigenvectors_and_the_zero_mode():
    scene = wv.Scene(5, 10.0, 10.0)
    res = st.stability(scene)
    j = res.jacobian
    for lam, v in zip(res.eigenvalues, res.modes.T):
        assert np.abs(j @ v - lam * v).max() < 1e-9 * np.abs(j).max()
    assert res.types[0] == "i"
    shift = np.concatenate([np.zeros(5), np.ones(5)]) / np.sqrt(5)
    assert np.abs(np.abs(np.vdot(shift, res.modes[:, 0])) - 1) < 1e-9
    assert list(res.types) == sorted(res.types, key=st.TYPES.index)


def test_classify_with_an_absolute_tolerance():
    lam = np.array([1e-14, -3.0, 2e-7, -1 + 1e-13j, 1e-7 + 2j, -1e-7 - 2j])
    np.testing.assert_array_equal(st.classify(lam, 1e-9), ["i", "ii", "iii", "ii", "v", "iv"])


@pytest.mark.parametrize("scale", [1e-8, 1.0, 1e8])
def test_classification_tolerance_is_scale_aware(scale):
    """A block-diagonal J, max|J| = scale, with eigenvalues 1e-10 (type i), -1 (ii), 1e-8 (iii, above the
    tolerance 1e-9 max|J|), -0.5 +- 0.3i (iv) and 2e-8 +- 0.4i (v), all times scale: the same types at
    every scale (a fixed tolerance would call all of them (i) at 1e-8 and the first (iii) at 1e8)."""
    jac = np.zeros((7, 7))
    jac[0, 0], jac[1, 1], jac[2, 2] = 1e-10, -1.0, 1e-8
    jac[3:5, 3:5] = [[-0.5, 0.3], [-0.3, -0.5]]
    jac[5:7, 5:7] = [[2e-8, 0.4], [-0.4, 2e-8]]
    result = st.analyse(wv.Scene(3, 10.0, 10.0), scale * jac, "numeric")
    assert result.tolerance == pytest.approx(1e-9 * scale, rel=1e-12)
    assert list(result.types) == ["i", "ii", "iii", "iv", "iv", "v", "v"]


def test_unstable_oscillating_mode_grows_in_simulation_as_linear_theory_says():
    """N = 4, R/a = 10, K = 10: seed a type (v) mode at 1e-6 of 2 pi / N (the paper's Fig. 3)."""
    from scipy.optimize import curve_fit

    scene = wv.Scene(4, 10.0, 10.0)
    res = st.stability(scene)
    idx = int(np.flatnonzero(res.types == "v")[0])
    lam = res.eigenvalues[idx]
    x0 = np.stack([wv.regular_cluster(scene), wv.mode_perturbation(scene, idx, 1e-6)])
    traj = wv.simulate(scene, x0, t_end=3.0 / lam.real, record_every=20)
    rho, phi = st.co_rotating_coordinates(scene, traj.t, traj.positions)
    dphi = phi[:, 1, 0] - phi[:, 0, 0]  # relative to the simulated unperturbed cluster
    assert np.abs(dphi).max() < 0.01 * 2 * np.pi / 4  # still in the linear regime

    def damped(t, a, g, w, p):
        return a * np.exp(g * t) * np.cos(w * t + p)

    guess = [np.abs(dphi[:50]).max(), 0.5 * lam.real, 0.9 * abs(lam.imag), 0.0]
    (_, growth, freq, _), _ = curve_fit(damped, traj.t, dphi, p0=guess, maxfev=20000)
    assert growth == pytest.approx(lam.real, rel=0.01)
    assert abs(freq) == pytest.approx(abs(lam.imag), rel=0.01)


def test_mode_perturbation_has_the_requested_amplitude():
    scene = wv.Scene(4, 10.0, 10.0)
    pos = wv.mode_perturbation(scene, 6, 1e-3, phase=0.3)
    rho, phi = st.co_rotating_coordinates(scene, np.zeros(1), pos[None])
    size = max(np.abs(rho).max(), np.abs(phi).max() / (2 * np.pi / 4))
    assert size == pytest.approx(1e-3, rel=1e-9)
    with pytest.raises(ValueError, match="mode_index"):
        wv.mode_perturbation(scene, 8, 1e-3)
    for bad, name in (({"mode_index": 1.5}, "mode_index = 1.5"), ({"amplitude": float("nan")}, "amplitude = nan"),
                      ({"phase": float("nan")}, "phase = nan")):
        with pytest.raises(ValueError, match=name):
            wv.mode_perturbation(scene, **{"mode_index": 6, "amplitude": 1e-3, **bad})
    result = wv.stability(scene)
    real = next(k for k in range(8) if result.eigenvalues[k].imag == 0 and np.abs(result.modes[:, k].imag).max() == 0)
    with pytest.raises(ValueError, match=f"leaves no real part of mode {real}"):  # cos(pi/2) v: rounding noise
        wv.mode_perturbation(scene, real, 1e-3, phase=np.pi / 2)
    with pytest.raises(ValueError, match="method"):
        wv.stability(scene, method="maple")


@pytest.mark.parametrize("call, message", [
    (lambda: st.jacobians([wv.Scene(3, 10.0, 10.0)], h=0.0),
     r"h = 0.0 is invalid: the stencil step must lie in \(0, 0.1\]"),
    (lambda: st.classify(np.array([0.0, -1.0]), float("nan")), "tolerance = nan is invalid"),
    (lambda: st.n3_first_order(0.0, 10.0), "stiffness = 0.0 is invalid"),
    (lambda: st.co_rotating_coordinates(wv.Scene(3, 10.0, 10.0), np.zeros(5), np.zeros((4, 3, 3))),
     r"t has shape \(5,\) and positions \(4, 3, 3\)"),
    (lambda: st.co_rotating_coordinates(wv.Scene(1, 10.0, 10.0), np.zeros(4), np.zeros((4, 3, 3))),
     r"expected \(T,\) and \(T, ..., 1, 3\)"),
])
def test_bad_linear_analysis_arguments_are_refused_by_name(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_a_free_radius_is_announced():
    """K = 0 makes the zero eigenvalue a Jordan block: rounding splits it, so the classification warns."""
    with pytest.warns(st.FreeRadiusWarning, match="K = 0"):
        result = wv.stability(wv.Scene(3, 10.0, 0.0))
    zero_pair = np.sort(np.abs(result.eigenvalues))[:2]
    assert zero_pair.max() < 1e-5 * np.abs(result.jacobian).max()  # both near zero, split by rounding only
