"""Generic figures and animations of run and cycle files (warp_vortex.experiments.figures): their content is
checked against the stored positions, recomputed here with NumPy alone."""

import argparse

import numpy as np
import pytest

import warp_vortex as wv
from warp_vortex.cli import experiment_commands
from warp_vortex.cli import main as cli
from warp_vortex.experiments import figures as plots


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp("generic")
    run, cycle = root / "run.h5", root / "cycle.h5"
    assert cli.main(["run", "--t-end", "20", "--ensembles", "2", "--quiet", "-o", str(run)]) == 0
    assert cli.main(["cycle", "--rtol", "1e-6", "--quiet", "-o", str(cycle)]) == 0
    return {"run": run, "cycle": cycle}


def stored(path, point=0, ensemble=0):
    with wv.open_results(path) as res:
        g = res.group(point)
        return g["t"][()], g["positions"][:, ensemble], res.point_summary(point)


def numpy_angles(pos):
    return np.unwrap(np.arctan2(pos[..., 1], pos[..., 0]), axis=0)


def test_angles_are_phi_minus_mean_rotation(files):
    t, pos, _ = stored(files["run"], ensemble=1)
    fig = plots.angles_figure(files["run"], ensemble=1)
    phi = numpy_angles(pos)
    omega = np.polyfit(t, phi.mean(axis=1), 1)[0]
    lines = fig.axes[0].get_lines()
    assert len(lines) == 3 and fig.mean_rotation == pytest.approx(omega, rel=1e-12)
    for j, ln in enumerate(lines):
        x, y = ln.get_data()
        np.testing.assert_allclose(x, t)
        diff = y - (phi[:, j] - omega * t)          # the same up to a whole number of turns (the branch)
        np.testing.assert_allclose(diff, diff[0], atol=1e-9)
        assert diff[0] / (2 * np.pi) == pytest.approx(round(diff[0] / (2 * np.pi)), abs=1e-9)


def test_angles_of_a_cycle_file_start_at_its_window(files):
    t, pos, _ = stored(files["cycle"])
    with wv.open_results(files["cycle"]) as res:
        start = float(res.group(0)["summary"]["limit_cycle"].attrs["window"][0])
    fig = plots.make_figure(files["cycle"], "angles")
    x = fig.axes[0].get_lines()[0].get_xdata()
    assert x[0] >= start and x[0] == t[t >= start][0] and x[-1] == t[-1]


def test_gaps_are_neighbour_surface_gaps(files):
    t, pos, _ = stored(files["cycle"])
    fig = plots.gaps_figure(files["cycle"], start=900.0)
    ax = fig.axes[0]
    assert ax.get_yscale() == "log"
    m = t >= 900.0
    p = pos[m]
    d = np.linalg.norm(p[:, :, None] - p[:, None, :], axis=-1) - 2.0
    d[:, np.arange(3), np.arange(3)] = np.inf
    want = np.sort(np.stack([d[:, 0, 1], d[:, 1, 2], d[:, 0, 2]], axis=1), axis=1)   # N = 3: every pair neighbours
    got = np.sort(np.stack([ln.get_ydata() for ln in ax.get_lines()], axis=1), axis=1)
    np.testing.assert_allclose(got, want, rtol=1e-12)


def test_snapshot_circles_are_stored_positions(files):
    t, pos, _ = stored(files["run"])
    for frame in ("lab", "corotating"):
        fig = plots.snapshots_figure(files["run"], count=4, frame=frame)
        idx = np.searchsorted(t, fig.snapshot_times)
        np.testing.assert_array_equal(t[idx], fig.snapshot_times)
        assert len(fig.axes) == 4
        phi = numpy_angles(pos)
        omega = np.polyfit(t, phi.mean(axis=1), 1)[0]
        for k, ax in enumerate(fig.axes):
            circles = [c for c in ax.patches if type(c).__name__ == "Circle"]
            assert len(circles) == 3 and all(c.get_radius() == 1.0 for c in circles)
            turn = 0.0 if frame == "lab" else np.pi / 2 - phi[0].mean() - omega * (t[idx[k]] - t[0])
            c, s = np.cos(turn), np.sin(turn)
            x, y = pos[idx[k], :, 0], pos[idx[k], :, 1]
            want = np.stack([c * x - s * y, s * x + c * y], axis=1)
            # the branch of the angles may differ by whole turns per sphere, not the mean's turn: compare mod 2 pi
            got = np.array([ci.center for ci in circles])
            if frame == "lab":
                np.testing.assert_allclose(got, want, atol=1e-9)
            else:
                ang = np.angle((got[:, 0] + 1j * got[:, 1]) / (want[:, 0] + 1j * want[:, 1]))
                shift = (np.angle(np.exp(1j * ang)) * 3 / (2 * np.pi))   # a turn of the mean by 2 pi k / N
                np.testing.assert_allclose(shift, np.round(shift), atol=1e-7)
                np.testing.assert_allclose(np.hypot(*got.T), np.hypot(*want.T), rtol=1e-12)


def test_drafting_snapshots_one_period_in_the_comoving_frame(files):
    t, pos, summary = stored(files["cycle"])
    fig = plots.drafting_figure(files["cycle"], count=6)
    period, freq = float(summary["period"][0]), float(summary["cycle_frequency"][0])
    times = fig.snapshot_times
    assert len(fig.axes) == 6 and times[-1] - times[0] == pytest.approx(5 / 6 * period, abs=t[1] - t[0])
    np.testing.assert_allclose(np.diff(fig.frame_angles), -freq * np.diff(times), rtol=1e-12)
    idx = np.searchsorted(t, times)
    for k, ax in enumerate(fig.axes):
        a = fig.frame_angles[k]
        x, y = pos[idx[k], :, 0], pos[idx[k], :, 1]
        want = np.stack([np.cos(a) * x - np.sin(a) * y, np.sin(a) * x + np.cos(a) * y], axis=1)
        got = np.array([c.center for c in ax.patches if type(c).__name__ == "Circle"])
        np.testing.assert_allclose(got, want, atol=1e-9)


def test_clusters_are_the_regular_clusters():
    fig = plots.clusters_figure(ns=(2, 3, 5), radius=8.0, frequencies=False)
    for ax, n in zip(fig.axes, (2, 3, 5)):
        got = np.array([c.center for c in ax.patches if type(c).__name__ == "Circle"])
        np.testing.assert_allclose(got, wv.regular_cluster(wv.Scene(n, 8.0, 10.0))[:, :2], atol=1e-12)
        assert ax.get_title() == f"N = {n}"


def test_spectrum_of_a_run_without_stored_spectrum(files):
    with wv.open_results(files["cycle"]) as res:
        assert "spectrum" not in res.group(0)
        traj = res.trajectory(0).load()
        start = float(res.group(0)["summary"]["limit_cycle"].attrs["window"][0])
        wstar = float(res.point_summary(0)["omega_star"][0])
    fig = plots.make_figure(files["cycle"], "spectrum")
    omega, a, b = wv.spectrum(traj, 0, start=start)
    x, y = fig.axes[0].get_lines()[0].get_data()
    np.testing.assert_allclose(y, a[: len(x), 0])
    marks = sorted(ln.get_xdata()[0] for ln in fig.axes[0].get_lines() if ln.get_linestyle() == ":")
    np.testing.assert_allclose(marks, [wstar, 2 * wstar, 3 * wstar])


@pytest.mark.parametrize("suffix, magic", [(".pdf", b"%PDF"), (".svg", b"<?xml"), (".png", b"\x89PNG")])
def test_format_from_the_suffix(files, tmp_path, suffix, magic):
    out = tmp_path / f"a{suffix}"
    plots.plot(files["run"], "gaps", out, width=400, height=300)
    assert out.read_bytes()[:len(magic)] == magic


def test_unknown_suffix_and_huge_size_are_refused(files, tmp_path):
    with pytest.raises(plots.PlotError, match=r"\.png, \.pdf, \.svg"):
        plots.plot(files["run"], "angles", tmp_path / "a.jpg")
    with pytest.raises(plots.PlotError, match="100000x100000 px is too large: at most 10000 px a side"):
        plots.plot(files["run"], "angles", tmp_path / "a.png", width=100000, height=100000)
    with pytest.raises(plots.PlotError, match="takes no option point"):
        plots.plot(files["run"], "mode-table", tmp_path / "a.png", point=0)
    assert list(tmp_path.iterdir()) == []


def test_style_talk_sets_fonts_and_short_titles(files):
    full = plots.make_figure(files["run"], "angles")
    talk = plots.make_figure(files["run"], "angles", style="talk")
    assert talk.axes[0].title.get_fontsize() == plots.STYLES["talk"]["axes.titlesize"]
    assert talk.axes[0].get_title() == "Angles relative to the mean rotation"
    assert full.axes[0].get_title().startswith("Angles relative to the mean rotation: N = 3")
    assert talk.axes[0].get_lines()[0].get_linewidth() == 1.0   # set explicitly by the figure


def test_corrupted_header_and_no_trajectory_are_one_line_errors(files, tmp_path):
    import h5py

    bad = tmp_path / "bad.h5"
    data = bytearray(files["run"].read_bytes())
    data[:64] = b"\0" * 64
    bad.write_bytes(bytes(data))
    with pytest.raises(plots.PlotError, match="bad.h5 is not a readable warp_vortex results file") as err:
        plots.make_figure(bad, "angles")
    assert "\n" not in str(err.value)
    empty = tmp_path / "empty.h5"
    with h5py.File(empty, "w") as f:
        f.attrs["creator"] = "warp_vortex.results"
    with pytest.raises(plots.PlotError, match="empty.h5") as err:
        plots.animation(empty)
    assert "\n" not in str(err.value)


def test_animation_frames_and_artists(files, tmp_path):
    t, pos, _ = stored(files["cycle"])
    anim = plots.animation(files["cycle"], every=7, max_frames=12, frame="lab")
    assert len(list(anim.new_frame_seq())) == 12 == len(anim.frame_times)
    k = 5
    anim.show(k)
    i = int(np.searchsorted(t, anim.frame_times[k]))
    got = np.array([c.center for c in anim.spheres])
    np.testing.assert_allclose(got, pos[i, :, :2], atol=1e-12)
    out = tmp_path / "ring.gif"
    plots.save_animation(files["cycle"], out, every=50, max_frames=4, width=200, height=200)
    from PIL import Image

    with Image.open(out) as im:
        assert im.format == "GIF" and im.n_frames == 4 and im.size == (200, 200)


def test_corotating_animation_turns_at_the_mean_rotation(files):
    t, pos, _ = stored(files["run"])
    anim = plots.animation(files["run"], frame="corotating")
    phi = numpy_angles(pos)
    omega = np.polyfit(t, phi.mean(axis=1), 1)[0]
    np.testing.assert_allclose(np.diff(anim.frame_angles), -omega * np.diff(t), rtol=1e-9)


def test_commands(files, tmp_path, capsys, monkeypatch):
    parser = argparse.ArgumentParser(prog="warp-vortex")
    sub = parser.add_subparsers(dest="command")
    experiment_commands.add_plot(sub)
    experiment_commands.add_animate(sub)
    out = tmp_path / "s.svg"
    args = parser.parse_args(["plot", str(files["cycle"]), "--figure", "snapshots", "--frame", "lab", "--count", "3",
                              "-o", str(out), "--style", "paper"])
    assert args.func(args) == 0 and out.read_bytes()[:5] == b"<?xml"
    gif = tmp_path / "r.gif"
    args = parser.parse_args(["animate", str(files["run"]), "-o", str(gif), "--max-frames", "3", "--size", "120x120"])
    assert args.func(args) == 0 and gif.exists()
    assert "3 frames" in capsys.readouterr().out
    monkeypatch.setattr("matplotlib.animation.writers.is_available", lambda name: name != "ffmpeg")
    args = parser.parse_args(["animate", str(files["run"]), "-o", str(tmp_path / "r.mp4")])
    assert args.func(args) == 2
    err = capsys.readouterr().err
    assert "needs ffmpeg" in err and ".gif" in err and err.count("\n") == 1
    with pytest.raises(SystemExit):
        parser.parse_args(["plot", str(files["run"]), "--figure", "angles", "-o", "x.png", "--size", "100000x100000"])
    assert "too large" in capsys.readouterr().err
