"""The command line: the main job runs and every command explains itself."""

import os
import subprocess
import sys

import numpy as np
import pytest

from warp_vortex.cli import main as cli


def test_main_job_runs_the_default_scene(capsys):
    assert cli.main(["run", "--t-end", "20", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "N=3  R/a=10  K=10  mobility=rpy" in out
    assert "Omega_N/Omega_1 of the regular cluster: 0.978" in out
    assert out.count("status OK") == 4


def test_main_job_averages_past_the_transition(capsys):
    """Four different perturbations reach the one drafting cycle; the default window must lie past all
    four transitions, so their means agree (measured 1.474135-1.474154; to tau = 500 they spread over
    1.29-1.42 Omega_1)."""
    import re

    assert cli.main(["run", "--quiet"]) == 0
    means = [float(m) for m in re.findall(r"second half ([0-9.]+) Omega_1", capsys.readouterr().out)]
    assert len(means) == 4 and max(means) - min(means) < 1e-4 and min(means) > 1.4


def test_main_job_output_holds_the_direct_simulation_and_the_printed_means(tmp_path, capsys):
    """``run -o``: the stored trajectory is the one simulate gives for the same perturbations, and the
    printed and stored means are the least-squares slope (np.polyfit here) of the mean angle over tau >= t_end/2."""
    import re

    import h5py
    import numpy as np

    import warp_vortex as wv

    out = tmp_path / "run.h5"
    args = ["run", "--t-end", "30", "--ensembles", "2", "--amplitude", "0.05", "--seed", "3",
            "--repulsion-exponent", "8", "--quiet", "-o", str(out)]
    assert cli.main(args) == 0
    printed = [float(m) for m in re.findall(r"second half ([0-9.]+) Omega_1", capsys.readouterr().out)]
    scene = wv.Scene(3, 10.0, 10.0, repulsion_exponent=8)
    direct = wv.simulate(scene, wv.perturbed_clusters(scene, 2, 0.05, 3), 30.0, integrator="rk45", rtol=1e-8,
                         atol=1e-10, record_every=10)
    with h5py.File(out, "r") as f:
        point = f["points/000000"]
        np.testing.assert_array_equal(point["positions"][()], direct.positions)
        stored = point["summary/mean_frequency"][()]
    late = direct.t >= 15.0
    phi = np.unwrap(np.arctan2(direct.positions[..., 1], direct.positions[..., 0]), axis=0).mean(axis=-1)
    slope = [np.polyfit(direct.t[late], phi[late, e], 1)[0] for e in range(2)]
    np.testing.assert_allclose(stored, slope, rtol=1e-10)
    np.testing.assert_allclose(printed, slope, atol=5e-7)  # printed to six decimals
    assert cli.main(args) == 0  # the same command on its own file: resumed, nothing recomputed
    assert "already holds this run: nothing simulated" in capsys.readouterr().out
    assert cli.main([*args[:-3], "--seed", "4", "--quiet", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "was written by a run with other options" in err and "different sweep text" in err


def test_cycle_output_holds_the_printed_numbers_and_the_trajectory_they_come_from(tmp_path, capsys):
    """``cycle -o``: the stored omega* and <Omega> are the printed ones, and the analysis functions run on
    the stored trajectory over the stored window give them again; an existing file is refused."""
    import re

    import numpy as np

    import warp_vortex.analysis as analysis
    from warp_vortex import open_results

    out = tmp_path / "cycle.h5"
    assert cli.main(["cycle", "--rtol", "1e-6", "--quiet", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    mean, star = (float(re.search(pattern, text).group(1)) for pattern in (r"<Omega> = ([0-9.]+)",
                                                                           r"omega\* = ([0-9.]+)"))
    with open_results(out) as res:
        traj = res.trajectory(0).load()
        summary = res.point_summary(0)
        window = res.group(0)["summary/omega_star"].attrs["window"]
        omega_n = res.group(0).attrs["omega_n"]
        assert res.sweep_text.startswith(f"# written by: warp-vortex cycle --rtol 1e-06 --quiet -o {out}") or \
            res.sweep_text.startswith(f"# written by: warp-vortex cycle --rtol 1e-6 --quiet -o {out}")
    assert summary["cycle_type"][0] == "drafting" and summary["limit_cycle"][0]
    assert summary["cycle_frequency"][0] == pytest.approx(mean, abs=5e-7)
    assert summary["omega_star"][0] == pytest.approx(star, abs=5e-7)
    assert window[1] - window[0] == pytest.approx(600.0)
    lc = analysis.limit_cycle(traj, start=window[0], omega_n=omega_n)
    np.testing.assert_allclose(summary["cycle_frequency"], lc.mean_frequency, rtol=1e-12)
    np.testing.assert_allclose(summary["omega_star"], analysis.characteristic_frequency(traj, start=window[0]),
                               rtol=1e-12)
    # the velocity range, independently: central differences of the mean unwrapped angle over the window
    late = traj.t >= window[0]
    phi = np.unwrap(np.arctan2(traj.positions[..., 1], traj.positions[..., 0]), axis=0).mean(axis=-1)[:, 0]
    speed = np.gradient(phi, traj.t)[late]
    assert summary["velocity_min"][0] == pytest.approx(speed.min(), abs=1e-9)
    assert summary["velocity_max"][0] == pytest.approx(speed.max(), abs=1e-9)
    assert cli.main(["cycle", "--rtol", "1e-6", "--quiet", "-o", str(out)]) == 2
    assert "exists" in capsys.readouterr().err


def test_cycle_window_only_stores_the_window_of_the_full_run_and_its_numbers(tmp_path, capsys):
    """``cycle --window-only -o``: the stored frames are the full run's from the last frame at or before the
    analysed window (bit for bit), every stored number but the transition time is the full run's to
    rounding, and the transition time is NaN, not a number from a cut trajectory."""
    import numpy as np

    from warp_vortex import open_results

    command = ["cycle", "--rtol", "1e-6", "--quiet", "--ensembles", "2", "-o"]
    assert cli.main(command + [str(tmp_path / "full.h5")]) == 0
    assert cli.main(["cycle", "--window-only"] + command[1:] + [str(tmp_path / "window.h5")]) == 0
    assert "(frames kept from " in capsys.readouterr().out
    with open_results(tmp_path / "full.h5") as res:
        full, full_summary = res.trajectory(0).load(), res.point_summary(0)
    with open_results(tmp_path / "window.h5") as res:
        kept, summary = res.trajectory(0).load(), res.point_summary(0)
        start = res.group(0)["summary/omega_star"].attrs["window"][0]
    first = len(full.t) - len(kept.t)
    assert full.t[first] <= start < full.t[first + 1]
    np.testing.assert_array_equal(kept.positions, full.positions[first:])
    for name, values in full_summary.items():
        if name == "transition_time":
            assert np.isfinite(values).all() and np.isnan(summary[name]).all()
        elif name == "cycle_type":
            np.testing.assert_array_equal(summary[name], values)
        else:
            np.testing.assert_allclose(summary[name], values, rtol=1e-11, err_msg=name)


def test_an_interrupted_cycle_output_goes_on_from_its_checkpoint(tmp_path, capsys, monkeypatch):
    """Ctrl-C after the first segment keeps OUT.h5.unfinished; the same command then ends with the trajectory
    of an uninterrupted run to another file, bit for bit, and removes the unfinished file; other options
    are refused."""
    import re

    import numpy as np

    from warp_vortex import open_results
    from warp_vortex.io import checkpoints

    command = ["cycle", "--rtol", "1e-6", "--quiet", "--ensembles", "2", "-o"]
    assert cli.main(command + [str(tmp_path / "whole.h5")]) == 0
    out = tmp_path / "cycle.h5"
    save = checkpoints.save_checkpoint

    def save_then_stop(path, traj, identity):
        save(path, traj, identity)
        raise KeyboardInterrupt

    monkeypatch.setattr(checkpoints, "save_checkpoint", save_then_stop)
    assert cli.main(command + [str(out)]) == 130
    assert "cycle.h5.unfinished keeps the run so far" in capsys.readouterr().err
    assert not out.exists() and (tmp_path / "cycle.h5.unfinished").exists()
    assert cli.main(["show", str(tmp_path / "cycle.h5.unfinished")]) == 0
    shown = capsys.readouterr().out
    assert "unfinished run" in shown and "frames in 1 part files" in shown
    tau, frames = re.search(r"tau 0\.\.(\S+) in (\d+) frames, 2 ensembles of N = 3", shown).groups()
    assert frames == "5731" and float(tau) == pytest.approx(600.0, abs=0.06)  # 600 tau of frames every 6 degrees
    monkeypatch.setattr(checkpoints, "save_checkpoint", save)
    assert cli.main(["cycle", "--rtol", "1e-6", "--quiet", "--ensembles", "2", "--seed", "1", "-o", str(out)]) == 2
    assert "holds the unfinished run of other options" in capsys.readouterr().err
    assert cli.main(command + [str(out)]) == 0
    assert "resuming" in capsys.readouterr().out and not list(tmp_path.glob("cycle.h5.unfinished*"))
    with open_results(out) as res, open_results(tmp_path / "whole.h5") as ref:
        np.testing.assert_array_equal(res.trajectory(0).load().positions, ref.trajectory(0).load().positions)


@pytest.mark.parametrize("ensembles", [1, 4])
def test_main_job_reports_steps_per_ensemble(capsys, ensembles):
    """Fixed-step RK4 to tau = 1: each ensemble takes t_end / dtau steps, whatever E (the count was once the
    sum over the ensembles)."""
    import re

    assert cli.main(["run", "--integrator", "rk4", "--t-end", "1", "--ensembles", str(ensembles), "--quiet"]) == 0
    out = capsys.readouterr().out
    steps, dtau = re.search(r"run: (\d+) rk4 steps per ensemble \(dtau=([0-9.e-]+)\)", out).groups()
    assert int(steps) == round(1.0 / float(dtau))


def test_main_job_says_when_it_cannot_average_or_shortened_the_step(capsys):
    with pytest.warns(UserWarning, match="frame interval record_every \\* dt is shortened"):
        assert cli.main(["run", "--t-end", "0.001", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert out.count("n/a (2 frames") == 4 and "nan" not in out
    with pytest.warns(UserWarning, match=r"shortened from 17.4533 to 1 tau \(dt 0.0174533 -> 0.001\)"):
        assert cli.main(["run", "--integrator", "rk4", "--t-end", "1", "--record-every", "1000", "--quiet"]) == 0
    # 1000 steps of 1e-3, not 58 of pi/180


def test_bad_scene_is_a_clear_error(capsys):
    assert cli.main(["run", "--n", "0", "--quiet"]) == 2
    assert "Scene.n = 0" in capsys.readouterr().err
    assert cli.main(["cycle", "--t-end", "20", "--quiet"]) == 2
    assert "t_end = 20.0 is invalid" in capsys.readouterr().err
    for command in ("run", "cycle"):
        assert cli.main([command, "--integrator", "rk4", "--rtol", "1e-6", "--quiet"]) == 2
        assert "--rtol is only for adaptive integrators" in capsys.readouterr().err


def test_version(capsys):
    import warp_vortex

    with pytest.raises(SystemExit) as exit_:
        cli.main(["--version"])
    assert exit_.value.code == 0 and capsys.readouterr().out.strip() == f"warp-vortex {warp_vortex.__version__}"


@pytest.mark.parametrize("args", [["--help"], ["run", "--help"]])
def test_help(args):
    res = subprocess.run([sys.executable, "-m", "warp_vortex", *args], capture_output=True, text=True)
    assert res.returncode == 0
    assert "usage: warp-vortex" in res.stdout


def test_stability_command_prints_eigenvalues_and_counts(capsys):
    assert cli.main(["stability", "--n", "4", "--radius", "10", "--stiffness", "10"]) == 0
    out = capsys.readouterr().out
    assert "counts: (i) 1  (ii) 2  (iii) 1  (iv) 2  (v) 2" in out
    assert cli.main(["stability", "--scan", "--scan-n", "2", "5", "--scan-k", "10"]) == 0
    table = capsys.readouterr().out.splitlines()
    assert len([line for line in table if line.endswith("ok")]) == 4
    assert cli.main(["stability", "--scan", "--scan-n", "5", "2"]) == 2
    assert "--scan-n 5 2 is invalid" in capsys.readouterr().err


def test_stability_header_names_the_model_the_method_used(capsys):
    assert cli.main(["stability", "--n", "3", "--mobility", "rpy", "--method", "oseen-analytic"]) == 0
    assert "mobility=oseen without repulsion" in capsys.readouterr().out
    with pytest.raises(SystemExit):  # float64 Jacobians only: no --precision to ignore
        cli.main(["stability", "--precision", "float32"])


def test_repulsion_exponent_reaches_the_scene_and_sets_the_default_strength(capsys):
    """With --repulsion-exponent 6 the default W makes -dV/dr (central difference of V = W/((r/2)^6 - 1))
    equal F_phi = 1 at the contact gap 1e-4; m = 1 is refused naming the field."""
    import re

    assert cli.main(["run", "--n", "3", "--repulsion-exponent", "6", "--ensembles", "1", "--t-end", "1",
                     "--quiet"]) == 0
    header = re.search(r"W=(\S+)\s+m=(\d+)", capsys.readouterr().out)
    w, m = float(header.group(1)), int(header.group(2))
    assert m == 6
    potential = lambda r: w / ((r / 2.0) ** m - 1.0)
    r, h = 2.0 + 1e-4, 1e-9
    assert -(potential(r + h) - potential(r - h)) / (2 * h) == pytest.approx(1.0, rel=1e-3)  # W printed to 4 digits
    assert cli.main(["run", "--repulsion-exponent", "1", "--t-end", "1", "--quiet"]) == 2
    assert "repulsion_exponent = 1 is invalid" in capsys.readouterr().err


def test_run_record_from_keeps_the_last_frames_and_prints_the_same_means(tmp_path, capsys):
    """``run --record-from 12`` (t_end 30): the same means as the full run, printed and stored; the stored
    frames are the full run's from tau = 12 (frames every 10 steps of ~pi/180 rk45 trial steps); a value
    past t_end / 2 is refused, since the means are over the second half."""
    import re

    import numpy as np

    from warp_vortex import open_results

    args = ["run", "--t-end", "30", "--ensembles", "2", "--quiet"]
    means = lambda text: [float(m) for m in re.findall(r"second half ([0-9.]+) Omega_1", text)]
    assert cli.main(args + ["-o", str(tmp_path / "full.h5")]) == 0
    full = means(capsys.readouterr().out)
    assert cli.main(args + ["--record-from", "12", "-o", str(tmp_path / "kept.h5")]) == 0
    assert means(capsys.readouterr().out) == full and len(full) == 2
    assert cli.main(args + ["--record-from", "12"]) == 0
    assert means(capsys.readouterr().out) == full
    with open_results(tmp_path / "full.h5") as a, open_results(tmp_path / "kept.h5") as b:
        whole, kept = a.trajectory(0).load(), b.trajectory(0).load()
        np.testing.assert_allclose(b.point_summary(0)["mean_frequency"], a.point_summary(0)["mean_frequency"],
                                   rtol=1e-12)
    first = len(whole.t) - len(kept.t)
    assert whole.t[first] <= 12.0 < whole.t[first + 1]
    np.testing.assert_array_equal(kept.positions, whole.positions[first:])
    assert cli.main(args + ["--record-from", "16"]) == 2
    assert "--record-from 16 is invalid: the means are over the second half" in capsys.readouterr().err


def test_run_checkpoints_go_into_the_one_point_sweep_and_need_its_file(tmp_path, capsys):
    """``run -o --checkpoint-every`` writes the same file as a sweep of the text with checkpoint_every (the
    sweep's own test interrupts and resumes it); without -o, or at a step <= 0, it is refused by name."""
    from warp_vortex import open_results

    out = tmp_path / "run.h5"
    assert cli.main(["run", "--t-end", "4", "--ensembles", "2", "--quiet", "--checkpoint-every", "1.5",
                     "-o", str(out)]) == 0
    with open_results(out) as res:
        assert "checkpoint_every = 1.5" in res.sweep_text and len(res.points()) == 1
    assert not list(tmp_path.glob("*.unfinished*"))
    capsys.readouterr()
    assert cli.main(["run", "--t-end", "4", "--quiet", "--checkpoint-every", "1.5"]) == 2
    assert "--checkpoint-every needs -o OUT.h5" in capsys.readouterr().err
    assert cli.main(["run", "--t-end", "4", "--quiet", "--checkpoint-every", "0", "-o", str(tmp_path / "x.h5")]) == 2
    assert "--checkpoint-every = 0.0 is invalid" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["stability", "bench"])
def test_subcommand_help(command):
    res = subprocess.run([sys.executable, "-m", "warp_vortex", command, "--help"], capture_output=True, text=True)
    assert res.returncode == 0 and f"usage: warp-vortex {command}" in res.stdout


def test_bench_help_names_every_layout_and_the_cpu_choice():
    """The --layout help states the layouts a bench accepts and the CPU limits ``auto`` applies."""
    from warp_vortex.bench.harness import BENCH_LAYOUTS
    from warp_vortex.device.layouts import packed
    from warp_vortex.device.layouts import registers as fast

    res = subprocess.run([sys.executable, "-m", "warp_vortex", "bench", "--help"], capture_output=True, text=True,
                         env=os.environ | {"COLUMNS": "1000"})
    text = " ".join(res.stdout.split())
    assert all(f" {layout} (" in text for layout in BENCH_LAYOUTS if layout != "auto")
    assert f"packed at every N with {', '.join(packed.MODELS[:-1])} and {packed.MODELS[-1]}" in text
    assert f"registers with the others for N <= {fast.MAX_N}, else arrays" in text


def test_bench_config_file_is_read_and_checked(tmp_path, capsys):
    cfg = tmp_path / "bench.toml"
    cfg.write_text('[bench]\nn = [2]\nensembles = [4]\nrepeats = 2\n')
    out = tmp_path / "bench.json"
    assert cli.main(["bench", "--config", str(cfg), "--threads", "1", "-o", str(out)]) == 0
    import json

    record = json.loads(out.read_text())
    rows = record["rows"]
    assert [(r["n"], r["ensembles"]) for r in rows] == [(2, 4)]
    import warp as wp

    import warp_vortex

    assert record["warp_version"] == wp.__version__ and record["warp_vortex_version"] == warp_vortex.__version__
    assert isinstance(record["git_revision"], str)
    assert rows[0]["speedup_vs_numpy"] > 0
    from warp_vortex.bench.harness import CPU_PEAK_SOURCE

    assert rows[0]["peak_source"] == CPU_PEAK_SOURCE  # the CPU's reference is the measured one
    assert rows[0]["peak_fraction"] == rows[0]["rk4_gflops"] / rows[0]["peak_gflops"]
    cfg.write_text('[bench]\nn = [2]\nensembles = [4]\nrepeats = 1\nnumpy = false\n')
    assert cli.main(["bench", "--config", str(cfg), "--threads", "1", "-o", str(out)]) == 0
    assert "numpy_rk4_steps_per_s" not in json.loads(out.read_text())["rows"][0]
    cfg.write_text('[bench]\nsizes = [2]\n')
    assert cli.main(["bench", "--config", str(cfg)]) == 2
    assert "bench.sizes" in capsys.readouterr().err


@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_cpu_reference_kernel_does_the_multiply_adds_it_is_credited_with(precision):
    """The CPU's reference rate (warp_vortex.bench.cpu_reference) counts 2 operations for each of the
    ``iterations`` multiply-adds of each chain: after 3 iterations of x <- x / 2 + 1 every chain is
    x0 / 8 + 7 / 4, so thread i writes the sum over the chains c of (1 + i / 4096 + c / 64) / 8 + 7 / 4
    (summed here in NumPy), for every chain count tried."""
    import warp as wp

    from warp_vortex.bench import cpu_reference
    from warp_vortex.device import runtime as _warp

    for chains in cpu_reference.CHAINS:
        out = wp.zeros(5, dtype=_warp.scalar_type(precision), device="cpu")
        wp.launch(cpu_reference.multiply_add_kernel(precision, chains), dim=5, inputs=[out, 0.5, 1.0, 3],
                  device="cpu")
        start = 1.0 + np.arange(5)[:, None] / 4096.0 + np.arange(chains)[None, :] / 64.0
        want = (start / 8.0 + 1.75).sum(axis=1)
        np.testing.assert_allclose(out.numpy(), want, rtol=1e-12 if precision == "float64" else 1e-6)


@pytest.mark.parametrize("options, named", [(["--layout", "auto,register"], "'register'"),
                                            (["--repeats", "0"], "repeats = 0"),
                                            (["--threads", "0"], "threads = 0")])
def test_bench_refuses_a_bad_option_before_timing(options, named, capsys):
    assert cli.main(["bench", "--n", "2", "--ensembles", "2", "--no-numpy", *options]) == 2
    err = capsys.readouterr().err
    assert named in err and "invalid" in err and "N=" not in err


def test_an_interrupted_bench_keeps_the_rows_it_measured(tmp_path, monkeypatch):
    """Ctrl-C while the second row is reported: -o holds the first, marked complete = false."""
    import json

    from warp_vortex.bench import harness as bench

    real, calls = bench.format_row, []

    def interrupt_second(row):
        calls.append(row)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(row)

    monkeypatch.setattr(bench, "format_row", interrupt_second)
    out = tmp_path / "bench.json"
    assert cli.main(["bench", "--n", "2,3", "--ensembles", "2", "--repeats", "1", "--no-numpy", "--threads", "1",
                     "-o", str(out)]) == 130
    record = json.loads(out.read_text())
    assert record["complete"] is False and [r["n"] for r in record["rows"]] == [2]
    assert record["device"] == "cpu" and "git_revision" in record
    monkeypatch.undo()
    assert cli.main(["bench", "--n", "2", "--ensembles", "2", "--repeats", "1", "--no-numpy", "--threads", "1",
                     "-o", str(out)]) == 0
    assert json.loads(out.read_text())["complete"] is True


def test_bench_config_takes_a_scalar_or_a_comma_string_for_a_list(tmp_path):
    import json

    cfg = tmp_path / "bench.toml"
    cfg.write_text('[bench]\nn = "2,3"\nensembles = 2\nlayout = "arrays"\nprecision = "float32"\n'
                   'repeats = 1\nnumpy = false\n')
    out = tmp_path / "bench.json"
    assert cli.main(["bench", "--config", str(cfg), "--threads", "1", "-o", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert [(r["n"], r["ensembles"], r["layout"], r["precision"]) for r in rows] == [
        (2, 2, "arrays", "float32"), (3, 2, "arrays", "float32")]


def test_bench_options_win_over_the_config_file(tmp_path):
    import json

    cfg = tmp_path / "bench.toml"
    cfg.write_text('[bench]\nn = [3]\nensembles = [2]\nrepeats = 1\nlayout = "arrays"\n')
    out = tmp_path / "bench.json"
    assert cli.main(["bench", "--config", str(cfg), "--n", "2", "--no-numpy", "--threads", "1", "-o", str(out)]) == 0
    rows = json.loads(out.read_text())["rows"]
    assert [(r["n"], r["ensembles"], r["layout"]) for r in rows] == [(2, 2, "arrays")]
    assert "numpy_rk4_steps_per_s" not in rows[0]


@pytest.mark.parametrize("config, args, named", [
    (None, ["--config", "MISSING"], "does not exist"),
    ("[bnch]\nn = [2]\n", [], "has no [bench] table"),
    ("[bench]\nnumpy = \"no\"\n", [], "bench.numpy = 'no'"),
    ("[bench]\nrepeats = 2.5\n", [], "bench.repeats = 2.5"),
    (None, ["--n", "3.7"], "3.7 is invalid"),
    (None, ["-o", "MISSING/x.json"], "its directory"),
])
def test_bench_refuses_a_bad_config_or_output_before_timing(tmp_path, capsys, config, args, named):
    if config is not None:
        (tmp_path / "b.toml").write_text(config)
        args = [*args, "--config", str(tmp_path / "b.toml")]
    args = [a.replace("MISSING", str(tmp_path / "missing")) for a in args]
    assert cli.main(["bench", "--ensembles", "2", "--no-numpy", *args]) == 2
    err = capsys.readouterr().err
    assert named in err and "N=" not in err


def test_card_peaks_match_the_datasheets():
    """Vector peaks from SM count x FMA rate x boost clock against NVIDIA's datasheet figures."""
    from types import SimpleNamespace

    from warp_vortex.bench.harness import peak_gflops

    def card(name, sms, arch=90):
        return SimpleNamespace(is_cuda=True, name=name, sm_count=sms, arch=arch)

    h100_sxm, h100_pcie, a100 = card("NVIDIA H100 80GB HBM3", 132), card("NVIDIA H100 PCIe", 114), card(
        "NVIDIA A100-SXM4-80GB", 108, 80)
    assert peak_gflops(h100_sxm, "float64") == pytest.approx(34e3, rel=0.02)
    assert peak_gflops(h100_sxm, "float32") == pytest.approx(67e3, rel=0.02)
    assert peak_gflops(h100_pcie, "float64") == pytest.approx(26e3, rel=0.02)
    assert peak_gflops(a100, "float64") == pytest.approx(9.7e3, rel=0.02)
    assert peak_gflops(card("NVIDIA H200", 132), "float64") == pytest.approx(34e3, rel=0.02)
    assert peak_gflops(card("Some future card", 200), "float64") is None
    assert peak_gflops(SimpleNamespace(is_cuda=False), "float64") is None


def test_bench_flags_rows_whose_ensembles_froze():
    """Spheres closer than contact fail the first step's check and freeze: the runner must see it."""
    import numpy as np

    import warp_vortex as wv
    from warp_vortex.bench.harness import format_row
    from warp_vortex.device import runtime as _warp
    from warp_vortex.engine.timing import TimedEnsembles

    scene = wv.Scene(3, 10.0, 10.0)
    run = TimedEnsembles(scene, 4, _warp.device("cpu"), 1)
    run.rk4(3)
    assert run.running_fraction() == 1.0
    xy = run.states[0].q.numpy()
    xy[0, 1] = xy[0, 0] + np.array([1.0, 0.0])  # the first ensemble: two centres 1 a apart
    run.states[0].q.assign(xy)
    run.rk4(1)
    assert run.running_fraction() == 0.75
    run.reset()
    assert run.running_fraction() == 1.0 and np.array_equal(run.positions(), run.xy)

    row = {"n": 3, "ensembles": 4, "precision": "float64", "model": "rpy", "threads": 1, "rk4_steps_per_s": 1.0,
           "rk4_min": 1.0, "rk4_max": 1.0, "velocity_evals_per_s": 1.0, "running_fraction": 0.75}
    assert "25.0% of the ensembles failed" in format_row(row) and "overstated" in format_row(row)
    assert "rate stands" in format_row(row | {"layout": "packed"})


def test_bench_reset_restores_every_slice():
    """Several host-thread slices: after steps, reset() gives back the initial states of all ensembles, in order."""
    import numpy as np

    import warp_vortex as wv
    from warp_vortex.device import runtime as _warp
    from warp_vortex.engine.timing import TimedEnsembles

    run = TimedEnsembles(wv.Scene(3, 10.0, 10.0), 5, _warp.device("cpu"), 2)
    start = wv.perturbed_clusters(wv.Scene(3, 10.0, 10.0), 5, 0.01, seed=0)[..., :2]
    run.rk4(20)
    assert len(run.states) > 1 and not np.allclose(run.positions(), start)
    run.reset()
    assert np.array_equal(run.positions(), start)


def test_bench_times_the_models_without_a_peer_and_skips_the_peer():
    """twobody and stokesian have no NumPy peer: their rows carry no peer rate (they used to abort the run)."""
    import warnings

    from warp_vortex.bench.harness import run_bench, stokesian_flops

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        record = run_bench(ns=(3,), es=(4,), models=("twobody", "stokesian", "rpy"), threads=1, repeats=1,
                           progress=None)
    rows = {r["model"]: r for r in record["rows"]}
    assert "numpy_rk4_steps_per_s" not in rows["twobody"] and "numpy_rk4_steps_per_s" not in rows["stokesian"]
    assert rows["rpy"]["numpy_rk4_steps_per_s"] > 0
    assert all(r["rk4_steps_per_s"] > 0 and r["running_fraction"] == 1.0 for r in rows.values())
    assert stokesian_flops(3) == 2 * (18**3 // 3 + 2 * 9**3) + 1300 * 3  # the docstring's formula by hand


def test_array_module_peer_runs_the_numpy_code_on_another_module():
    """The CuPy peer is the NumPy peer's code with ``xp = cupy``; with ``xp = numpy`` and identity transfers
    the same plumbing must reproduce the NumPy peer and refuse a wrong result."""
    import numpy as np

    import warp_vortex as wv
    from warp_vortex.bench.harness import _array_peer_rate
    from warp_vortex.device import runtime as _warp
    from warp_vortex.engine.timing import TimedEnsembles
    from warp_vortex.model import reference as peers

    scene = wv.Scene(3, 10.0, 10.0)
    run = TimedEnsembles(scene, 8, _warp.device("cpu"), 1)
    row = _array_peer_rate(scene, run, 8, 1, np, np.asarray, np.asarray, lambda: None, "fake")
    assert row["fake_rk4_steps_per_s"] > 0
    with pytest.raises(RuntimeError, match="fake and NumPy RK4 disagree"):
        _array_peer_rate(scene, run, 8, 1, np, np.asarray, lambda a: np.asarray(a) + 1e-9, lambda: None, "fake")
    scene = wv.Scene(3, 10.0, 10.0, precision="float32")  # float32 peers are checked too, to 1e-3
    run = TimedEnsembles(scene, 8, _warp.device("cpu"), 1)
    row = _array_peer_rate(scene, run, 8, 1, np, np.asarray, np.asarray, lambda: None, "fake")
    assert row["fake_rk4_steps_per_s"] > 0
    with pytest.raises(RuntimeError, match="fake and NumPy RK4 disagree"):
        _array_peer_rate(scene, run, 8, 1, np, np.asarray, lambda a: np.asarray(a) + 1e-2, lambda: None, "fake")
    with pytest.raises(ValueError, match="model = 'stokesian' has no NumPy peer"):
        peers.velocities(np.zeros((1, 3, 2)), 10.0, 10.0, 0.0, 12, "stokesian")


def test_bench_scene_survives_a_timed_sample():
    """A frozen ensemble costs nothing, so a bench row is only meaningful while every ensemble runs: the
    benchmark rings must outlast the longest timed sample from their initial states."""
    import math
    import warnings

    import warp_vortex as wv
    from warp_vortex.bench.harness import MAX_SAMPLE_STEPS, bench_scene

    for n in (3, 8, 16, 32, 64):
        scene = bench_scene(n, "rpy", "float64")
        x0 = wv.perturbed_clusters(scene, 32, 0.01, seed=0)
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a failed ensemble warns
            traj = wv.simulate(scene, x0, MAX_SAMPLE_STEPS * math.pi / 180, record_every=MAX_SAMPLE_STEPS,
                               device="cpu")
        assert traj.ok.all() and traj.min_distance.min() > 2.0


def test_a_peer_out_of_device_memory_is_recorded_not_fatal(monkeypatch):
    """At N = 64, E = 1e6 the array peers' (E, N, N) pair arrays exhaust the card: the row must say so and
    the run go on, with the JAX layouts that did fit; any other error must still surface."""
    import numpy as np
    import pytest

    import warp_vortex as wv
    from warp_vortex.bench import harness as bench
    from warp_vortex.bench import peers_jax
    from warp_vortex.device import runtime as _warp  # peers_jax imports JAX only in make_rk4
    from warp_vortex.model import reference as peers

    def fake_make_rk4(n, model, precision, radius, k, w, m, batch="leading", **options):
        def call(q, dt, steps):
            if q.shape[0] > 8 and batch in failing:  # the 8-ensemble check passes, the timed batch does not fit
                raise RuntimeError(message)
            return peers.rk4(np.asarray(q), dt, steps, radius, k, w, m, model)
        call.put = call.get = np.asarray
        return call

    monkeypatch.setattr(peers_jax, "make_rk4", fake_make_rk4)
    scene = wv.Scene(3, 10.0, 10.0)
    run = bench.TimedEnsembles(scene, 16, _warp.device("cpu"), 1)
    message = "RESOURCE_EXHAUSTED: Out of memory while trying to allocate 34359738368 bytes."
    failing = ("leading", "trailing")
    result = bench._jax_rate(scene, run, 16, 1)
    assert "jax_rk4_steps_per_s" not in result and "out of device memory" in result["jax_error"]
    failing = ("trailing",)
    result = bench._jax_rate(scene, run, 16, 1, layouts=("leading", "trailing"))
    assert result["jax_layout"] == "leading" and result["jax_rk4_steps_per_s"] > 0
    assert "out of device memory" in result["jax_layout_rates"]["trailing"]
    message = "INVALID_ARGUMENT: something else"
    with pytest.raises(RuntimeError, match="INVALID_ARGUMENT"):
        bench._jax_rate(scene, run, 16, 1, layouts=("trailing",))


def test_the_jax_peer_in_each_layout_follows_the_numpy_peer():
    """Both batch layouts, an unroll that does not divide the step count, the count traced or compiled in:
    each gives the NumPy peer's RK4 (an independent implementation) to rounding (where JAX is installed)."""
    import numpy as np
    import pytest

    pytest.importorskip("jax")
    from warp_vortex.bench.peers_jax import BATCH_AXES, make_rk4
    from warp_vortex.model import reference as peers

    rng = np.random.default_rng(3)
    phi = np.linspace(0.0, 2.0 * np.pi, 5, endpoint=False)
    q = 10.0 * np.stack([np.cos(phi), np.sin(phi)], -1)[None] + 0.05 * rng.standard_normal((4, 5, 2))
    for model in peers.PEER_MODELS:
        want = peers.rk4(q, 0.17, 7, 10.0, 10.0, 1.0, 12, model)
        for batch in BATCH_AXES:
            for unroll, static in ((1, False), (3, False), (3, True)):
                run = make_rk4(5, model, "float64", 10.0, 10.0, 1.0, 12, batch, unroll, static)
                state = run.put(q)
                assert state.shape[BATCH_AXES[batch]] == 4
                assert np.abs(run.get(run(state, 0.17, 7)) - want).max() < 1e-12, (model, batch, unroll, static)
    run = make_rk4(5, "rpy", "float32", 10.0, 10.0, 1.0, 12, "trailing", 3)
    assert np.abs(run.get(run(q, 0.17, 7)) - peers.rk4(q, 0.17, 7, 10.0, 10.0, 1.0, 12, "rpy")).max() < 1e-4


def test_a_bench_record_names_the_version_of_each_peer_it_timed():
    """JAX's own ``__version__`` in the record of a run that timed it (where JAX is installed); a run that
    was not asked to time a peer does not name it."""
    import pytest

    jax = pytest.importorskip("jax")
    from warp_vortex.bench.harness import run_bench

    options = {"ns": (3,), "es": (4,), "repeats": 1, "numpy_peer": False, "progress": None, "threads": 1,
               "device": "cpu"}
    timed = run_bench(jax_peer=True, **options)
    assert timed["jax_version"] == jax.__version__ and timed["rows"][0]["jax_rk4_steps_per_s"] > 0
    assert "cupy_version" not in timed
    assert "jax_version" not in run_bench(**options)


def test_out_of_device_memory_is_told_from_other_peer_errors():
    """Messages of the H100 records (XLA, CuPy pool) and CUDA runtime errors, against other errors."""
    from warp_vortex.bench.harness import out_of_device_memory

    class OutOfMemoryError(Exception):  # cupy.cuda.memory.OutOfMemoryError, by name
        pass

    class CUDARuntimeError(RuntimeError):
        pass

    assert out_of_device_memory(RuntimeError("RESOURCE_EXHAUSTED: Out of memory while trying to allocate 30.53GiB "
                                             "with allocator GPU_0_bfc on device 0."))
    assert out_of_device_memory(OutOfMemoryError("Out of memory allocating 3,355,443,200 bytes"))
    assert out_of_device_memory(CUDARuntimeError("cudaErrorMemoryAllocation: out of memory"))
    assert not out_of_device_memory(RuntimeError("INVALID_ARGUMENT: shapes must match"))
    assert not out_of_device_memory(CUDARuntimeError("cudaErrorIllegalAddress: an illegal memory access"))


def test_a_first_call_compile_stays_out_of_the_bench_calibration(monkeypatch):
    """A peer that compiles on its first call (JAX, CuPy) must still be timed over many steps: the
    calibration ended at one step a sample when the compile fell into it, and the H100 records of
    2026-12-14 then timed the JAX peer's call overhead (0.8 ms) instead of its steps (50 us).
    A fake clock: the first call costs 1 s, every later one 1 us a step."""
    import numpy as np

    from warp_vortex.engine import timing

    clock = [0.0]
    calls = []

    def fn(count):
        clock[0] += 1.0 if not calls else 1e-6 * count
        calls.append(count)

    monkeypatch.setattr(timing.time, "perf_counter", lambda: clock[0])
    m, times = timing.calibrated_times(fn, 3, target=0.2)
    assert abs(m - 200_000) <= 1 and calls[0] == 1
    assert np.allclose(times, 0.2, rtol=1e-5)


def test_bench_record_names_the_host_cpu():
    """The CPU model and vector flags come from /proc/cpuinfo's first processor, whatever its format."""
    from warp_vortex.bench.harness import host_cpu

    x86 = ("processor\t: 0\nvendor_id\t: AuthenticAMD\nmodel name\t: AMD EPYC 9B14\n"
           "flags\t\t: fpu sse sse4_2 avx fma avx2 avx512f avx512vl\n\n"
           "processor\t: 1\nmodel name\t: something else\nflags\t\t: fpu\n")
    assert host_cpu(x86) == {"cpu_model": "AMD EPYC 9B14", "cpu_features": ["sse4_2", "avx", "avx2", "fma", "avx512f"]}
    arm = "processor\t: 0\nBogoMIPS\t: 50.00\nFeatures\t: fp asimd evtstrm aes\nCPU implementer\t: 0x41\n"
    assert host_cpu(arm)["cpu_features"] == ["asimd"]
    assert set(host_cpu()) == {"cpu_model", "cpu_features"}


def test_ctrl_c_is_a_one_line_note_and_exit_code_130(monkeypatch, capsys):
    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "_run", interrupted)
    assert cli.main(["run"]) == 130
    assert capsys.readouterr().err.strip() == "warp-vortex: interrupted"


@pytest.mark.parametrize("args, named", [(["run", "--ensembles", "0"], "argument --ensembles: '0' is invalid"),
                                         (["cycle", "--seed", "-1"], "argument --seed: '-1' is invalid"),
                                         (["run", "--record-every", "x"], "argument --record-every: 'x'")])
def test_bad_counts_name_their_flag(args, named, capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(args)
    assert exit_.value.code == 2 and named in capsys.readouterr().err


def test_warnings_print_as_one_line_without_source():
    res = subprocess.run([sys.executable, "-m", "warp_vortex", "run", "--mobility", "twobody", "--t-end", "1",
                          "--quiet"], capture_output=True, text=True)
    assert res.returncode == 0
    lines = [line for line in res.stderr.splitlines() if "TwoBodyWarning" in line]
    assert len(lines) == 1 and lines[0].startswith("warp-vortex: TwoBodyWarning: Scene(mobility='twobody', n=3)")
    assert "warn(" not in res.stderr
