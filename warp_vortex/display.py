"""Short text forms of result objects, for notebooks and logs: arrays by shape and type, not by value."""

from __future__ import annotations

import dataclasses

import numpy as np

SHOWN = 6
"""Arrays of at most this many values are shown in full."""


def short(value) -> str:
    """``value`` as a short text: a small array in full, a larger one as ``<float64 (2, 3)>``."""
    if isinstance(value, np.ndarray):
        if value.size <= SHOWN:
            return np.array2string(value, precision=6, separator=", ", max_line_width=200)
        return f"<{value.dtype} {tuple(value.shape)}>"
    if isinstance(value, np.generic):
        return repr(value.item())
    if isinstance(value, dict) and len(value) > SHOWN:
        return f"<dict of {len(value)}>"
    return repr(value)


def compact_repr(obj) -> str:
    """Render a dataclass as ``Name(field=value, ...)``, its arrays by :func:`short` (a ``__repr__`` for results).

    Parameters
    ----------
    obj : dataclass instance
        The result to render; fields with ``repr=False`` are left out.

    Returns
    -------
    str
        One line.

    Examples
    --------
    >>> import dataclasses
    >>> import numpy as np
    >>> from warp_vortex.display import compact_repr
    >>> @dataclasses.dataclass
    ... class Fit:
    ...     rate: np.ndarray
    ...     residual: float
    ...     __repr__ = compact_repr
    >>> Fit(np.zeros((100, 3)), 0.5)
    Fit(rate=<float64 (100, 3)>, residual=0.5)
    """
    parts = [f"{f.name}={short(getattr(obj, f.name))}" for f in dataclasses.fields(obj) if f.repr]
    return f"{type(obj).__name__}({', '.join(parts)})"
