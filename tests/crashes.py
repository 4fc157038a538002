"""Crashes injected into a sweep from outside the package: after k points, or while a point is written.

``install(monkeypatch, after, mode)`` patches the sweep's calls (the package carries no test hooks):
``raise`` / ``kill`` stop before the point after the first ``after`` written ones (before its simulation,
or before it is written where it was simulated in a batch with them), ``raise-mid-write`` /
``kill-mid-write`` while writing that point, after its datasets and before its ``complete`` flag
(:func:`warp_vortex.io.results.mark_complete`).  ``delay`` sleeps before each point instead (before its
simulation, and before writing each point after the first), so that a run can be killed from outside at
an arbitrary moment.  Run as a script, it runs a sweep command with
the crash of ``WARP_VORTEX_TEST_CRASH`` (``after:mode`` or ``delay:seconds``) in a fresh process::

    python tests/crashes.py sweep FILE.toml -o OUT.h5
"""

import os
import signal
import sys
import time

from warp_vortex.experiments import sweeps
from warp_vortex.io import results

ENV = "WARP_VORTEX_TEST_CRASH"
MODES = ("raise", "kill", "raise-mid-write", "kill-mid-write", "delay")


class InjectedCrash(RuntimeError):
    """The crash a test asked for."""


def _crash(mode: str):
    if mode.startswith("kill"):
        os.kill(os.getpid(), signal.SIGKILL)
    raise InjectedCrash(mode)


def install(patch, after: float, mode: str = "raise") -> None:
    """Patch the sweep with ``patch(module, name, value)`` (``monkeypatch.setattr``, or ``setattr``)."""
    if mode not in MODES:
        raise ValueError(f"mode = {mode!r} is unknown; allowed: {', '.join(MODES)}")
    real_simulate, real_write, real_complete = sweeps.simulate, results.write_point, results.mark_complete
    written = [0]

    def simulate(*args, **kwargs):
        if mode == "delay":
            time.sleep(after)
        elif mode in ("raise", "kill") and written[0] >= after:
            _crash(mode)
        return real_simulate(*args, **kwargs)

    def write_point(*args, **kwargs):
        if mode == "delay" and written[0] > 0:  # a batch's points are simulated together: a pause between writes
            time.sleep(after)
        elif mode in ("raise", "kill") and written[0] >= after:
            _crash(mode)
        name = real_write(*args, **kwargs)
        written[0] += 1
        return name

    def mark_complete(file, group):
        if mode.endswith("mid-write") and written[0] >= after:
            file.flush()
            _crash(mode)
        real_complete(file, group)

    patch(sweeps, "simulate", simulate)
    patch(results, "write_point", write_point)
    patch(results, "mark_complete", mark_complete)


if __name__ == "__main__":
    what, value = os.environ[ENV].split(":")
    if what == "delay":
        install(setattr, float(value), "delay")
    else:
        install(setattr, int(what), value)
    from warp_vortex.cli.sweep_commands import main

    sys.exit(main(sys.argv[1:]))
