"""Progress of a long run, through tqdm (``tqdm.auto``: a text bar on a terminal, a widget in Jupyter).

``simulate`` counts frames with it, a sweep its grid points.  A bar is shown only where someone watches:
stderr is a terminal, or the code runs in a Jupyter kernel; piped into a log file it writes nothing, unless
asked for with ``progress="always"`` or the environment variable ``WARP_VORTEX_PROGRESS=always``
(``never`` turns every bar off).  The estimate of the time left counts from :meth:`Progress.restart`, which
the callers invoke once the kernels are compiled, so a compile does not inflate it.
"""

from __future__ import annotations

import os
import sys
from typing import Any

ENVIRONMENT = "WARP_VORTEX_PROGRESS"
"""``always`` / ``never`` / ``auto`` (the default): override where bars are shown."""


def _in_notebook() -> bool:
    shell = sys.modules.get("IPython")
    ip = getattr(shell, "get_ipython", lambda: None)() if shell else None
    return ip is not None and "IPKernelApp" in getattr(ip, "config", {})


def shown(progress: Any, stream=None) -> bool:
    """Whether a bar asked for with ``progress`` (True/None: where someone watches, False: never,
    ``"always"``: also into files) is drawn on ``stream`` (default stderr)."""
    if progress is False:
        return False
    wish = os.environ.get(ENVIRONMENT, "auto").strip().lower()
    if wish == "never":
        return False
    if progress == "always" or wish == "always":
        return True
    if progress not in (True, None):
        raise ValueError(f"progress = {progress!r} is invalid: allowed are True (where someone watches), False "
                         "and 'always'")
    stream = sys.stderr if stream is None else stream
    return bool(getattr(stream, "isatty", lambda: False)()) or _in_notebook()


class Progress:
    """A progress bar over ``total`` units, or nothing where :func:`shown` says so.

    Parameters
    ----------
    total : int
        The count at which the work is done.
    progress : bool, None or "always"
        Whether to draw (see :func:`shown`).
    unit : str, default ""
        What is counted (``"frames"``, ``"points"``).
    name : str, default ""
        A word before the bar (``"sweep"``).
    done : int, default 0
        The count already done when the bar starts (resumed work).
    stream : file or None, default None
        Where a text bar goes (None: stderr).
    """

    def __init__(self, total: int, progress: Any = True, unit: str = "", name: str = "", done: int = 0,
                 stream=None):
        self.bar = None
        if not shown(progress, stream):
            return
        from tqdm.auto import tqdm

        self.bar = tqdm(total=total, initial=done, unit=unit or "it", desc=name or None,
                        file=stream, smoothing=0.0, mininterval=0.25, delay=0.5, dynamic_ncols=True, leave=True)

    def restart(self) -> None:
        """Count the rate (and the time left) from now on: the work so far was a warm-up (a compile)."""
        if self.bar is not None:
            drawn = self.bar.last_print_t >= self.bar.start_t + self.bar.delay
            self.bar.initial, self.bar.start_t = self.bar.n, self.bar._time()
            if drawn:   # tqdm would take a bar drawn before now for one never drawn, and end it without a newline
                self.bar.delay, self.bar.last_print_t = 0.0, self.bar.start_t

    def update_to(self, done: int, label: str = "") -> None:
        """Move the bar to the count ``done``, with ``label`` after it."""
        if self.bar is None:
            return
        if label:
            self.bar.set_postfix_str(label, refresh=False)
        self.bar.update(done - self.bar.n)

    def close(self) -> None:
        """End the bar (its last state stays on a terminal)."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None
