"""Attributes of the files the package writes: datasets annotated with units and a description, and
attribute values read back as plain Python."""

from __future__ import annotations

import numpy as np

REDUCED_UNITS: dict[str, str] = {
    "a": "a (sphere radius)",
    "tau": "1/Omega_1 (reduced time tau = Omega_1 t)",
    "Omega_1": "Omega_1 = 1/R (angular velocity of a lone sphere)",
    "mu_t F": "mu_t F (speed of a lone sphere under the force F)",
    "F_phi / R": "F_phi / R (reduced trap stiffness)",
    "F_phi a": "F_phi a (the driving force times the sphere radius)",
}
"""The package's scaled units: not UDUNITS units, so a dataset in one of them is stored with ``units = "1"``,
the scale's short name in ``reduced_units`` and its meaning at the end of ``description``."""


def annotate(ds, units: str | None, description: str, **attrs):
    """Set ``units``, ``description`` and ``attrs`` on the dataset or group ``ds`` (CF conventions); returns ``ds``.

    ``units`` is a UDUNITS string (``"1"``, ``"rad"``, ``"s"``), a scaled unit of :data:`REDUCED_UNITS` (stored
    as ``units = "1"``, ``reduced_units`` = its short name, and named in the description), ``"none"`` (a label:
    no ``units`` for strings, ``"1"`` for numbers) or None (no ``units``: flags, codes).
    """
    if units in REDUCED_UNITS:
        ds.attrs["units"] = "1"
        ds.attrs["reduced_units"] = units
        description = f"{description}; in units of {REDUCED_UNITS[units]}"
    elif units == "radians":
        ds.attrs["units"] = "rad"
    elif units == "none":
        if getattr(ds, "dtype", np.dtype("S1")).kind not in "SUO":
            ds.attrs["units"] = "1"
    elif units is not None:
        ds.attrs["units"] = units
    ds.attrs["description"] = description
    for key, value in attrs.items():
        ds.attrs[key] = value
    return ds


def reduced_units(ds) -> str:
    """The units of a stored dataset in the package's terms: ``reduced_units`` where set (``"a"``, ``"tau"``,
    ``"Omega_1"``), else ``units`` (layout_version 1 files store those there), else ``"none"`` (a label)."""
    for key in ("reduced_units", "units"):
        if key in ds.attrs:
            return plain(ds.attrs[key])
    return "none"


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
