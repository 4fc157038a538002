"""Mobility blocks and velocities against an independent NumPy transcription."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import warp_vortex as wv

from . import reference as ref

seeds = st.integers(0, 2**32 - 1)


@pytest.mark.parametrize("model", ["oseen", "rpy", "none"])
@given(seed=seeds)
def test_mobility_matrix_equals_numpy_transcription(model, seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 9))
    pos = rng.uniform(-6, 6, size=(n, 3))  # overlaps allowed: exercises the RPY r < 2a branch
    got = wv.mobility_matrix(pos, model)
    want = ref.mobility_matrix(pos, model)
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13)


def test_rpy_overlap_branch_is_continuous_at_contact():
    pos = np.array([[0, 0, 0], [2 - 1e-12, 0, 0], [0, 2 + 1e-12, 0]], dtype=float)
    m = wv.mobility_matrix(pos, "rpy")
    np.testing.assert_allclose(m[:3, 3:6], m[:3, 6:9][[1, 0, 2]][:, [1, 0, 2]], atol=1e-11)


@given(seed=seeds, log_gap=st.floats(-6, 0))
def test_rpy_is_symmetric_positive_definite(seed, log_gap):
    rng = np.random.default_rng(seed)
    pos = ref.random_spheres(rng, int(rng.integers(2, 13)), 10.0**log_gap)
    m = wv.mobility_matrix(pos, "rpy")
    np.testing.assert_allclose(m, m.T, atol=1e-15)
    assert np.linalg.eigvalsh(m).min() > 0


@pytest.mark.parametrize("model", ["none", "oseen", "rpy"])
@given(seed=seeds)
def test_velocities_equal_direct_sum(model, seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 7))
    radius = float(rng.uniform(3, 20))
    scene = wv.Scene(n, radius, float(rng.uniform(0, 50)), mobility=model, repulsion_strength=1e-3)
    pos = np.stack([ref.random_spheres(rng, n, 0.05, planar=True) for _ in range(3)])
    pos[..., :2] += radius  # off the origin, so r > 0 for every sphere
    got = wv.velocities(scene, pos)
    want = np.stack([ref.velocities(p, radius, scene.stiffness, 1e-3, model) for p in pos])
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-13 * np.abs(want).max())
    assert np.all(got[..., 2] == 0)


@pytest.mark.parametrize("model", ["none", "oseen", "rpy"])
def test_numpy_peer_of_the_benchmark_matches_the_kernels(model):
    from warp_vortex.bench import harness as bench
    from warp_vortex.model import reference as peers

    scene = wv.Scene(4, 8.0, 10.0, mobility=model, repulsion_strength=1e-3)
    q = wv.perturbed_clusters(scene, 3, 0.05, seed=5)
    got = peers.velocities(q[..., :2], 8.0, scene.trap_constant, 1e-3, 12, model)
    np.testing.assert_allclose(got, wv.velocities(scene, q)[..., :2], rtol=1e-12, atol=1e-14)
    assert bench.check_against_numpy(scene) <= 1e-10


@given(gap=st.floats(1e-5, 2.0), exponent=st.integers(2, 24))
def test_repulsion_slope_is_the_derivative_of_the_repulsion(gap, exponent):
    from warp_vortex.device import physics

    r, w, h = 2.0 + gap, 1e-3, 1e-3 * gap

    def magnitude(s):  # -dV/dr of V = w / ((s/2)^m - 1), written out independently
        x = s / 2
        return w * exponent * x ** (exponent - 1) / (2 * (x**exponent - 1) ** 2)

    fd = (8 * (magnitude(r + h) - magnitude(r - h)) - (magnitude(r + 2 * h) - magnitude(r - 2 * h))) / (12 * h)
    assert physics.repulsion_slope(r, w, exponent) == pytest.approx(fd, rel=1e-6)
    assert physics.repulsion_over_r(r, w, exponent) * r == pytest.approx(magnitude(r), rel=1e-10)


@pytest.mark.parametrize("m", range(26))
def test_integer_power_by_squaring_equals_numpy_power(m):
    from warp_vortex.device import physics

    for x in (0.5, 1.0, 1.0005, 1.7, 3.25):
        assert physics.integer_power(x, m) == pytest.approx(np.power(x, m), rel=1e-14)


def test_coincident_centres_and_unknown_names_are_refused_by_name():
    """Two spheres at one centre made NaN velocities (every model divides by r); float16 was a KeyError."""
    import re

    import warp_vortex as wv

    scene = wv.Scene(3, 10.0, 10.0)
    x = np.stack([wv.regular_cluster(scene)] * 2)
    x[1, 2] = x[1, 0]
    with pytest.raises(ValueError, match=re.escape("spheres 0 and 2 share a centre in configuration (1,)")):
        wv.velocities(scene, x)
    with pytest.raises(ValueError, match="spheres 0 and 2 share a centre"):
        wv.mobility_matrix(x[1], "rpy")
    with pytest.raises(ValueError, match="precision = 'float16' is unknown; allowed: float32, float64"):
        wv.mobility_matrix(x[0], "rpy", precision="float16")
    from warp_vortex.device.binding import model_table

    with pytest.raises(ValueError, match="model = 'foo' is unknown"):
        model_table("foo", "float64", "cpu")
