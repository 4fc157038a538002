"""The commands' input and output files, checked before any computing; the errors name the option and the path."""

import difflib
import pathlib
import tomllib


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


def load_toml(path, what: str) -> tuple[str, dict]:
    """(text, table) of the TOML file at ``path``; ValueError naming it if it is missing or does not parse."""
    text = check_input(path, what).read_text()
    try:
        return text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{path} is not valid TOML: {err}") from None


def check_keys(table: str, given, allowed, source, error=ValueError) -> None:
    """``error`` naming the first key of ``given`` that ``allowed`` lacks (``table.key in source``), the allowed
    keys, and the closest allowed one where a misspelling is likely."""
    for key in given:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), list(allowed), n=1)
            raise error(f"{table}.{key} in {source} is unknown; allowed keys: {', '.join(allowed)}"
                        + (f" (did you mean {close[0]}?)" if close else ""))
