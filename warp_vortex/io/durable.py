"""Durable writing: a file appears whole or not at all, what is finished survives any later failure, and one
writer at a time holds an output.

Every file the package writes goes through :func:`written_beside` (or :func:`written_h5` for HDF5): the
content goes into ``PATH.writing-PID`` first, is flushed to the disk (``fsync``), and only then replaces
``PATH`` (``os.replace``, atomic on POSIX file systems), after which the directory entry is flushed too.
A failure at any moment (no space, an I/O error, a killed process, a crash of the HDF5 library) leaves
``PATH`` as it was before, and at worst a partial file that the next writer removes.

:func:`exclusive` makes a writer the only one of its output: it holds an advisory lock (``flock``) on
``OUTPUT.lock`` for as long as it writes, and a second writer is refused at once with a message naming the
holder.  The lock goes away with its process, so a killed run never leaves a stale lock behind.  Readers
take no lock.
"""

from __future__ import annotations

import contextlib
import datetime
import errno
import glob
import json
import os
import pathlib
import socket
import sys
import traceback
from collections.abc import Iterator

try:
    import fcntl
except ImportError:  # Windows
    fcntl = None


class OutputBusyError(ValueError):
    """Another process is writing the same output (it holds the output's lock)."""


def _fsync_path(path: str | os.PathLike, directory: bool = False) -> None:
    if directory and sys.platform == "win32":
        return
    fd = os.open(path, os.O_RDONLY | (getattr(os, "O_DIRECTORY", 0) if directory else 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def partial_name(path: str | os.PathLike) -> str:
    """The name :func:`written_beside` writes ``path``'s new content under: ``PATH.writing-PID``."""
    return f"{path}.writing-{os.getpid()}"


def remove_partials(path: str | os.PathLike) -> list[str]:
    """Remove what interrupted writes of ``path`` left (``PATH.writing*``); only the holder of ``path``'s
    output lock may call this.

    Returns
    -------
    list of str
        The files removed.
    """
    found = glob.glob(glob.escape(str(path)) + ".writing*")
    for name in found:
        with contextlib.suppress(FileNotFoundError):
            os.remove(name)
    return found


@contextlib.contextmanager
def written_beside(path: str | os.PathLike) -> Iterator[str]:
    """Write a file beside ``path`` and move it onto ``path`` once it is whole and on the disk.

    A reader never sees a half-written file at ``path``, and a failure leaves ``path`` as it was; the
    partial file of a failed write is removed.  Two processes writing the same ``path`` never touch each
    other's partial file (its name carries the process id).

    Parameters
    ----------
    path : str or os.PathLike
        The file to replace (or create).

    Yields
    ------
    str
        ``PATH.writing-PID``, the file to write the new content into.

    Examples
    --------
    >>> from warp_vortex.io.durable import written_beside
    >>> with written_beside("notes.txt") as partial:
    ...     with open(partial, "w") as f:
    ...         _ = f.write("finished")
    >>> open("notes.txt").read()
    'finished'
    """
    partial = partial_name(path)
    try:
        yield partial
        _fsync_path(partial)
        os.replace(partial, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(partial)
        raise
    with contextlib.suppress(OSError):
        _fsync_path(pathlib.Path(path).resolve().parent, directory=True)


def create_h5(partial: str, **kwargs):
    """Open ``partial`` as a new HDF5 file for writing (the one place the package creates an HDF5 file to
    write, so that tests can put a failing disk under every write)."""
    import h5py

    return h5py.File(partial, "w", **kwargs)


@contextlib.contextmanager
def written_h5(path: str | os.PathLike, **kwargs):
    """Write an HDF5 file beside ``path`` and move it onto ``path`` once whole (:func:`written_beside`).

    Parameters
    ----------
    path : str or os.PathLike
        The file to replace (or create).
    **kwargs
        Passed on to ``h5py.File`` (e.g. ``track_order=True``).

    Yields
    ------
    h5py.File
        The new file, open for writing; it is closed, flushed to the disk and moved onto ``path`` when the
        block ends without an error.

    Examples
    --------
    >>> from warp_vortex.io.durable import written_h5
    >>> with written_h5("numbers.h5") as f:
    ...     f["x"] = [1.0, 2.0]
    >>> import h5py
    >>> h5py.File("numbers.h5", "r")["x"][()].tolist()
    [1.0, 2.0]
    """
    with written_beside(path) as partial:
        f = create_h5(partial, **kwargs)
        try:
            yield f
        except BaseException as err:
            # The HDF5 library crashes the process when a dataset of a file whose write failed is freed after
            # the file: free the failed write's objects (held by its traceback) while the file is still open,
            # quietly (their close fails again on a full disk).
            hook, sys.unraisablehook = sys.unraisablehook, lambda _: None
            try:
                traceback.clear_frames(err.__traceback__)
                _release(f)
            finally:
                sys.unraisablehook = hook
            raise
        f.close()


failed_writes = 0
"""HDF5 writes that failed in this process: after one, the HDF5 library may crash when it shuts down at exit,
so a command that reports the failure leaves without that shutdown (:func:`warp_vortex.cli.dispatch.dispatch`)."""


def _release(f) -> None:
    """Close ``f`` after a failed write, as far as the library can."""
    global failed_writes
    failed_writes += 1
    with contextlib.suppress(Exception):
        f.close()


_held: dict[str, int] = {}


def lock_path(output: str | os.PathLike) -> str:
    """The lock file of ``output``: ``OUTPUT.lock``."""
    return f"{output}.lock"


def _holder_text(path: str) -> str:
    try:
        with open(path) as f:
            holder = json.loads(f.read() or "{}")
    except (OSError, ValueError):
        holder = {}
    if not holder:
        return "process ? (it has just started and not yet written who it is)"
    return (f"process {holder.get('pid', '?')} on {holder.get('host', '?')} since {holder.get('since', '?')}"
            + (f" ({holder['command']})" if holder.get("command") else ""))


def _try_lock(fd: int) -> bool:
    try:
        if fcntl is not None:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        else:
            import msvcrt

            msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)
    except OSError as err:
        if err.errno in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
            return False
        raise
    return True


@contextlib.contextmanager
def exclusive(output: str | os.PathLike, what: str = "") -> Iterator[str]:
    """Hold the write lock of ``output`` for the block: refuse at once if another process holds it.

    The lock is ``OUTPUT.lock`` (an advisory ``flock``, released by the system when its process ends), holding
    the holder's process id, host, start time and ``what``.  The holder removes it at the end.  Nested calls
    for one output in one process share the lock.

    Parameters
    ----------
    output : str or os.PathLike
        The output file to be written.
    what : str, default ""
        What the writer does (e.g. the command line), shown to a refused writer.

    Yields
    ------
    str
        The lock file's path.

    Raises
    ------
    OutputBusyError
        Another process holds the lock; the message names it and its lock file.
    ValueError
        The lock cannot be made (the directory is missing or not writable); the message names the path.

    Examples
    --------
    >>> from warp_vortex.io.durable import exclusive
    >>> with exclusive("out.h5") as lock:
    ...     lock
    'out.h5.lock'
    """
    path = lock_path(output)
    key = os.path.abspath(path)
    if key in _held:
        yield path
        return
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as err:
            raise ValueError(f"cannot write {output}: its lock file {path} cannot be made "
                             f"({err.strerror or err})") from None
        if not _try_lock(fd):
            os.close(fd)
            raise OutputBusyError(f"{output} is being written by {_holder_text(path)}, which holds its lock "
                                  f"{path}; wait for it to finish, or choose another output")
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(path))
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)   # the previous holder removed the file between our open and our lock: take the new one
    holder = {"pid": os.getpid(), "host": socket.gethostname(),
              "since": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"), "command": what}
    os.ftruncate(fd, 0)
    os.write(fd, json.dumps(holder).encode())
    _held[key] = fd
    try:
        yield path
    finally:
        del _held[key]
        with contextlib.suppress(OSError):
            os.remove(path)
        os.close(fd)


def describe_os_error(err: OSError) -> str:
    """A short cause for a failed write, with the remedy where there is one (no space, read-only, ...)."""
    cause = err.strerror or str(err)
    if err.errno == errno.ENOSPC:
        return f"{cause}: free space"
    if err.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return f"{cause}: write somewhere else"
    return cause
