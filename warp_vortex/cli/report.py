"""What a command reports: lines of text as it goes, or (``--json``) one JSON object at the end with every
number the text shows."""

from __future__ import annotations

import json
import math
import sys
from typing import Any

import numpy as np


def plain(value: Any) -> Any:
    """``value`` as JSON can hold it: NumPy scalars and arrays as numbers and lists, NaN and inf as null,
    complex numbers as ``[real, imag]``."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (complex, np.complexfloating)):
        return [plain(value.real), plain(value.imag)]
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.str_):
        return str(value)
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
            print(json.dumps(plain(self.data), allow_nan=False))
