"""A real limit-cycle run (N = 3, R/a = 10, K = 10, RPY, default repulsion) through the analysis."""

import dataclasses

import h5py
import numpy as np
import pytest

import warp_vortex as wv
from warp_vortex.cli.sweep_commands import show_lines
from warp_vortex.engine import continuation
from warp_vortex.experiments import cycle_runs as runs
from warp_vortex.io import checkpoints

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
    joined = continuation.join(first, more)
    assert joined.status[1] == wv.Status.OVERLAP and joined.fail_time[1] == first.fail_time[1]
    np.testing.assert_array_equal(joined.positions[-1, 1], first.positions[-1, 1])
    np.testing.assert_allclose(joined.t[-1], 10.0, rtol=1e-12)
    np.testing.assert_array_equal(joined.positions[len(first.t):, 0], more.positions[1:, 0])


def test_joins_grow_one_buffer_and_leave_earlier_trajectories_as_they_were():
    """A chain of joins (as a run in segments makes) equals concatenating the frames; later joins write into
    the buffer of the earlier result instead of copying it, and two joins from one trajectory (a branch)
    leave each other and their common start unchanged."""
    x0 = wv.perturbed_clusters(SCENE, 2, 0.05, seed=2)
    run = lambda x, frames: wv.simulate(SCENE, x, frames * 0.1, dt=0.01, record_every=10)
    pieces = [run(x0, 4)]
    for frames in (3, 5, 2):
        pieces.append(run(pieces[-1].positions[-1], frames))
    chain = [pieces[0]]
    for more in pieces[1:]:
        chain.append(continuation.join(chain[-1], more))
    concatenated = np.concatenate([pieces[0].positions] + [p.positions[1:] for p in pieces[1:]])
    for k, traj in enumerate(chain):
        np.testing.assert_array_equal(traj.positions, concatenated[:len(traj.t)])
        np.testing.assert_allclose(traj.t, np.arange(len(traj.t)) * 0.1, rtol=1e-12, atol=1e-14)
        assert len(traj.t) == 5 + sum((3, 5, 2)[:k])
    assert np.shares_memory(chain[3].positions, chain[1].positions)  # grown in place, not copied
    start, left, right = chain[1], run(chain[1].positions[-1], 2), run(chain[1].positions[-1] * 1.01, 3)
    kept = start.positions.copy()
    a, b = continuation.join(start, left), continuation.join(start, right)
    np.testing.assert_array_equal(a.positions[len(start.t):], left.positions[1:])
    np.testing.assert_array_equal(b.positions[len(start.t):], right.positions[1:])
    np.testing.assert_array_equal(start.positions, kept)
    np.testing.assert_array_equal(chain[3].positions, concatenated)


@pytest.mark.parametrize("integrator", ["rk4", "rk45"])
def test_a_run_in_segments_does_not_simulate_its_failed_ensembles_again(integrator, monkeypatch):
    """The colliding pair of the test above fails in the first of four segments: the segmented run ends as
    the run in one go (frozen state, status, fail time, steps), warns once, and the later segments
    simulate only the running ensemble (and nothing once every ensemble has failed)."""
    scene = wv.Scene(2, 10.0, 0.0, mobility="none", repulsion_strength=0.0)
    collide = np.array([[8.5 * np.cos(-0.3), 8.5 * np.sin(-0.3), 0.0], [10.0, 0.0, 0.0]])
    x0 = np.stack([wv.regular_cluster(scene), collide])
    options = {"integrator": integrator, "record_every": 10, **({"rtol": 1e-8} if integrator == "rk45" else {})}
    with pytest.warns(wv.EnsembleFailureWarning):
        whole = wv.simulate(scene, x0, 8.0, **options)
    counts, simulate = [], continuation.simulate
    monkeypatch.setattr(continuation, "simulate",
                        lambda sc, x, *a, **k: (counts.append(len(x)), simulate(sc, x, *a, **k))[1])
    with pytest.warns(wv.EnsembleFailureWarning) as caught:
        parts = continuation.simulate_in_segments(scene, x0, 8.0, 2.0, **options)
    assert counts == [2, 1, 1, 1] and len(caught) == 1
    np.testing.assert_array_equal(parts.status, whole.status)
    np.testing.assert_array_equal(parts.fail_time, whole.fail_time)
    np.testing.assert_array_equal(parts.steps, whole.steps)
    np.testing.assert_array_equal(parts.positions[:, 1], whole.positions[:, 1])
    np.testing.assert_allclose(parts.positions[:, 0], whole.positions[:, 0], rtol=0, atol=1e-12)
    counts.clear()
    with pytest.warns(wv.EnsembleFailureWarning):
        dead = continuation.simulate_in_segments(scene, collide[None], 8.0, 2.0, **options)
    assert counts == [1] and dead.positions.shape[0] == whole.positions.shape[0]
    np.testing.assert_array_equal(dead.positions[:, 0], whole.positions[:, 1])
    assert dead.fail_time[0] == whole.fail_time[1] and dead.steps[0] == whole.steps[1]


@pytest.mark.parametrize("integrator, options", [("rk45", {"rtol": 1e-8, "atol": 1e-10}), ("ros2", {"rtol": 1e-6}),
                                                  ("rk4", {})])
def test_a_run_continued_from_its_last_frame_with_next_step_is_the_longer_run(integrator, options):
    """Twelve frames, then eighteen more from the last frame with the controller's next step, against one
    run of thirty frames: same frames to rounding (the step goes through reduced units and back), same step
    counts."""
    from warp_vortex.engine.continuation import continued, join

    x0 = wv.perturbed_clusters(SCENE, 5, 0.05, seed=1)
    dt, every = (0.01, 10) if integrator == "rk4" else (0.05, 2)
    run = lambda x, frames, **more: wv.simulate(SCENE, x, frames * every * dt, dt=dt, record_every=every,
                                                integrator=integrator, **options, **more)
    whole = run(x0, 30)
    first = run(x0, 12)
    joined = join(first, run(first.positions[-1], 18, **continued(first)))
    np.testing.assert_allclose(joined.positions, whole.positions, rtol=0, atol=1e-13)
    np.testing.assert_allclose(joined.t, whole.t, rtol=1e-15, atol=0)
    np.testing.assert_array_equal(joined.steps, whole.steps)
    np.testing.assert_array_equal(joined.rejected, whole.rejected)
    assert (first.next_step is None) == (integrator == "rk4")


def test_a_checkpointed_limit_cycle_run_resumed_after_an_interruption_ends_as_the_uninterrupted_one(tmp_path):
    """The checkpointed run (segments of cycle_window) agrees with one plain run to rounding; a run stopped
    after its first checkpoint and resumed from the file ends bit for bit as the checkpointed run; another
    run's checkpoint is refused."""
    kwargs = {"count": 2, "amplitude": 0.02, "seed": 4, "t_end": 150.0, "cycle_window": 40.0}
    plain = runs.limit_cycle_run(SCENE, **kwargs)
    seen = []
    whole = runs.limit_cycle_run(SCENE, checkpoint=seen.append, **kwargs)
    assert [len(t.t) for t in seen][-1] == len(plain.traj.t) and len(seen) == 4  # 40 + 40 + 40 + 30 tau
    np.testing.assert_allclose(whole.traj.positions, plain.traj.positions, rtol=0, atol=1e-11)
    np.testing.assert_allclose(whole.mean_frequency, plain.mean_frequency, rtol=1e-12)

    path = str(tmp_path / "cycle.h5.unfinished")

    class Stop(Exception):
        pass

    def stop_after_first(traj):
        checkpoints.save_checkpoint(path, traj, "the run")
        raise Stop

    with pytest.raises(Stop):
        runs.limit_cycle_run(SCENE, checkpoint=stop_after_first, **kwargs)
    kept = checkpoints.load_checkpoint(path, "the run", SCENE)
    assert kept.t[-1] == pytest.approx(40.0, rel=1e-3)
    resumed = runs.limit_cycle_run(SCENE, resume=kept, checkpoint=seen.append, **kwargs)
    np.testing.assert_array_equal(resumed.traj.positions, whole.traj.positions)
    np.testing.assert_array_equal(resumed.traj.steps, whole.traj.steps)
    np.testing.assert_array_equal(resumed.period, whole.period)
    with pytest.raises(ValueError, match="does not start where this run starts"):
        runs.limit_cycle_run(SCENE, resume=kept, **{**kwargs, "seed": 5})
    with pytest.raises(ValueError, match="holds the unfinished run of other options"):
        checkpoints.load_checkpoint(path, "another run", SCENE)
    with pytest.raises(ValueError, match="max_steps is invalid for a run in segments"):
        runs.limit_cycle_run(SCENE, checkpoint=seen.append, max_steps=10, **kwargs)


def test_a_limit_cycle_run_that_keeps_only_its_window_has_the_same_numbers_and_resumes(tmp_path):
    """keep_transient=False (K = 100, a 300-tau window: the run is extended once): the frames kept are the
    last of the run that keeps all, from the last frame at or before the analysed window, and the numbers
    are the same to rounding (transition_time NaN: not kept).  Checkpointed, stopped after its second checkpoint and
    resumed from the file, it ends bit for bit as the uninterrupted checkpointed run; part files holding
    only dropped frames are deleted, so the checkpoint holds no frame before the window's segment."""
    scene = wv.Scene(3, 10.0, 100.0)
    kwargs = {"count": 2, "amplitude": 0.01, "seed": 0, "cycle_window": 300.0}
    full = runs.limit_cycle_run(scene, **kwargs)
    window = runs.limit_cycle_run(scene, keep_transient=False, **kwargs)
    k = len(full.traj.t) - len(window.traj.t)
    assert full.traj.t[k] <= full.traj.t[-1] - 300.0 < full.traj.t[k + 1]
    assert full.traj.t[-1] > runs.transition_estimate(scene, 0.01) + 300.0 + 1.0  # extended
    np.testing.assert_array_equal(window.traj.positions, full.traj.positions[k:])
    np.testing.assert_array_equal(window.traj.t, full.traj.t[k:])
    np.testing.assert_array_equal(window.periodic, full.periodic)
    np.testing.assert_array_equal(window.cycle_type, full.cycle_type)
    for name in ("mean_frequency", "period", "omega_star", "harmonic_ratios", "velocity_range"):  # phases unwrap
        np.testing.assert_allclose(getattr(window, name), getattr(full, name), rtol=1e-11, err_msg=name)  # elsewhere
    assert full.periodic.all() and np.isfinite(full.transition_time).all() and np.isnan(window.transition_time).all()

    path, saves = str(tmp_path / "cycle.h5.unfinished"), []

    class Stop(Exception):
        pass

    def save(traj, stop_at=None):
        checkpoints.save_checkpoint(path, traj, "the run")
        saves.append((len(traj.t), sorted(p.name for p in tmp_path.iterdir())))
        if len(saves) == stop_at:
            raise Stop

    with pytest.raises(Stop):
        runs.limit_cycle_run(scene, keep_transient=False, checkpoint=lambda traj: save(traj, 2), **kwargs)
    assert saves[0][0] == saves[1][0] == 1  # 0..300 and 300..600 tau: only the segments' last frames are kept
    assert saves[1][1] == ["cycle.h5.unfinished", "cycle.h5.unfinished.frames-1"]  # frames-0 dropped, deleted
    kept = checkpoints.load_checkpoint(path, "the run", scene)
    resumed = runs.limit_cycle_run(scene, keep_transient=False, resume=kept, checkpoint=save, **kwargs)
    seen = []
    whole = runs.limit_cycle_run(scene, keep_transient=False, checkpoint=seen.append, **kwargs)
    np.testing.assert_array_equal(resumed.traj.positions, whole.traj.positions)
    np.testing.assert_array_equal(resumed.traj.t, whole.traj.t)
    np.testing.assert_array_equal(resumed.mean_frequency, whole.mean_frequency)
    np.testing.assert_allclose(whole.traj.positions, window.traj.positions, rtol=0, atol=1e-8)  # 5e-10: rounding,
    np.testing.assert_allclose(whole.mean_frequency, full.mean_frequency, rtol=1e-12)  # grown by the transient
    assert max(len(t.t) for t in seen) <= len(window.traj.t) + 1  # never more than the window's frames
    for frames in (whole.traj.positions, resumed.traj.positions):  # nor holds the frames it dropped
        assert frames.base is None or frames.ctypes.data == frames.base.ctypes.data
    final = checkpoints.load_checkpoint(path, "the run", scene)
    frame = whole.traj.t[1] - whole.traj.t[0]
    assert final.t[0] > whole.traj.t[0] - 300.0 - frame and final.t[-1] == whole.traj.t[-1]  # one segment more


def test_a_checkpoint_writes_each_frame_once_and_survives_an_interruption_between_its_files(tmp_path, monkeypatch):
    """Three checkpoints of a run growing by 4 and 3 frames: the part files hold 5, 4 and 3 frames and an
    earlier part is not rewritten; a save interrupted after its part file (before the main file) leaves the
    previous checkpoint, which reads back as the frames so far; removing it leaves no file behind."""
    x0 = wv.perturbed_clusters(SCENE, 2, 0.05, seed=2)
    whole = wv.simulate(SCENE, x0, 1.1, dt=0.01, record_every=10)
    upto = lambda k: dataclasses.replace(whole, t=whole.t[:k], positions=whole.positions[:k])
    path = str(tmp_path / "run.unfinished")
    checkpoints.save_checkpoint(path, upto(5), "the run")
    first_part = tmp_path / "run.unfinished.frames-0"
    inode = first_part.stat().st_ino
    checkpoints.save_checkpoint(path, upto(9), "the run")

    def stop_at_main_file(target, **kwargs):
        if target == path:
            raise KeyboardInterrupt
        return original(target, **kwargs)

    original = checkpoints.written_h5
    monkeypatch.setattr(checkpoints, "written_h5", stop_at_main_file)
    with pytest.raises(KeyboardInterrupt):
        checkpoints.save_checkpoint(path, upto(12), "the run")
    monkeypatch.setattr(checkpoints, "written_h5", original)
    kept = checkpoints.load_checkpoint(path, "the run", SCENE)
    np.testing.assert_array_equal(kept.positions, whole.positions[:9])
    np.testing.assert_array_equal(kept.t, whole.t[:9])
    checkpoints.save_checkpoint(path, upto(12), "the run")
    counts = []
    for k in range(3):
        with h5py.File(tmp_path / f"run.unfinished.frames-{k}", "r") as part:
            counts.append(len(part["t"]))
    assert counts == [5, 4, 3] and first_part.stat().st_ino == inode
    np.testing.assert_array_equal(checkpoints.load_checkpoint(path, "the run", SCENE).positions, whole.positions)
    (tmp_path / "run.unfinished.frames-1").unlink()
    with pytest.raises(ValueError, match="frames-1, which is missing"):
        checkpoints.load_checkpoint(path, "the run", SCENE)
    checkpoints.remove_checkpoint(path)
    assert list(tmp_path.iterdir()) == []
    with h5py.File(path, "w") as f:  # a checkpoint of the one-file layout (before part files)
        f.attrs.update({"checkpoint_of": "the run", "dt": whole.dt, "integrator": whole.integrator,
                        "provenance": "{}", "unfinished": "a run so far"})
        for name in ("t", "positions", "status", "fail_time", "min_distance", "steps"):
            f.create_dataset(name, data=getattr(upto(9), name))
    with pytest.warns(UserWarning, match="other code wrote it"):
        np.testing.assert_array_equal(checkpoints.load_checkpoint(path, "the run", SCENE).positions,
                                      whole.positions[:9])
    shown = show_lines(path)
    assert f"tau 0..{whole.t[8]:g} in 9 frames, 2 ensembles of N = 3" in shown[1] and "one-file" in shown[2]
    checkpoints.save_checkpoint(path, upto(12), "the run")
    np.testing.assert_array_equal(checkpoints.load_checkpoint(path, "the run", SCENE).positions, whole.positions)
    shown = show_lines(path)
    assert f"tau 0..{whole.t[11]:g} in 12 frames" in shown[1] and "in 1 part files" in shown[2]


def test_a_checkpoint_of_a_run_that_dropped_its_first_frames_starts_afresh_and_survives_an_interruption(
        tmp_path, monkeypatch):
    """After 5 frames, a run that now keeps only frames 7..11 (record_from) does not go on from the frames
    saved: the checkpoint starts afresh in a part file of a new name, which an interruption before the main
    file leaves unlisted (the previous checkpoint reads back); once the main file is written, the old part
    is deleted and the checkpoint reads back as the kept frames."""
    x0 = wv.perturbed_clusters(SCENE, 2, 0.05, seed=2)
    whole = wv.simulate(SCENE, x0, 1.1, dt=0.01, record_every=10)
    frames = lambda a, b: dataclasses.replace(whole, t=whole.t[a:b], positions=whole.positions[a:b])
    path = str(tmp_path / "run.unfinished")
    checkpoints.save_checkpoint(path, frames(0, 5), "the run")
    original = checkpoints.written_h5
    monkeypatch.setattr(checkpoints, "written_h5", lambda target, **kw: (_ for _ in ()).throw(KeyboardInterrupt)
                        if target == path else original(target, **kw))
    with pytest.raises(KeyboardInterrupt):
        checkpoints.save_checkpoint(path, frames(7, 12), "the run")
    monkeypatch.setattr(checkpoints, "written_h5", original)
    np.testing.assert_array_equal(checkpoints.load_checkpoint(path, "the run", SCENE).positions, whole.positions[:5])
    checkpoints.save_checkpoint(path, frames(7, 12), "the run")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.unfinished", "run.unfinished.frames-1"]
    kept = checkpoints.load_checkpoint(path, "the run", SCENE)
    np.testing.assert_array_equal(kept.positions, whole.positions[7:12])
    np.testing.assert_array_equal(kept.t, whole.t[7:12])
    assert f"tau {whole.t[7]:g}..{whole.t[11]:g} in 5 frames" in show_lines(path)[1]
