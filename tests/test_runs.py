"""A real limit-cycle run (N = 3, R/a = 10, K = 10, RPY, default repulsion) through the analysis."""

import numpy as np
import pytest

import warp_vortex as wv
from warp_vortex import runs

SCENE = wv.Scene(3, 10.0, 10.0)
T_END = 900.0


@pytest.fixture(scope="module")
def default_run():
    return runs.limit_cycle_run(SCENE, t_end=T_END, cycle_window=450.0)


def test_the_system_settles_on_a_drafting_cycle_faster_than_the_regular_cluster(default_run):
    r = default_run
    assert r.traj.ok.all()
    assert r.periodic[0] and r.cycle_type[0] == "drafting"
    omega_3 = wv.regular_frequency(SCENE)
    assert r.mean_frequency[0] > omega_3 + 0.3  # drafting: 1.474 vs 0.978
    lo, hi = r.velocity_range[0]
    assert lo < r.mean_frequency[0] < hi
    # omega* is the fundamental of the relative motion: 2 pi / period
    assert r.omega_star[0] == pytest.approx(2 * np.pi / r.period[0], rel=1e-4)
    assert 0 < r.transition_time[0] < r.start


def test_omega_star_is_converged_in_the_tolerance(default_run):
    tight = runs.limit_cycle_run(SCENE, t_end=T_END, cycle_window=450.0, rtol=1e-9, atol=1e-11)
    assert tight.omega_star[0] == pytest.approx(default_run.omega_star[0], rel=1e-6)
    assert tight.mean_frequency[0] == pytest.approx(default_run.mean_frequency[0], rel=1e-6)


def test_omega_star_is_stable_when_the_rk4_step_halves_and_agrees_with_the_default(default_run):
    """Fixed-step RK4 needs 1/128 degree to survive the contacts (measured: 1/64 fails)."""
    stars = []
    for divisor in (128, 256):
        r = runs.limit_cycle_run(SCENE, t_end=T_END, cycle_window=450.0, integrator="rk4",
                                 dt=wv.DEFAULT_DT / divisor)
        assert r.traj.ok.all()
        stars.append(r.omega_star[0])
    assert stars[1] == pytest.approx(stars[0], rel=1e-6)
    assert stars[1] == pytest.approx(default_run.omega_star[0], rel=1e-6)


def test_transition_estimate_comes_from_the_fastest_linear_mode():
    growth = wv.stability(SCENE).eigenvalues.real.max()
    assert runs.transition_estimate(SCENE, 0.01) == pytest.approx(1.5 * np.log(30) / growth)
    with pytest.raises(ValueError, match="linearly stable"):
        runs.transition_estimate(wv.Scene(1, 10.0, 10.0), 0.01)
