"""Provenance, the one builder for every record: which source produced it (the package version, the git
revision of its source tree, a hash of its Python sources) and, for a run, on which device and when."""

from __future__ import annotations

import datetime
import functools
import hashlib
import os
import pathlib
import subprocess
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import warp as wp


@functools.cache
def git_revision() -> str:
    """``git rev-parse HEAD`` of the repository holding this package's source; "" when unavailable."""
    try:
        env = dict(os.environ, GIT_OPTIONAL_LOCKS="0")
        res = subprocess.run(["git", "rev-parse", "HEAD"], cwd=pathlib.Path(__file__).resolve().parent,
                             capture_output=True, text=True, timeout=10, env=env)
        return res.stdout.strip() if res.returncode == 0 else ""
    except Exception:  # no git, not a repository, timeout: provenance only
        return ""


@functools.cache
def source_sha256() -> str:
    """SHA-256 over this package's ``*.py`` files, in sorted order of their paths relative to the package
    folder, each as ``path NUL bytes NUL``: names the code that ran where there is no git (an installed
    package), where the files carry uncommitted edits, or where git metadata lags a copied tree."""
    root = pathlib.Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py"), key=lambda p: p.relative_to(root).as_posix()):
        digest.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def source_provenance() -> dict[str, str]:
    """Name the code that runs: the versions, the git revision and a hash of the package's sources.

    Returns
    -------
    dict of str to str
        ``warp_vortex_version``, ``warp_version``, ``numpy_version``, ``git_revision`` (:func:`git_revision`,
        "" without git) and ``source_sha256`` (:func:`source_sha256`).
    """
    import numpy as np
    import warp as wp

    from .version import __version__

    return {"warp_vortex_version": __version__, "warp_version": wp.__version__, "numpy_version": np.__version__,
            "git_revision": git_revision(), "source_sha256": source_sha256()}


def provenance(dev: wp.context.Device | None = None, *, stamp: str | None = "created", **extra: Any) -> dict:
    """Build the provenance of a record, the one builder every record of the package uses.

    Parameters
    ----------
    dev : warp.context.Device or None, default None
        The device the record was computed on (``device``, ``device_name``); None leaves them out.
    stamp : str or None, default "created"
        The key of the UTC date and time (ISO 8601, seconds); None leaves it out.
    **extra
        Keys the record adds (wall time, steps, host, versions of the libraries it wrote with).

    Returns
    -------
    dict
        :func:`source_provenance`, then the device, the date and ``extra``.
    """
    out = source_provenance()
    if dev is not None:
        out.update(device=str(dev), device_name=str(dev.name))
    if stamp is not None:
        out[stamp] = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    out.update(extra)
    return out
