"""The store of a sweep while it runs: every finished point in a file of its own, the output an index over them,
packed into one file at the end.

A sweep into ``OUT.h5`` works in the directory ``OUT.h5.d/``::

    OUT.h5.d/sweep.h5                 the root attributes of the results (provenance, sweep text, grid)
    OUT.h5.d/points/000017.h5         point 17, finished: /points/000017 as in the packed layout
    OUT.h5.d/points/000017.unfinished the run so far of a running point ([run] checkpoint_every)
    OUT.h5.d/base.h5                  a results file of the same sweep adopted on resume (its points kept)

and ``OUT.h5`` is meanwhile an *index*: the root attributes and, for each finished point, an HDF5 external
link ``/points/000017 -> OUT.h5.d/points/000017.h5:/points/000017``, so that :func:`~.results.open_results`,
h5py and xarray read the finished points while the sweep runs.  A point file is written whole and moved into
place (:func:`~.durable.written_h5`) before the index that names it; the index is replaced whole after every
write.  So each point is durable the moment it is reported, and a failed write (no space, an I/O error, a
killed process) costs at most the point being written.  When every point is finished, :meth:`SweepStore.pack`
writes the whole results file beside ``OUT.h5`` and moves it into place; only then is ``OUT.h5.d`` removed.
A pack that fails leaves the index and its points as they were.

The writer holds ``OUT.h5``'s lock (:func:`~.durable.exclusive`) while it uses the store.
"""

from __future__ import annotations

import contextlib
import json
import os
import pathlib
import shutil
from collections.abc import Callable

import h5py

from .durable import remove_partials, written_h5
from .results import POINTS, is_complete, point_name, write_grid_axes

INDEX_ATTRIBUTE = "points_stored_in"
"""Root attribute of an index file: the directory (relative to the file) that holds its points."""

HEADER = "sweep.h5"
BASE = "base.h5"
_DS_ATTRIBUTES = ("DIMENSION_LIST", "REFERENCE_LIST", "CLASS", "NAME")


def work_directory(output: str | os.PathLike) -> pathlib.Path:
    """The directory a sweep into ``output`` works in: ``OUTPUT.d``."""
    return pathlib.Path(f"{output}.d")


def is_index(f: h5py.File) -> bool:
    """Whether the open results file ``f`` is the index of a running sweep (its points in another directory)."""
    return INDEX_ATTRIBUTE in f.attrs


def copy_group(source: h5py.Group, parent: h5py.Group, name: str) -> h5py.Group:
    """Copy ``source`` (with its datasets, compression and attributes) to ``parent[name]`` in another file,
    dimension scales included.

    HDF5's object copy keeps a dataset's ``DIMENSION_LIST`` as references into the source file, which dangle
    in the copy; the scales and their attachments are made anew from the source's.  A scale may sit anywhere in
    the copied subtree (layout 2 attaches a point's ``ensemble`` to the datasets of its ``summary`` group); one
    outside it is refused (``ValueError``), as the copy could not stand alone.

    Returns
    -------
    h5py.Group
        The copy.
    """
    datasets = []
    source.visititems(lambda key, item: datasets.append(key) if isinstance(item, h5py.Dataset) else None)
    prefix = source.name.rstrip("/") + "/"
    for key in datasets:
        for axis, dim in enumerate(source[key].dims):
            for scale in dim.values():
                if not scale.name.startswith(prefix):
                    raise ValueError(f"{source[key].name} axis {axis} is scaled by {scale.name}, outside the copied "
                                     f"group {source.name}")
    parent.copy(source, name)
    copy = parent[name]
    for key in datasets:
        for attr in _DS_ATTRIBUTES:
            if attr in copy[key].attrs:
                del copy[key].attrs[attr]
    for key in datasets:
        if h5py.h5ds.is_scale(source[key].id):
            copy[key].make_scale(h5py.h5ds.get_scale_name(source[key].id).decode())
    for key in datasets:
        for axis, dim in enumerate(source[key].dims):
            for scale in dim.values():
                copy[key].dims[axis].attach_scale(copy[scale.name[len(prefix):]])
    return copy


class SweepStore:
    """The finished points of one sweep into ``output`` and the files that hold them (see the module).

    Parameters
    ----------
    output : str or os.PathLike
        The results file of the sweep.
    """

    def __init__(self, output: str | os.PathLike):
        self.output = pathlib.Path(output)
        self.work = work_directory(output)
        self.points_dir = self.work / POINTS

    # ----------------------------------------------------------------- where things are
    @property
    def header(self) -> pathlib.Path:
        """The file of the root attributes."""
        return self.work / HEADER

    @property
    def base(self) -> pathlib.Path:
        """A results file of the same sweep adopted on resume."""
        return self.work / BASE

    def point_file(self, index: int) -> pathlib.Path:
        """The file of finished point ``index``."""
        return self.points_dir / f"{point_name(index)}.h5"

    def checkpoint(self, index: int) -> str:
        """Where running point ``index`` keeps its run so far."""
        return str(self.points_dir / f"{point_name(index)}.unfinished")

    def checkpoints(self) -> list[str]:
        """The checkpoints of points left running by an interrupted sweep."""
        return sorted(str(p) for p in self.points_dir.glob("*.unfinished")) if self.points_dir.is_dir() else []

    @property
    def running(self) -> bool:
        """Whether a sweep is under way here: its work directory has the root attributes."""
        return self.header.is_file()

    # ----------------------------------------------------------------- state
    def finished(self) -> dict[int, tuple[str, str]]:
        """Point index -> (file, group path) of every finished point, in the point files and the adopted file."""
        found: dict[int, tuple[str, str]] = {}
        if self.base.is_file():
            with h5py.File(self.base, "r", locking=False) as f:
                for name, g in f.get(POINTS, {}).items():
                    if is_complete(g):
                        found[int(name)] = (str(self.base), f"/{POINTS}/{name}")
        if self.points_dir.is_dir():
            for path in self.points_dir.glob("*.h5"):
                if path.stem.isdigit():
                    found[int(path.stem)] = (str(path), f"/{POINTS}/{path.stem}")
        return dict(sorted(found.items()))

    def header_attributes(self) -> dict:
        """The root attributes of the results."""
        with h5py.File(self.header, "r", locking=False) as f:
            return dict(f.attrs)

    # ----------------------------------------------------------------- writing
    def start(self, create: Callable[[h5py.File], None]) -> None:
        """Begin a sweep here: ``create(file)`` writes the root attributes into the new header file."""
        self.points_dir.mkdir(parents=True, exist_ok=True)
        with written_h5(self.header, track_order=True) as f:
            create(f)
        self.write_index()

    def adopt(self) -> None:
        """Take over ``output`` (a whole results file of the same sweep, some points missing) to resume it:
        its root attributes become the header, the file itself the base whose points are kept."""
        self.points_dir.mkdir(parents=True, exist_ok=True)
        with h5py.File(self.output, "r", locking=False) as src, written_h5(self.header, track_order=True) as f:
            f.attrs.update(dict(src.attrs))
            f.create_group(POINTS, track_order=True).attrs.update(dict(src[POINTS].attrs) if POINTS in src else {})
        os.replace(self.output, self.base)
        self.write_index()

    def recover(self) -> None:
        """Bring the store to a state the sweep can go on from after an interruption at any moment."""
        for path in (self.header, self.output, *self.points_dir.glob("*")):
            remove_partials(path)
        if self.output.exists() and not self.base.exists():
            with h5py.File(self.output, "r", locking=False) as f:
                whole = not is_index(f)
            if whole:   # interrupted between the header and the move of adopt()
                os.replace(self.output, self.base)
        self.write_index()

    def update_header(self, change: Callable[[dict], dict]) -> None:
        """Replace the root attributes by ``change(attributes)``."""
        attrs = change(self.header_attributes())
        with h5py.File(self.header, "r", locking=False) as src, written_h5(self.header, track_order=True) as f:
            f.attrs.update(attrs)
            f.create_group(POINTS, track_order=True).attrs.update(dict(src[POINTS].attrs))

    def write_point(self, index: int, write: Callable[[h5py.File], None]) -> None:
        """Add finished point ``index``: ``write(file)`` fills its new file (``/points/<index>``), which is moved
        into place once whole; the index then names it."""
        with written_h5(self.point_file(index), track_order=True) as f:
            write(f)
        self.write_index()

    def _points_into(self, f: h5py.File, place: Callable[[h5py.Group, str, str, str], None]) -> None:
        with h5py.File(self.header, "r", locking=False) as src:
            f.attrs.update(dict(src.attrs))
            if int(src.attrs.get("layout_version", 1)) >= 2:
                write_grid_axes(f, json.loads(src.attrs.get("grid_axes", "[]")))
            group = f.create_group(POINTS, track_order=True)
            group.attrs.update(dict(src[POINTS].attrs))
        for index, (path, inside) in self.finished().items():
            place(group, point_name(index), path, inside)

    def write_index(self) -> None:
        """Replace ``output`` by the index of the finished points."""
        relative = os.path.relpath(self.work, self.output.parent)

        def link(group, name, path, inside):
            group[name] = h5py.ExternalLink(os.path.relpath(path, self.output.parent), inside)

        with written_h5(self.output, track_order=True) as f:
            self._points_into(f, link)
            f.attrs[INDEX_ATTRIBUTE] = relative
            f.attrs["index_note"] = (f"an unfinished sweep: /{POINTS}/* are external links into the point files in "
                                     f"{relative}/; they become one file when the sweep is complete")

    def pack(self) -> None:
        """Replace ``output`` by one whole results file of every finished point, then remove the store."""
        def copy(group, name, path, inside):
            with h5py.File(path, "r", locking=False) as src:
                copy_group(src[inside], group, name)

        with written_h5(self.output, track_order=True) as f:
            self._points_into(f, copy)
        self.remove()

    def remove(self) -> None:
        """Remove the work directory, the header first (a directory without it is a leftover)."""
        with contextlib.suppress(FileNotFoundError):
            os.remove(self.header)
        shutil.rmtree(self.work, ignore_errors=True)
