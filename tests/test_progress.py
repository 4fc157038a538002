"""The progress line of simulate and of sweeps, on a fake clock: what it draws, when, and its estimate."""

import io

from warp_vortex.engine import progress


def line_at(monkeypatch, **options):
    clock = [100.0]
    monkeypatch.setattr(progress.time, "perf_counter", lambda: clock[0])
    stream = io.StringIO()
    return progress.ProgressLine(stream=stream, **options), clock, stream


def test_the_estimate_counts_only_this_runs_work(monkeypatch):
    """3 of 10 points were done before; 2 more in 4 s leave 5 at 2 s each: 10 s."""
    bar, clock, stream = line_at(monkeypatch, total=10, enabled=True, unit="points", name="sweep", done=3)
    clock[0] += 4.0
    bar.draw(5, "running point 5")
    want = "\r  sweep [" + "#" * 15 + " " * 15 + "] 5/10 points  4.0 s, ~10.0 s left  running point 5"
    assert stream.getvalue() == want
    bar.draw(10, "done")
    bar.finish()
    last = stream.getvalue().split("\r")[-1]
    assert last.startswith("  sweep [" + "#" * 30 + "] 10/10 points  4.0 s  done") and last.endswith("\n")
    assert "left" not in last


def test_a_shorter_line_overwrites_the_longer_one_before_it(monkeypatch):
    bar, clock, stream = line_at(monkeypatch, total=4, enabled=True)
    bar.draw(1, "a long label that the next line does not have")
    bar.draw(2)
    first, second = stream.getvalue().split("\r")[1:]
    assert len(second) == len(first) and second.rstrip() == second[:len(second.rstrip())]


def test_redraws_wait_for_the_interval_and_a_quick_run_leaves_no_line(monkeypatch):
    bar, clock, stream = line_at(monkeypatch, total=100, enabled=True, unit="frames", interval=0.25)
    clock[0] += 0.1
    bar.draw(10)
    bar.draw(100)          # ended within its first interval
    bar.finish()
    assert stream.getvalue() == ""
    bar, clock, stream = line_at(monkeypatch, total=100, enabled=True, unit="frames", interval=0.25)
    for done, at in ((10, 0.3), (20, 0.4), (30, 0.6), (100, 0.65)):
        clock[0] = 100.0 + at
        bar.draw(done)
    bar.finish()
    drawn = [part.split("]")[1].split()[0] for part in stream.getvalue().split("\r")[1:]]
    assert drawn == ["10/100", "30/100", "100/100"]   # 20 came 0.1 s after 10; the last count is always drawn
    assert stream.getvalue().endswith("\n") and stream.getvalue().count("\n") == 1


def test_a_disabled_line_draws_nothing(monkeypatch):
    bar, clock, stream = line_at(monkeypatch, total=2, enabled=False)
    bar.draw(1)
    bar.draw(2)
    bar.finish()
    assert stream.getvalue() == ""
