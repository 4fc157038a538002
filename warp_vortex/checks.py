"""Argument checks that name the argument and its rule when a value breaks it: argparse types of the
command line, and the checks of the public functions."""

import argparse
import math
import numbers


def at_least(minimum: int):
    """An argparse type: an integer >= ``minimum`` (argparse prefixes the flag's name to the error)."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < minimum:
            raise argparse.ArgumentTypeError(f"{text!r} is invalid: expected an integer >= {minimum}")
        return value
    return parse


def checked(name: str, value, kind, accept, rule: str):
    """``value`` if it is a ``kind`` (``numbers.Real`` or ``numbers.Integral``; NumPy scalars included, a bool
    never) that ``accept(value)`` takes, else a ValueError "``name = value`` is invalid: ``rule``"."""
    if isinstance(value, bool) or not isinstance(value, kind) or not accept(value):
        raise ValueError(f"{name} = {value!r} is invalid: {rule}")
    return value


def positive_real(name: str, value, rule: str = "must be a finite number > 0") -> float:
    """``value`` (a 0-d array unwrapped) as a float if it is a finite real number > 0, else a ValueError
    naming ``name``, the value and ``rule``."""
    return float(checked(name, _scalar(value), numbers.Real, lambda v: math.isfinite(v) and v > 0, rule))


def _scalar(value):
    """A 0-d NumPy array as its Python scalar; anything else as it is."""
    return value.item() if getattr(value, "ndim", None) == 0 and hasattr(value, "item") else value


def positive_integer(name: str, value, rule: str = "must be an integer >= 1") -> int:
    """``value`` (a 0-d array unwrapped) as an int if it is an integer >= 1, else a ValueError naming it."""
    return int(checked(name, _scalar(value), numbers.Integral, lambda v: v >= 1, rule))
