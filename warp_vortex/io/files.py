"""The commands' input and output files, checked before any computing; the errors name the option and the
path."""

import pathlib


def check_input(path, what: str, error=ValueError) -> pathlib.Path:
    """``path`` as a Path; ``error`` if it is not an existing file (``what``: how the user named it)."""
    p = pathlib.Path(path)
    if not p.is_file():
        raise error(f"{what} {path} does not exist")
    return p


def check_output(path, what: str, suffix: str | None = None, error=ValueError) -> pathlib.Path:
    """``path`` as a Path; ``error`` if its directory does not exist or (with ``suffix``, e.g. ``".png"``)
    its name does not end in ``suffix``."""
    p = pathlib.Path(path)
    if suffix is not None and p.suffix.lower() != suffix:
        raise error(f"{what} {path} is invalid: figures are written as {suffix[1:].upper()}, the name must end "
                    f"in {suffix}")
    if not p.parent.is_dir():
        raise error(f"{what} {path} is invalid: its directory {p.parent} does not exist")
    return p
