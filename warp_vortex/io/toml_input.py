"""The TOML input files (sweep, study and bench files): parsed with the file named in any error, and
unknown keys refused with the allowed ones and the closest of them."""

import difflib
import tomllib

from .files import check_input


def load_toml(path, what: str) -> tuple[str, dict]:
    """(text, table) of the TOML file at ``path``; ValueError naming it if it is missing or does not parse."""
    try:
        text = check_input(path, what).read_text(encoding="utf-8")
    except UnicodeDecodeError as err:
        raise ValueError(f"{path} is not a UTF-8 text file (byte {err.start}: {err.reason}); TOML files are "
                         "UTF-8") from None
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
