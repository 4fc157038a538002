"""Resuming unfinished output: nothing finished is lost when a run stops half-way, and a run of the same
work goes on from what is kept.

Every output of the package follows one rule:

* a file is replaced only by a whole new one (:func:`written_beside`), so a reader never sees half a file;
* the units of work that are finished are kept as they finish, under the identity of the work (its sweep or
  study text, its run options): points in a sweep file (each with ``complete = True``, written last), the
  cases of a study (:class:`Cases`, in ``OUTPUT.unfinished``), the run so far of a checkpointed trajectory
  (:mod:`warp_vortex.io.checkpoints`);
* a run of the same identity goes on from them, a run of another identity is refused, and where other code
  (:func:`warp_vortex.provenance.source_provenance`) kept them, the resumed run warns (:func:`other_code`).
"""

from __future__ import annotations

import contextlib
import json
import os
import warnings
from collections.abc import Callable, Iterator, Mapping
from typing import Any

from ..provenance import source_provenance
from .attributes import plain


@contextlib.contextmanager
def written_beside(path: str | os.PathLike) -> Iterator[str]:
    """Write a file beside ``path`` and move it onto ``path`` when the block ends without an error.

    A reader never sees a half-written file at ``path``; a stale ``PATH.writing`` is removed first, and
    one left by an error stays beside.

    Parameters
    ----------
    path : str or os.PathLike
        The file to replace (or create).

    Yields
    ------
    str
        ``PATH.writing``, the file to write the new content into.

    Examples
    --------
    >>> from warp_vortex.io.resumable import written_beside
    >>> with written_beside("notes.txt") as partial:
    ...     with open(partial, "w") as f:
    ...         _ = f.write("finished")
    >>> open("notes.txt").read()
    'finished'
    """
    partial = f"{path}.writing"
    if os.path.exists(partial):
        os.remove(partial)
    yield partial
    os.replace(partial, path)


def other_code(attrs: Mapping[str, Any]) -> list[str]:
    """Name what differs between the code that kept some work and the running code.

    Parameters
    ----------
    attrs : mapping
        The attributes of the kept work (its :func:`~warp_vortex.provenance.source_provenance` keys).

    Returns
    -------
    list of str
        ``"key old -> new"`` for each key of :func:`~warp_vortex.provenance.source_provenance` (code,
        versions) that differs; empty if none.
    """
    now = source_provenance()
    return [f"{k} {str(attrs.get(k, '')) or '?'} -> {str(v) or '?'}" for k, v in now.items()
            if str(attrs.get(k, "")) != str(v)]


class Cases:
    """The finished cases of a study, kept beside its output while it runs so that nothing computed is lost.

    ``case(key, compute)`` returns the value of ``compute()`` (numbers, strings, lists and dicts of them)
    after a JSON round trip, so a fresh and a resumed run hand the study the same types.  Each new value is
    written to ``/cases`` of ``OUTPUT.unfinished`` (a study file with ``complete = False``, created with the
    first case) before the next case starts; the output itself is untouched until the study ends and
    :meth:`finish` removes the unfinished file.  Running the same study text again resumes from it (with a
    warning if another revision of the code computed its cases).  The finished output keeps its cases too:
    the same study text on a complete output computes nothing and writes the same numbers (and figure)
    again.  With ``output=None`` nothing is written.

    Parameters
    ----------
    output : str or None, default None
        The study's output file; the cases are kept in ``OUTPUT.unfinished`` (None: nowhere).
    text : str, default ""
        The study text: the identity of the work (another text's unfinished file is refused).
    kind : str, default ""
        The study kind, stored with the cases.
    progress : callable or None, default None
        Called with a line of text where cases are resumed.
    """

    def __init__(self, output: str | None = None, text: str = "", kind: str = "",
                 progress: Callable[[str], Any] | None = None):
        self.path = None if output is None else f"{output}.unfinished"
        self.text, self.kind, self.done = text, kind, {}
        if self.path is None:
            return
        import h5py

        if not os.path.exists(self.path):
            self._finished(output, progress)
            return
        with h5py.File(self.path, "r") as f:
            if f.attrs.get("study_text") != text:
                raise ValueError(f"{self.path} holds the unfinished cases of a different study text; remove it "
                                 "or choose another output")
            self.done = {k: json.loads(v) for k, v in f["cases"].attrs.items()}
            changed = other_code(f.attrs)
        if changed:
            warnings.warn(f"resuming {self.path}: its {len(self.done)} cases were computed by other code "
                          f"({'; '.join(changed)}); remove it to compute every case with this one", stacklevel=3)
        if progress:
            progress(f"resuming {self.path}: {len(self.done)} cases already computed")

    def _finished(self, output: str, progress) -> None:
        """Take the cases of a complete ``output`` of the same study text (none where it is another's)."""
        import h5py

        if not os.path.exists(output):
            return
        with h5py.File(output, "r") as f:
            if f.attrs.get("study_text") != self.text or not f.attrs.get("complete", False) or "cases" not in f:
                return
            self.done = {k: json.loads(v) for k, v in f["cases"].attrs.items()}
        if progress:
            progress(f"{output} already holds this study ({len(self.done)} cases): nothing to compute, writing "
                     "it again from its cases")

    def case(self, key: str, compute: Callable[[], Any]) -> Any:
        """Return the value of the case ``key``, computing and keeping it unless it is kept already.

        Parameters
        ----------
        key : str
            The case's name, unique in the study.
        compute : callable
            ``compute()`` gives the value: numbers, strings, lists and dicts of them.

        Returns
        -------
        object
            The value after a JSON round trip (the same types fresh or resumed).
        """
        if key not in self.done:
            text = json.dumps(plain(compute()))
            if self.path is not None:
                self._store(key, text)
            self.done[key] = json.loads(text)
        return self.done[key]

    def _store(self, key: str, text: str) -> None:
        import h5py

        from ..provenance import provenance

        with h5py.File(self.path, "a") as f:
            if "cases" not in f:
                f.attrs.update({"study": self.kind, "study_text": self.text, "complete": False, **provenance(),
                                "unfinished": "the attributes of /cases are the finished cases (JSON each); run "
                                              "the same study file again with the same output to compute the rest"})
                f.create_group("cases")
            f["cases"].attrs[key] = text

    def finish(self) -> None:
        """Remove the unfinished file (the final output has been written)."""
        if self.path is not None and os.path.exists(self.path):
            os.remove(self.path)
