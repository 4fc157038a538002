"""The HDF5 results layout: written points read back equal, self-describing with plain h5py."""

import dataclasses
import hashlib
import os
import pathlib

import h5py
import numpy as np
import pytest

import warp_vortex as wv
from warp_vortex.engine.simulate import Status, Trajectory
from warp_vortex.io import results

SCENE = wv.Scene(3, 10.0, 10.0)


def fake_trajectory(scene=SCENE, frames=9, ensembles=3, seed=1):
    """A Trajectory with arbitrary (not simulated) numbers: the layout must not care."""
    rng = np.random.default_rng(seed)
    pos = rng.normal(scale=scene.radius, size=(frames, ensembles, scene.n, 3))
    pos[..., 2] = 0.0
    status = np.zeros(ensembles, dtype=np.int32)
    status[1] = int(Status.OVERLAP)
    fail_time = np.where(status != 0, 1.25, np.nan)
    extra = {}
    names = {f.name for f in dataclasses.fields(Trajectory)}
    if "steps" in names:
        extra = {"steps": np.arange(ensembles, dtype=np.int64) + 100, "rejected": np.zeros(ensembles, np.int64)}
    return Trajectory(scene=scene, t=np.linspace(0.0, 4.0, frames), positions=pos, status=status,
                      fail_time=fail_time, min_distance=rng.uniform(2.0, 9.0, ensembles), dt=0.05,
                      integrator="rk4", provenance={"device": "cpu", "device_name": "CPU", "steps": 80,
                                                    "threads": 1, "wall_time": 0.5, "created": "then"}, **extra)


def new_file(path, text="# sweep text\n[run]\nt_end = 4.0\n"):
    results.create_results(path, text, device="cpu", precision="float64", integrator="rk4",
                           grid_axes=[("radius", (10.0, 20.0))], points_total=2)


@pytest.fixture
def written(tmp_path):
    path = tmp_path / "r.h5"
    new_file(path)
    traj = fake_trajectory()
    summaries = {"mean_frequency": np.array([0.97, np.nan, 0.99]),
                 "cycle_type": np.array(["regular", "failed", "drafting"]),
                 "limit_cycle": np.array([False, False, True])}
    stab = wv.stability(SCENE)
    omega = np.linspace(0.0, 3.0, 5)
    spec = (omega, np.ones((5, 3)), np.zeros((5, 3)), {"particle": 0})
    with h5py.File(path, "a") as f:
        name = results.write_point(f, 1, SCENE, traj, summaries, stab, spectrum=spec,
                                   attrs={"seed": 7}, grid_index=(1,))
    return path, name, traj, summaries, stab


def test_write_point_reads_back_equal(written):
    path, name, traj, summaries, stab = written
    assert name == "000001"
    with results.open_results(path) as res:
        assert res.points() == [1] and res.missing() == [0]
        assert res.scenes() == [("000001", SCENE)]
        lazy = res.trajectory(1)
        assert isinstance(lazy.positions, h5py.Dataset)      # nothing read yet
        np.testing.assert_array_equal(lazy.positions[:, 2], traj.positions[:, 2])
        back = lazy.load()
        for key in ("t", "positions", "status", "fail_time", "min_distance"):
            np.testing.assert_array_equal(getattr(back, key), getattr(traj, key))
        assert back.scene == SCENE and back.dt == traj.dt and back.integrator == "rk4"
        summ = res.point_summary(1)
        np.testing.assert_array_equal(summ["mean_frequency"], summaries["mean_frequency"])
        assert list(summ["cycle_type"]) == ["regular", "failed", "drafting"]
        np.testing.assert_array_equal(summ["min_gap"], traj.min_distance - 2.0)
        st = res.stability(1)
        np.testing.assert_array_equal(st["eigenvalues"], stab.eigenvalues)
        np.testing.assert_array_equal(st["modes"], stab.modes)
        assert list(st["types"]) == list(stab.types)
        assert st["count_v"] == stab.counts["v"] and st["method"] == "numeric"
        assert res.group(1).attrs["seed"] == 7
        np.testing.assert_array_equal(res.spectrum(1)["a"], np.ones((5, 3)))


def test_summary_is_one_row_per_point_and_ensemble(written):
    path, _, traj, summaries, _ = written
    with results.open_results(path) as res:
        table = res.summary()
        units = res.summary_units()
    assert table.shape == (3,)
    for field in ("point", "n", "radius", "stiffness", "mobility", "ensemble", "status", "mean_frequency",
                  "cycle_type", "limit_cycle", "min_gap"):
        assert field in table.dtype.names
    assert list(table["point"]) == [1, 1, 1] and list(table["ensemble"]) == [0, 1, 2]
    assert np.all(table["radius"] == 10.0) and np.all(table["mobility"] == "rpy")
    np.testing.assert_array_equal(table["status"], traj.status)
    np.testing.assert_array_equal(table["mean_frequency"], summaries["mean_frequency"])
    assert list(table["cycle_type"]) == ["regular", "failed", "drafting"]
    assert units["mean_frequency"] == "Omega_1" and units["min_gap"] == "a"


def test_every_dataset_is_self_describing_with_plain_h5py(written):
    path = written[0]
    seen = []
    with h5py.File(path, "r") as f:
        def check(name, obj):
            if isinstance(obj, h5py.Dataset):
                obj[()]  # readable without this package
                # CF: numbers carry units ("1" if dimensionless) unless flags; strings (labels) carry none
                labelled = obj.dtype.kind in "SO" or "flag_values" in obj.attrs
                assert (obj.attrs.get("units") is None) == labelled, name
                assert len(obj.attrs.get("description", "")) > 10, name
                seen.append(name.rsplit("/", 1)[-1])
        f.visititems(check)
        g = f["points/000001"]
        pos, t = g["positions"], g["t"]
        assert pos.attrs["units"] == "1" and pos.attrs["reduced_units"] == "a" and "sphere radius" in \
            pos.attrs["description"]
        assert t.attrs["units"] == "1" and t.attrs["reduced_units"] == "tau"
        assert pos.compression == "gzip" and pos.chunks is not None
        assert pos.dims[0][0] == t and t.is_scale and [d.label for d in pos.dims] == ["t", "ensemble", "sphere", "xyz"]
        assert [d[0].name.rsplit("/", 1)[-1] for d in pos.dims] == ["t", "ensemble", "sphere", "xyz"]
        assert list(g["ensemble"][()]) == list(range(pos.shape[1])) and list(g["sphere"][()]) == [0, 1, 2]
        assert list(g["status"].attrs["flag_values"]) == [int(s) for s in Status]
        assert g["status"].attrs["flag_meanings"].split() == [s.name for s in Status]
        assert g["status"].dtype == np.int32
        assert dict(zip(g["status"].attrs["codes"], g["status"].attrs["names"])) == {int(s): s.name for s in Status}
        assert g["stability/types"].dtype.kind == "S" and g["stability/eigenvalues"].dtype == np.complex128
        assert g.attrs["complete"] and g.attrs["n"] == 3 and g.attrs["mobility"] == "rpy"
        assert g.attrs["repulsion_strength"] == SCENE.repulsion_strength
    for name in ("t", "positions", "status", "fail_time", "min_distance", "mean_frequency", "cycle_type",
                 "eigenvalues", "types", "modes", "jacobian", "omega", "a", "b"):
        assert name in seen


def test_root_attributes_record_provenance(written):
    with results.open_results(written[0]) as res:
        prov = res.provenance
        assert res.sweep_text == "# sweep text\n[run]\nt_end = 4.0\n"
    assert prov["layout_version"] == results.LAYOUT_VERSION
    assert prov["warp_vortex_version"] == wv.__version__
    import warp

    assert prov["warp_version"] == warp.__version__
    assert prov["device"] == "cpu" and prov["device_name"]
    assert prov["precision"] == "float64" and prov["integrator"] == "rk4"
    assert prov["created"].startswith("20") and isinstance(prov["git_revision"], str)
    assert prov["grid_axes"] == [["radius", [10.0, 20.0]]] and prov["points_total"] == 2
    assert prov["source_sha256"] == _sources_hash(pathlib.Path(wv.__file__).parent)


def _sources_hash(package: pathlib.Path) -> str:
    """revision.source_sha256's definition, computed here by walking the folder with os.walk."""
    files = []
    for folder, _, names in os.walk(package):
        files += [pathlib.Path(folder, name) for name in names if name.endswith(".py")]
    digest = hashlib.sha256()
    for rel, path in sorted((p.relative_to(package).as_posix(), p) for p in files):
        digest.update(rel.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def test_source_hash_names_the_files_not_the_git_revision(tmp_path):
    """A copy of the package hashes as the package does; one added comment in one module changes it."""
    import importlib.util
    import shutil

    from warp_vortex import provenance as revision

    copy = tmp_path / "warp_vortex"
    shutil.copytree(pathlib.Path(wv.__file__).parent, copy, ignore=shutil.ignore_patterns("__pycache__"))

    def copied_hash():
        spec = importlib.util.spec_from_file_location("copied_revision", copy / "provenance.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module.source_sha256()

    assert copied_hash() == revision.source_sha256() == _sources_hash(copy)
    with open(copy / "model" / "scene.py", "a") as fh:
        fh.write("# an edit\n")
    assert copied_hash() == _sources_hash(copy) != revision.source_sha256()


def test_unfinished_point_is_invisible_then_replaced_and_finished_one_never_rewritten(tmp_path, monkeypatch):
    path = tmp_path / "r.h5"
    new_file(path)
    traj = fake_trajectory()

    def crash(file, group):
        raise RuntimeError("killed while writing")

    with monkeypatch.context() as patch, pytest.raises(RuntimeError):
        patch.setattr(results, "mark_complete", crash)
        results.write_point(path, 0, SCENE, traj, {})
    with h5py.File(path, "r") as f:
        assert "000000" in f["points"] and "complete" not in f["points/000000"].attrs
    with results.open_results(path) as res:
        assert res.points() == [] and res.points(complete_only=False) == [0] and res.summary().size == 0
    results.write_point(path, 0, SCENE, traj, {})
    with results.open_results(path) as res:
        assert res.points() == [0]
        stamp = res.group(0).attrs["written_at"]
    with pytest.raises(ValueError, match="never rewritten"):
        results.write_point(path, 0, SCENE, fake_trajectory(seed=2), {})
    with results.open_results(path) as res:
        assert res.group(0).attrs["written_at"] == stamp
        np.testing.assert_array_equal(res.trajectory(0).positions[()], traj.positions)


def test_open_results_is_read_only(written):
    with results.open_results(written[0]) as res:
        assert res.file.mode == "r"
        with pytest.raises((ValueError, OSError, KeyError)):
            res.file.create_group("x")
    assert not res.file  # closed by the context manager


def test_summaries_need_metadata_and_one_value_per_ensemble(tmp_path):
    path = tmp_path / "r.h5"
    new_file(path)
    traj = fake_trajectory()
    with pytest.raises(ValueError, match="not in SUMMARY_FIELDS"):
        results.write_point(path, 0, SCENE, traj, {"my_field": np.zeros(3)})
    with pytest.raises(ValueError, match="one value per ensemble"):
        results.write_point(path, 0, SCENE, traj, {"mean_frequency": np.zeros(2)})
    results.write_point(path, 0, SCENE, traj, {"my_field": results.Summary(np.ones(3), "tau", "my own summary")})
    with h5py.File(path, "r") as f:
        ds = f["points/000000/summary/my_field"]
        assert ds.attrs["units"] == "1" and ds.attrs["reduced_units"] == "tau"   # CF: tau is no UDUNITS unit
        assert ds.attrs["description"].startswith("my own summary; in units of 1/Omega_1")


@pytest.mark.parametrize("change, message", [
    ({"scene": wv.Scene(4, 10.0, 10.0)}, r"positions have shape \(9, 3, 3, 3\); expected \(T, E, 4, 3\)"),
    ({"summaries": {"passings": np.array([np.nan, 2.7, 1.0])}}, "'passings' .* cannot be stored as int64"),
    ({"summaries": {"limit_cycle": np.array([0.3, np.nan, 1.0])}}, "'limit_cycle' .* cannot be stored as bool"),
    ({"summaries": {"cycle_type": np.array([1.5, 2.5, 1.0])}}, "'cycle_type' .* cannot be stored as S9"),
    ({"summaries": {"cycle_type": np.array(["drafting", "a-much-longer-label", "regular"])}},
     "'cycle_type' .* cannot be stored as S9"),
    ({"spectrum": (np.zeros(3), np.zeros((4, 3)), np.zeros((4, 3)), {})}, r"spectrum has omega \(3,\), a \(4, 3\)"),
    ({"index": 7.9}, "point index 7.9 is invalid"), ({"index": -3}, "point index -3 is invalid"),
])
def test_a_point_that_cannot_be_stored_faithfully_is_refused_before_writing(tmp_path, change, message):
    path = tmp_path / "r.h5"
    new_file(path)
    args = {"index": 0, "scene": SCENE, "traj": fake_trajectory(), "summaries": {}, "spectrum": None, **change}
    with pytest.raises(ValueError, match=message):
        results.write_point(path, args["index"], args["scene"], args["traj"], args["summaries"],
                            spectrum=args["spectrum"])
    with h5py.File(path, "r") as f:
        assert len(f["points"]) == 0  # nothing half-written


def test_create_results_checks_before_creating_and_points_are_found_by_digits(tmp_path, written):
    for text, total, message in ((None, 2, "sweep_text = None is invalid"), ("x", -4, "points_total = -4")):
        with pytest.raises(ValueError, match=message):
            results.create_results(tmp_path / "new.h5", text, points_total=total)
        assert not (tmp_path / "new.h5").exists()
    path, name, *_ = written
    with results.open_results(path) as res:
        assert res.group("1").name == res.group(1).name == res.group(name).name == f"/points/{name}"
        with pytest.raises(ValueError, match="point index 0.7 is invalid"):
            res.trajectory(0.7)


def test_not_a_results_file_is_refused(tmp_path):
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f["x"] = 1
    with pytest.raises(ValueError, match="not a warp_vortex results file"):
        results.open_results(path)


def test_a_results_file_of_the_flat_layout_opens_and_resumes(tmp_path):
    """``tests/data/sweep_a935cd9.h5`` was written by ``run_sweep`` at a935cd9, before the package moved into
    subpackages (from ``tests/data/sweep_a935cd9.toml``): it still opens, and the same sweep on it computes
    nothing, warns that other code computed its point, and leaves it as it was."""
    import shutil

    from warp_vortex.experiments.sweeps import run_sweep

    data = pathlib.Path(__file__).parent / "data"
    path = tmp_path / "old.h5"
    shutil.copyfile(data / "sweep_a935cd9.h5", path)
    with results.open_results(path) as res:
        assert res.points() == [0] and res.trajectory(0).shape == (7, 2, 3, 3)  # 6 frames of 20 steps
    before = path.read_bytes()
    with pytest.warns(UserWarning, match="computed by other code .*source_sha256 80d318e1"):
        report = run_sweep(data / "sweep_a935cd9.toml", path, progress=False)
    assert report.computed == [] and report.skipped == 1
    assert path.read_bytes() == before
