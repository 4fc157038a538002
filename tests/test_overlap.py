"""Overlapping or non-finite configurations passed to velocities or mobility_matrix: a ValueError that names the
ensemble, the pair and the distance, or the model's documented overlap form, never a silent NaN."""

import re
import warnings

import numpy as np
import pytest

import warp_vortex as wv

MODELS = ["none", "oseen", "rpy", "twobody", "stokesian"]


def scene_of(model, **fields):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", wv.TwoBodyWarning)
        return wv.Scene(3, 10.0, 10.0, mobility=model, **fields)


def overlapping(scene, distance=1.5):
    """Two regular clusters; in the second, sphere 2 sits ``distance`` a from sphere 0 (at (R, 0, 0))."""
    x = np.stack([wv.regular_cluster(scene)] * 2)
    x[1, 2] = x[1, 0] + [0.0, distance, 0.0]
    return x


@pytest.mark.parametrize("model", MODELS)
def test_velocities_refuse_overlapping_spheres_by_ensemble_pair_and_distance(model):
    scene = scene_of(model)
    with pytest.raises(ValueError, match=re.escape(
            "spheres 0 and 2 of ensemble 1 overlap: centre distance 1.5 a <= 2a; velocities takes configurations "
            "whose centres are all more than 2a apart (the repulsion W [(r/2)^m - 1]^-1 is infinite at contact "
            "and attractive inside it); simulate stops such an ensemble with status OVERLAP")):
        wv.velocities(scene, overlapping(scene))
    with pytest.raises(ValueError, match=re.escape("spheres 0 and 2 overlap: centre distance 1.5 a <= 2a")):
        wv.velocities(scene, overlapping(scene)[1])  # a single configuration names no ensemble


def test_velocities_at_contact_are_refused_only_with_the_repulsion_on():
    scene = scene_of("rpy")
    touching = overlapping(scene, 2.0)
    with pytest.raises(ValueError, match=re.escape("spheres 0 and 2 of ensemble 1 overlap: centre distance 2 a <= 2a")):
        wv.velocities(scene, touching)
    off = scene.replace(repulsion_strength=0.0)
    assert np.all(np.isfinite(wv.velocities(off, touching)))
    with pytest.raises(ValueError, match=re.escape(
            "centre distance 1.5 a < 2a; velocities takes configurations whose centres are all more than 2a apart "
            "(2a with the repulsion off); simulate stops")):
        wv.velocities(off, overlapping(off))


@pytest.mark.parametrize("model", MODELS)
def test_mobility_matrix_of_overlapping_spheres_is_the_overlap_form_or_an_error(model):
    p = np.array([[0.0, 0.0, 0.0], [1.5, 0.0, 0.0], [0.0, 5.0, 0.0]])
    if model == "stokesian":
        with pytest.raises(ValueError, match=re.escape(
                "spheres 0 and 1 overlap: centre distance 1.5 a < 2a; Stokesian dynamics has no overlap form (its "
                "resistance matrix is not positive definite there): allowed are centre distances >= 2a, or a model "
                "with one (none, oseen, rpy, twobody)")):
            wv.mobility_matrix(p, model)
        touching = p.copy()
        touching[1, 0] = 2.0
        assert np.all(np.isfinite(wv.mobility_matrix(touching, model)))
        return
    m = wv.mobility_matrix(p, model)
    assert np.all(np.isfinite(m))
    block = m[:3, 3:6]
    want = {"none": (0.0, 0.0), "oseen": (1.0, 0.5), "rpy": (1 - 9 * 1.5 / 32 + 3 * 1.5 / 32, 1 - 9 * 1.5 / 32)}
    if model in want:  # (xx, yy) of the pair block along x
        np.testing.assert_allclose([block[0, 0], block[1, 1]], want[model], rtol=1e-15)


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_positions_are_refused_by_name(bad):
    scene = scene_of("rpy")
    x = np.stack([wv.regular_cluster(scene)] * 2)
    x[1, 2, 0] = bad
    message = "positions contain non-finite values: positions[{}] = " + repr(bad)
    with pytest.raises(ValueError, match=re.escape(message.format("1, 2, 0"))):
        wv.velocities(scene, x)
    with pytest.raises(ValueError, match=re.escape(message.format("2, 0"))):
        wv.mobility_matrix(x[1], "rpy")
