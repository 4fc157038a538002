"""Integrator studies: the Pareto front, and a small stability map checked by direct runs."""

import inspect
import re
import warnings

import numpy as np
import pytest

import warp_vortex as wv
import warp_vortex.analysis  # noqa: F401
import warp_vortex.experiments.cycle_runs  # noqa: F401
from warp_vortex import provenance as revision
from warp_vortex.experiments import studies


def test_pareto_front_by_hand():
    cost = np.array([1.0, 2.0, 3.0, 1.5, 4.0, 0.5])
    error = np.array([1e-3, 1e-5, 1e-4, 1e-3, 1e-8, np.nan])
    np.testing.assert_array_equal(studies.pareto(cost, error), [True, True, False, False, True, False])


def test_stability_map_steps_and_phase_errors_are_confirmed_by_direct_runs(tmp_path):
    """The largest stable, failing and accurate steps are re-run directly from an independently prepared
    start; their phase errors are measured against a fixed-step RK4 reference at a 16 times smaller step
    (another integrator than the study's adaptive rk45 reference).  The stable edge of this start is a
    rounding matter (docs/methods.md, "How sharp the stable edge is"): 0.25 degree overlaps on an AVX2 host and survives
    on an AVX-512 one, ~1 rad off.  So the steps are checked by what defines them, on whichever side:
    the largest survives and twice it fails; the accurate step is within the tolerance 1e-6 rad and twice
    it (stable) is not."""
    study = {"scene": {"n": 3, "radius": 10.0, "stiffness": 10.0},
             "map": {"models": ["rpy"], "methods": ["rk4"], "gaps": [1e-3], "probe_time": 40.0,
                     "levels": 8, "phase_tolerance": 1e-6}}
    result = studies.stability_map(study, progress=None)
    dt_ok, dt_bad, dt_accurate = (result[k][0, 0, 0] for k in ("largest", "failing", "accurate"))
    assert dt_bad == pytest.approx(2 * dt_ok) and result["fail_status"][0, 0, 0] == "OVERLAP"
    assert dt_accurate < dt_ok and np.log2(dt_ok / dt_accurate) == pytest.approx(round(np.log2(dt_ok / dt_accurate)))
    scene = wv.Scene(3, 10.0, 10.0, repulsion_strength=wv.default_repulsion_strength(gap=1e-3))
    prep = wv.experiments.cycle_runs.limit_cycle_run(scene, cycle_window=40.0, rtol=1e-7, atol=1e-9)
    start = prep.traj.positions[np.searchsorted(prep.traj.t, prep.start)]
    duration = result["probe_time"]
    frame = wv.experiments.cycle_runs.RECORD_INTERVAL
    assert abs(duration - 40.0) <= frame / 2 and duration / frame == pytest.approx(round(duration / frame))

    def run(dt):
        return wv.simulate(scene, start, duration, dt=dt, record_every=round(frame / dt))

    fine = wv.angle(run(dt_accurate / 16))[-1, 0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", wv.EnsembleFailureWarning)
        assert not run(dt_bad).ok.all()
    errors = {}
    for dt in dict.fromkeys((dt_ok, 2 * dt_accurate, dt_accurate)):  # 2 * dt_accurate may be dt_ok
        traj = run(dt)
        assert traj.ok.all()
        errors[dt] = np.max(np.abs(wv.angle(traj)[-1, 0] - fine))
    assert result["phase_error"][0, 0, 0] == pytest.approx(errors[dt_ok], abs=1e-8)
    assert result["accurate_error"][0, 0, 0] == pytest.approx(errors[dt_accurate], abs=1e-8)
    assert errors[dt_accurate] < 1e-6 / 10 and errors[2 * dt_accurate] > 10 * 1e-6
    assert 0 < result["reference_error"][0, 0] < 1e-8  # the rk45 reference against rtol / 10
    path = tmp_path / "map.h5"
    result["fail_status"] = np.array([[["model: " + wv.Status.STEP_TOO_SMALL.name]]])  # the longest one written
    studies.write(result, "stability_map", "[study]", str(path))
    import h5py

    studies.plot(result, "stability_map", str(tmp_path / "map.png"))
    assert (tmp_path / "map.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with h5py.File(path) as f:
        for name, ds in f.items():
            # CF: numbers carry units ("1" if dimensionless); strings (labels) carry none
            assert ("units" in ds.attrs) == (ds.dtype.kind not in "SO") and "description" in ds.attrs, name
        np.testing.assert_array_equal(f["largest_stable_dt"][()], result["largest"])
        np.testing.assert_array_equal(f["largest_accurate_dt"][()], result["accurate"])
        assert f.attrs["phase_tolerance"] == 1e-6 and f["phase_error"].attrs["units"] == "rad"
        np.testing.assert_array_equal(f["reference_phase_error"][()], result["reference_error"])
        assert f["fail_status"][0, 0, 0].decode() == "model: STEP_TOO_SMALL"
        import warp as wp

        assert f.attrs["warp_version"] == wp.__version__ and f.attrs["numpy_version"] == np.__version__
        assert "git_revision" in f.attrs and f.attrs["study"] == "stability_map"


def test_a_stability_map_of_several_starts_is_the_fate_of_each_start_run_alone():
    """With ``starts = 16`` the map's stable step is the largest at which every start survives when run
    alone (one ensemble each, from starts built here by hand), its failing step stores how many of them
    survive it, and its phase error is the worst start's against RK4 at a 16 times smaller step.  The
    edge of this scene is not sharp (docs/results/stable_edge.txt): on the AVX2 and AVX-512 hosts tried,
    some starts survive the failing step and some do not, so the stored count is checked where it is
    neither 0 nor 16.  Which survive is a matter of rounding, so the test asks only what defines it:
    below 16, and equal to the count of the direct runs."""
    count, spread = 16, 1e-9
    study = {"scene": {"n": 3, "radius": 10.0, "stiffness": 10.0},
             "map": {"models": ["rpy"], "methods": ["rk4"], "gaps": [1e-3], "probe_time": 40.0, "levels": 5,
                     "starts": count, "start_spread": spread}}
    result = studies.stability_map(study, progress=None)
    scene = wv.Scene(3, 10.0, 10.0, repulsion_strength=wv.default_repulsion_strength(gap=1e-3))
    prep = wv.experiments.cycle_runs.limit_cycle_run(scene, cycle_window=40.0, rtol=1e-7, atol=1e-9)
    state = prep.traj.positions[np.searchsorted(prep.traj.t, prep.start), 0]
    noise = np.random.default_rng(0).standard_normal((count - 1, 3, 3))
    starts = [state] + [state + spread * np.concatenate([d[:, :2], np.zeros((3, 1))], axis=1) for d in noise]
    frame, duration = wv.experiments.cycle_runs.RECORD_INTERVAL, result["probe_time"]

    def run(start, dt):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", wv.EnsembleFailureWarning)
            return wv.simulate(scene, start, duration, dt=dt, record_every=round(frame / dt))

    survivors = {}
    for k in range(5):
        dt = wv.DEFAULT_DT * 2.0**-k
        survivors[dt] = sum(bool(run(start, dt).ok[0]) for start in starts)
        if survivors[dt] == count:
            break
    dt_ok, dt_bad = result["largest"][0, 0, 0], result["failing"][0, 0, 0]
    assert survivors[dt_ok] == count and all(survivors[dt] < count for dt in survivors if dt > dt_ok)
    assert survivors[dt_bad] < count and result["failing_survivors"][0, 0, 0] == survivors[dt_bad]
    assert result["fail_status"][0, 0, 0] == "OVERLAP" and result["starts"] == count
    coarse, fine = (wv.angle(run(np.array(starts), dt))[-1] for dt in (dt_ok, dt_ok / 16))
    error = np.max(np.abs(coarse - fine))
    assert result["phase_error"][0, 0, 0] == pytest.approx(error, abs=1e-8)


def test_a_model_whose_converged_run_fails_has_no_stable_step_and_says_why():
    """``twobody`` superposed over three spheres drives the pressed pair into overlap even under a converged
    adaptive integrator (docs/methods.md, "The stable step of each model"): the map stores no step and the
    status of the failed run."""
    study = {"scene": {"n": 3, "radius": 10.0, "stiffness": 10.0},
             "map": {"models": ["twobody"], "methods": ["rk4", "euler"], "gaps": [1e-4], "probe_time": 40.0,
                     "levels": 2, "starts": 3}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", wv.TwoBodyWarning)
        result = studies.stability_map(study, progress=None)
    assert np.isnan(result["largest"]).all() and np.isnan(result["failing_survivors"]).all()
    assert result["fail_status"].tolist() == [[["model: STEP_TOO_SMALL"], ["model: STEP_TOO_SMALL"]]]


@pytest.mark.parametrize("key, value", [("starts", 0), ("starts", 2.5), ("start_spread", -1e-9),
                                        ("start_spread", float("nan"))])
def test_a_bad_start_count_or_spread_is_refused_by_name_before_anything_runs(key, value):
    study = {"scene": {"n": 3}, "map": {"gaps": [1e-3], "methods": ["rk4"], key: value}}
    with pytest.raises(ValueError, match=rf"map\.{key} = "):
        studies.stability_map(study, progress=None)


def test_line_speeds_equal_the_numpy_transcription_and_twobody_is_exact_for_the_doublet():
    from . import reference as ref

    for g in (0.01, 1.0):
        pos = np.array([[0, 0, 0], [2 + g, 0, 0], [4 + 2 * g, 0, 0]], dtype=float)
        want = (ref.mobility_matrix(pos, "rpy") @ np.tile([1.0, 0, 0], 3))[0::3]
        np.testing.assert_allclose(studies.line_speeds("rpy", [g], 3)[0], want, rtol=1e-13)
    doublet = studies.line_speeds("twobody", [1e-6], 2)[0, 0]
    assert doublet == pytest.approx(studies.DOUBLET_REFERENCE, rel=1e-5)


def test_ring_radius_for_gap_puts_neighbours_at_that_gap():
    import warp_vortex as wv

    for n, gap in ((3, 0.1), (6, 1e-3), (12, 0.5)):
        x = wv.regular_cluster(wv.Scene(n, studies.ring_radius_for_gap(n, gap), 10.0))
        assert np.linalg.norm(x[0] - x[1]) == pytest.approx(2.0 + gap, rel=1e-13)


def test_bad_study_paths_and_files_are_refused_before_anything_runs(tmp_path, capsys):
    """Each mistake is a one-line error (exit code 2) before computing, and nothing is written."""
    import h5py

    from warp_vortex.cli import main as cli

    good = tmp_path / "ma.toml"
    good.write_text('[study]\nkind = "model_accuracy"\n[accuracy]\nmodels = ["none"]\n')
    no_table = tmp_path / "nomap.toml"
    no_table.write_text('[study]\nkind = "stability_map"\n[scene]\nn = 3\n')
    broken = tmp_path / "broken.toml"
    broken.write_text('[study\n')
    misspelt = tmp_path / "misspelt.toml"
    misspelt.write_text('[study]\nkind = "model_accuracy"\n[accuracy]\nmodels = ["none"]\nring_gapp = 0.5\n')
    extra = tmp_path / "extra.toml"
    extra.write_text('[study]\nkind = "model_accuracy"\n[accuracy]\nmodels = ["none"]\n[map]\ngaps = [1e-3]\n')
    sweep_result = tmp_path / "sweep.h5"
    with h5py.File(sweep_result, "w") as f:
        f.attrs["points_total"] = 10
    cases = [
        ([str(tmp_path / "none.toml"), "-o", str(tmp_path / "x.h5")], "study file .*none.toml does not exist"),
        ([str(good), "-o", str(tmp_path / "no" / "x.h5")], "its directory .*no does not exist"),
        ([str(good), "-o", str(tmp_path / "x.h5"), "--png", str(tmp_path / "no" / "x.png")], "--png .* directory"),
        ([str(good), "-o", str(tmp_path / "x.h5"), "--add-costs", str(tmp_path / "c.h5")], "--add-costs file"),
        ([str(good), "-o", str(sweep_result)], "exists and is not a study result"),
        ([str(no_table), "-o", str(tmp_path / "x.h5")], r"without its \[map\] table"),
        ([str(broken), "-o", str(tmp_path / "x.h5")], "broken.toml is not valid TOML"),
        ([str(misspelt), "-o", str(tmp_path / "x.h5")], "accuracy.ring_gapp in .* is unknown"),
        ([str(extra), "-o", str(tmp_path / "x.h5")], r"\[map\] in .* is unknown for a model_accuracy study"),
    ]
    for args, message in cases:
        assert cli.main(["study", *args]) == 2, args
        err = capsys.readouterr().err
        assert re.search(message, err), (args, err)
    assert not (tmp_path / "x.h5").exists()
    with h5py.File(sweep_result, "r") as f:
        assert dict(f.attrs) == {"points_total": 10}


class _Interrupt(Exception):
    pass


def _interrupt_on_call(monkeypatch, module, name, call):
    """Make ``module.name`` raise on its ``call``-th call (1-based); returns the list of calls made."""
    real, calls = getattr(module, name), []

    def wrapped(*args, **kwargs):
        calls.append((args, kwargs))
        if len(calls) == call:
            raise _Interrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(module, name, wrapped)
    return calls


def test_an_interrupted_study_keeps_its_finished_cases_and_resumes_to_the_uninterrupted_result(tmp_path, monkeypatch):
    """Interrupted in its second (model, gap) case, OUT.unfinished keeps the first and a finished OUT from an
    earlier run is left as it was; the rerun computes only the rest, and its result equals that of a run
    never interrupted, written to another file."""
    import h5py

    from warp_vortex.cli.sweep_commands import show_lines

    text = ('[study]\nkind = "stability_map"\n[scene]\nn = 3\nradius = 10.0\nstiffness = 10.0\n'
            '[map]\nmodels = ["rpy"]\nmethods = ["rk4", "ros2"]\ngaps = [1e-3, 1e-2]\nprobe_time = 20.0\n'
            'levels = 6\n')
    spec = tmp_path / "map.toml"
    spec.write_text(text)
    whole = studies.run_study(str(spec), str(tmp_path / "whole.h5"), progress=None)
    out = tmp_path / "map.h5"
    studies.write(whole, "stability_map", text.replace("20.0", "30.0"), str(out))  # another study's result
    before = out.read_bytes()
    calls = _interrupt_on_call(monkeypatch, studies, "limit_cycle_run", 2)
    with pytest.raises(_Interrupt):
        studies.run_study(str(spec), str(out), progress=None)
    assert out.read_bytes() == before
    unfinished = tmp_path / "map.h5.unfinished"
    with h5py.File(unfinished, "r") as f:
        assert not f.attrs["complete"] and f.attrs["study_text"] == text
        assert list(f["cases"].attrs) == ["rpy gap 0.001"]
    assert show_lines(str(unfinished))[0] == (f"{unfinished}: warp_vortex study 'stability_map' "
                                              "(UNFINISHED, 1 cases kept)")
    monkeypatch.undo()
    calls = _interrupt_on_call(monkeypatch, studies, "limit_cycle_run", 0)
    lines = []
    resumed = studies.run_study(str(spec), str(out), progress=lines.append)
    assert len(calls) == 1 and lines[0].startswith(f"resuming {unfinished}: 1 cases")
    for key in ("largest", "failing", "min_gap"):
        np.testing.assert_array_equal(resumed[key], whole[key])
    np.testing.assert_array_equal(resumed["fail_status"], whole["fail_status"])
    assert not unfinished.exists()
    # the same study on its complete output: nothing computed, the same numbers written again, the figure drawn
    monkeypatch.undo()
    calls = _interrupt_on_call(monkeypatch, studies, "limit_cycle_run", 1)
    lines = []
    again = studies.run_study(str(spec), str(out), png=str(tmp_path / "map.png"), progress=lines.append)
    assert not calls and lines == [f"{out} already holds this study (2 cases): nothing to compute, writing it "
                                   "again from its cases"]
    for key in ("largest", "failing", "min_gap", "phase_error", "reference_error"):
        np.testing.assert_array_equal(again[key], whole[key])
    assert (tmp_path / "map.png").exists()
    with h5py.File(out, "r") as f:
        assert f.attrs["complete"] and sorted(f["cases"].attrs) == ["rpy gap 0.001", "rpy gap 0.01"]
        np.testing.assert_array_equal(f["largest_stable_dt"][()], whole["largest"])
    shown = show_lines(str(out))
    values = shown[shown.index(next(line for line in shown if line.startswith("  contact_gap"))) + 1]
    assert shown[0].endswith("(complete)") and [float(v) for v in values.strip(" []").split()] == [1e-3, 1e-2]
    # unfinished cases of another study text are refused, and kept
    out.unlink()
    monkeypatch.undo()
    calls = _interrupt_on_call(monkeypatch, studies, "limit_cycle_run", 2)
    with pytest.raises(_Interrupt):
        studies.run_study(str(spec), str(out), progress=None)
    spec.write_text(text.replace("levels = 6", "levels = 5"))
    with pytest.raises(ValueError, match="holds the unfinished cases of a different study text"):
        studies.run_study(str(spec), str(out), progress=None)
    with h5py.File(unfinished, "r") as f:
        assert f.attrs["study_text"] == text


def test_cases_computed_by_other_code_are_resumed_with_a_warning(tmp_path):
    import h5py

    cases = studies.Cases(str(tmp_path / "x.h5"), "[study]", "stability_map")
    cases.case("a", lambda: 1.5)
    with h5py.File(tmp_path / "x.h5.unfinished", "a") as f:
        f.attrs["git_revision"] = "0123abc"
    with pytest.warns(UserWarning, match=r"computed by other code \(git_revision 0123abc -> "):
        again = studies.Cases(str(tmp_path / "x.h5"), "[study]", "stability_map")
    assert again.case("a", lambda: 2.0) == 1.5
    with h5py.File(tmp_path / "x.h5.unfinished", "a") as f:  # same commit, edited files
        f.attrs["git_revision"] = revision.git_revision()
        f.attrs["source_sha256"] = "0" * 64
    with pytest.warns(UserWarning, match=r"computed by other code \(source_sha256 0{64} -> [0-9a-f]{64}\)"):
        studies.Cases(str(tmp_path / "x.h5"), "[study]", "stability_map")


def test_a_resumed_model_accuracy_study_gives_the_types_of_a_fresh_one(tmp_path, monkeypatch):
    """The costs' N keys and the speed arrays survive the stored round trip (the figure and the file use them)."""
    import h5py

    text = ('[study]\nkind = "model_accuracy"\n[accuracy]\nmodels = ["none", "rpy"]\ncost_n = [3]\n'
            'cost_ensembles = 4\nring_n = [3]\nring_reference = "rpy"\n')
    spec = tmp_path / "ma.toml"
    spec.write_text(text)
    out = tmp_path / "ma.h5"
    _interrupt_on_call(monkeypatch, studies, "line_speeds", 3)  # the second model's doublet
    with pytest.raises(_Interrupt):
        studies.run_study(str(spec), str(out), progress=None)
    monkeypatch.undo()
    resumed = studies.run_study(str(spec), str(out), png=str(tmp_path / "ma.png"), progress=None)
    fresh = studies.model_accuracy(studies.load_toml(str(spec), "study")[1], progress=None)
    assert len(resumed["rows"]) == len(fresh["rows"]) == 2
    for got, want in zip(resumed["rows"], fresh["rows"]):
        assert set(got["cost"]["cpu"]) == {3} and got["model"] == want["model"]
        for key in ("triplet", "error_triplet", "ring", "error_ring"):
            assert isinstance(got[key], np.ndarray)
            np.testing.assert_array_equal(got[key], want[key])
    with h5py.File(out, "r") as f:
        assert f.attrs["complete"] and list(f["cost_n"][()]) == [3]
        assert f["triplet_error"].shape == (2, 3, 2)


def test_speed_accuracy_rows_are_the_direct_runs_against_the_reference_and_survive_a_resume(tmp_path, monkeypatch):
    """Each row's error is |<Omega>_run - <Omega>_ref| of limit_cycle_run called directly; interrupted at
    the second run, the resumed study runs only that one and gives the same rows.  Each timed run follows
    a short run of the same configuration, so that its cost leaves out compiling and loading the kernels
    (a first run in a process measured 0.96 CPU s per ensemble, the same run again 0.30)."""
    text = ('[study]\nkind = "speed_accuracy"\n[scene]\nn = 3\nradius = 10.0\n[chart]\nensembles = 1\n'
            'rtol_ref = 1e-8\nstiffness = [10.0]\n[[chart.runs]]\nintegrator = "rk23"\n'
            'values = [1e-4, 1e-6]\n')
    spec = tmp_path / "chart.toml"
    spec.write_text(text)
    out = tmp_path / "chart.h5"
    _interrupt_on_call(monkeypatch, studies, "limit_cycle_run", 6)  # reference, its check, 2 x (warm-up, run)
    with pytest.raises(_Interrupt):
        studies.run_study(str(spec), str(out), progress=None)
    monkeypatch.undo()
    calls = _interrupt_on_call(monkeypatch, studies, "limit_cycle_run", 0)
    rows = studies.run_study(str(spec), str(out), progress=None)["rows"]
    assert len(calls) == 2 and [r["value"] for r in rows] == [1e-4, 1e-6]
    default_window = inspect.signature(wv.experiments.cycle_runs.limit_cycle_run).parameters["cycle_window"].default
    (warm_scene,), warm = calls[0]
    (timed_scene,), timed = calls[1]
    assert warm_scene == timed_scene and warm.pop("t_end") < timed.pop("t_end") / 100
    assert warm.pop("cycle_window") < timed.pop("cycle_window", default_window) / 100 and warm == timed
    scene = wv.Scene(3, 10.0, 10.0)
    ref = wv.experiments.cycle_runs.limit_cycle_run(scene, count=1, integrator="rk45", rtol=1e-8, atol=1e-10, threads=1)
    for row in rows:
        run = wv.experiments.cycle_runs.limit_cycle_run(scene, count=1, t_end=ref.traj.t[-1], integrator="rk23",
                                      rtol=row["value"], atol=row["value"] * 1e-2, threads=1)
        assert row["ok"] and row["error_mean_frequency"] == abs(run.mean_frequency[0] - ref.mean_frequency[0])
        assert row["steps"] == run.traj.steps[0]
    assert rows[1]["error_mean_frequency"] < rows[0]["error_mean_frequency"]
