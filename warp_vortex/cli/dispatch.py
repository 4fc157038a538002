"""Running a parsed command: errors as one line and an exit code, as every command of the CLI does."""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import warnings


def _leave(code: int) -> int:
    """``code``; but after a failed HDF5 write, end the process here with it: the HDF5 library can crash
    while it shuts down at exit after such a write (everything finished is on the disk already)."""
    from ..io import durable

    if durable.failed_writes:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


def dispatch(parser: argparse.ArgumentParser, argv=None) -> int:
    """Parse ``argv`` and run the chosen command; a ValueError becomes a one-line error and exit code 2 (an
    OSError one with code 1),
    Ctrl-C a one-line note and exit code 130 (``sweep`` keeps its finished points and says so itself);
    warnings print as one line, without the source line that raised them."""
    args = parser.parse_args(argv)
    args.command_line = shlex.join([parser.prog, *(sys.argv[1:] if argv is None else argv)])
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    saved = warnings.formatwarning
    warnings.formatwarning = lambda message, category, *_, **__: f"{parser.prog}: {category.__name__}: {message}\n"
    try:
        return args.func(args)
    except ValueError as err:
        print(f"{parser.prog}: error: {err}", file=sys.stderr)
        return _leave(2)
    except OSError as err:   # a failure of the system (a file, the disk) that no command turned into its message
        where = f"{err.filename}: " if err.filename else ""
        print(f"{parser.prog}: error: {where}{err.strerror or err}", file=sys.stderr)
        return _leave(1)
    except KeyboardInterrupt:
        print(f"\n{parser.prog}: interrupted", file=sys.stderr)
        return 130
    finally:
        warnings.formatwarning = saved
