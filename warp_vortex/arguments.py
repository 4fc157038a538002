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


def positive_real(name: str, value, rule: str = "must be a finite number > 0") -> float:
    """``value`` as a float if it is a finite real number > 0 (NumPy scalars included), else a ValueError
    naming ``name``, the value and ``rule``."""
    value = _scalar(value)
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name} = {value!r} is invalid: {rule}")
    return float(value)


def _scalar(value):
    """A 0-d NumPy array as its Python scalar; anything else as it is."""
    return value.item() if getattr(value, "ndim", None) == 0 and hasattr(value, "item") else value


def positive_integer(name: str, value, rule: str = "must be an integer >= 1") -> int:
    """``value`` as an int if it is an integer >= 1 (NumPy integers included), else a ValueError naming it."""
    value = _scalar(value)
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
        raise ValueError(f"{name} = {value!r} is invalid: {rule}")
    return int(value)
