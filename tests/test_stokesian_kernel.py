"""The Stokesian-dynamics model on the device, against published values and the NumPy reference.

Yardsticks: multipole-converged three-sphere speeds and the exact two-sphere
functions (published values, from the brief), Stimson & Jeffery's doublet,
the independent NumPy transcription :mod:`warp_vortex.model.stokesian` (itself
checked against those in ``test_stokesian.py``), an RK4 written here in NumPy
over that reference, and the paper's table of mode types.
"""

import numpy as np
import pytest

import warp_vortex as wv
from warp_vortex.device import stokesian as stokesian_device
from warp_vortex.model import stokesian as sd

from . import reference as ref
from .shipped import assert_table_current
from .test_stability import paper_table

TRIPLET = {0.01: (1.9421, 1.9485), 0.1: (1.9092, 1.9571), 1.0: (1.6899, 1.8381)}
TWO_SPHERES = {3.0: (0.961280, 0.470760, 0.998237, 0.268565),   # x11a, x12a, y11a, y12a
               2.1: (0.835613, 0.700721, 0.974065, 0.417674)}


def test_shipped_tables_equal_a_fresh_build():
    assert_table_current(stokesian_device.TABLE_FILE, sd.lubrication_tables("FTS"), sd.evaluate_lubrication)


@pytest.mark.parametrize("s", sorted(TWO_SPHERES))
def test_two_spheres_reach_the_published_mobility_functions(s):
    d = np.array([np.cos(0.7), np.sin(0.7), 0.0])
    m = wv.mobility_matrix(np.array([[0.0, 0, 0], s * d]), "stokesian")
    x11, x12, y11, y12 = TWO_SPHERES[s]
    dd, eye = np.outer(d, d), np.eye(3)
    np.testing.assert_allclose(m[:3, :3], x11 * dd + y11 * (eye - dd), atol=1e-6)
    np.testing.assert_allclose(m[:3, 3:], x12 * dd + y12 * (eye - dd), atol=1e-6)


def test_touching_doublet_moves_at_the_stimson_jeffery_speed():
    m = wv.mobility_matrix(np.array([[0.0, 0, 0], [2.000001, 0, 0]]), "stokesian")
    assert (m @ np.array([1.0, 0, 0, 1, 0, 0]))[0] == pytest.approx(1 / 0.645141, rel=1e-4)


@pytest.mark.parametrize("g", sorted(TRIPLET))
def test_triplet_speeds_within_one_percent_of_the_multipole_values(g):
    pos = np.array([[0.0, 0, 0], [2 + g, 0, 0], [4 + 2 * g, 0, 0]])
    v = wv.mobility_matrix(pos, "stokesian") @ np.tile([1.0, 0, 0], 3)
    end, middle = TRIPLET[g]
    assert v[0] == pytest.approx(end, rel=1e-2) and v[6] == pytest.approx(end, rel=1e-2)
    assert v[3] == pytest.approx(middle, rel=1e-2)


@pytest.mark.parametrize("planar", [True, False])
def test_device_mobility_equals_the_numpy_reference(planar):
    rng = np.random.default_rng(7)
    for n in (2, 3, 5, 8, 12):
        for gap in (1e-5, 1e-2, 1.0):
            pos = ref.random_spheres(rng, n, gap, planar=planar)
            want = sd.mobility_matrix(pos)
            got = wv.mobility_matrix(pos, "stokesian")
            np.testing.assert_allclose(got, want, atol=1e-9 * np.abs(want).max(), err_msg=f"N={n} gap={gap}")


@pytest.mark.parametrize("planar", [True, False])
def test_symmetric_positive_definite_down_to_gaps_of_1e_5(planar):
    rng = np.random.default_rng(11)
    for n in range(2, 13):
        pos = ref.random_spheres(rng, n, 1e-5, planar=planar)
        m = wv.mobility_matrix(pos, "stokesian")
        assert np.abs(m - m.T).max() <= 1e-10 * np.abs(m).max()
        # the closest pair's relative approach ~ 2 (s - 2) = 2e-5 is the smallest eigenvalue
        assert np.linalg.eigvalsh(0.5 * (m + m.T)).min() > 1e-6


def test_velocities_are_the_reference_mobility_times_the_forces():
    scene = wv.Scene(5, 4.0, 10.0, mobility="stokesian")
    x = wv.perturbed_clusters(scene, 3, 0.05, seed=2)
    v = wv.velocities(scene, x)
    for e in range(3):
        f = ref.forces(x[e], 4.0, 10.0, scene.repulsion_strength, scene.repulsion_exponent)[:, :2]
        want = (sd.planar_mobility(x[e, :, :2]) @ f.ravel()).reshape(-1, 2)
        np.testing.assert_allclose(v[e, :, :2], want, atol=1e-12 * np.abs(want).max())


def test_float32_agrees_with_float64():
    scene = wv.Scene(4, 4.0, 10.0, mobility="stokesian")
    x = wv.perturbed_clusters(scene, 2, 0.05, seed=3)
    v64 = wv.velocities(scene, x)
    v32 = wv.velocities(scene.replace(precision="float32"), x)
    np.testing.assert_allclose(v32, v64, atol=2e-5 * np.abs(v64).max())


def test_rk4_trajectory_equals_a_numpy_rk4_over_the_reference():
    scene = wv.Scene(3, 4.0, 10.0, mobility="stokesian")
    x0 = wv.perturbed_clusters(scene, 1, 0.05, seed=4)[0]
    dtau, steps = np.radians(1.0), 12
    tr = wv.simulate(scene, x0, steps * dtau, dt=dtau)

    def rate(xy):
        pos = np.c_[xy, np.zeros(len(xy))]
        f = ref.forces(pos, 4.0, 10.0, scene.repulsion_strength, scene.repulsion_exponent)[:, :2]
        return (sd.planar_mobility(xy) @ f.ravel()).reshape(-1, 2)

    xy, h = x0[:, :2].copy(), dtau * scene.radius
    for _ in range(steps):
        k1 = rate(xy)
        k2 = rate(xy + 0.5 * h * k1)
        k3 = rate(xy + 0.5 * h * k2)
        k4 = rate(xy + h * k3)
        xy = xy + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(tr.positions[-1, 0, :, :2], xy, atol=1e-11)


@pytest.mark.parametrize("n", [3, 4, 5])
def test_mode_table_matches_the_paper(n):
    result = wv.stability(wv.Scene(n, 10.0, 10.0, mobility="stokesian"))
    assert result.counts == paper_table(n)
