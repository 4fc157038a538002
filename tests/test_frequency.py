"""Regular clusters: Omega_N against the closed form (Oseen) and a direct sum (RPY)."""

import numpy as np
import pytest

import warp_vortex as wv

from . import reference as ref


@pytest.mark.parametrize("radius", [5.0, 10.0, 20.0, 100.0])
def test_oseen_frequency_equals_closed_form(radius):
    for n in range(1, 13):
        scene = wv.Scene(n, radius, 10.0, mobility="oseen", repulsion_strength=0.0)
        assert abs(wv.regular_frequency(scene) - ref.omega_n_oseen(n, radius)) < 1e-12


@pytest.mark.parametrize("radius", [5.0, 10.0, 20.0])
def test_rpy_frequency_equals_direct_sum(radius):
    for n in range(1, 13):
        scene = wv.Scene(n, radius, 10.0, mobility="rpy")
        pos = wv.regular_cluster(scene)
        v = ref.velocities(pos, radius, 10.0, scene.repulsion_strength, "rpy")
        e_phi = np.stack([-pos[:, 1], pos[:, 0]], axis=-1) / radius
        omega = np.sum(v[:, :2] * e_phi, axis=-1)
        assert np.ptp(omega) < 1e-12  # every sphere of a regular cluster moves alike
        assert abs(wv.regular_frequency(scene) - omega[0]) < 1e-12


def test_frequency_rises_with_n_and_dips_below_one_for_small_rings():
    """The paper's Fig. 9: Omega_N < Omega_1 for N < 4, and it grows with N."""
    omegas = [wv.regular_frequency(wv.Scene(n, 5.0, 10.0)) for n in range(2, 13)]
    assert omegas[0] < 1 and omegas[1] < 1
    assert np.all(np.diff(omegas[1:]) > 0)
