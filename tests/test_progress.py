"""The progress bars of simulate and of sweeps (tqdm), on a fake clock: where they draw, and what they
estimate; and that the commands write no redraws into a log."""

import io
import subprocess
import sys

import pytest
import tqdm.std

from warp_vortex.engine import progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


@pytest.fixture
def clock(monkeypatch):
    now = [1000.0]
    monkeypatch.setattr(tqdm.std, "time", lambda: now[0])
    monkeypatch.delenv(progress.ENVIRONMENT, raising=False)
    return now


def remaining(bar) -> str:
    """The time left as the bar prints it."""
    return tqdm.std.tqdm.format_meter(**bar.bar.format_dict).split("<")[1].split(",")[0]


def test_the_estimate_ignores_the_compile_before_restart(clock):
    """1 of 10 frames after a 30 s compile, then 2 more in 2 s: 7 frames at 1 s each are left, not the
    7 x 32 / 3 s that counting the compile would say."""
    for restart, left in ((True, "00:07"), (False, "01:14")):
        clock[0] = 1000.0
        bar = progress.Progress(10, True, "frames", stream=Terminal())
        clock[0] += 30.0
        bar.update_to(1)
        if restart:
            bar.restart()
        clock[0] += 2.0
        bar.update_to(3)
        assert remaining(bar) == left


def test_a_resumed_sweep_counts_only_this_runs_points(clock):
    stream = Terminal()
    bar = progress.Progress(10, True, "points", name="sweep", done=3, stream=stream)
    clock[0] += 4.0
    bar.update_to(5, "running point 5")
    assert remaining(bar) == "00:10"   # 2 points in 4 s, 5 left
    bar.close()
    assert "sweep" in stream.getvalue() and "5/10" in stream.getvalue() and "running point 5" in stream.getvalue()


def test_no_bar_into_a_file_unless_asked_for(clock, monkeypatch):
    for stream, wish, drawn in ((io.StringIO(), True, False), (io.StringIO(), "always", True),
                                (Terminal(), True, True), (Terminal(), False, False)):
        bar = progress.Progress(4, wish, "frames", stream=stream)
        clock[0] += 1.0
        bar.update_to(4)
        bar.close()
        assert bool(stream.getvalue()) == drawn, (wish, type(stream).__name__)
    monkeypatch.setenv(progress.ENVIRONMENT, "always")
    assert progress.shown(True, io.StringIO())
    monkeypatch.setenv(progress.ENVIRONMENT, "never")
    assert not progress.shown("always", Terminal())


def test_a_quick_run_leaves_no_bar(clock):
    stream = Terminal()
    bar = progress.Progress(100, True, "frames", stream=stream)
    clock[0] += 0.2
    bar.update_to(50)
    bar.update_to(100)
    bar.close()
    assert stream.getvalue() == ""


def test_a_bad_wish_is_refused():
    with pytest.raises(ValueError, match="progress = 'yes' is invalid"):
        progress.shown("yes")


@pytest.mark.parametrize("command", [["run", "--t-end", "40", "--ensembles", "2"],
                                     ["sweep", "sweeps/example_small.toml", "-o", "{out}"]])
def test_the_commands_write_no_redraws_into_a_log(tmp_path, command):
    from .conftest import ROOT

    args = [a.format(out=tmp_path / "out.h5") for a in command]
    res = subprocess.run([sys.executable, "-m", "warp_vortex", *args], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    assert "\r" not in res.stderr and "frames" not in res.stderr and "points" not in res.stderr


def test_a_bar_drawn_before_a_restart_ends_with_its_line(clock):
    stream = Terminal()
    bar = progress.Progress(2, True, "points", stream=stream)
    clock[0] += 5.0
    bar.update_to(2, "done")
    clock[0] += 1.0
    bar.restart()
    clock[0] += 1.0
    bar.close()
    assert stream.getvalue().endswith("\n")
