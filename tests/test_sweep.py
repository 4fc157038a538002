"""Sweeps: TOML validation before any work, one flushed point at a time, resumption, the CLI."""

import argparse
import hashlib
import json
import math
import os
import pathlib
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

import warp_vortex as wv
from warp_vortex.cli import sweep_commands as sweep_cli
from warp_vortex.experiments import sweeps as sweep
from warp_vortex.experiments.sweeps import SweepError, parse_sweep, run_sweep
from warp_vortex.io import results

from . import crashes
from .crashes import InjectedCrash

ROOT = pathlib.Path(__file__).resolve().parents[1]

REFERENCE = """\
# three grid points, every analysis
[scene]
n = 3
radius = [10.0, 15.0, 20.0]
stiffness = 10.0

[ensembles]
count = 2
amplitude = 0.05
seed = 3

[run]
t_end = 10.0
record_every = 5

[analysis]
compute = ["stability", "mean_frequency", "limit_cycle", "characteristic_frequency", "harmonic_ratios",
           "cycle_type", "passings", "spectrum"]
start = 2.0
"""

TINY = """\
[scene]
n = 3
radius = 10.0
stiffness = 10.0
[ensembles]
count = 2
perturbation = "mode"
mode = 4
amplitude = 0.01
[run]
t_end = 2.0
"""


def snapshot(path) -> dict:
    """Every object's data and attributes, without the volatile (time) attributes and HDF5 references.

    ``git_revision`` is left out too: others commit to this repository while the tests run.
    """
    skip = results.VOLATILE_ATTRIBUTES | {"DIMENSION_LIST", "REFERENCE_LIST", "git_revision"}
    out = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            attrs = {k: v for k, v in obj.attrs.items() if k not in skip}
            out[name] = (obj[()] if isinstance(obj, h5py.Dataset) else None, attrs)
        visit("/", f)
        f.visititems(visit)
    return out


def assert_same_contents(a, b):
    sa, sb = snapshot(a), snapshot(b)
    assert sorted(sa) == sorted(sb)
    for key in sa:
        np.testing.assert_equal(sa[key], sb[key], err_msg=key)


def digest(path) -> str:
    return hashlib.sha256(pathlib.Path(path).read_bytes()).hexdigest()


def complete_points(path) -> list[int]:
    with results.open_results(path) as res:
        return res.points()


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("sweep") / "reference.toml"
    path.write_text(REFERENCE)
    return path


@pytest.fixture(scope="module")
def reference(sweep_file):
    """The uninterrupted run every interrupted one must reproduce."""
    out = sweep_file.with_suffix(".h5")
    report = run_sweep(sweep_file, out, progress=False)
    assert report.computed == [0, 1, 2] and report.skipped == 0
    return out


@pytest.fixture
def count_simulate(monkeypatch):
    calls = []
    real = sweep.simulate

    def counting(scene, *args, **kwargs):  # the scenes of each call (a batch of points: all of them)
        calls.append(list(scene.scenes) if isinstance(scene, wv.SceneBatch) else [scene])
        return real(scene, *args, **kwargs)

    monkeypatch.setattr(sweep, "simulate", counting)
    return calls


@pytest.fixture
def no_work(monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("simulate was called")

    monkeypatch.setattr(sweep, "simulate", refuse)


# --------------------------------------------------------------------------- the format

def test_example_sweep_parses():
    sw = sweep.load_sweep(ROOT / "sweeps" / "example_small.toml")
    assert [s.radius for s in sw.scenes] == [10.0, 20.0]
    assert {(s.n, s.stiffness) for s in sw.scenes} == {(3, 10.0)}
    assert sw.ensembles.count == 2 and sw.ensembles.perturbation == "random" and sw.ensembles.amplitude == 0.01
    assert sw.run.t_end == 20.0 and sw.run.record_every == 10 and sw.run.dt is None and sw.run.device == "cpu"
    assert sw.analysis.compute == ("stability", "mean_frequency")


def test_grid_is_the_cartesian_product_in_scene_field_order_last_fastest():
    text = "[scene]\nstiffness = [1, 10]\nn = 3\nradius = [10.0, 20.0, 30.0]\n[run]\nt_end = 1.0\n"
    sw = parse_sweep(text)
    assert [name for name, _ in sw.axes] == ["radius", "stiffness"]   # Scene order, not file order
    assert [(s.radius, s.stiffness) for s in sw.scenes] == [(r, k) for r in (10.0, 20.0, 30.0) for k in (1.0, 10.0)]
    assert sw.shape == (3, 2) and sw.grid_indices[3] == (1, 1)
    assert all(isinstance(s.stiffness, float) for s in sw.scenes)


BASE = {"scene": "n = 3\nradius = 10.0\nstiffness = 10.0\n", "run": "t_end = 2.0\n"}


def sweep_text(**tables) -> str:
    parts = dict(BASE, **tables)
    return "".join(f"[{name}]\n{body}" for name, body in parts.items() if body is not None)


MALFORMED = [
    (sweep_text(scene="n = 3\nradius = 10.0\nstiffness = 10.0\nradus = 3.0\n"),
     ["scene.radus", "allowed keys", "did you mean radius?"]),
    (sweep_text(run="t_end = 2.0\nrecord = 3\n"), ["run.record in <text> is unknown", "record_every"]),
    (sweep_text(extra="a = 1\n"), ["[extra]", "[scene]"]),
    (sweep_text(scene="n = 3\nradius = 'ten'\nstiffness = 10.0\n"), ["radius", "number"]),
    (sweep_text(scene="n = 3.0\nradius = 10.0\nstiffness = 10.0\n"), ["n = 3.0", "integer"]),
    (sweep_text(scene="n = 3\nradius = 10.0\nstiffness = true\n"), ["stiffness", "number"]),
    (sweep_text(scene="n = 3\nradius = []\nstiffness = 10.0\n"), ["radius", "empty"]),
    (sweep_text(scene="n = 3\nradius = [10.0, 1.0]\nstiffness = 10.0\n"), ["grid point 1", "radius = 1.0", "Scene.n"]),
    (sweep_text(scene="n = 3\nradius = 10.0\nstiffness = [10.0, -1.0]\n"), ["grid point 1", "Scene.stiffness"]),
    (sweep_text(scene="n = 3\nradius = 10.0\nstiffness = 10.0\nmobility = 'stokes'\n"), ["Scene.mobility"]),
    (sweep_text(scene="n = 3\nradius = 10.0\n"), ["stiffness", "required"]),
    (sweep_text(run="record_every = 10\n"), ["t_end", "required"]),
    (sweep_text(run="t_end = -1.0\n"), ["t_end", "> 0"]),
    (sweep_text(run="t_end = 2.0\nintegrator = 'rk9'\n"), ["integrator", "rk4"]),
    (sweep_text(run="t_end = 2.0\nrecord_every = 0\n"), ["record_every"]),
    (sweep_text(run="t_end = 2.0\nrtol = 1e-6\n"), ["rtol", "adaptive"]),
    (sweep_text(ensembles="count = 0\n"), ["count"]),
    (sweep_text(ensembles="count = [1, 2]\n"), ["count", "integer"]),
    (sweep_text(ensembles="amplitude = 1.5\n"), ["amplitude", "[0, 1)"]),
    (sweep_text(ensembles="perturbation = 'gaussian'\n"), ["perturbation", "random"]),
    (sweep_text(ensembles="perturbation = 'mode'\n"), ["mode", "required"]),
    (sweep_text(ensembles="perturbation = 'mode'\nmode = 6\n"), ["mode = 6", "[0, 6)"]),
    (sweep_text(ensembles="mode = 2\n"), ["mode", "only"]),
    (sweep_text(analysis="compute = ['fourier']\n"), ["fourier", "stability"]),
    (sweep_text(analysis="compute = 'stability'\n"), ["compute", "list"]),
    (sweep_text(analysis="compute = ['limit_cycle']\nstart = 3.0\n"), ["start", "window"]),
    (sweep_text(analysis="compute = ['limit_cycle']\nparticle = 3\n"), ["particle = 3"]),
    (sweep_text(analysis="compute = ['characteristic_frequency']\nstart = 1.9\n"), ["characteristic_frequency",
                                                                                     "frames"]),
    (sweep_text(run="t_end = 2.0\ncheckpoint_every = 0.0\n"), ["checkpoint_every = 0.0", "> 0"]),
    (sweep_text(run="t_end = 2.0\nrecord_from = -1.0\n"), ["record_from = -1.0", "[0, t_end = 2]"]),
    (sweep_text(run="t_end = 2.0\nrecord_from = 2.5\n"), ["record_from = 2.5 is invalid"]),
    (sweep_text(run="t_end = 2.0\nrecord_from = 1.0\n", analysis="compute = ['limit_cycle']\nstart = 0.5\n"),
     ["start = 0.5 is before the first frame kept", "record_from = 1"]),
    (sweep_text(run="t_end = 2.0\nintegrator = 'rk45'\nmax_steps = 10\ncheckpoint_every = 1.0\n"),
     ["max_steps", "checkpoint_every", "per segment"]),
    ("[scene\nn = 3\n", ["not valid TOML"]),
    ("title = 'x'\n" + sweep_text(), ["top-level key 'title'"]),
]


@pytest.mark.parametrize("text, words", MALFORMED)
def test_malformed_sweep_is_refused_before_any_work(tmp_path, no_work, text, words):
    with pytest.raises(SweepError) as err:
        parse_sweep(text)
    for word in words:
        assert word in str(err.value)
    out = tmp_path / "out.h5"
    with pytest.raises(SweepError):
        run_sweep(text, out, progress=False)
    assert not out.exists()


def test_unavailable_device_is_refused_before_any_work(tmp_path, no_work):
    out = tmp_path / "out.h5"
    with pytest.raises(SweepError, match="device"):
        run_sweep(sweep_text(), out, device="cuda:99", progress=False)
    assert not out.exists()


def test_missing_analysis_module_fails_only_the_analyses_that_need_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "warp_vortex.analysis", None)   # import now fails
    with pytest.raises(SweepError, match="limit_cycle.*warp_vortex.analysis"):
        parse_sweep(sweep_text(analysis="compute = ['stability', 'limit_cycle']\n"))
    sw = parse_sweep(sweep_text(analysis="compute = ['stability']\n"))
    assert sw.analysis.compute == ("stability",)


# --------------------------------------------------------------------------- round trip

def test_sweep_round_trip(reference, sweep_file):
    import warp_vortex.analysis as analysis

    sw = sweep.load_sweep(sweep_file)
    with results.open_results(reference) as res:
        assert res.points() == [0, 1, 2] and res.missing() == []
        assert [s for _, s in res.scenes()] == list(sw.scenes)
        assert res.sweep_text == REFERENCE and res.provenance["points_total"] == 3
        table = res.summary()
        assert table.shape == (6,) and list(table["point"]) == [0, 0, 1, 1, 2, 2]
        # point 1 again, independently: same initial states, same simulation, same analyses
        scene = sw.scenes[1]
        x0 = wv.perturbed_clusters(scene, 2, 0.05, 3)
        traj = wv.simulate(scene, x0, 10.0, record_every=5, progress=False)
        stored = res.trajectory(1).load()
        np.testing.assert_array_equal(stored.t, traj.t)
        np.testing.assert_array_equal(stored.positions, traj.positions)
        np.testing.assert_array_equal(stored.status, traj.status)
        np.testing.assert_array_equal(stored.min_distance, traj.min_distance)
        summ = res.point_summary(1)
        np.testing.assert_array_equal(summ["mean_frequency"], analysis.mean_frequency(traj, 2.0, None))
        lc = analysis.limit_cycle(traj, 2.0, None)
        np.testing.assert_array_equal(summ["limit_cycle"], lc.periodic)
        np.testing.assert_array_equal(summ["period"], lc.period)
        np.testing.assert_array_equal(summ["cycle_type"], analysis.cycle_type(traj, 2.0, None))
        np.testing.assert_array_equal(summ["omega_star"], analysis.characteristic_frequency(traj, 2.0, None))
        np.testing.assert_array_equal(summ["min_gap"], traj.min_distance - 2.0)
        np.testing.assert_array_equal(table["mean_frequency"][2:4], summ["mean_frequency"])
        np.testing.assert_array_equal(res.stability(1)["eigenvalues"], wv.stability(scene).eigenvalues)
        g = res.group(1)
        assert g.attrs["seed"] == 3 and g.attrs["perturbation"] == "random" and list(g.attrs["grid_index"]) == [1]
        assert g.attrs["t_end"] == 10.0 and g.attrs["record_every"] == 5
    with h5py.File(reference, "r") as f:
        def check(name, obj):
            if isinstance(obj, h5py.Dataset):
                obj[()]
                # CF: numbers carry units ("1" if dimensionless) unless flags; strings (labels) carry none
                labelled = obj.dtype.kind in "SO" or "flag_values" in obj.attrs
                assert ("units" in obj.attrs) != labelled and "description" in obj.attrs, name
        f.visititems(check)


def test_mode_perturbation_ensembles_start_on_the_mode(tmp_path):
    out = tmp_path / "mode.h5"
    run_sweep(TINY, out, progress=False)
    scene = wv.Scene(3, 10.0, 10.0)
    with results.open_results(out) as res:
        x0 = res.trajectory(0).positions[0]
        assert res.group(0).attrs["mode"] == 4
    np.testing.assert_allclose(x0[0], wv.mode_perturbation(scene, 4, 0.01, phase=0.0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(x0[1], wv.mode_perturbation(scene, 4, 0.01, phase=math.pi), rtol=0, atol=1e-12)


# --------------------------------------------------------------------------- resumption

def test_resume_after_an_exception_skips_finished_points(tmp_path, sweep_file, reference, monkeypatch,
                                                         count_simulate):
    out = tmp_path / "out.h5"
    with monkeypatch.context() as crash:
        crashes.install(crash.setattr, 1, "raise")
        with pytest.raises(InjectedCrash):
            run_sweep(sweep_file, out, progress=False)
    assert complete_points(out) == [0] and len(count_simulate) == 1   # the three points in one batch
    with results.open_results(out) as res:
        stamp = res.group(0).attrs["written_at"]
    report = run_sweep(sweep_file, out, progress=False)
    assert report.computed == [1, 2] and report.skipped == 1
    assert [s.radius for s in count_simulate[-1]] == [15.0, 20.0]   # point 0 was not recomputed
    with results.open_results(out) as res:
        assert res.group(0).attrs["written_at"] == stamp
        assert len(res.provenance["sessions"]) == 2
    assert_same_contents(out, reference)


def test_resume_redoes_a_point_left_unfinished_mid_write(tmp_path, sweep_file, reference, monkeypatch):
    out = tmp_path / "out.h5"
    with monkeypatch.context() as crash:
        crashes.install(crash.setattr, 1, "raise-mid-write")
        with pytest.raises(InjectedCrash):
            run_sweep(sweep_file, out, progress=False)
    with h5py.File(out, "r") as f:
        assert list(f["points"]) == ["000000"]   # the point being written never reaches the index
    assert not list(tmp_path.glob("out.h5.d/points/000001.*"))   # nor is its partial file left
    assert complete_points(out) == [0]
    assert run_sweep(sweep_file, out, progress=False).computed == [1, 2]
    assert_same_contents(out, reference)


def _sweep_process(sweep_file, out, crash: str):
    """The sweep command in a fresh process with the crash ``crash`` of :mod:`tests.crashes`."""
    env = dict(os.environ, **{crashes.ENV: crash})
    return subprocess.Popen([sys.executable, str(ROOT / "tests" / "crashes.py"), "sweep", str(sweep_file), "-o",
                             str(out), "--quiet"], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)


def test_sigkill_while_writing_a_point_leaves_the_finished_ones(tmp_path, sweep_file, reference):
    out = tmp_path / "out.h5"
    proc = _sweep_process(sweep_file, out, "1:kill-mid-write")
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == -9, err.decode()
    assert complete_points(out) == [0]
    run_sweep(sweep_file, out, progress=False)
    assert_same_contents(out, reference)


def test_sigkill_at_an_arbitrary_moment_then_resume(tmp_path, sweep_file, reference):
    out = tmp_path / "out.h5"
    proc = _sweep_process(sweep_file, out, "delay:0.4")
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline:
            try:
                if complete_points(out):
                    break
            except (OSError, ValueError, KeyError):
                pass   # not created yet, or caught mid-write
            assert proc.poll() is None, proc.communicate()[1].decode()
            time.sleep(0.05)
    finally:
        proc.kill()
        proc.wait()
    done = complete_points(out)   # opens: nothing finished was lost
    assert 1 <= len(done) < 3 and done == list(range(len(done)))
    report = run_sweep(sweep_file, out, progress=False)
    assert report.computed == list(range(len(done), 3))
    assert_same_contents(out, reference)


def test_different_sweep_text_is_refused_and_the_file_untouched(tmp_path, reference, no_work):
    out = tmp_path / "copy.h5"
    out.write_bytes(reference.read_bytes())
    before, mtime = digest(out), out.stat().st_mtime_ns
    changed = REFERENCE.replace("seed = 3", "seed = 4")
    with pytest.raises(SweepError, match="different sweep") as err:
        run_sweep(changed, out, progress=False)
    assert "seed = 4" in str(err.value)
    assert digest(out) == before and out.stat().st_mtime_ns == mtime


def test_resuming_points_that_other_code_computed_warns(tmp_path, sweep_file, reference, no_work):
    """The last session that wrote points names its code (source_sha256 and versions): a resume by other
    code warns and names what differs; by the same code it is silent."""
    import warnings

    out = tmp_path / "copy.h5"
    out.write_bytes(reference.read_bytes())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert run_sweep(sweep_file, out, progress=False).skipped == 3
    with h5py.File(out, "a") as f:
        sessions = json.loads(f.attrs["sessions"])
        sessions[-1]["source_sha256"] = "0" * 64
        f.attrs["sessions"] = json.dumps(sessions)
    with pytest.warns(UserWarning, match="computed by other code \\(source_sha256 0{64} -> [0-9a-f]{64}\\)"):
        assert run_sweep(sweep_file, out, progress=False).skipped == 3


def test_finished_sweep_is_left_alone(tmp_path, sweep_file, reference, no_work):
    out = tmp_path / "copy.h5"
    out.write_bytes(reference.read_bytes())
    before = digest(out)
    report = run_sweep(sweep_file, out, progress=False)
    assert report.computed == [] and report.skipped == 3
    assert digest(out) == before


def test_an_output_that_is_not_a_sweep_file_is_refused(tmp_path, no_work):
    out = tmp_path / "notes.h5"
    out.write_text("my notes")
    with pytest.raises(SweepError, match="refusing"):
        run_sweep(sweep_text(), out, progress=False)
    assert out.read_text() == "my notes"
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = 1
    before = digest(other)
    with pytest.raises(SweepError, match="not a warp_vortex"):
        run_sweep(sweep_text(), other, progress=False)
    assert digest(other) == before


def test_a_browser_open_while_the_sweep_runs_neither_blocks_it_nor_sees_half_a_point(tmp_path, monkeypatch):
    """The sweep never writes its output in place (it replaces it whole), so a browser open on it in this
    process keeps what it opened, and one opened afterwards sees every point."""
    out, text = tmp_path / "out.h5", sweep_text(scene="n = 3\nradius = [10.0, 12.0, 14.0]\nstiffness = 10.0\n")
    with monkeypatch.context() as crash:
        crashes.install(crash.setattr, 1, "raise")      # one point, then stop
        with pytest.raises(InjectedCrash):
            run_sweep(text, out, progress=False)
    with results.open_results(out) as before:
        assert run_sweep(text, out, progress=False).computed == [1, 2]
        assert before.points() == [0] and before.trajectory(0).load().positions.shape[2] == 3
    with results.open_results(out) as after:
        assert after.points() == [0, 1, 2]


def test_progress_counts_the_points_with_their_labels(tmp_path, capsys, monkeypatch):
    """Asked for into a file (stderr here is not a terminal), on a clock that moves a second a reading."""
    import tqdm.std

    now = [0.0]
    monkeypatch.setattr(tqdm.std, "time", lambda: now.__setitem__(0, now[0] + 1.0) or now[0])
    run_sweep(sweep_text(scene="n = 3\nradius = [10.0, 12.0]\nstiffness = 10.0\n"), tmp_path / "p.h5",
              progress="always")
    err = capsys.readouterr().err
    assert "sweep" in err and "| 2/2 [" in err and "points" in err and err.endswith("\n")
    assert "done point 1 (radius=12.0)" in err
    assert run_sweep(sweep_text(scene="n = 3\nradius = [10.0, 12.0]\nstiffness = 10.0\n"), tmp_path / "q.h5")
    assert capsys.readouterr().err == ""   # where nobody watches, no bar


# --------------------------------------------------------------------------- command line

def parser():
    p = argparse.ArgumentParser(prog="warp-vortex")
    sweep_cli.add_commands(p.add_subparsers(dest="command"))
    return p


def call(*argv) -> int:
    args = parser().parse_args(list(argv))
    return args.func(args)


def test_show_prints_the_tree_with_shapes_units_and_a_summary(reference, capsys):
    assert call("show", str(reference)) == 0
    out = capsys.readouterr().out
    with h5py.File(reference, "r") as f:
        shape = f["points/000000/positions"].shape
    assert str(shape) in out and "float64" in out
    assert "[a]" in out and "[tau]" in out and "[Omega_1]" in out   # reduced units (units = "1" since layout 2)
    assert "3 of 3 points complete" in out and "summary (6 rows" in out and "mean_frequency" in out
    with h5py.File(reference, "r") as f:
        assert f"@source_sha256 = {f.attrs['source_sha256']}" in out
    assert call("show", str(reference), "2") == 0
    out = capsys.readouterr().out
    assert "points/000002" in out and "@radius = 20" in out and "reduced time tau" in out


def test_show_errors_are_exit_code_2(reference, tmp_path, capsys):
    assert call("show", str(reference), "points/999999") == 2
    assert "no group" in capsys.readouterr().err
    assert call("show", str(tmp_path / "missing.h5")) == 2
    for option, value in (("--rows", "0"), ("--points", "-1")):
        with pytest.raises(SystemExit) as exit_:
            call("show", str(reference), option, value)
        assert exit_.value.code == 2 and f"'{value}' is invalid" in capsys.readouterr().err


def test_sweep_command_runs_and_reports(tmp_path, capsys):
    src = tmp_path / "tiny.toml"
    src.write_text(TINY)
    out = tmp_path / "tiny.h5"
    assert call("sweep", str(src), "-o", str(out), "--quiet", "--device", "cpu") == 0
    assert "1 points computed" in capsys.readouterr().out
    assert complete_points(out) == [0]
    bad = tmp_path / "bad.toml"
    bad.write_text(TINY.replace("t_end", "t_stop"))
    assert call("sweep", str(bad), "-o", str(tmp_path / "bad.h5")) == 2
    assert "t_stop" in capsys.readouterr().err


def test_module_entry_point(reference):
    res = subprocess.run([sys.executable, "-m", "warp_vortex.cli.sweep_commands", "show", str(reference)], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "positions" in res.stdout and "[a]" in res.stdout   # reduced units since layout 2
    res = subprocess.run([sys.executable, "-m", "warp_vortex.cli.sweep_commands", "sweep", "--help"], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and "resumes" in res.stdout


def test_a_real_mode_at_a_quarter_phase_is_refused_naming_the_ensemble(tmp_path):
    """count = 4 puts ensemble 1 at phase pi/2, where a real mode has no real part (it gave scaled noise)."""
    scene = wv.Scene(3, 10.0, 10.0)
    real = int(np.flatnonzero(np.abs(wv.stability(scene).modes.imag).max(axis=0) == 0)[0])
    text = TINY.replace("count = 2", "count = 4").replace("mode = 4", f"mode = {real}")
    with pytest.raises(SweepError, match=r"ensemble 1 starts at phase .* = 1.5708: .* count <= 2"):
        run_sweep(text, tmp_path / "real.h5", progress=False)


CHECKPOINTED = """\
[scene]
n = 3
radius = [10.0, 12.0]
stiffness = 10.0
[ensembles]
count = 2
amplitude = 0.05
[run]
t_end = 6.0
integrator = "rk45"
rtol = 1e-8
record_every = 3
"""


def test_a_point_interrupted_between_checkpoints_resumes_and_ends_as_the_uninterrupted_sweep(tmp_path, monkeypatch):
    """checkpoint_every = 2 tau: Ctrl-C after the first checkpoint of point 1 leaves point 0 complete and
    point 1's run so far in OUT.h5.d/points/000001.unfinished; the same call again finishes, removes it, and stores
    the trajectories of an uninterrupted checkpointed sweep bit for bit, and those of a sweep in one go to
    rounding."""
    from warp_vortex.io import checkpoints

    text = CHECKPOINTED + "checkpoint_every = 2.0\n"
    run_sweep(text, tmp_path / "whole.h5", progress=False)
    run_sweep(CHECKPOINTED, tmp_path / "plain.h5", progress=False)
    save, calls = checkpoints.save_checkpoint, []

    def save_then_stop(path, traj, identity):
        save(path, traj, identity)
        calls.append(path)
        if path.endswith("000001.unfinished"):
            raise KeyboardInterrupt

    monkeypatch.setattr(checkpoints, "save_checkpoint", save_then_stop)
    out = tmp_path / "out.h5"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(text, out, progress=False)
    kept = tmp_path / "out.h5.d" / "points"
    assert calls.count(str(kept / "000000.unfinished")) == 4  # 38, 38, 38 and 1 of 115 frames
    assert calls[-1] == str(kept / "000001.unfinished") and os.path.exists(calls[-1])
    shown = sweep_cli.show_lines(str(out))
    assert shown[0].endswith("1 of 2 points complete") and shown[1].startswith("  an unfinished sweep")
    assert shown[2].startswith(f"  running when interrupted: {calls[-1]} keeps tau 0..{38 * 6.0 / 115:g} ")
    assert not (kept / "000000.unfinished").exists()
    again = []
    monkeypatch.setattr(checkpoints, "save_checkpoint", lambda *args: (save(*args), again.append(args[0])))
    report = run_sweep(text, out, progress=False)
    assert report.computed == [1] and again == [calls[-1]] * 3  # goes on from the first segment
    assert not (tmp_path / "out.h5.d").exists()  # nor any of its part files: the sweep is packed
    with results.open_results(out) as res, results.open_results(tmp_path / "whole.h5") as whole, \
            results.open_results(tmp_path / "plain.h5") as plain:
        for i in (0, 1):
            got = res.trajectory(i).load().positions
            np.testing.assert_array_equal(got, whole.trajectory(i).load().positions)
            np.testing.assert_allclose(got, plain.trajectory(i).load().positions, rtol=0, atol=1e-12)


def test_record_from_stores_the_last_frames_of_the_full_sweep_in_one_go_and_in_checkpointed_segments(tmp_path):
    """[run] record_from = 4 (of 6 tau): each point stores the full sweep's frames from the last at or
    before tau = 4, bit for bit in one go and to rounding in checkpointed segments of 2 tau, and the same
    mean frequency over [4.5, 6]; the point records record_from."""
    window = "[analysis]\ncompute = ['mean_frequency']\nstart = 4.5\n"
    run_sweep(CHECKPOINTED + window, tmp_path / "full.h5", progress=False)
    run_sweep(CHECKPOINTED + "record_from = 4.0\n" + window, tmp_path / "kept.h5", progress=False)
    run_sweep(CHECKPOINTED + "record_from = 4.0\ncheckpoint_every = 2.0\n" + window, tmp_path / "continuation.h5",
              progress=False)
    with results.open_results(tmp_path / "full.h5") as full, results.open_results(tmp_path / "kept.h5") as kept, \
            results.open_results(tmp_path / "continuation.h5") as parts:
        for i in (0, 1):
            whole, tail, pieces = (f.trajectory(i).load() for f in (full, kept, parts))
            first = len(whole.t) - len(tail.t)
            assert whole.t[first] <= 4.0 < whole.t[first + 1]
            np.testing.assert_array_equal(tail.positions, whole.positions[first:])
            np.testing.assert_allclose(pieces.positions, tail.positions, rtol=0, atol=1e-12)
            np.testing.assert_allclose(pieces.t, tail.t, rtol=1e-14)
            for f in (kept, parts):
                np.testing.assert_allclose(f.point_summary(i)["mean_frequency"],
                                           full.point_summary(i)["mean_frequency"], rtol=1e-12)
                assert f.group(i).attrs["record_from"] == 4.0
    assert not list(tmp_path.glob("continuation.h5.point-*"))


def test_a_trajectory_read_from_a_results_file_continues_as_the_longer_run(tmp_path):
    """An adaptive point stores next_step: continued from the file's last frame for 50 more frames, it matches
    a sweep of the run twice as long (100 frames) to rounding, with the same step counts."""
    from warp_vortex.engine.continuation import continued, join

    short = (CHECKPOINTED.replace("radius = [10.0, 12.0]", "radius = 10.0")
             .replace("t_end = 6.0", "t_end = 3.0\ndt = 0.02"))  # whole frames of 0.06: one grid for both
    run_sweep(short.replace("t_end = 3.0", "t_end = 6.0"), tmp_path / "long.h5", progress=False)
    run_sweep(short, tmp_path / "short.h5", progress=False)
    with results.open_results(tmp_path / "short.h5") as res, results.open_results(tmp_path / "long.h5") as ref:
        first, whole = res.trajectory(0).load(), ref.trajectory(0).load()
    assert first.next_step is not None and first.next_step.shape == (2,)
    frames = len(whole.t) - len(first.t)
    more = wv.simulate(first.scene, first.positions[-1], frames * (first.t[1] - first.t[0]), dt=first.dt,
                       record_every=3, integrator="rk45", rtol=1e-8, **continued(first))
    joined = join(first, more)
    np.testing.assert_allclose(joined.positions, whole.positions, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(joined.steps, whole.steps)
