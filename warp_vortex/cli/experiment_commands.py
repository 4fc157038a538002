"""The commands of the experiments: ``plot`` (a figure of the paper from a results file) and ``study`` (a
study file into HDF5 and a figure)."""

from __future__ import annotations

import argparse
import sys

from ..checks import at_least
from ..experiments.figures import DEFAULT_DPI, FIGURES, PlotError, plot
from ..experiments.studies import run_study


def _parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
        if w < 1 or h < 1:
            raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size {text!r}: expected WIDTHxHEIGHT in pixels, e.g. 1200x800") from None
    return w, h


def _plot_command(args) -> int:
    w, h = args.size if args.size else (None, None)
    try:
        plot(args.file, args.figure, args.output, width=w, height=h, dpi=args.dpi)
    except PlotError as err:
        print(f"warp-vortex: error: {err}", file=sys.stderr)
        return 2
    print(f"wrote {args.output} ({args.figure} from {args.file})")
    return 0


def add_plot(subparsers) -> None:
    """Add ``plot OUT.h5 --figure NAME -o FIG.png`` to ``subparsers`` (``ArgumentParser.add_subparsers()``)."""
    lines = "; ".join(f"{k}: {v[1]}" for k, v in FIGURES.items())
    p = subparsers.add_parser(
        "plot", help="draw a figure of the paper from a sweep results file",
        description=f"Draw a named figure from an HDF5 file written by `sweep` (sweeps/fig_*.toml make the "
                    f"inputs). Figures: {lines}.")
    p.add_argument("file", metavar="OUT.h5", help="results file written by `sweep`")
    p.add_argument("--figure", required=True, metavar="NAME",
                   help=f"one of: {', '.join(FIGURES)}")
    p.add_argument("-o", "--output", required=True, metavar="FIG.png", help="PNG file to write")
    p.add_argument("--size", type=_parse_size, default=None, metavar="WxH",
                   help="image size in pixels (default per figure)")
    p.add_argument("--dpi", type=at_least(1), default=DEFAULT_DPI, help=f"dots per inch (default {DEFAULT_DPI})")
    p.set_defaults(func=_plot_command)


def add_study(subparsers) -> None:
    """Add ``study FILE.toml -o OUT.h5 [--png FIG.png]`` to ``subparsers``."""
    p = subparsers.add_parser("study", help="run a study file (stability map, speed-accuracy, model accuracy)",
                              description="Run a study TOML file (sweeps/stability_map.toml, speed_accuracy.toml, "
                                          "model_steps.toml, model_accuracy.toml): HDF5 results and a figure.")
    p.add_argument("file", help="study TOML file")
    p.add_argument("-o", "--output", required=True,
                   help="HDF5 output file, written at the end; finished cases are kept in OUTPUT.unfinished "
                        "meanwhile, and the same command resumes from them; on a finished output of the same "
                        "study it computes nothing and writes the file and the figure again")
    p.add_argument("--png", default=None, help="write the figure here")
    p.add_argument("--add-costs", default=None, metavar="H5",
                   help="model_accuracy only: add the per-device costs of this earlier result "
                        "(e.g. from a GPU machine)")
    p.set_defaults(func=lambda args: (run_study(args.file, args.output, args.png, add_costs=args.add_costs), 0)[1])
