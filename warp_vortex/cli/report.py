"""What a command reports: lines of text as it goes, or (``--json``) one JSON object at the end with every
number the text shows."""

from __future__ import annotations

import json
import math
import sys
from typing import Any

from ..io.attributes import plain


def jsonable(value: Any) -> Any:
    """``value`` as JSON can hold it: :func:`~warp_vortex.io.attributes.plain` (NumPy scalars and arrays as
    numbers and lists), then NaN and inf as null and complex numbers as ``[real, imag]``."""
    return _finite(plain(value))


def _finite(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_finite(v) for v in value]
    if isinstance(value, complex):
        return [_finite(value.real), _finite(value.imag)]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


class Report:
    """A command's output: :meth:`line` prints text (not with ``as_json``), :meth:`add` keeps numbers for the
    JSON object that :meth:`finish` prints (only with ``as_json``)."""

    def __init__(self, command: str, as_json: bool = False):
        self.as_json = as_json
        self.data: dict[str, Any] = {"command": command}

    def line(self, text: str = "") -> None:
        """Print ``text`` (text mode) or nothing (JSON mode)."""
        if not self.as_json:
            print(text)

    def note(self, text: str) -> None:
        """Tell the user something that is no result: stdout in text mode, stderr in JSON mode."""
        print(text, file=sys.stderr if self.as_json else sys.stdout)

    def add(self, **values: Any) -> None:
        """Keep ``values`` (names to numbers, arrays, dicts) for the JSON object."""
        self.data.update(values)

    def finish(self) -> None:
        """Print the JSON object (JSON mode)."""
        if self.as_json:
            print(json.dumps(jsonable(self.data), allow_nan=False))
