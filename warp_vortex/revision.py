"""Which source produced a record: the package version and the git revision of its source tree."""

import os
import pathlib
import subprocess


def git_revision() -> str:
    """``git rev-parse HEAD`` of the repository holding this package's source; "" when unavailable."""
    try:
        env = dict(os.environ, GIT_OPTIONAL_LOCKS="0")
        res = subprocess.run(["git", "rev-parse", "HEAD"], cwd=pathlib.Path(__file__).resolve().parent,
                             capture_output=True, text=True, timeout=10, env=env)
        return res.stdout.strip() if res.returncode == 0 else ""
    except Exception:  # no git, not a repository, timeout: provenance only
        return ""


def source_provenance() -> dict:
    """``warp_vortex_version``, ``warp_version``, ``numpy_version`` and ``git_revision`` (plain str values)."""
    import numpy as np
    import warp as wp

    from . import __version__

    return {"warp_vortex_version": __version__, "warp_version": wp.__version__, "numpy_version": np.__version__,
            "git_revision": git_revision()}
