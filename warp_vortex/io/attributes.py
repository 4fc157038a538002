"""Attributes of the files the package writes: datasets annotated with units and a description, and
attribute values read back as plain Python."""

from __future__ import annotations

import numpy as np


def annotate(ds, units: str, description: str, **attrs):
    """Set ``units``, ``description`` and ``attrs`` on the dataset or group ``ds``; returns ``ds``."""
    ds.attrs["units"] = units
    ds.attrs["description"] = description
    for key, value in attrs.items():
        ds.attrs[key] = value
    return ds


def plain(value):
    """``value`` as plain Python, for reading attributes back and for JSON: bytes decoded, NumPy arrays and
    containers as lists (dict keys as str), NumPy scalars as Python numbers."""
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    return value
