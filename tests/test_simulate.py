"""The RK4 ensemble driver against reference integrations and the regular cluster."""

import numpy as np
import pytest

import warp_vortex as wv

from . import reference as ref


def polar(pos):
    return np.hypot(pos[..., 0], pos[..., 1]), np.unwrap(np.arctan2(pos[..., 1], pos[..., 0]), axis=0)


@pytest.mark.parametrize("model", ["none", "oseen", "rpy"])
@pytest.mark.parametrize("n", [2, 3, 7])
def test_regular_cluster_keeps_its_radius_and_rotates_at_omega_n(model, n):
    scene = wv.Scene(n, 10.0, 10.0, mobility=model)
    # RK4's own truncation error on the circular orbit is ~5e-10 at dt = 0.005, falling as dt^4
    traj = wv.simulate(scene, wv.regular_cluster(scene), t_end=30.0, dt=0.0025, record_every=500)
    r, phi = polar(traj.positions[:, 0])
    omega_n = wv.regular_frequency(scene)
    assert np.abs(r / scene.radius - 1).max() < 1e-10
    assert np.abs(phi - phi[0] - omega_n * traj.t[:, None]).max() < 1e-10


def test_rk4_matches_an_independent_numpy_rk4():
    scene = wv.Scene(4, 6.0, 5.0, mobility="rpy", repulsion_strength=1e-4)
    x0 = wv.perturbed_clusters(scene, 2, 0.1, seed=11)
    traj = wv.simulate(scene, x0, t_end=1.0, dt=0.05, record_every=20)
    for e in range(2):
        want = ref.rk4(x0[e], 6.0, 5.0, 1e-4, "rpy", 0.05, 20)
        np.testing.assert_allclose(traj.positions[-1, e], want, rtol=0, atol=1e-12)


@pytest.mark.parametrize("model", ["oseen", "rpy"])
def test_rk4_error_falls_sixteenfold_when_dt_halves(model):
    scene = wv.Scene(3, 10.0, 10.0, mobility=model)
    x0 = wv.perturbed_clusters(scene, 2, 0.05, seed=1)
    t_end = 4.0
    exact = wv.simulate(scene, x0, t_end, dt=t_end / 3200).positions[-1]
    errors = np.array([np.abs(wv.simulate(scene, x0, t_end, dt=t_end / steps).positions[-1] - exact).max()
                       for steps in (100, 200, 400)])
    ratios = errors[:-1] / errors[1:]
    assert np.all((ratios > 14.5) & (ratios < 18.5)), ratios


def test_batched_run_equals_separate_runs():
    scene = wv.Scene(5, 10.0, 3.0)
    x0 = wv.perturbed_clusters(scene, 5, 0.05, seed=4)
    batch = wv.simulate(scene, x0, t_end=5.0, record_every=7, threads=2)
    assert batch.provenance["threads"] == 2  # host threads, not the (more numerous) slices they take
    for e in range(5):
        alone = wv.simulate(scene, x0[e], t_end=5.0, record_every=7, threads=1)
        np.testing.assert_array_equal(batch.positions[:, e], alone.positions[:, 0])
        assert batch.min_distance[e] == alone.min_distance[0]


def test_float32_agrees_with_float64_to_its_precision():
    scene = wv.Scene(3, 10.0, 10.0)
    x0 = wv.perturbed_clusters(scene, 3, 0.05, seed=2)
    p64 = wv.simulate(scene, x0, t_end=10.0, record_every=100).positions
    p32 = wv.simulate(scene.replace(precision="float32"), x0, t_end=10.0, record_every=100).positions
    err = np.abs(p32 - p64).max() / scene.radius
    assert 1e-9 < err < 1e-5  # float32 rounding is visible but small


def test_frames_sit_on_the_documented_time_grid():
    scene = wv.Scene(2, 10.0, 10.0)
    traj = wv.simulate(scene, wv.regular_cluster(scene), t_end=1.0, dt=0.03, record_every=4)
    # 1.0 / (0.03 * 4) = 8.33 -> 9 records of 4 steps, dt shortened to 1/36
    assert traj.dt == pytest.approx(1.0 / 36.0)
    np.testing.assert_allclose(traj.t, np.arange(10) / 9.0, atol=1e-15)
    assert traj.positions.shape == (10, 1, 2, 3)
    assert np.all(traj.positions[..., 2] == 0.0)


def test_overlap_is_flagged_frozen_and_leaves_the_others_running():
    """Sphere 0 on an inner track (r = 8.5) overtakes sphere 1 (r = 10) without repulsion."""
    scene = wv.Scene(2, 10.0, 0.0, mobility="none", repulsion_strength=0.0)
    safe = wv.regular_cluster(scene)
    collide = np.array([[8.5 * np.cos(-0.3), 8.5 * np.sin(-0.3), 0.0], [10.0, 0.0, 0.0]])
    x0 = np.stack([safe, collide, safe])
    with pytest.warns(wv.EnsembleFailureWarning, match="1 of 3 ensembles failed.*1 OVERLAP"):
        traj = wv.simulate(scene, x0, t_end=40.0, record_every=10)
    np.testing.assert_array_equal(traj.status, [wv.Status.OK, wv.Status.OVERLAP, wv.Status.OK])
    last = traj.positions[-1, 1]
    assert np.linalg.norm(last[0] - last[1]) >= 2.0  # frozen at the last valid state
    # each sphere circles its own track at angular speed 1/r per unit t = 10 tau; centres 2 a apart at
    # the angle arccos((8.5^2 + 10^2 - 4) / (2 8.5 10)): the failing step is the one that crosses tau_c,
    # and fail_time is where that step starts
    contact_angle = np.arccos((8.5 ** 2 + 10.0 ** 2 - 4.0) / (2 * 8.5 * 10.0))
    tau_c = (0.3 - contact_angle) / (10.0 * (1 / 8.5 - 1 / 10.0))
    assert tau_c - traj.dt < traj.fail_time[1] <= tau_c
    assert np.isnan(traj.fail_time[[0, 2]]).all()
    np.testing.assert_array_equal(traj.positions[:, 0], traj.positions[:, 2])
    assert traj.failures() == {"OVERLAP": 1}


def test_runaway_is_flagged_nonfinite_not_returned_as_nan():
    scene = wv.Scene(1, 10.0, 1e6, mobility="none")  # dtau * K = 1.7e4: far beyond RK4's limit
    with pytest.warns(wv.EnsembleFailureWarning, match="NONFINITE"):
        traj = wv.simulate(scene, [[10.5, 0.0, 0.0]], t_end=5.0)
    assert traj.status[0] == wv.Status.NONFINITE
    assert np.isfinite(traj.positions).all()


def test_initial_overlap_is_reported_at_time_zero():
    scene = wv.Scene(2, 10.0, 1.0)
    x0 = np.array([[10.0, 0.0, 0.0], [10.0, 1.0, 0.0]])
    with pytest.warns(wv.EnsembleFailureWarning):
        traj = wv.simulate(scene, x0, t_end=1.0)
    assert traj.status[0] == wv.Status.OVERLAP and traj.fail_time[0] == 0.0


@pytest.mark.parametrize("kwargs, match", [
    ({"t_end": -1.0}, "t_end"), ({"dt": 0.0}, "dt"), ({"record_every": 0}, "record_every"),
    ({"integrator": "leapfrog"}, "integrator"), ({"initial": np.zeros((2, 3, 3))}, "shape"),
    ({"device": "cuda:7"}, "device"), ({"threads": 0}, "threads = 0"), ({"threads": 1.5}, "threads = 1.5"),
    ({"rtol": 1e-8}, "rtol is only for adaptive steps; integrator 'rk4' has a fixed step"),
    ({"integrator": "rk45", "adaptive": False, "atol": 1e-9, "max_steps": 10},
     "atol, max_steps are only for adaptive steps; integrator 'rk45' runs at the fixed step"),
    ({"integrator": "rk45", "rtol": 0.0}, "rtol = 0.0 is invalid"),
    ({"integrator": "rk45", "max_steps": -5}, "max_steps = -5 is invalid"),
    ({"integrator": "rk45", "h_min": float("nan")}, "h_min = nan is invalid"),
    ({"first_step": 0.01}, "first_step is only for adaptive steps; integrator 'rk4' has a fixed step"),
    ({"integrator": "rk45", "first_step": np.ones(2)}, r"first_step = .* one per ensemble, shape \(1,\)"),
    ({"integrator": "rk45", "first_step": -0.1}, "first_step = -0.1 is invalid"),
    ({"integrator": "rk45", "adaptive": "no"}, "adaptive = 'no' is invalid"), ({"threads": True}, "threads = True"),
    ({"initial": np.zeros((0, 2, 3))}, r"initial has shape \(0, 2, 3\); expected \(E, 2, 3\) with E >= 1"),
    ({"t_end": 5.0, "dt": 1e-12}, r"simulate would need about .* GiB of host memory .* 5000000000001 kept frames"),
    ({"record_from": -0.5}, r"record_from = -0.5 is invalid: .* in \[0, t_end = 1\]"),
    ({"record_from": 1.5}, "record_from = 1.5 is invalid"), ({"record_from": True}, "record_from = True"),
    ({"record_from": float("nan")}, "record_from = nan is invalid"), ({"record_from": "end"}, "record_from = 'end'"),
])
def test_bad_run_arguments_are_refused(kwargs, match):
    scene = wv.Scene(2, 10.0, 1.0)
    args = {"initial": wv.regular_cluster(scene), "t_end": 1.0, **kwargs}
    with pytest.raises(ValueError, match=match):
        wv.simulate(scene, **args)


@pytest.mark.parametrize("integrator, options", [("rk4", {}), ("rk45", {"rtol": 1e-8})])
def test_record_from_keeps_the_last_frames_of_the_whole_run(integrator, options):
    """The frames kept from record_from on are those of the run that keeps all (bit for bit), from the last
    frame at or before record_from; a value on a frame (to rounding) keeps that frame, t_end keeps only the
    last."""
    scene = wv.Scene(3, 10.0, 10.0)
    x0 = wv.perturbed_clusters(scene, 3, 0.05, seed=1)
    run = lambda **more: wv.simulate(scene, x0, 20.0, dt=0.01, record_every=10, integrator=integrator, **options,
                                     **more)
    whole = run()  # frames every 0.1 tau
    for record_from, first in ((0.0, 0), (0.05, 0), (0.1, 1), (0.3 * 1.000000000001, 3), (7.33, 73), (19.95, 199),
                               (20.0, 200)):
        kept = run(record_from=record_from)
        np.testing.assert_array_equal(kept.t, whole.t[first:])
        np.testing.assert_array_equal(kept.positions, whole.positions[first:])
        np.testing.assert_array_equal(kept.status, whole.status)
        np.testing.assert_array_equal(kept.steps, whole.steps)


def test_numpy_scalars_are_valid_run_arguments():
    """np.int64 / np.float32 from array arithmetic are numbers like any other (they were refused)."""
    scene = wv.Scene(2, 10.0, 1.0)
    x0 = wv.regular_cluster(scene)
    want = wv.simulate(scene, x0, 1.0, dt=0.125, record_every=2)
    got = wv.simulate(scene, x0, np.float32(1.0), dt=np.float64(0.125), record_every=np.int64(2))
    np.testing.assert_array_equal(got.positions, want.positions)
    got = wv.simulate(scene, x0, np.array(1.0), dt=np.array(0.125), record_every=np.array(2))  # 0-d arrays
    np.testing.assert_array_equal(got.positions, want.positions)
    adaptive = wv.simulate(scene, x0, 1.0, integrator="rk45", adaptive=np.False_, dt=0.125, record_every=2)
    assert adaptive.integrator == "rk45 (fixed step)"


def test_a_much_shortened_step_is_announced():
    """t_end = 1 with record_every = 1000: the one frame of 1000 steps makes dt 1e-3, 17x below pi/180."""
    scene = wv.Scene(2, 10.0, 1.0)
    with pytest.warns(UserWarning, match=r"shortened from 17.4533 to 1 tau"):
        traj = wv.simulate(scene, wv.regular_cluster(scene), 1.0, record_every=1000)
    assert traj.dt == pytest.approx(1e-3, rel=1e-12)


@pytest.mark.parametrize("model, n", [("rpy", 3), ("oseen", 6), ("none", 4)])
def test_register_kernel_equals_the_general_tableau_kernel(model, n):
    scene = wv.Scene(n, 6.0, 10.0, mobility=model, repulsion_strength=1e-3)
    x0 = wv.perturbed_clusters(scene, 3, 0.1, seed=9)
    fast = wv.simulate(scene, x0, 3.0, dt=0.01, record_every=30)
    general = wv.simulate(scene, x0, 3.0, dt=0.01, record_every=30, kernel_layout="arrays")
    np.testing.assert_allclose(fast.positions, general.positions, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(fast.status, general.status)
    np.testing.assert_allclose(fast.min_distance, general.min_distance, rtol=1e-13)


@pytest.mark.parametrize("flags, want", [
    ("-march=native -mllvm=-inline-threshold=9000 -mllvm=-slp-recursion-max-depth=4 -mllvm=-undef-reg-clearance=1",
     "-march=native -mllvm=-inline-threshold=9000 -mllvm=-undef-reg-clearance=1"),  # Warp 1.20's default, shortened
    ("-march=native -mllvm -slp-recursion-max-depth=12", "-march=native"),  # the two-word -mllvm form
    ("-march=native -fno-vectorize", "-march=native -fno-vectorize"),  # no cap: unchanged
    ("", ""),  # generic target
    (None, None),  # Warp's LLVM defaults: the module inherits them
])
def test_register_kernels_drop_only_the_slp_depth_cap_from_warps_cpu_flags(monkeypatch, flags, want):
    import warp as wp

    from warp_vortex.device import runtime as _warp

    monkeypatch.setattr(wp.config, "cpu_compiler_flags", flags)
    assert _warp.cpu_flags_without_slp_cap() == want


def test_the_register_kernel_module_is_built_without_the_slp_depth_cap():
    import warp as wp

    from warp_vortex.device.layouts.registers import register_rk4

    options = register_rk4("float64", "rpy", True, 5).module.options
    assert "slp-recursion-max-depth" not in options["cpu_compiler_flags"]
    if wp.config.cpu_compiler_flags is not None:
        assert options["cpu_compiler_flags"].split() == [
            f for f in wp.config.cpu_compiler_flags.split() if "slp-recursion-max-depth" not in f]


def test_small_batches_are_spread_over_every_sm_of_a_card():
    from types import SimpleNamespace

    from warp_vortex.device.runtime import ensemble_block_dim

    card = SimpleNamespace(is_cuda=True, sm_count=132)
    sizes = (1, 1000, 132 * 64 - 1, 132 * 64, 10**4, 132 * 128, 10**5, 10**6)
    assert [ensemble_block_dim(e, card) for e in sizes] == [32, 32, 32, 64, 64, 128, 256, 256]
    assert ensemble_block_dim(1000, SimpleNamespace(is_cuda=False, sm_count=0)) == 256


@pytest.mark.parametrize("layout, scratch_vectors", [("auto", 0), ("arrays", 6)])
def test_device_memory_per_ensemble_is_stated_and_linear_in_e(layout, scratch_vectors):
    """float64, N = 5, one frame per launch: the state and a frame (2 N vec2 of 16 B), status (4 B),
    fail time and closest distance (8 B each); the tableau kernel adds its RK4 scratch: stage
    positions, forces and four stage velocities (6 N vec2).  Packed kernel (what auto runs here): nothing
    else."""
    n, scene = 5, wv.Scene(5, 10.0, 10.0)
    want = (2 * n + scratch_vectors * n) * 16 + 4 + 8 + 8
    for e in (3, 30):
        traj = wv.simulate(scene, wv.perturbed_clusters(scene, e, 0.01, seed=0), 0.1, dt=0.01, record_every=10,
                           kernel_layout=layout)
        assert traj.provenance["kernel_layout"] == ("packed" if layout == "auto" else "arrays")
        assert traj.provenance["device_bytes_per_ensemble"] == want


@pytest.mark.parametrize("layout", ["registers", "packed"])
@pytest.mark.parametrize("exponent", [2, 5, 12, 24])
def test_cpu_kernels_with_the_exponent_compiled_in_match_the_numpy_peer(exponent, layout):
    """Neighbours 0.26 a apart, so that the repulsion (x^(m-1) unrolled at compile time) matters: the
    register kernel and the packed one (what auto runs on the CPU at N = 4) agree with the NumPy peer
    to 1e-12 after 50 RK4 steps of 8 ensembles."""
    from warp_vortex.bench.harness import DEFAULT_DT, check_against_numpy
    from warp_vortex.model import reference as peers

    scene = wv.Scene(4, 1.6, 10.0, repulsion_strength=1e-3, repulsion_exponent=exponent)
    x0 = wv.perturbed_clusters(scene, 8, 0.01, seed=0)[..., :2]  # the states the check starts from
    dt = DEFAULT_DT * scene.radius
    want = peers.rk4(x0, dt, 50, scene.radius, scene.trap_constant, 1e-3, exponent, "rpy")
    without = peers.rk4(x0, dt, 50, scene.radius, scene.trap_constant, 0.0, exponent, "rpy")
    assert np.abs(want - without).max() > 1e-6  # the repulsion moved the spheres
    assert check_against_numpy(scene, steps=50, layout=layout) <= 1e-12
    traj = wv.simulate(scene, wv.perturbed_clusters(scene, 2, 0.01, seed=0), 0.1, dt=0.01, record_every=5)
    assert traj.provenance["kernel_layout"] == "packed"


def test_auto_layout_follows_the_measured_rates():
    """Where the H100 record timed both layouts in one run, ``lanes_preferred`` must pick the faster one."""
    import json
    import pathlib

    from warp_vortex.device.layouts.choice import lanes_preferred

    path = pathlib.Path(__file__).parents[1] / "benchmarks" / "records" / "bench_gpu_h100_auto_2026-12-14.jsonl"
    rates = {}
    for line in path.read_text().splitlines():
        row = json.loads(line)
        rates.setdefault((row["n"], row["ensembles"], row["precision"]), {})[row["layout"]] = row["rk4_steps_per_s"]
    both = {key: r for key, r in rates.items() if {"lanes", "registers"} <= r.keys()}
    assert len(both) == 8
    for (n, e, precision), r in both.items():
        assert lanes_preferred(n, e, precision) == (r["lanes"] > r["registers"]), (n, e, precision, r)


def test_cpu_auto_layout_follows_the_measured_rates():
    """Where both CPU crossover runs put one kernel ahead of the others by more than 8 %, auto must run it
    (``cpu_packed_preferred``; N = 3..64, none / oseen / rpy, float64 and float32); ``simulate`` follows it."""
    import json
    import pathlib

    from warp_vortex.device.layouts.choice import cpu_packed_preferred

    folder = pathlib.Path(__file__).parents[1] / "benchmarks" / "records"
    ratios = {}  # (n, model, precision) -> [fastest other kernel / packed, per run]
    for run in ("", "b"):
        rates = {}
        for name in (f"bench_cpu1_crossover_2026-12-18{run}.json", f"bench_cpu1_crossover_large_2026-12-18{run}.json"):
            for row in json.loads((folder / name).read_text())["rows"]:
                rates.setdefault((row["n"], row["model"], row["precision"]), {})[row["layout"]] = row["rk4_steps_per_s"]
        for key, r in rates.items():
            ratios.setdefault(key, []).append(max(v for lay, v in r.items() if lay != "packed") / r["packed"])
    decided = {key: min(q) > 1 for key, q in ratios.items() if len(q) == 2 and (min(q) > 1.08 or max(q) < 1 / 1.08)}
    assert len(ratios) == 54 and len(decided) >= 50
    for (n, model, precision), other_ahead in decided.items():
        assert cpu_packed_preferred(model) != other_ahead, (n, model, precision, ratios[n, model, precision])
    scene = wv.Scene(13, 13.0, 10.0)
    traj = wv.simulate(scene, wv.perturbed_clusters(scene, 2, 0.01, seed=0), 0.05, dt=0.01, device="cpu")
    assert traj.provenance["kernel_layout"] == "packed"


def test_a_trajectory_shows_its_scene_shapes_span_and_outcome_not_its_arrays():
    """``repr(Trajectory)`` is one line: the scene in short, E, T, the tau span, the method and the outcome."""
    scene = wv.Scene(3, 10.0, 10.0)
    t = np.linspace(0.0, 1200.0, 201)
    status = np.array([wv.Status.OK, wv.Status.OVERLAP, wv.Status.OK, wv.Status.OK], dtype=np.int32)
    traj = wv.Trajectory(scene=scene, t=t, positions=np.zeros((201, 4, 3, 3)), status=status,
                         fail_time=np.array([np.nan, 3.5, np.nan, np.nan]), min_distance=np.full(4, 2.5),
                         dt=0.05, integrator="rk45", provenance={"created": "now"})
    assert repr(traj) == ("Trajectory(scene=Scene(n=3, R/a=10, K=10, rpy, float64), ensembles=4, frames=201, "
                          "tau 0..1200, rk45, 3 OK, 1 OVERLAP)")
    traj.status = np.zeros(4, dtype=np.int32)
    traj.t = t + 600.0
    traj.scene = wv.Scene(4, 12.5, 0.5, mobility="oseen", precision="float32")
    assert repr(traj) == ("Trajectory(scene=Scene(n=4, R/a=12.5, K=0.5, oseen, float32), ensembles=4, frames=201, "
                          "tau 600..1800, rk45, 4 OK)")
    assert "array" not in repr(traj) and len(repr(traj)) < 120
