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


def test_transition_estimate_bounds_the_simulated_transition(default_run):
    """The simulated transition comes after pure growth of the fastest linear mode from 0.01 to 0.3 (the
    random start projects only partly on it) and before the estimate, which the runs rely on."""
    growth = wv.stability(SCENE).eigenvalues.real.max()
    assert np.log(0.3 / 0.01) / growth < default_run.transition_time[0] < runs.transition_estimate(SCENE, 0.01)


def test_a_run_too_short_for_its_window_or_an_amplitude_without_an_estimate_is_refused():
    with pytest.raises(ValueError, match="t_end = 20.0 is invalid.*cycle_window = 600"):
        runs.limit_cycle_run(SCENE, t_end=20.0)
    for amplitude in (0.0, 0.3):
        with pytest.raises(ValueError, match=f"amplitude = {amplitude} is invalid"):
            runs.limit_cycle_run(SCENE, amplitude=amplitude)
    for kwargs, message in (({"t_end": 3.0, "cycle_window": 2.0, "dt": 0.0}, "dt = 0.0 is invalid"),
                            ({"cycle_window": float("inf")}, "cycle_window = inf is invalid"),
                            ({"t_end": 3.0, "cycle_window": 0.2}, r"at least 6 frames .* every 0.1047 tau"),
                            ({"t_end": "5"}, "t_end = '5' is invalid")):
        with pytest.raises(ValueError, match=message):
            runs.limit_cycle_run(SCENE, **kwargs)


def test_transition_estimate_refuses_stable_and_marginal_clusters():
    with pytest.raises(ValueError, match="linearly stable"):
        runs.transition_estimate(wv.Scene(1, 10.0, 10.0), 0.01)
    with pytest.raises(ValueError, match="linearly stable or marginal"):  # free draining: all modes neutral
        runs.transition_estimate(wv.Scene(3, 10.0, 10.0, mobility="none"), 0.01)


def test_runs_are_continued_until_every_ensemble_is_in_the_cycle():
    """K = 100: ensemble 0 of seed 0 transitions at tau ~ 4066, after the estimate (3842) + window."""
    scene = wv.Scene(3, 10.0, 100.0)
    r = runs.limit_cycle_run(scene, count=2, cycle_window=600.0)
    assert r.periodic.all() and np.isfinite(r.omega_star).all()
    assert r.traj.t[-1] > runs.transition_estimate(scene, 0.01) + 600.0
    np.testing.assert_allclose(np.diff(r.traj.t), r.traj.t[1] - r.traj.t[0], rtol=1e-9)  # one frame grid
    assert r.omega_star[0] == pytest.approx(r.omega_star[1], rel=1e-5)  # one cycle, whatever the start


def test_joined_trajectory_keeps_failed_ensembles_frozen():
    scene = wv.Scene(2, 10.0, 0.0, mobility="none", repulsion_strength=0.0)
    collide = np.array([[8.5 * np.cos(-0.3), 8.5 * np.sin(-0.3), 0.0], [10.0, 0.0, 0.0]])
    x0 = np.stack([wv.regular_cluster(scene), collide])
    with pytest.warns(wv.EnsembleFailureWarning):
        first = wv.simulate(scene, x0, 5.0, record_every=10)
    with pytest.warns(wv.EnsembleFailureWarning):  # the frozen pair overlaps again at once
        more = wv.simulate(scene, first.positions[-1], 5.0, record_every=10)
    joined = runs._join(first, more)
    assert joined.status[1] == wv.Status.OVERLAP and joined.fail_time[1] == first.fail_time[1]
    np.testing.assert_array_equal(joined.positions[-1, 1], first.positions[-1, 1])
    np.testing.assert_allclose(joined.t[-1], 10.0, rtol=1e-12)
    np.testing.assert_array_equal(joined.positions[len(first.t):, 0], more.positions[1:, 0])
