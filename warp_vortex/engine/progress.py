"""Progress of a long run: one line on stderr, redrawn in place, with a bar, the count, the time so far and
an estimate of the time left.  ``simulate`` counts frames with it, a sweep its grid points."""

from __future__ import annotations

import sys
import time


class ProgressLine:
    """One line on ``stream`` (default stderr) redrawn with a carriage return.

    Parameters
    ----------
    total : int
        The count at which the work is done.
    enabled : bool
        Draw at all (False: every call does nothing).
    unit : str
        What is counted (``"frames"``, ``"points"``).
    name : str
        A word before the bar (``"sweep"``), or nothing.
    done : int
        The count already done when the line starts (resumed work): the estimate of the time left counts
        only what this run does.
    interval : float
        Seconds between redraws (the last count is always drawn, if anything was drawn before: a run that
        ends within its first interval leaves no line).
    stream : file or None
        Where the line goes (None: ``sys.stderr`` at each draw).
    """

    WIDTH = 30
    """Characters of the bar."""

    def __init__(self, total: int, enabled: bool, unit: str = "", name: str = "", done: int = 0,
                 interval: float = 0.0, stream=None):
        self.total, self.enabled, self.unit, self.name = total, enabled, unit, name
        self.done0, self.interval, self.stream = done, interval, stream
        self.start = self.last = time.perf_counter()
        self.drawn, self.width = False, 0

    def draw(self, done: int, label: str = "") -> None:
        """Redraw the line at the count ``done``, with ``label`` after it."""
        if not self.enabled:
            return
        now = time.perf_counter()
        final = done >= self.total
        if self.drawn:
            if not final and now - self.last < self.interval:
                return
        elif self.interval > 0 and (final or now - self.start < self.interval):
            return
        self.last, self.drawn = now, True
        frac = done / self.total if self.total else 1.0
        elapsed = now - self.start
        new = done - self.done0
        eta = f", ~{elapsed / new * (self.total - done):.1f} s left" if new > 0 and not final else ""
        head = f"{self.name} " if self.name else ""
        line = (f"  {head}[{'#' * int(self.WIDTH * frac):<{self.WIDTH}}] {done}/{self.total} {self.unit}  "
                f"{elapsed:.1f} s{eta}  {label}").rstrip()
        stream = self.stream or sys.stderr
        stream.write("\r" + line + " " * max(0, self.width - len(line)))
        self.width = len(line)
        stream.flush()

    def finish(self) -> None:
        """End the line (a newline), if anything was drawn."""
        if self.drawn:
            stream = self.stream or sys.stderr
            stream.write("\n")
            stream.flush()
            self.drawn = False
