"""Figures (warp_vortex.experiments.figures): tiny sweeps in, PNGs of the requested size with the expected axes out."""

import argparse
import math

import numpy as np
import pytest

import warp_vortex as wv
from warp_vortex.cli import experiment_commands
from warp_vortex.experiments import figures as plots
from warp_vortex.experiments.sweeps import run_sweep

MODE_TABLE = """\
[scene]
n = [2, 3, 4]
radius = 10.0
stiffness = 10.0
[ensembles]
amplitude = 0.0
[run]
t_end = 0.01
dt = 0.01
record_every = 1
integrator = "euler"
[analysis]
compute = ["stability"]
"""

UNSTABLE = """\
[scene]
n = 4
radius = 10.0
stiffness = 10.0
[ensembles]
perturbation = "mode"
mode = 6
amplitude = 1e-6
[run]
t_end = 20.0
dt = 0.004363323129985824
record_every = 40
[analysis]
compute = ["stability"]
"""

CLUSTERS = """\
[scene]
n = [1, 2, 3]
radius = [5.0, 10.0]
stiffness = 10.0
[ensembles]
amplitude = 0.0
[run]
t_end = 1.0
record_every = 10
[analysis]
compute = ["mean_frequency"]
"""

CYCLE = """\
[scene]
n = 3
radius = 6.0
stiffness = [10.0, 30.0]
[ensembles]
amplitude = 0.1
[run]
t_end = 900.0
integrator = "ros2"
rtol = 1e-4
atol = 1e-8
record_every = 10
[analysis]
compute = ["limit_cycle", "mean_frequency", "characteristic_frequency", "harmonic_ratios", "spectrum"]
start = 600.0
"""

FOUR = """\
[scene]
n = 4
radius = 5.0
stiffness = 1.0
[ensembles]
amplitude = 0.01
[run]
t_end = 300.0
integrator = "ros2"
rtol = 1e-4
atol = 1e-8
record_every = 5
[analysis]
compute = ["limit_cycle", "cycle_type"]
start = 200.0
tolerance = 1e-2
"""


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp("plots")
    out = {}
    for name, text in (("mode", MODE_TABLE), ("unstable", UNSTABLE), ("clusters", CLUSTERS), ("cycle", CYCLE),
                       ("four", FOUR)):
        path = root / f"{name}.h5"
        run_sweep(text, path, progress=False)
        out[name] = path
    return out


def png_shape(path):
    from matplotlib.image import imread

    return imread(str(path)).shape


def texts(ax):
    return [t.get_text() for t in ax.texts]


def test_unknown_figure_names_the_allowed_ones(files, tmp_path):
    with pytest.raises(plots.PlotError) as err:
        plots.plot(files["mode"], "fig-11", tmp_path / "x.png")
    msg = str(err.value)
    assert "fig-11" in msg
    for name in plots.FIGURES:
        assert name in msg
    assert isinstance(err.value, ValueError)
    assert not (tmp_path / "x.png").exists()


def test_missing_analysis_is_a_clear_error(files, tmp_path):
    with pytest.raises(plots.PlotError, match="'characteristic_frequency'"):
        plots.plot(files["mode"], "omega-star", tmp_path / "x.png")
    with pytest.raises(plots.PlotError, match="figure 'spectrum' needs at least 8 frames"):   # none stored: computed
        plots.plot(files["mode"], "spectrum", tmp_path / "x.png")
    with pytest.raises(plots.PlotError, match="no results file"):
        plots.plot(tmp_path / "none.h5", "spectrum", tmp_path / "x.png")


@pytest.mark.parametrize("output, dpi, message", [("missing/x.png", 100, "directory .*missing does not exist"),
                                                  ("x.txt", 100, r"must end in one of \.png, \.pdf, \.svg"),
                                                  ("x.png", 0, "dpi = 0 is invalid")])
def test_bad_output_or_dpi_is_refused_before_anything_is_written(files, tmp_path, output, dpi, message):
    with pytest.raises(plots.PlotError, match=message):
        plots.plot(files["mode"], "mode-table", tmp_path / output, dpi=dpi)
    assert list(tmp_path.iterdir()) == []


def test_mode_table(files, tmp_path):
    out = tmp_path / "mode.png"
    fig = plots.plot(files["mode"], "mode-table", out, width=800, height=640, dpi=80)
    assert out.stat().st_size > 10_000
    assert png_shape(out)[:2] == (640, 800)
    top, grid = fig.axes[:2]
    assert top.get_xlabel() == "number of spheres $N$"
    assert top.get_ylabel() == "number of eigenmodes"
    assert "3 of 3 scenes agree" in top.get_title()
    cells = texts(grid)
    assert cells == ["1 2 1 0 0", "1 1 0 2 2", "1 2 1 2 2"]      # N = 2, 3, 4: the paper's table
    assert [t.get_text() for t in grid.get_xticklabels()] == ["2", "3", "4"]
    assert plots.paper_mode_counts(5) == [1, 1, 0, 4, 4] and plots.paper_mode_counts(6) == [1, 2, 1, 4, 4]


def test_unstable_mode_follows_linear_theory(files, tmp_path):
    out = tmp_path / "mode.png"
    fig = plots.plot(files["unstable"], "unstable-mode", out, width=700, height=500, dpi=70)
    assert png_shape(out)[:2] == (500, 700)
    ax, dev = fig.axes[:2]
    assert ax.get_ylabel() == r"$\delta\phi_0(\tau)$ (rad)"
    assert "tau" in dev.get_xlabel() and dev.get_xlim() == pytest.approx((0.0, 20.0))
    assert "type v" in ax.get_title()
    # the simulated points lie on the theory curve: compare them with mode_theory directly
    with wv.open_results(files["unstable"]) as res:
        scene, st, g = res.scene(0), res.stability(0), res.group(0)
        t = g["t"][()]
        theory = plots.mode_theory(scene, st["eigenvalues"][6], st["modes"][:, 6], 1e-6, 0.0, t)
    sim = [ln for ln in ax.get_lines() if ln.get_marker() == "o"][0]
    ts, ys = sim.get_data()
    want = np.interp(ts, t, theory[:, scene.n])
    envelope = np.abs(theory[:, scene.n]).max()
    assert np.max(np.abs(ys - want)) < 1e-3 * envelope
    assert np.max(np.abs(dev.get_lines()[0].get_ydata())) < 1e-3
    assert theory[0, scene.n] == pytest.approx(wv.mode_perturbation(scene, 6, 1e-6)[0, 1] / scene.radius, rel=1e-6)


def test_cluster_frequencies_are_omega_n(files, tmp_path):
    out = tmp_path / "c.png"
    fig = plots.plot(files["clusters"], "cluster-frequencies", out, width=900, height=400, dpi=90)
    assert png_shape(out)[:2] == (400, 900)
    left, right = fig.axes[:2]
    assert left.get_xlabel() == "number of spheres $N$" and right.get_xlabel().startswith("line density")
    assert left.get_ylabel() == r"$\Omega_N / \Omega_1$"
    lines = [ln for ln in left.get_lines() if ln.get_label().startswith("R/a")]
    assert [ln.get_label() for ln in lines] == ["R/a = 5", "R/a = 10"]
    for ln, radius in zip(lines, (5.0, 10.0)):
        n, w = ln.get_data()
        want = [wv.regular_frequency(wv.Scene(int(k), radius, 10.0)) for k in n]
        np.testing.assert_allclose(w, want, rtol=0, atol=1e-7)   # RK4 at one degree per step, tau = 1
    rl = [ln for ln in right.get_lines() if ln.get_label() == "R/a = 10"][0]
    np.testing.assert_allclose(rl.get_xdata(), np.array([1, 2, 3]) / (2 * math.pi * 10.0))


def test_spectrum_marks_omega_star(files, tmp_path):
    out = tmp_path / "s.png"
    fig = plots.plot(files["cycle"], "spectrum", out, width=640, height=480, dpi=80)
    assert png_shape(out)[:2] == (480, 640)
    with wv.open_results(files["cycle"]) as res:
        wstar = float(res.point_summary(0)["omega_star"][0])
    a_ax, b_ax = fig.axes[:2]
    assert 0.17 < wstar < 0.19
    assert a_ax.get_xlim() == pytest.approx((0.0, 4.5 * wstar))
    assert a_ax.get_ylabel() == r"$a(\omega)$ (rad)" and b_ax.get_ylabel() == r"$b(\omega)$ (rad)"
    assert r"\omega / \Omega_1" in b_ax.get_xlabel()
    marks = sorted(ln.get_xdata()[0] for ln in a_ax.get_lines() if ln.get_linestyle() == ":")
    np.testing.assert_allclose(marks, [wstar, 2 * wstar, 3 * wstar])
    # the largest |b| peak is at omega*
    om, b = b_ax.get_lines()[0].get_data()
    assert abs(om[np.argmax(np.abs(b))] - wstar) < 2 * 2 * math.pi / 300.0


def test_omega_star_and_velocity(files, tmp_path):
    fig = plots.plot(files["cycle"], "omega-star", tmp_path / "w.png", width=800, height=400, dpi=80)
    assert png_shape(tmp_path / "w.png")[:2] == (400, 800)
    left, right = fig.axes[:2]
    assert left.get_xlabel() == "ring radius $R/a$" and left.get_ylabel() == r"$\omega^* / \Omega_1$"
    with wv.open_results(files["cycle"]) as res:
        table = res.summary()
    got = {c.get_label(): c.lines[0].get_ydata()[0] for c in left.containers}
    assert sorted(got) == ["K = 10", "K = 30"]
    for row in table:
        assert got[f"K = {row['stiffness']:g}"] == pytest.approx(row["omega_star"], rel=1e-12)
    right_k10 = [c for c in right.containers if c.get_label() == "K = 10"][0]
    assert right_k10.lines[0].get_ydata()[0] == pytest.approx(table["omega_star"][0] / 6.0, rel=1e-12)

    fig = plots.plot(files["cycle"], "limit-cycle-velocity", tmp_path / "v.png", width=600, height=450, dpi=75)
    assert png_shape(tmp_path / "v.png")[:2] == (450, 600)
    ax = fig.axes[0]
    assert ax.get_ylabel() == r"$\langle\Omega\rangle / \Omega_1$"
    with wv.open_results(files["cycle"]) as res:
        rows = plots.velocity_table(res, [(i, res.scene(i), res.group(i)) for i in res.points()])
    for (_radius, _k, mean, vmin, vmax, count), row in zip(rows, table):
        assert mean == pytest.approx(row["cycle_frequency"], rel=1e-12)
        assert vmin < mean < vmax and count == 1
    regular = [ln for ln in ax.get_lines() if ln.get_label().startswith("regular")][0]
    assert regular.get_ydata()[0] == pytest.approx(wv.regular_frequency(wv.Scene(3, 6.0, 10.0)), rel=1e-12)


def test_dynamic_transition(files, tmp_path):
    fig = plots.plot(files["cycle"], "dynamic-transition", tmp_path / "d.png", width=900, height=700, dpi=90)
    assert png_shape(tmp_path / "d.png")[:2] == (700, 900)
    a, b, c, d = fig.axes[:4]
    assert a.get_ylabel() == r"$\phi_0 - \Omega_N \tau$ (rad)"
    assert c.get_ylabel().startswith(r"$\phi_0 - \langle\Omega\rangle \tau$")
    assert "K = 10" in a.get_title() and "K = 30" in d.get_title()
    assert a.get_title().startswith("(a)") and d.get_title().startswith("(d)")
    dashed = [ln for ln in d.get_lines() if ln.get_linestyle() == "--"][0]
    with wv.open_results(files["cycle"]) as res:
        freq = float(res.point_summary(1)["cycle_frequency"][0])
        omega_n = wv.regular_frequency(res.scene(1))
    x, y = dashed.get_data()
    assert (y[-1] - y[0]) / (x[-1] - x[0]) == pytest.approx(freq - omega_n, rel=1e-9)


def test_four_spheres_snapshots(files, tmp_path):
    fig = plots.plot(files["four"], "four-spheres", tmp_path / "f.png", width=1200, height=360, dpi=100)
    assert png_shape(tmp_path / "f.png")[:2] == (360, 1200)
    axes = fig.axes
    assert len(axes) == 8
    for k, ax in enumerate(axes):
        circles = [p for p in ax.patches if type(p).__name__ == "Circle"]
        assert len(circles) == 4 and all(p.get_radius() == 1.0 for p in circles)
        assert ax.get_title() == f"$\\tau_0$ + {k}/8 P"
        assert ax.get_xlabel() == "x / a"
    assert axes[0].get_ylabel() == "y / a"
    # relative to the mean rotation the cluster sits at the top of the ring (centre below)
    ys = np.concatenate([[p.center[1] for p in ax.patches if type(p).__name__ == "Circle"] for ax in axes])
    assert np.all(ys > 0)


def test_command_line(files, tmp_path, capsys):
    parser = argparse.ArgumentParser(prog="warp-vortex")
    experiment_commands.add_plot(parser.add_subparsers(dest="command"))
    out = tmp_path / "cli.png"
    args = parser.parse_args(["plot", str(files["clusters"]), "--figure", "cluster-frequencies", "-o", str(out),
                              "--size", "640x360"])
    assert args.func(args) == 0
    assert png_shape(out)[:2] == (360, 640)
    assert "wrote" in capsys.readouterr().out
    args = parser.parse_args(["plot", str(files["clusters"]), "--figure", "nope", "-o", str(tmp_path / "n.png")])
    assert args.func(args) == 2
    err = capsys.readouterr().err
    assert "unknown figure 'nope'" in err and "four-spheres" in err
    with pytest.raises(SystemExit):
        parser.parse_args(["plot", str(files["clusters"]), "--figure", "spectrum", "-o", "x.png", "--size", "big"])
