"""Scenes batched into one launch (SceneBatch): each scene's part of the run equals the scene run alone, bit
for bit, for the fixed-step and adaptive kernels, with the scenes differing in R, K and W; a sweep run in
batches writes the file that one point a launch writes."""

import warnings

import numpy as np
import pytest

import warp_vortex as wv
from warp_vortex.experiments import sweeps
from warp_vortex.experiments.sweeps import run_sweep

from .test_sweep import assert_same_contents

SCENES = [wv.Scene(3, 10.0, 10.0), wv.Scene(3, 20.0, 30.0), wv.Scene(3, 14.0, 100.0, repulsion_strength=1e-7)]
FIELDS = ("t", "positions", "status", "fail_time", "min_distance", "steps", "rejected", "next_step")


def initial(scenes, count=2):
    return np.concatenate([wv.perturbed_clusters(s, count, 0.05, seed=i) for i, s in enumerate(scenes)])


def assert_same_run(alone, part):
    for field in FIELDS:
        a, b = getattr(alone, field), getattr(part, field)
        if a is None:
            assert b is None, field
        else:
            np.testing.assert_array_equal(b, a, err_msg=field, strict=True)
    assert part.scene == alone.scene and part.dt == alone.dt and part.integrator == alone.integrator
    for key in ("steps", "threads", "kernel_layout", "rtol", "atol"):
        assert part.provenance.get(key) == alone.provenance.get(key), key


@pytest.mark.parametrize("integrator, options", [("rk4", {}), ("rk4", {"kernel_layout": "arrays"}),
                                                 ("rk45", {}), ("ros2", {}), ("rk45", {"adaptive": False})])
def test_each_scene_of_a_batch_is_the_scene_run_alone_bit_for_bit(integrator, options):
    batch = wv.SceneBatch(SCENES, 2)
    x0 = initial(SCENES)
    parts = wv.simulate(batch, x0, 3.0, integrator=integrator, record_every=5, progress=False, **options).split()
    assert len(parts) == len(SCENES)
    for scene, part, where in zip(SCENES, parts, batch.slices):
        alone = wv.simulate(scene, x0[where], 3.0, integrator=integrator, record_every=5, progress=False, **options)
        assert_same_run(alone, part)


@pytest.mark.parametrize("integrator, options", [("rk4", {"dt": 0.3}), ("ros2", {"dt": 0.2, "max_steps": 40})])
def test_failures_in_a_batch_keep_their_scene_and_time(integrator, options):
    """A crowded scene whose ensembles overlap (rk4) or run out of steps (ros2) beside one that runs: the
    statuses and failure times (reduced, each by its own R) are those of the scenes alone."""
    crowded = wv.Scene(3, 1.5, 10.0, repulsion_strength=0.0)
    calm = wv.Scene(3, 10.0, 10.0, repulsion_strength=0.0)
    scenes = [crowded, calm]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # one crowded cluster starts overlapping; most fail
        x0 = np.concatenate([wv.perturbed_clusters(crowded, 3, 0.2, seed=4), wv.perturbed_clusters(calm, 3, 0.05)])
        parts = wv.simulate(wv.SceneBatch(scenes, 3), x0, 6.0, integrator=integrator, progress=False,
                            **options).split()
        for scene, part, where in zip(scenes, parts, (slice(0, 3), slice(3, 6))):
            alone = wv.simulate(scene, x0[where], 6.0, integrator=integrator, progress=False, **options)
            assert_same_run(alone, part)
    assert not parts[0].ok.all() and np.nanmax(parts[0].fail_time) > 0.0


def test_a_batch_refuses_scenes_that_differ_in_what_the_kernels_compile_in():
    base = wv.Scene(3, 10.0, 10.0)
    for change, field in ((dict(n=4), "n"), (dict(mobility="oseen"), "mobility"),
                          (dict(precision="float32"), "precision"), (dict(repulsion_exponent=8), "repulsion_exponent"),
                          (dict(repulsion_strength=0.0), "repulsion_strength")):
        with pytest.raises(ValueError, match=f"scene 1 has {field} = .*scene 0 has"):
            wv.SceneBatch([base, base.replace(**change)], 1)
    with pytest.raises(ValueError, match="one count a scene"):
        wv.SceneBatch([base, base], [1, 2, 3])
    with pytest.raises(ValueError, match="the batch has 4"):
        wv.simulate(wv.SceneBatch([base, base], 2), initial([base]), 1.0)


def test_a_single_scene_is_the_batch_of_one():
    scene = SCENES[0]
    x0 = initial([scene], 3)
    whole = wv.simulate(scene, x0, 2.0, record_every=10, progress=False)
    assert whole.split() == [whole]
    part, = wv.simulate(wv.SceneBatch([scene], 3), x0, 2.0, record_every=10, progress=False).split()
    assert_same_run(whole, part)


GRID = """\
[scene]
n = 3
radius = [10.0, 14.0, 20.0]
stiffness = [10.0, 100.0]
mobility = ["rpy", "oseen"]
[ensembles]
count = 2
amplitude = 0.05
seed = 1
[run]
t_end = 6.0
integrator = "{integrator}"
record_every = 10
[analysis]
compute = ["mean_frequency", "limit_cycle", "characteristic_frequency"]
start = 2.0
"""


@pytest.mark.parametrize("integrator", ["rk4", "ros2"])
def test_a_batched_sweep_writes_the_file_of_one_point_a_launch(tmp_path, integrator):
    text = GRID.format(integrator=integrator)
    sweep = sweeps.parse_sweep(text)
    chunks = sweeps.batches(sweep, list(range(len(sweep))), "cpu")
    assert sorted(i for c in chunks for i in c) == list(range(len(sweep))) and len(chunks) == 2  # rpy, oseen
    assert all(len({sweep.scenes[i].mobility for i in c}) == 1 for c in chunks)
    assert [len(c) for c in sweeps.batches(sweep, list(range(len(sweep))), "cpu", max_ensembles=5)] == [2, 2, 2] * 2
    batched, alone = tmp_path / "batched.h5", tmp_path / "alone.h5"
    run_sweep(text, batched, progress=False)
    run_sweep(text, alone, progress=False, batched=False)
    assert_same_contents(batched, alone)


def test_a_batch_picks_the_layout_of_its_scenes_run_alone(monkeypatch):
    """On CUDA the layout and the lanes' split depend on E: a batch asks for them with the ensembles of one
    scene's largest host slice alone, so that each scene runs in the kernel it would run in alone."""
    from warp_vortex.engine import stepper

    asked = []
    real = stepper.Stepper.__init__

    def spy(self, scene, integrator, device, kernel_layout, ensembles, **kwargs):
        asked.append(int(ensembles))
        real(self, scene, integrator, device, kernel_layout, ensembles, **kwargs)

    monkeypatch.setattr(stepper.Stepper, "__init__", spy)
    scenes = SCENES[:2]
    wv.simulate(wv.SceneBatch(scenes, 16), initial(scenes, 16), 0.5, threads=2, progress=False)
    wv.simulate(scenes[0], initial(scenes[:1], 16), 0.5, threads=2, progress=False)
    assert asked == [2, 2]  # 16 ensembles in 2 x 4 slices alone; the batch's 32 would give 4
