"""Argument types of the command line that name the flag's rule when a value breaks it."""

import argparse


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
