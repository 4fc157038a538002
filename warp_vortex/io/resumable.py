"""Resuming unfinished output: nothing finished is lost when a run stops half-way, and a run of the same
work goes on from what is kept.

Every output of the package follows one rule:

* a file is replaced only by a whole new one (:func:`~.durable.written_beside`), so a reader never sees half
  a file and a failed write leaves the previous one;
* one process at a time writes an output (:func:`~.durable.exclusive`);
* the units of work that are finished are kept as they finish, under the identity of the work (its sweep or
  study text, its run options): the points of a sweep (:mod:`warp_vortex.io.sweep_store`), the cases of a
  study (:class:`Cases`, in ``OUTPUT.unfinished``), the run so far of a checkpointed trajectory
  (:mod:`warp_vortex.io.checkpoints`);
* a run of the same identity goes on from them, a run of another identity is refused, and where other code
  (:func:`warp_vortex.provenance.source_provenance`) kept them, the resumed run warns (:func:`other_code`).
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Callable, Mapping
from typing import Any

from ..provenance import source_provenance
from .attributes import plain
from .durable import written_h5


def _read_cases(path: str) -> tuple[dict, dict]:
    """(attributes, cases) of the study file or unfinished file ``path``; a ValueError naming it if unreadable."""
    import h5py

    try:
        with h5py.File(path, "r", locking=False) as f:
            return dict(f.attrs), {k: json.loads(v) for k, v in f["cases"].attrs.items()} if "cases" in f else {}
    except (OSError, ValueError) as err:
        raise ValueError(f"{path} cannot be read ({err}): remove it to compute its cases again") from None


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
        if not os.path.exists(self.path):
            self._finished(output, progress)
            return
        attrs, self.done = _read_cases(self.path)
        if attrs.get("study_text") != text:
            raise ValueError(f"{self.path} holds the unfinished cases of a different study text; remove it "
                             "or choose another output")
        changed = other_code(attrs)
        if changed:
            warnings.warn(f"resuming {self.path}: its {len(self.done)} cases were computed by other code "
                          f"({'; '.join(changed)}); remove it to compute every case with this one", stacklevel=3)
        if progress:
            progress(f"resuming {self.path}: {len(self.done)} cases already computed")

    def _finished(self, output: str, progress) -> None:
        """Take the cases of a complete ``output`` of the same study text (none where it is another's)."""
        if not os.path.exists(output):
            return
        attrs, done = _read_cases(output)
        if attrs.get("study_text") != self.text or not attrs.get("complete", False) or not done:
            return
        self.done = done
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
            value = json.loads(json.dumps(plain(compute())))
            if self.path is not None:
                self._store({**self.done, key: value})
            self.done[key] = value
        return self.done[key]

    def _store(self, cases: dict) -> None:
        """Replace the unfinished file by one of ``cases`` (whole, so a failed write loses no earlier case)."""
        from ..provenance import provenance

        with written_h5(self.path) as f:
            f.attrs.update({"study": self.kind, "study_text": self.text, "complete": False, **provenance(),
                            "unfinished": "the attributes of /cases are the finished cases (JSON each); run "
                                          "the same study file again with the same output to compute the rest"})
            f.create_group("cases").attrs.update({k: json.dumps(v) for k, v in cases.items()})

    def finish(self) -> None:
        """Remove the unfinished file (the final output has been written)."""
        if self.path is not None and os.path.exists(self.path):
            os.remove(self.path)
