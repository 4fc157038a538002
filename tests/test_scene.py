"""Scene validation: every bad argument names the field, the value and what is allowed."""

import math

import numpy as np
import pytest

import warp_vortex as wv


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"n": 0}, "n"),
        ({"n": 2.5}, "n"),
        ({"n": True}, "n"),
        ({"radius": 0.0}, "radius"),
        ({"radius": -3.0}, "radius"),
        ({"radius": math.inf}, "radius"),
        ({"radius": math.nan}, "radius"),
        ({"stiffness": -1.0}, "stiffness"),
        ({"stiffness": math.nan}, "stiffness"),
        ({"mobility": "stokes"}, "mobility"),
        ({"precision": "float16"}, "precision"),
        ({"repulsion_strength": -1e-8}, "repulsion_strength"),
        ({"repulsion_strength": math.inf}, "repulsion_strength"),
        ({"repulsion_exponent": 1}, "repulsion_exponent"),
        ({"n": 40, "radius": 10.0}, "n"),  # neighbours 2R sin(pi/N) = 1.56 a < 2a: overlap
    ],
)
def test_invalid_scene_raises_naming_the_field(kwargs, field):
    args = {"n": 3, "radius": 10.0, "stiffness": 10.0, **kwargs}
    with pytest.raises(ValueError, match=rf"Scene\.{field} = "):
        wv.Scene(**args)


def test_largest_regular_cluster_that_fits():
    # 2 R sin(pi / N) > 2 holds up to N = 31 at R = 10 and fails at N = 32
    wv.Scene(31, 10.0, 1.0)
    with pytest.raises(ValueError, match="overlap"):
        wv.Scene(32, 10.0, 1.0)


def test_default_repulsion_balances_the_drive_at_the_documented_gap():
    scene = wv.Scene(3, 10.0, 10.0)
    w, m, r = scene.repulsion_strength, 12, 2.0 + 1e-4
    h = 1e-9
    potential = lambda s: w / ((s / 2) ** m - 1)  # noqa: E731
    force = -(potential(r + h) - potential(r - h)) / (2 * h)
    assert force == pytest.approx(1.0, rel=1e-5)


def test_scene_is_immutable_and_replace_revalidates():
    scene = wv.Scene(3, 10.0, 10.0)
    with pytest.raises(AttributeError):
        scene.n = 4
    assert scene.replace(n=4).n == 4
    with pytest.raises(ValueError):
        scene.replace(radius=-1.0)


def test_perturbed_clusters_are_regular_clusters_displaced_within_the_amplitude():
    scene = wv.Scene(5, 10.0, 10.0)
    amp = 0.02
    pos = wv.perturbed_clusters(scene, 200, amp, seed=3)
    assert pos.shape == (200, 5, 3)
    r = np.hypot(pos[..., 0], pos[..., 1])
    phi = np.arctan2(pos[..., 1], pos[..., 0])
    dphi = np.angle(np.exp(1j * (phi - 2 * np.pi * np.arange(5) / 5)))
    assert np.abs(r / 10 - 1).max() <= amp and np.abs(r / 10 - 1).max() > 0.9 * amp
    assert np.abs(dphi).max() <= amp * 2 * np.pi / 5 * (1 + 1e-12)
    np.testing.assert_array_equal(pos, wv.perturbed_clusters(scene, 200, amp, seed=3))
    for count, amplitude, message in ((2, -0.1, r"amplitude = -0.1 is invalid: must be a finite number in \[0, 1\)"),
                                      (2, True, "amplitude = True is invalid"),
                                      (2, float("nan"), "amplitude = nan is invalid"),
                                      (0, 0.1, "count = 0 is invalid"), (2.0, 0.1, "count = 2.0 is invalid"),
                                      (True, 0.1, "count = True is invalid")):
        with pytest.raises(ValueError, match=message):
            wv.perturbed_clusters(scene, count, amplitude)


@pytest.mark.parametrize("kwargs, message", [
    ({"exponent": 0}, "exponent = 0 is invalid"), ({"exponent": 12.5}, "exponent = 12.5 is invalid"),
    ({"gap": -2.0}, "gap = -2.0 is invalid"), ({"gap": 0.0}, "gap = 0.0 is invalid"),
    ({"gap": float("nan")}, "gap = nan is invalid"),
])
def test_default_repulsion_strength_refuses_what_has_no_contact_balance(kwargs, message):
    with pytest.raises(ValueError, match=message):
        wv.default_repulsion_strength(**kwargs)


def test_perturbed_clusters_names_a_bad_seed():
    with pytest.raises(ValueError, match="seed = -1 is invalid"):
        wv.perturbed_clusters(wv.Scene(3, 10.0, 10.0), 2, 0.01, seed=-1)


def test_perturbed_clusters_that_start_overlapping_are_announced():
    """Neighbours 2.7 a apart and 90 % of the spacing as random angular shift: some ensembles start in contact."""
    scene = wv.Scene(3, 2.7 / np.sqrt(3.0), 10.0)
    with pytest.warns(UserWarning, match="of 200 perturbed clusters start with overlapping spheres"):
        x = wv.perturbed_clusters(scene, 200, 0.9)
    d = np.linalg.norm(x[:, :, None] - x[:, None, :], axis=-1) + 3 * np.eye(3)
    assert (d.min(axis=(1, 2)) < 2.0).any()


def test_min_pair_distance_is_the_smallest_of_all_pairs_in_every_chunk():
    rng = np.random.default_rng(7)
    x = rng.normal(size=(10, 5, 3))
    want = [min(np.linalg.norm(c[i] - c[j]) for i in range(5) for j in range(i)) for c in x]
    np.testing.assert_allclose(wv.model.scene.min_pair_distance(x, chunk=3), want, rtol=1e-15)
    assert wv.model.scene.min_pair_distance(x[0]).shape == ()
    assert wv.model.scene.min_pair_distance(x[:, :1]).min() == np.inf
