"""The exact two-sphere model on the device, against the host reference of warp_vortex.model.twobody."""

import numpy as np
import pytest

import warp_vortex as wv
from warp_vortex.device import twobody as twobody_device
from warp_vortex.model import twobody

from . import reference as ref
from .shipped import assert_table_current


def test_shipped_tables_equal_a_fresh_build():
    assert_table_current(twobody_device.TABLE_FILE, twobody.device_tables(), twobody.evaluate_tables)


@pytest.mark.parametrize("precision, smallest_gap", [("float64", 1e-6), ("float32", 1e-3)])
def test_kernel_blocks_equal_the_two_sphere_functions(precision, smallest_gap):
    """float64: 1e-12 down to gap 1e-5, 2e-6 in the closed-form tail below it; float32: 2e-5
    down to gap 1e-3 (a float32 centre distance near 2a resolves gaps only to ~2.4e-7 a)."""
    s = np.concatenate([2 + np.logspace(np.log10(smallest_gap), 0, 25), np.linspace(3.1, 12, 9), [40.0, 1e3]])
    want = np.array(twobody.mobility_functions(s)).T  # (S, 4): x11a, x12a, y11a, y12a
    for si, (x11, x12, y11, y12) in zip(s, want):
        tol = 2e-5 if precision == "float32" else (1e-12 if si - 2 >= 1e-5 else 2e-6)
        d = np.array([np.cos(0.3), np.sin(0.3), 0.0]) * si  # along an arbitrary in-plane direction
        m = wv.mobility_matrix(np.array([[0, 0, 0], d]), "twobody", precision=precision)
        u = d / si
        rr, eye = np.outer(u, u), np.eye(3)
        np.testing.assert_allclose(m[:3, :3], x11 * rr + y11 * (eye - rr), atol=tol)
        np.testing.assert_allclose(m[:3, 3:], x12 * rr + y12 * (eye - rr), atol=tol)


def test_touching_doublet_moves_at_the_stimson_jeffery_speed():
    m = wv.mobility_matrix(np.array([[0, 0, 0], [2.00001, 0, 0]]), "twobody")
    speed = (m @ np.array([1.0, 0, 0, 1, 0, 0]))[0]
    assert speed == pytest.approx(1 / 0.645141, rel=1e-4)  # drag factor of the touching doublet


def test_velocities_equal_the_pairwise_superposition_of_the_two_sphere_functions():
    rng = np.random.default_rng(5)
    with pytest.warns(wv.TwoBodyWarning):
        scene = wv.Scene(4, 6.0, 10.0, mobility="twobody", repulsion_strength=1e-3)
    pos = wv.perturbed_clusters(scene, 2, 0.1, seed=1)
    for p in pos:
        f = ref.forces(p, 6.0, 10.0, 1e-3)
        v = f.copy()
        for i in range(4):
            for j in range(4):
                if i != j:
                    d = p[i] - p[j]
                    s = np.linalg.norm(d)
                    u = d / s
                    x11, x12, y11, y12 = twobody.mobility_functions(s)
                    rr = np.outer(u, u)
                    v[i] += ((x11 - 1) * rr + (y11 - 1) * (np.eye(3) - rr)) @ f[i]
                    v[i] += (x12 * rr + y12 * (np.eye(3) - rr)) @ f[j]
        np.testing.assert_allclose(wv.velocities(scene, p), v, atol=1e-12)
    del rng


def test_pairwise_superposition_is_not_positive_definite_for_dense_clusters():
    """Measured: the pairwise twobody mobility loses positive definiteness for most dense random
    clusters (139 of 200 with N = 2..12, gaps 1e-5..1); a touching pair alone is fine."""
    rng = np.random.default_rng(0)
    negative = 0
    for _ in range(40):
        pos = ref.random_spheres(rng, int(rng.integers(6, 13)), 10 ** rng.uniform(-5, -2))
        negative += np.linalg.eigvalsh(wv.mobility_matrix(pos, "twobody")).min() <= 0
    assert negative > 10
    pair = wv.mobility_matrix(np.array([[0, 0, 0], [2.00001, 0, 0]]), "twobody")
    assert np.linalg.eigvalsh(pair).min() > 0


PRESSED_PAIR = np.array([[10 - 1.00005, 0.0, 0.0], [10 + 1.00005, 0.0, 0.0]])  # trap presses, gap 1e-4


def test_lubrication_lets_rk4_run_a_pressed_pair_at_the_papers_step():
    """RK4 at one degree holds the pressed pair with twobody (measured error 5.5e-3 a at tau = 5, 1.9e-6 at
    a quarter degree) and fails with RPY.  (Not asserted, measured 2026-12-17: RPY overlaps at 1/256 degree
    and is accurate below its linear limit of 1/940 degree: tests/test_integrators.py.)"""
    scene = wv.Scene(2, 10.0, 10.0, mobility="twobody")
    exact = wv.simulate(scene, PRESSED_PAIR, 5.0, integrator="rk45", rtol=1e-10, atol=1e-12, dt=1e-3)
    for div, tol in ((1, 2e-2), (4, 1e-5)):
        traj = wv.simulate(scene, PRESSED_PAIR, 5.0, dt=wv.DEFAULT_DT / div)
        assert traj.ok.all()
        assert np.abs(traj.positions[-1] - exact.positions[-1]).max() < tol
    with pytest.warns(wv.EnsembleFailureWarning):
        assert not wv.simulate(scene.replace(mobility="rpy"), PRESSED_PAIR, 5.0).ok.any()


def test_pairwise_superposition_collapses_a_pressed_pair_next_to_a_third_sphere():
    """A known defect of pairwise-additive mobilities, measured here: a distant third sphere's
    self corrections (x11a - 1 ~ -15/(4 s^4)) act on the pair's internal repulsion without
    lubrication protection, and the pair is driven into overlap even with a converged integrator."""
    with pytest.warns(wv.TwoBodyWarning, match="not positive definite"):
        scene = wv.Scene(3, 10.0, 10.0, mobility="twobody")
    x0 = np.vstack([PRESSED_PAIR, [[-10.0, 0.0, 0.0]]])
    with pytest.warns(wv.EnsembleFailureWarning):
        traj = wv.simulate(scene, x0, 5.0, integrator="rk45", rtol=1e-10, atol=1e-12, dt=1e-3)
    assert traj.status[0] in (wv.Status.OVERLAP, wv.Status.STEP_TOO_SMALL)
    assert 2.0 < traj.fail_time[0] < 3.0
