"""Every kind of file the package writes opens in xarray (netCDF-4 through h5netcdf) with the values h5py and
open_results read and CF/UDUNITS units; Results.to_xarray and to_dataframe hold summary()'s numbers."""

import json
import pathlib

import h5py
import numpy as np
import pytest

import warp_vortex as wv
from warp_vortex.cli import main as cli
from warp_vortex.io import results
from warp_vortex.io.sweep_store import SweepStore, copy_group

xr = pytest.importorskip("xarray")
pytest.importorskip("h5netcdf")
pytest.importorskip("pandas")

SWEEP = pathlib.Path(__file__).resolve().parent.parent / "sweeps" / "example_small.toml"
UDUNITS = {"1", "rad", "s", "s-1", "1e9 s-1"}
"""The units the package stores: scaled units (a, tau, Omega_1, ...) are "1" with reduced_units naming them."""


def groups_with_datasets(path) -> list[str]:
    """Every group of ``path`` (root "") that holds a dataset, external links followed."""
    found = []
    with h5py.File(path, "r") as f:
        def visit(group):
            if any(isinstance(v, h5py.Dataset) for v in group.values()):
                found.append(group.name.lstrip("/"))
            for v in group.values():
                if isinstance(v, h5py.Group):
                    visit(v)
        visit(f)
    return found


def check_file(path, groups=None) -> list[str]:
    """Open every group holding datasets with xarray; each variable equals the HDF5 dataset, and its units
    are a UDUNITS string (absent for strings and flags); returns the groups opened."""
    groups = groups_with_datasets(path) if groups is None else groups
    assert groups
    with h5py.File(path, "r") as f:
        for name in groups:
            ds = xr.open_dataset(path, engine="h5netcdf", group=name or None)
            try:
                h5 = f[name] if name else f
                stored = [k for k, v in h5.items() if isinstance(v, h5py.Dataset)]
                assert sorted(ds.variables) == sorted(stored), name
                for key in stored:
                    want, got = h5[key][()], ds[key].values
                    if want.dtype.kind in "SO":
                        want = np.char.decode(want.astype("S"), "utf-8") if want.dtype.kind == "S" or \
                            isinstance(want.flat[0], bytes) else want
                        got = np.array([v.decode() if isinstance(v, bytes) else v for v in got.ravel()]).reshape(
                            got.shape)
                        np.testing.assert_array_equal(got.astype(str), want.astype(str), err_msg=f"{name}/{key}")
                    else:
                        np.testing.assert_array_equal(got, want, err_msg=f"{name}/{key}", strict=False)
                    label = want.dtype.kind in "SOU" or "flag_values" in h5[key].attrs
                    units = ds[key].attrs.get("units")
                    assert (units is None) == label, f"{name}/{key} units {units!r}"
                    assert units is None or units in UDUNITS, f"{name}/{key} units {units!r}"
                    assert len(ds[key].attrs.get("description", "")) > 5, f"{name}/{key}"
            finally:
                ds.close()
    return groups


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    from warp_vortex.experiments.sweeps import run_sweep

    path = tmp_path_factory.mktemp("sweep") / "sweep.h5"
    run_sweep(SWEEP, path, progress=False)
    return path


def test_a_sweep_opens_in_xarray_with_units_and_grid_axes(sweep):
    opened = check_file(sweep)
    assert {"", "points/000000", "points/000000/summary", "points/000000/stability"} <= set(opened)
    root = xr.load_dataset(sweep, engine="h5netcdf")
    np.testing.assert_array_equal(root["radius"].values, [10.0, 20.0])
    assert root["radius"].attrs["units"] == "1" and root["radius"].attrs["reduced_units"] == "a"
    with results.open_results(sweep) as res:   # (h5py with and without HDF5 file locking cannot share a file)
        traj, summary, stability = res.trajectory(1).load(), res.point_summary(1), res.stability(1)
        units = res.summary_units()
    pt = xr.load_dataset(sweep, engine="h5netcdf", group="points/000001")
    np.testing.assert_array_equal(pt["positions"].values, traj.positions)
    np.testing.assert_array_equal(pt["t"].values, traj.t)
    assert pt["positions"].dims == ("t", "ensemble", "sphere", "xyz")
    assert list(pt["xyz"].values) == ["x", "y", "z"] and list(pt["sphere"].values) == [0, 1, 2]
    assert pt["positions"].attrs["reduced_units"] == "a" and "sphere radius" in pt["positions"].attrs["description"]
    assert pt["t"].attrs["units"] == "1" and pt["t"].attrs["reduced_units"] == "tau"
    status = pt["status"]
    assert "units" not in status.attrs
    assert dict(zip(status.attrs["flag_values"], status.attrs["flag_meanings"].split())) == {
        int(s): s.name for s in wv.Status}
    summ = xr.load_dataset(sweep, engine="h5netcdf", group="points/000001/summary")
    np.testing.assert_array_equal(summ["mean_frequency"].values, summary["mean_frequency"])
    assert summ["mean_frequency"].attrs["reduced_units"] == "Omega_1"
    st = xr.load_dataset(sweep, engine="h5netcdf", group="points/000001/stability")
    np.testing.assert_array_equal(st["eigenvalues"].values, stability["eigenvalues"])
    assert st["jacobian"].dims == ("rate", "coordinate") and st["modes"].dims == ("coordinate", "mode")
    assert units["mean_frequency"] == "Omega_1" and units["min_gap"] == "a"


def test_to_xarray_and_to_dataframe_hold_the_summary(sweep):
    with results.open_results(sweep) as res:
        table, units = res.summary(), res.summary_units()
        ds = res.to_xarray(trajectories=True)
        df = res.to_dataframe()
        traj = res.trajectory(1).load()
    assert ds["mean_frequency"].dims == ("radius", "ensemble") and list(ds["radius"].values) == [10.0, 20.0]
    assert list(ds["point"].values) == [0, 1] and ds["complete"].values.all()
    for row in table:
        at = ds.sel(radius=row["radius"], ensemble=row["ensemble"])
        for key in ("status", "fail_time", "mean_frequency", "min_gap"):
            np.testing.assert_array_equal(at[key].values, row[key], err_msg=key)
    np.testing.assert_array_equal(ds["positions"].sel(radius=20.0).values, traj.positions)
    assert ds["mean_frequency"].attrs["reduced_units"] == "Omega_1" and ds["min_gap"].attrs["reduced_units"] == "a"
    assert list(df.columns) == list(table.dtype.names) and len(df) == len(table)
    for name in table.dtype.names:
        np.testing.assert_array_equal(df[name].to_numpy(), table[name], err_msg=name)
    assert df.attrs["units"] == {k: units[k] for k in table.dtype.names}


def test_run_cycle_and_bench_files_open_in_xarray(tmp_path):
    run, cycle = tmp_path / "run.h5", tmp_path / "cycle.h5"
    assert cli.main(["run", "--t-end", "10", "--ensembles", "2", "--quiet", "-o", str(run)]) == 0
    assert "points/000000" in check_file(run)
    assert cli.main(["cycle", "--rtol", "1e-6", "--quiet", "-o", str(cycle)]) == 0
    assert "points/000000/summary" in check_file(cycle)
    with results.open_results(cycle) as res:
        omega_star = res.point_summary(0)["omega_star"]
    summ = xr.load_dataset(cycle, engine="h5netcdf", group="points/000000/summary")
    np.testing.assert_array_equal(summ["omega_star"].values, omega_star)
    assert summ["velocity_max"].attrs["reduced_units"] == "Omega_1"

    cfg = tmp_path / "bench.toml"
    cfg.write_text('[bench]\nn = [2]\nensembles = [4]\nrepeats = 2\nnumpy = false\n')
    bench, bench_json = tmp_path / "bench.h5", tmp_path / "bench.json"
    for out in (bench, bench_json):
        assert cli.main(["bench", "--config", str(cfg), "--threads", "1", "-o", str(out)]) == 0
    assert check_file(bench) == [""]
    ds = xr.load_dataset(bench, engine="h5netcdf")
    rows = json.loads(bench_json.read_text())["rows"]
    assert ds.sizes["row"] == len(rows) == 1 and bool(ds.attrs["complete"])
    assert list(ds["n"].values) == [2] and list(ds["ensembles"].values) == [4]
    assert ds["rk4_steps_per_s"].attrs["units"] == "s-1" and ds["rk4_steps_per_s"].values[0] > 0
    assert str(ds["precision"].values[0]) == rows[0]["precision"]


def test_a_study_file_opens_in_xarray(tmp_path):
    from warp_vortex.experiments import studies

    study = {"scene": {"n": 3, "radius": 10.0, "stiffness": 10.0},
             "map": {"models": ["rpy"], "methods": ["rk4"], "gaps": [1e-3], "probe_time": 20.0, "levels": 4}}
    result = studies.stability_map(study, progress=None)
    path = tmp_path / "map.h5"
    studies.write(result, "stability_map", "[study]", str(path))
    check_file(path)
    ds = xr.load_dataset(path, engine="h5netcdf")
    assert ds["largest_stable_dt"].dims == ("model", "method", "contact_gap")
    assert list(ds["model"].values) == ["rpy"] and list(ds["method"].values) == ["rk4"]
    np.testing.assert_array_equal(ds["largest_stable_dt"].values, result["largest"])
    assert ds["largest_stable_dt"].attrs["reduced_units"] == "tau" and ds["phase_error"].attrs["units"] == "rad"


def test_the_index_of_a_running_sweep_opens_in_xarray(tmp_path):
    """The root of an index opens as it is; its points are external links, whose dimension scales h5netcdf
    looks up in the index itself, so each point opens through the file its link names (and to_xarray reads
    the index whole)."""
    scene = wv.Scene(3, 10.0, 10.0)
    traj = wv.simulate(scene, wv.perturbed_clusters(scene, 2, 0.01), 5.0, dt=0.05, record_every=20, progress=False)
    out = tmp_path / "idx.h5"
    store = SweepStore(out)
    store.start(lambda f: results.create_results(f, "note", grid_axes=[("radius", [10.0, 12.0])], points_total=2))
    store.write_point(1, lambda f: results.write_point(f, 1, scene, traj, {}, wv.stability(scene), grid_index=[1]))
    assert check_file(out, [""]) == [""]
    with h5py.File(out, "r") as f:
        link = f["points"].get("000001", getlink=True)
        point_file = out.parent / link.filename
    assert set(check_file(point_file)) == {"points/000001", "points/000001/summary", "points/000001/stability"}
    with results.open_results(out) as res:
        ds = res.to_xarray()
    assert list(ds["complete"].values) == [False, True]
    np.testing.assert_array_equal(ds["min_gap"].sel(radius=12.0).values, traj.min_distance - 2)
    assert np.isnan(ds["min_gap"].sel(radius=10.0).values).all()


def test_copy_group_keeps_scales_of_a_parent_group_and_refuses_outside_ones(tmp_path):
    scene = wv.Scene(3, 10.0, 10.0)
    traj = wv.simulate(scene, wv.perturbed_clusters(scene, 2, 0.01), 5.0, dt=0.05, record_every=20, progress=False)
    src = tmp_path / "src.h5"
    results.create_results(src, "note")
    results.write_point(src, 0, scene, traj, {})
    with h5py.File(src, "a") as f, h5py.File(tmp_path / "dst.h5", "w") as g:
        copy = copy_group(f["points/000000"], g, "p")
        summ = copy["summary/min_gap"]
        assert summ.dims[0][0] == copy["ensemble"] and copy["positions"].dims[2][0] == copy["sphere"]
        with pytest.raises(ValueError, match="outside the copied group"):
            copy_group(f["points/000000/summary"], g, "s")
    assert check_file(tmp_path / "dst.h5", ["p", "p/summary"])


def test_an_old_layout_file_opens_and_an_unfinished_one_is_not_resumed(tmp_path):
    """A layout_version 1 file still opens; resuming an unfinished one is refused with the reason."""
    import shutil

    from warp_vortex.experiments.sweeps import SweepError, run_sweep

    data = pathlib.Path(__file__).parent / "data"
    path = tmp_path / "old.h5"
    shutil.copyfile(data / "sweep_a935cd9.h5", path)
    with results.open_results(path) as res:
        assert res.provenance["layout_version"] == 1 and res.summary_units()["min_gap"] == "a"
        assert res.to_dataframe()["min_gap"].size == 2 and res.to_xarray()["min_gap"].shape[-1] == 2
    with h5py.File(path, "a") as f:   # the same sweep's file with its point made unfinished
        del f["points/000000"].attrs["complete"]
    with pytest.raises(SweepError, match="unfinished sweep of layout_version 1"):
        run_sweep(data / "sweep_a935cd9.toml", path, progress=False)
