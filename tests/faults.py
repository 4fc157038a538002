"""A disk that fills up or fails under the package's HDF5 writes, from outside the package.

``FullDisk(free, code)`` replaces :func:`warp_vortex.io.durable.create_h5`, the one function through which the
package creates the HDF5 files it writes, by one that writes through a file object with ``free`` bytes left on
the whole disk: the write that would exceed them fails with ``OSError(code)`` (``ENOSPC`` or ``EIO``) inside
the HDF5 library, as a real full or failing disk does.  Reads are not affected.
"""

import errno
import io
import os

import h5py

from warp_vortex.io import durable


class _Disk(io.RawIOBase):
    def __init__(self, raw, disk):
        self.raw, self.disk = raw, disk

    def write(self, data):
        n = len(data)
        if n > self.disk.free:
            self.disk.failures += 1
            del data   # a view of HDF5's buffer: the traceback must not keep it past the buffer's life
            raise OSError(self.disk.code, os.strerror(self.disk.code))
        self.disk.free -= n
        return self.raw.write(data)

    def readinto(self, buffer):
        return self.raw.readinto(buffer)

    def seek(self, *args):
        return self.raw.seek(*args)

    def tell(self):
        return self.raw.tell()

    def truncate(self, *args):
        return self.raw.truncate(*args)

    def flush(self):
        return self.raw.flush()

    def readable(self):
        return True

    def writable(self):
        return True

    def seekable(self):
        return True


class _File(h5py.File):
    """An h5py file on a :class:`_Disk`, closing the OS file with it."""

    def close(self):
        super().close()   # a failed close leaves the file open in the library, and its OS file with it
        self._raw.close()


def in_child(work, *args):
    """Run ``work(*args)`` in a forked process and return what it raised, as ``(type name, message)`` (or
    None): after a failed write the HDF5 library is not fit for more work in its process (it can crash when
    the process exits), so a failing disk is only ever put under a child that ends without that shutdown."""
    import multiprocessing

    context = multiprocessing.get_context("fork")
    parent, child = context.Pipe(duplex=False)

    def run():
        try:
            work(*args)
            child.send(None)
        except BaseException as err:
            child.send((type(err).__name__, str(err)))
        os._exit(0)

    process = context.Process(target=run)
    process.start()
    result = parent.recv()
    process.join()
    assert process.exitcode == 0, process.exitcode
    return result


class FullDisk:
    """A disk with ``free`` bytes left; a write past them fails with ``OSError(code)``."""

    def __init__(self, free: int, code: int = errno.ENOSPC):
        self.free, self.code, self.failures = int(free), code, 0

    def create(self, partial, **kwargs):
        raw = open(partial, "w+b")
        f = _File(_Disk(raw, self), "w", **kwargs)
        f._raw = raw
        return f

    def install(self, monkeypatch) -> "FullDisk":
        monkeypatch.setattr(durable, "create_h5", self.create)
        return self
