"""The lane-parallel RK4 kernel (one thread per sphere) against the register kernel and the tableau kernel.

All on the CPU, where Warp runs the lanes of a block as cooperative fibers
(``wp.config.enable_cpu_blocks``, switched on by ``launch_lanes``).  Every
compiled kernel is shared between the tests through the caches of
``lanes_rk4``, ``register_rk4`` and ``kernels``.
"""

import warnings

import numpy as np
import pytest
import warp as wp

import warp_vortex as wv
from warp_vortex.device import runtime as _warp
from warp_vortex.device.binding import scene_arguments, scene_kernels
from warp_vortex.device.layouts import lanes, registers
from warp_vortex.device.layouts.registers import register_rk4
from warp_vortex.engine.stepper import EnsembleState
from warp_vortex.engine.tableaus import tableau
from warp_vortex.engine.trajectory import Status
from warp_vortex.model.scene import perturbed_clusters

E = 9  # a multiple of no G below (G = 16, 10, 6, 4, 7 for N = 2, 3, 5, 8, 17): the last block is partly masked
DTAU = 0.02
STEPS_PER_FRAME = 4
FRAMES = 5


def make_scene(n, model, precision="float64", **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", wv.TwoBodyWarning)
        return wv.Scene(n, max(10.0, 0.4 * n), 10.0, mobility=model, precision=precision, **kw)


def lane_kernel(scene, split=1):
    return lanes.lanes_rk4(scene.precision, scene.mobility, scene.repulsion_strength > 0.0, scene.n, split)


def workspace(scene, xy, frames=FRAMES):
    """Device arrays as simulate() builds them, after its initial check."""
    dev = _warp.device("cpu")
    k = scene_kernels(scene)
    ws = EnsembleState(k, np.asarray(xy), tableau("rk4"), frames, dev, _warp.numpy_dtype(scene.precision))
    wp.launch(k.initial_check, dim=ws.q.shape[0], inputs=[ws.q, ws.status, ws.fail_time, ws.min_distance],
              device=dev)
    return ws


def result(ws):
    return {"frames": ws.frames.numpy().astype(np.float64), "q": ws.q.numpy().astype(np.float64),
            "status": ws.status.numpy(), "fail_time": ws.fail_time.numpy().astype(np.float64),
            "min_distance": ws.min_distance.numpy().astype(np.float64)}


def run(scene, xy, layout, dtau=DTAU, steps_per_frame=STEPS_PER_FRAME, frames=FRAMES, launches=1, split=1):
    """Integrate xy (E, N, 2) with the lane (``split`` lanes a sphere) or register kernel; ``launches``
    splits the frames."""
    dev = _warp.device("cpu")
    k = scene_kernels(scene)
    ws = workspace(scene, xy, frames)
    args = scene_arguments(scene, k, dev, len(xy))
    dt = float(dtau)  # the kernels take reduced times and scale them by each ensemble's R
    per = frames // launches
    for part in range(launches):
        view = ws.frames[part * per:(part + 1) * per]
        start = float(part * per * steps_per_frame * dtau)
        if layout == "lanes":
            lanes.launch_lanes(lane_kernel(scene, split), ws.q, dt, steps_per_frame, start, view, ws.status,
                               ws.fail_time, ws.min_distance, args, dev)
        else:
            kernel = register_rk4(scene.precision, scene.mobility, scene.repulsion_strength > 0.0, scene.n)
            registers.launch(kernel, ws, None, None, dt, steps_per_frame, start, view, args, dev)
    return result(ws)


def initial(scene, count=E, amplitude=0.01, seed=0):
    return perturbed_clusters(scene, count, amplitude, seed=seed)[..., :2]


def assert_same(got, want, atol=1e-12, rtol=0.0):
    np.testing.assert_allclose(got["frames"], want["frames"], atol=atol, rtol=rtol)
    np.testing.assert_allclose(got["q"], want["q"], atol=atol, rtol=rtol)
    np.testing.assert_array_equal(got["status"], want["status"])
    np.testing.assert_allclose(got["min_distance"], want["min_distance"], atol=atol, rtol=rtol)
    failed = want["status"] != Status.OK
    np.testing.assert_allclose(got["fail_time"][failed], want["fail_time"][failed], atol=atol, rtol=rtol)


CASES = [(2, "none"), (3, "rpy"), (5, "twobody"), (8, "rpy"), (16, "oseen"), (17, "twobody")]


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8, 16, 17, 33, 64, 100, 1024])
def test_block_geometry_holds_whole_ensembles_in_whole_warps(n):
    block, per_block = lanes.block_geometry(n)
    assert block % 32 == 0 and block <= 1024
    assert per_block == block // n >= 1
    if n <= 256:
        assert block - per_block * n <= block // 8


def test_block_geometry_rejects_too_many_spheres():
    with pytest.raises(ValueError, match="n = 1025"):
        lanes.block_geometry(1025)


@pytest.mark.parametrize("n, model", CASES)
def test_lanes_equal_the_register_kernel(n, model):
    scene = make_scene(n, model)
    xy = initial(scene)
    got, want = run(scene, xy, "lanes"), run(scene, xy, "registers")
    assert np.all(got["status"] == Status.OK)
    assert np.abs(got["frames"][-1] - xy).max() > 0.1  # the spheres moved
    assert_same(got, want)


@pytest.mark.parametrize("n, model", CASES)
def test_lanes_equal_the_tableau_kernel_of_simulate(n, model):
    scene = make_scene(n, model)
    x0 = perturbed_clusters(scene, E, 0.01, seed=0)
    traj = wv.simulate(scene, x0, t_end=DTAU * STEPS_PER_FRAME * FRAMES, dt=DTAU, record_every=STEPS_PER_FRAME,
                       threads=1, kernel_layout="arrays")
    got = run(scene, x0[..., :2], "lanes", dtau=traj.dt)
    np.testing.assert_allclose(got["frames"], traj.positions[1:, ..., :2], atol=1e-12, rtol=0)
    np.testing.assert_array_equal(got["status"], traj.status)
    np.testing.assert_allclose(got["min_distance"], traj.min_distance, atol=1e-12, rtol=0)


@pytest.mark.parametrize("n, split", [(8, 1), (16, 1), (40, 1), (64, 1), (8, 8), (40, 4), (64, 16)])
def test_long_ranged_repulsion_counts_every_pair_once(n, split):
    """With a long-ranged repulsion (m = 2, no hydrodynamics) the far pairs matter: lanes that took a pair
    twice or not at all, e.g. at the half-warp offset or in a sphere's split partner loop, would differ from
    the tableau kernel."""
    scene = wv.Scene(n, max(10.0, float(n)), 10.0, mobility="none", repulsion_strength=0.5, repulsion_exponent=2)
    x0 = perturbed_clusters(scene, E, 0.01, seed=0)
    traj = wv.simulate(scene, x0, t_end=DTAU * STEPS_PER_FRAME * FRAMES, dt=DTAU, record_every=STEPS_PER_FRAME,
                       threads=1, kernel_layout="arrays")
    got = run(scene, x0[..., :2], "lanes", dtau=traj.dt, split=split)
    assert np.abs(traj.positions[-1, ..., :2] - x0[..., :2]).max() > 0.01  # the spheres moved
    np.testing.assert_allclose(got["frames"], traj.positions[1:, ..., :2], atol=1e-12, rtol=0)


SPLIT_CASES = [(3, "rpy", 2), (5, "twobody", 4), (8, "rpy", 8), (16, "oseen", 4), (17, "twobody", 2)]


@pytest.mark.parametrize("n, model, split", SPLIT_CASES)
def test_lanes_split_over_several_lanes_a_sphere_equal_the_register_or_tableau_kernel(n, model, split):
    scene = make_scene(n, model)
    x0 = perturbed_clusters(scene, E, 0.01, seed=0)
    got = run(scene, x0[..., :2], "lanes", split=split)
    if n <= 16:
        want = run(scene, x0[..., :2], "registers")
    else:
        traj = wv.simulate(scene, x0, t_end=DTAU * STEPS_PER_FRAME * FRAMES, dt=DTAU,
                           record_every=STEPS_PER_FRAME, threads=1, kernel_layout="arrays")
        want = {"frames": traj.positions[1:, ..., :2], "q": traj.positions[-1, ..., :2], "status": traj.status,
                "min_distance": traj.min_distance, "fail_time": traj.fail_time}
    assert np.all(got["status"] == Status.OK)
    assert np.abs(got["frames"][-1] - x0[..., :2]).max() > 0.1
    assert_same(got, want)


def test_split_lanes_freeze_an_overlap_and_a_nonfinite_state_like_the_register_kernel():
    scene = make_scene(3, "rpy", repulsion_strength=0.0)
    xy = overlapping_batch(scene)
    xy[2, 0] = 0.0
    got, want = run(scene, xy, "lanes", split=2), run(scene, xy, "registers")
    assert got["status"][1] == got["status"][4] == Status.OVERLAP and got["status"][2] == Status.NONFINITE
    assert_same(got, want)


@pytest.mark.parametrize("n, ensembles, sm_count, want", [
    (64, 1, 132, 4),       # N K <= 256 lanes, a block that launches with any register count
    (8, 1, 132, 8),        # 7 partners: K = 8 covers them
    (3, 1, 132, 1),        # below SPLIT_MIN_N (and K = 2 would be below MIN_SPLIT)
    (5, 1, 132, 1),        # below SPLIT_MIN_N
    (10, 1000, 132, 4),    # 1000 * 10 * 4 = 40000 <= 67584 < 80000
    (2, 1, 132, 1),        # one partner: nothing to split
    (16, 1, 132, 16),
    (32, 1, 132, 8),
    (300, 1, 132, 1),
    (8, 1000, 132, 8),     # 1000 * 8 * 8 = 64000 <= 132 * 512 = 67584
    (16, 1000, 132, 4),    # 1000 * 16 * 4 = 64000 <= 67584 < 1000 * 16 * 8
    (32, 1000, 132, 1),    # K = 2 would fit, below MIN_SPLIT
    (64, 1000, 132, 1),
    (8, 100, 0, 1),        # the CPU (no SMs)
])
def test_split_for_fills_the_card_and_no_more(n, ensembles, sm_count, want):
    assert lanes.split_for(n, ensembles, sm_count) == want


@pytest.mark.parametrize("n, want", [(2, 1), (3, 2), (8, 8), (9, 8), (16, 16), (32, 8), (40, 4), (64, 4), (300, 1)])
def test_split_cap_is_a_power_of_two_within_the_partners_and_256_lanes(n, want):
    assert lanes.split_cap(n) == want


def test_split_for_picks_a_split_measured_fastest():
    """Every (N, E, precision) of the H100 record where the split ``split_for`` picks was timed: it is within
    5 % of the fastest split timed there (same run, ``gpu_session.py OUT split``)."""
    import json
    import pathlib

    path = pathlib.Path(__file__).parent.parent / "benchmarks" / "records" / "split_h100_2026-12-14.jsonl"
    rates = {}
    for row in map(json.loads, path.read_text().splitlines()):
        assert row["device_name"].startswith("NVIDIA H100") and row["running_fraction"] == 1.0
        rates.setdefault((row["n"], row["ensembles"], row["precision"]), {})[row["lanes_per_sphere"]] = \
            row["rk4_steps_per_s"]
    checked = 0
    for (n, e, _), by_split in rates.items():
        chosen = lanes.split_for(n, e, 132)
        if chosen in by_split and len(by_split) > 1:
            assert by_split[chosen] >= 0.95 * max(by_split.values()), (n, e, chosen, by_split)
            checked += 1
    assert checked >= 10


@pytest.mark.parametrize("n, split, match", [(8, 3, "power of two"), (8, 64, "power of two"), (8, 0, "power of two"),
                                              (64, 32, "2048")])
def test_invalid_split_is_refused(n, split, match):
    with pytest.raises(ValueError, match=match):
        lanes.lanes_rk4("float64", "rpy", True, n, split)


def test_split_launches_continue_the_state():
    scene = make_scene(3, "rpy")
    xy = initial(scene)
    assert_same(run(scene, xy, "lanes", launches=5), run(scene, xy, "lanes"), atol=0.0)


@pytest.mark.parametrize("n, split", [(5, 1), (6, 2)])  # G = 6, 5: the last block is partly masked
def test_masked_lanes_touch_nothing_outside_the_batch(n, split):
    scene = make_scene(n, "twobody")
    k, dev = scene_kernels(scene), _warp.device("cpu")
    info = lane_kernel(scene, split)
    xy = initial(scene, count=E + 3, seed=3)
    q = wp.array(xy, dtype=k.vec2, device=dev)
    frames = wp.full((FRAMES, E + 3, scene.n), k.vec2(7.0, 7.0), dtype=k.vec2, device=dev)
    status = wp.full(E + 3, 5, dtype=wp.int32, device=dev)
    fail_time = wp.full(E + 3, 7.0, dtype=k.scalar, device=dev)
    status.assign(np.r_[np.zeros(E, np.int32), np.full(3, 5, np.int32)])
    min_distance = wp.full(E + 3, 7.0, dtype=k.scalar, device=dev)
    min_distance.assign(np.r_[np.full(E, 1e30), np.full(3, 7.0)])
    assert info.blocks(E) * info.ensembles_per_block > E
    lanes.launch_lanes(info, q[:E], DTAU, STEPS_PER_FRAME, 0.0, frames[:, :E], status[:E], fail_time[:E],
                       min_distance[:E], scene_arguments(scene, k, dev, E), dev)
    np.testing.assert_array_equal(q.numpy()[E:], xy[E:])
    assert np.all(frames.numpy()[:, E:] == 7.0)
    assert np.all(status.numpy()[E:] == 5) and np.all(fail_time.numpy()[E:] == 7.0)
    assert np.all(min_distance.numpy()[E:] == 7.0)
    assert np.all(status.numpy()[:E] == Status.OK) and np.all(min_distance.numpy()[:E] < 1e30)


def test_float32_agrees_with_the_register_kernel_and_with_float64():
    scene = make_scene(5, "rpy", "float32")
    xy = initial(scene)
    got = run(scene, xy, "lanes")
    assert_same(got, run(scene, xy, "registers"), atol=1e-5, rtol=1e-5)
    exact = run(scene.replace(precision="float64"), xy, "lanes")
    np.testing.assert_allclose(got["frames"], exact["frames"], rtol=1e-4, atol=1e-4 * scene.radius)
    np.testing.assert_allclose(got["min_distance"], exact["min_distance"], rtol=1e-4)


def overlapping_batch(scene):
    """Regular clusters; in ensembles 1 and 4 spheres 0 and 1 start on one ray, 3 a apart radially."""
    xy = initial(scene, count=E, amplitude=0.0)
    for e in (1, 4):
        phi = np.arctan2(xy[e, 0, 1], xy[e, 0, 0])
        for i, r in ((0, scene.radius + 1.5), (1, scene.radius - 1.5)):
            xy[e, i] = r * np.cos(phi), r * np.sin(phi)
    return xy


def test_overlap_freezes_only_its_ensemble_at_the_register_kernels_fail_time():
    scene = make_scene(3, "rpy", repulsion_strength=0.0)
    xy = overlapping_batch(scene)
    got, want = run(scene, xy, "lanes"), run(scene, xy, "registers")
    failed = np.zeros(E, bool)
    failed[[1, 4]] = True
    np.testing.assert_array_equal(got["status"], np.where(failed, Status.OVERLAP, Status.OK))
    assert np.all((got["fail_time"][failed] > 0) & (got["fail_time"][failed] < DTAU * STEPS_PER_FRAME * FRAMES
                                                    * scene.radius))
    assert np.all(got["min_distance"][failed] >= 2.0)
    assert_same(got, want)
    # a frozen ensemble keeps its last valid state in every later frame
    stop = int(round(got["fail_time"][1] / (DTAU * scene.radius))) // STEPS_PER_FRAME
    np.testing.assert_array_equal(got["frames"][stop:, 1], np.broadcast_to(got["q"][1], got["frames"][stop:, 1].shape))


def test_nonfinite_state_fails_at_the_first_step_like_the_register_kernel():
    scene = make_scene(3, "rpy", repulsion_strength=0.0)
    xy = overlapping_batch(scene)
    xy[2, 0] = 0.0  # the trap force at the ring centre is 0/0
    got, want = run(scene, xy, "lanes"), run(scene, xy, "registers")
    assert got["status"][2] == Status.NONFINITE and got["fail_time"][2] == 0.0
    np.testing.assert_array_equal(got["frames"][:, 2], np.broadcast_to(xy[2], got["frames"][:, 2].shape))
    assert_same(got, want)


def test_wrong_n_is_refused():
    scene = make_scene(3, "rpy")
    ws = workspace(make_scene(5, "rpy"), initial(make_scene(5, "rpy")))
    k, dev = scene_kernels(scene), _warp.device("cpu")
    with pytest.raises(ValueError, match="N = 5"):
        lanes.launch_lanes(lane_kernel(scene), ws.q, 0.01, 1, 0.0, ws.frames, ws.status,
                           ws.fail_time, ws.min_distance, scene_arguments(scene, k, dev, ws.q.shape[0]), dev)


def test_cpu_blocks_setting_is_restored():
    before = wp.config.enable_cpu_blocks
    with lanes.cpu_blocks(_warp.device("cpu")):
        with lanes.cpu_blocks(_warp.device("cpu")):
            assert wp.config.enable_cpu_blocks is True
        assert wp.config.enable_cpu_blocks is True
    assert wp.config.enable_cpu_blocks is before


def test_launches_from_several_host_threads_equal_one_launch():
    """simulate() splits the ensembles over host threads on the CPU; the lane kernel must survive that."""
    import concurrent.futures

    scene = make_scene(3, "rpy")
    xy = initial(scene, count=2 * E)
    k, dev = scene_kernels(scene), _warp.device("cpu")
    args = scene_arguments(scene, k, dev, E)
    halves = [workspace(scene, xy[:E]), workspace(scene, xy[E:])]

    def go(ws):
        lanes.launch_lanes(lane_kernel(scene), ws.q, DTAU, STEPS_PER_FRAME, 0.0, ws.frames, ws.status,
                           ws.fail_time, ws.min_distance, args, dev)

    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        for _ in range(3):
            list(pool.map(go, halves))
    whole = run(scene, xy, "lanes", frames=FRAMES * 3)
    np.testing.assert_array_equal(np.concatenate([ws.q.numpy() for ws in halves]), whole["q"])


def test_a_block_whose_ensembles_all_failed_skips_its_frames_and_keeps_the_last_state():
    scene = make_scene(3, "rpy", repulsion_strength=0.0)
    xy = overlapping_batch(scene)
    xy[:, 0] = 0.0  # every ensemble goes non-finite at its first step
    got, want = run(scene, xy, "lanes", launches=5), run(scene, xy, "registers")
    assert np.all(got["status"] == Status.NONFINITE) and np.all(got["fail_time"] == 0.0)
    np.testing.assert_array_equal(got["frames"], np.broadcast_to(xy, got["frames"].shape))
    assert_same(got, want, atol=0.0)


def test_shared_memory_per_block_by_hand():
    """The shared-memory scheme holds P, PF, C (8 scalars a lane); the one-warp exchange scheme P and C
    (4 a lane) and a one-element PF."""
    assert lanes.lanes_rk4("float64", "rpy", True, 17).shared_bytes == 8 * 8 * 128  # BLOCK = 128
    assert lanes.lanes_rk4("float64", "rpy", True, 3).shared_bytes == 8 * (4 * 32 + 4)  # BLOCK = 32
    assert lanes.lanes_rk4("float32", "rpy", True, 16).shared_bytes == 4 * (4 * 32 + 4)
    # split: one slot a sphere of the G = 3 ensembles (N K = 20 lanes, BLOCK = 64) and one for masked lanes
    assert lanes.lanes_rk4("float64", "rpy", True, 5, 4).shared_bytes == 8 * 8 * (3 * 5 + 1)
