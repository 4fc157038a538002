"""Integrators as data: order conditions, measured orders, step control and named failures."""

import itertools

import numpy as np
import pytest

import warp_vortex as wv
from warp_vortex.engine.tableaus import TABLEAUS


def rooted_trees(order):
    """Rooted trees with ``order`` nodes, as sorted tuples of child trees."""
    if order == 1:
        return [()]
    trees = set()

    def partitions(n, smallest=1):
        if n == 0:
            yield []
            return
        for first in range(smallest, n + 1):
            for rest in partitions(n - first, first):
                yield [first] + rest

    for sizes in partitions(order - 1):
        for combo in itertools.product(*[rooted_trees(s) for s in sizes]):
            trees.add(tuple(sorted(combo)))
    return sorted(trees)


def size(tree):
    return 1 + sum(size(c) for c in tree)


def density(tree):
    return size(tree) * np.prod([density(c) for c in tree])


def weights(tree, a):
    phi = np.ones(len(a))
    for child in tree:
        phi = phi * (a @ weights(child, a))
    return phi


def satisfied_order(a, b, max_order=6):
    for p in range(1, max_order + 1):
        if any(abs(b @ weights(t, a) - 1.0 / density(t)) > 1e-12 for t in rooted_trees(p)):
            return p - 1
    return max_order


def test_tree_counts():
    assert [len(rooted_trees(p)) for p in range(1, 6)] == [1, 1, 2, 4, 9]


@pytest.mark.parametrize("name", [n for n, t in TABLEAUS.items() if t.family == "explicit"])
def test_explicit_tableaus_satisfy_their_order_conditions(name):
    t = TABLEAUS[name]
    assert np.allclose(t.c, t.a.sum(axis=1))
    assert np.all(np.triu(t.a) == 0)
    assert satisfied_order(t.a, t.b) == t.order
    if t.adaptive:
        assert satisfied_order(t.a, t.b - t.b_err) == t.error_order


def _fixed_step(scene, x0, t_end, steps, integrator):
    return wv.simulate(scene, x0, t_end, dt=t_end / steps, record_every=steps, integrator=integrator,
                       adaptive=False).positions[-1]


@pytest.mark.parametrize("name, scene", [
    ("euler", wv.Scene(3, 10.0, 10.0)),
    ("rk4", wv.Scene(3, 10.0, 10.0)),
    ("rk23", wv.Scene(3, 10.0, 10.0)),
    ("rk45", wv.Scene(3, 10.0, 10.0)),
    # close spheres and a strong repulsion, so that the W-method's matrix matters
    ("ros2", wv.Scene(3, 2.0, 3.0, repulsion_strength=0.05)),
    # stokesian: the W-matrix uses the free-draining mobility, which a W-method allows at full order
    ("ros2", wv.Scene(3, 2.0, 3.0, repulsion_strength=0.05, mobility="stokesian")),
])
def test_measured_convergence_order_matches_the_tableau(name, scene):
    x0 = wv.perturbed_clusters(scene, 1, 0.05, seed=7)
    t_end = 2.0
    exact = wv.simulate(scene, x0, t_end, dt=t_end / 4000, integrator="rk45", rtol=1e-13, atol=1e-13,
                        record_every=4000).positions[-1]
    base = {"euler": 200, "rk4": 50, "rk23": 50, "rk45": 60, "ros2": 100}[name]
    if name in ("euler", "rk4"):
        run = lambda m: wv.simulate(scene, x0, t_end, dt=t_end / m, integrator=name).positions[-1]  # noqa: E731
    else:
        run = lambda m: _fixed_step(scene, x0, t_end, m, name)  # noqa: E731
    errors = np.array([np.abs(run(base * 2**j) - exact).max() for j in range(3)])
    orders = np.log2(errors[:-1] / errors[1:])
    assert np.all(np.abs(orders - TABLEAUS[name].order) < 0.35), orders


@pytest.mark.parametrize("name", ["rk23", "rk45", "ros2"])
def test_adaptive_runs_meet_their_tolerance(name):
    scene = wv.Scene(3, 10.0, 10.0)
    x0 = wv.perturbed_clusters(scene, 2, 0.05, seed=1)
    exact = wv.simulate(scene, x0, 5.0, dt=5.0 / 4000).positions[-1]
    errors = []
    for rtol in (1e-5, 1e-7):
        got = wv.simulate(scene, x0, 5.0, integrator=name, rtol=rtol, atol=1e-12, record_every=50)
        errors.append(np.abs(got.positions[-1] - exact).max())
        # local control: the global error over ~100-1000 steps stays within 20 local tolerances
        assert errors[-1] < 20 * rtol * scene.radius, (rtol, errors[-1])
    assert errors[0] > 10 * errors[1]  # and it follows the tolerance


def test_ensembles_take_their_own_steps_and_match_running_alone():
    scene = wv.Scene(3, 10.0, 10.0)
    calm = wv.regular_cluster(scene)
    rough = wv.perturbed_clusters(scene, 1, 0.2, seed=3)[0]
    x0 = np.stack([calm, rough, calm])
    batch = wv.simulate(scene, x0, 5.0, integrator="rk45", rtol=1e-9, record_every=20, threads=1)
    assert batch.steps[1] != batch.steps[0] and batch.steps[0] == batch.steps[2]
    for e in range(3):
        alone = wv.simulate(scene, x0[e], 5.0, integrator="rk45", rtol=1e-9, record_every=20)
        np.testing.assert_array_equal(batch.positions[:, e], alone.positions[:, 0])
        assert batch.steps[e] == alone.steps[0]


def test_adaptive_frames_sit_on_the_record_grid():
    scene = wv.Scene(2, 10.0, 10.0, mobility="oseen")
    x0 = wv.perturbed_clusters(scene, 1, 0.1, seed=2)
    fine = wv.simulate(scene, x0, 3.0, dt=0.001, record_every=100)  # frames every 0.1
    adaptive = wv.simulate(scene, x0, 3.0, dt=0.02, record_every=5, integrator="rk45", rtol=1e-10)
    np.testing.assert_allclose(adaptive.t, fine.t, atol=1e-14)
    assert len(np.unique(adaptive.t)) == len(adaptive.t) == 31
    assert np.abs(adaptive.positions - fine.positions).max() < 1e-7
    assert np.abs(np.diff(adaptive.positions[:, 0, 0, 1])).min() > 0  # no frame repeated


def _touching_pair():
    """Two spheres stacked radially across the ring, gap 1e-4: the trap presses them together
    with about F_phi, which the default repulsion balances at that gap (RPY relative rate ~1.5e5)."""
    scene = wv.Scene(2, 10.0, 10.0, mobility="rpy")
    return scene, np.array([[10 - 1.00005, 0.0, 0.0], [10 + 1.00005, 0.0, 0.0]])


def test_rk4_beyond_its_limit_on_a_touching_pair_reports_a_named_status():
    scene, x0 = _touching_pair()
    with pytest.warns(wv.EnsembleFailureWarning):
        traj = wv.simulate(scene, x0, 1.0)
    assert traj.status[0] in (wv.Status.OVERLAP, wv.Status.NONFINITE)
    assert np.isfinite(traj.positions).all()


def test_ros2_runs_the_touching_pair_at_the_papers_step():
    scene, x0 = _touching_pair()
    traj = wv.simulate(scene, x0, 5.0, integrator="ros2", rtol=1e-6, atol=1e-8)
    assert traj.ok.all()
    reference = wv.simulate(scene, x0, 5.0, dt=wv.DEFAULT_DT / 4096, record_every=4096)
    assert reference.ok.all()
    assert np.abs(traj.positions[-1] - reference.positions[-1]).max() < 1e-4
    assert abs(traj.min_distance[0] - reference.min_distance[0]) < 1e-5
    assert traj.steps[0] < reference.steps[0] / 10


def test_rk4_past_the_pressed_pairs_linear_limit_keeps_status_ok_but_gets_the_transient_wrong():
    """The linear limit, derived: at the gap g = 1e-4 the repulsion's stiffness is 2 F / g (F = F_phi), the
    RPY relative mobility along the line at contact 2 (1 - 3/4 + 1/8) = 3/4, so the rate is 1.5e4 per unit
    time, R times that per tau, and RK4's real-axis bound |z| <= 2.7853 gives dtau <= 1/940 degree.  Past it,
    at 1/512 degree, the first steps amplify the gap's error and push the pair open: no overlap (status
    OK) but at tau = 0.2 the gap is 30 % off the converged one; inside it, at 1/1024, it agrees to 1e-3."""
    scene, x0 = _touching_pair()
    z = np.roots([1 / 24, 1 / 6, 1 / 2, 1])  # 1 + z + z^2/2 + z^3/6 + z^4/24 = 1, z != 0: the real-axis edge
    bound = -min(r.real for r in z if abs(r.imag) < 1e-9)
    rate = scene.radius * 0.75 * 2.0 * 1.0 / 1e-4
    limit_degrees = bound / rate / wv.DEFAULT_DT
    assert bound == pytest.approx(2.7853, abs=1e-4) and 1 / 1024 < limit_degrees < 1 / 512

    def gap(divisor):
        traj = wv.simulate(scene, x0, 0.2, dt=wv.DEFAULT_DT / divisor, record_every=divisor // 8)
        assert traj.ok.all()
        return np.linalg.norm(traj.positions[-1, 0, 0] - traj.positions[-1, 0, 1]) - 2.0

    reference = gap(8192)
    assert gap(4096) == pytest.approx(reference, rel=1e-5)
    assert gap(1024) == pytest.approx(reference, rel=1e-3)
    assert abs(gap(512) - reference) > 0.2 * reference


def test_fixed_step_ros2_is_stable_where_rk4_is_not():
    """Fixed-step ros2 holds the pressed pair at dt = 1/4 degree, where RK4 fails.  (Not asserted, measured
    2026-12-17: fixed-step ros2 fails at 1 and 1/2 degree; RK4 overlaps at 1/256 degree, runs but wrongly at
    1/512 and is accurate from its linear limit, 1/940, down: see the test above.)"""
    scene, x0 = _touching_pair()
    dt = wv.DEFAULT_DT / 4
    traj = wv.simulate(scene, x0, 5.0, integrator="ros2", adaptive=False, dt=dt, record_every=4)
    assert traj.ok.all() and traj.integrator == "ros2 (fixed step)"
    assert traj.steps[0] == 4 * (len(traj.t) - 1)
    assert abs(traj.min_distance[0] - 2.0 - 1e-4) < 1e-8
    with pytest.warns(wv.EnsembleFailureWarning):
        assert not wv.simulate(scene, x0, 5.0, dt=dt, record_every=4).ok.any()


def test_step_budget_failures_are_named():
    scene = wv.Scene(3, 10.0, 10.0)
    x0 = wv.perturbed_clusters(scene, 2, 0.05, seed=1)
    with pytest.warns(wv.EnsembleFailureWarning, match="MAX_STEPS"):
        traj = wv.simulate(scene, x0, 5.0, integrator="rk45", rtol=1e-10, max_steps=20)
    assert np.all(traj.status == wv.Status.MAX_STEPS)
    assert np.all((traj.fail_time > 0) & (traj.fail_time < 5))
    with pytest.warns(wv.EnsembleFailureWarning, match="STEP_TOO_SMALL"):
        traj = wv.simulate(scene, x0, 5.0, integrator="rk23", rtol=1e-12, atol=1e-14, h_min=0.01)
    assert np.all(traj.status == wv.Status.STEP_TOO_SMALL)


def test_step_budget_holds_when_every_frame_takes_one_step():
    """At a loose tolerance and record_every = 1 each frame is one (clipped) step; the budget of 5 steps
    must still end the run at the 5th frame, tau = 5 dtau (it once went unchecked on frame-ending steps)."""
    scene = wv.Scene(3, 10.0, 10.0)
    x0 = wv.perturbed_clusters(scene, 2, 0.05, seed=1)
    with pytest.warns(wv.EnsembleFailureWarning, match="MAX_STEPS"):
        traj = wv.simulate(scene, x0, 5.0, integrator="rk45", rtol=1e-3, atol=1e-5, max_steps=5)
    assert np.all(traj.status == wv.Status.MAX_STEPS) and np.all(traj.steps == 5)
    np.testing.assert_allclose(traj.fail_time, 5 * traj.dt, rtol=1e-12)
    with pytest.warns(wv.EnsembleFailureWarning, match="STEP_TOO_SMALL"):
        traj = wv.simulate(scene, x0, 5.0, integrator="rk45", rtol=1e-3, atol=1e-5, h_min=1.0)
    assert np.all(traj.status == wv.Status.STEP_TOO_SMALL) and np.all(traj.fail_time < 5.0)
