"""The commands of the experiments: ``plot`` (a figure from a results file), ``animate`` (the spheres on the ring
as a GIF or MP4) and ``study`` (a study file into HDF5 and a figure)."""

from __future__ import annotations

import argparse
import sys

from ..checks import at_least
from ..experiments.figures import (
    DEFAULT_DPI,
    FIGURES,
    FRAMES,
    MAX_FRAMES,
    MAX_PIXELS,
    MAX_SIDE,
    NO_FILE,
    STYLES,
    PlotError,
    check_size,
    plot,
    save_animation,
)
from ..experiments.studies import run_study


def _parse_size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
        if w < 1 or h < 1:
            raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size {text!r}: expected WIDTHxHEIGHT in pixels, e.g. 1200x800") from None
    return w, h


def _checked_size(text: str) -> tuple[int, int]:
    w, h = _parse_size(text)
    try:
        check_size(w, h)
    except PlotError as err:
        raise argparse.ArgumentTypeError(f"--size {text!r}: {err}") from None
    return w, h


def _fail(err) -> int:
    print(f"warp-vortex: error: {err}", file=sys.stderr)
    return 2


def _plot_command(args) -> int:
    w, h = args.size if args.size else (None, None)
    options = {"point": args.point, "ensemble": args.ensemble, "start": args.start, "stop": args.stop,
               "count": args.count, "frame": args.frame}
    try:
        plot(args.file, args.figure, args.output, width=w, height=h, dpi=args.dpi, style=args.style, **options)
    except PlotError as err:
        return _fail(err)
    source = f" from {args.file}" if args.file else ""
    print(f"wrote {args.output} ({args.figure}{source})")
    return 0


def _selection(p) -> None:
    p.add_argument("--point", type=at_least(0), default=None, help="point of the file (default: the first finished)")
    p.add_argument("--ensemble", type=at_least(0), default=None,
                   help="ensemble of the point (default: the first periodic, else the first that did not fail)")
    p.add_argument("--start", type=float, default=None, metavar="TAU", help="first reduced time shown")
    p.add_argument("--stop", type=float, default=None, metavar="TAU", help="last reduced time shown")


def _looks(p) -> None:
    p.add_argument("--size", type=_checked_size, default=None, metavar="WxH",
                   help=f"image size in pixels, at most {MAX_SIDE} a side and {MAX_PIXELS // 1_000_000} Mpx "
                        "(default per figure)")
    p.add_argument("--dpi", type=at_least(1), default=DEFAULT_DPI, help=f"dots per inch (default {DEFAULT_DPI})")
    p.add_argument("--style", choices=list(STYLES), default=None,
                   help="preset of font sizes and line widths, with short titles (default: none)")


def add_plot(subparsers) -> None:
    """Add ``plot OUT.h5 --figure NAME -o FIG.png|pdf|svg`` to ``subparsers`` (``ArgumentParser.add_subparsers()``)."""
    lines = "; ".join(f"{k}: {v[1]}" for k, v in FIGURES.items())
    p = subparsers.add_parser(
        "plot", help="draw a figure from a results file (sweep, run -o, cycle -o)",
        description=f"Draw a named figure from an HDF5 file written by `sweep`, `run -o` or `cycle -o`; the "
                    f"format follows the suffix of -o (.png, .pdf, .svg). Figures: {lines}.")
    p.add_argument("file", metavar="OUT.h5", nargs="?", default=None,
                   help=f"results file (not needed for: {', '.join(sorted(NO_FILE))})")
    p.add_argument("--figure", required=True, metavar="NAME",
                   help=f"one of: {', '.join(FIGURES)}")
    p.add_argument("-o", "--output", required=True, metavar="FIG.png", help="PNG, PDF or SVG file to write")
    _looks(p)
    _selection(p)
    p.add_argument("--count", type=at_least(1), default=None, help="snapshots (snapshots, drafting)")
    p.add_argument("--frame", choices=list(FRAMES), default=None, help="frame of reference (snapshots)")
    p.set_defaults(func=_plot_command)


def _animate_command(args) -> int:
    w, h = args.size if args.size else (640, 640)
    try:
        anim = save_animation(args.file, args.output, point=args.point, ensemble=args.ensemble, frame=args.frame,
                              every=args.every, max_frames=args.max_frames, fps=args.fps, start=args.start,
                              stop=args.stop, width=w, height=h, dpi=args.dpi, style=args.style)
    except PlotError as err:
        return _fail(err)
    print(f"wrote {args.output} ({len(anim.frame_times)} frames, tau {anim.frame_times[0]:g} to "
          f"{anim.frame_times[-1]:g}, {args.frame} frame, from {args.file})")
    return 0


def add_animate(subparsers) -> None:
    """Add ``animate OUT.h5 -o ring.gif|mp4`` to ``subparsers`` (``ArgumentParser.add_subparsers()``)."""
    p = subparsers.add_parser(
        "animate", help="animate the spheres on the ring from a results file (GIF or MP4)",
        description="Draw the spheres of one stored run (a sweep's point, run -o, cycle -o) on the ring, frame by "
                    "frame, in the lab or the co-rotating frame; GIF with Pillow, MP4 with ffmpeg where it is on "
                    "PATH (the format follows the suffix of -o).")
    p.add_argument("file", metavar="OUT.h5", help="results file with trajectories")
    p.add_argument("-o", "--output", required=True, metavar="ring.gif", help="GIF or MP4 file to write")
    p.add_argument("--frame", choices=list(FRAMES), default="lab", help="frame of reference (default lab)")
    p.add_argument("--fps", type=at_least(1), default=20, help="frames per second (default 20)")
    p.add_argument("--every", type=at_least(1), default=1, help="draw every K-th stored frame (default 1)")
    p.add_argument("--max-frames", type=at_least(1), default=MAX_FRAMES,
                   help=f"at most this many frames, spread over the run (default {MAX_FRAMES})")
    _looks(p)
    _selection(p)
    p.set_defaults(func=_animate_command)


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
