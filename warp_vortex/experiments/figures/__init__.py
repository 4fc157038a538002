"""Figures and animations from results files: the paper's figures and generic figures of any stored run.

Every results file the package writes can be drawn: a sweep's (``warp-vortex sweep``, the sweep files
``sweeps/fig_*.toml``), and the one-point files of ``warp-vortex run -o`` and ``warp-vortex cycle -o``::

    from warp_vortex.experiments.figures import plot, angles_figure
    plot("cycle.h5", "angles", "angles.pdf")          # format from the suffix: .png, .pdf, .svg
    fig = angles_figure("cycle.h5", ensemble=0)        # a matplotlib Figure, e.g. for a notebook

or on the command line (:mod:`warp_vortex.cli.experiment_commands`)::

    warp-vortex plot OUT.h5 --figure NAME -o FIG.png|pdf|svg [--point P --ensemble E --style talk|paper]
    warp-vortex animate OUT.h5 -o ring.gif|mp4 [--frame lab|corotating]

Modules: :mod:`.paper` (the paper's figures, named by their LaTeX labels; figure 2, the regular clusters, and
figure 5, the drafting mechanism), :mod:`.generic` (angles, gaps, spectrum and ring snapshots of any run),
:mod:`.animation` (GIF / MP4), :mod:`.common` (formats, sizes, styles, choosing a run).  Units as everywhere in
the package: lengths in ``a``, reduced time ``tau = Omega_1 t``, frequencies in ``Omega_1``.  matplotlib is
imported only inside the functions, and only its Agg canvas is used (no pyplot, no global state).
"""

from __future__ import annotations

import os

from .animation import MAX_FRAMES, MOVIE_FORMATS, animation, check_movie_output, save_animation
from .common import (
    DEFAULT_DPI,
    FORMATS,
    MAX_PIXELS,
    MAX_SIDE,
    STYLES,
    PlotError,
    check_figure_output,
    check_size,
    check_style,
    render,
)
from .generic import (
    COMPUTED_SPECTRUM,
    FRAMES,
    GENERIC_FIGURES,
    GENERIC_OPTIONS,
    angles_figure,
    gaps_figure,
    neighbour_gaps,
    snapshots_figure,
    spectrum_figure,
)
from .paper import (
    CLUSTER_SIZES,
    DEFAULT_SIZES,
    PAPER_FIGURES,
    PAPER_OPTIONS,
    clusters_figure,
    drafting_figure,
    mode_theory,
    paper_mode_counts,
    velocity_table,
)

SELECT = {"point", "ensemble", "start", "stop"}


def _spectrum(res, fig, point=None, ensemble=None, start=None, stop=None):
    """The stored spectra (fig. 6) where the file holds them and no run is chosen; else computed from a run."""
    stored = [i for i in res.points() if "spectrum" in res.group(i)]
    if stored and point is None and ensemble is None and start is None and stop is None:
        return PAPER_FIGURES["spectrum"][0](res, fig)
    return COMPUTED_SPECTRUM(res, fig, point=point, ensemble=ensemble, start=start, stop=stop)


FIGURES = {**{k: v for k, v in PAPER_FIGURES.items() if k != "spectrum"},
           "spectrum": (_spectrum, "Fourier spectrum a(omega), b(omega) of phi - <Omega> tau (Fig. 6; stored, else "
                                   "computed from the trajectory of any run)"),
           **GENERIC_FIGURES}
"""Figure name -> (builder, description): the paper's and the generic ones."""

OPTIONS = {**PAPER_OPTIONS, "spectrum": SELECT, **GENERIC_OPTIONS}
"""Figure name -> the options it takes (``point``, ``ensemble``, ``start``, ``stop``, ``count``, ``frame``, ...)."""

NO_FILE = {"clusters"}
"""Figures drawn without a results file."""

DEFAULT_SIZES = {**DEFAULT_SIZES, "spectrum": (1100, 800), "angles": (1100, 700), "gaps": (1100, 700),
                 "snapshots": (1500, None)}    # snapshots: 330 px per row of six


def _check_name(figure: str) -> None:
    if figure not in FIGURES:
        raise PlotError(f"unknown figure {figure!r}; allowed: {', '.join(FIGURES)}")


def _options(figure: str, options: dict) -> dict:
    given = {k: v for k, v in options.items() if v is not None}
    extra = sorted(set(given) - OPTIONS.get(figure, set()))
    if extra:
        takes = ", ".join(sorted(OPTIONS.get(figure, ()))) or "none (it draws every point of the file)"
        raise PlotError(f"figure {figure!r} takes no option {', '.join(extra)}; its options: {takes}")
    return given


def _sizer(figure: str, width, height, options: dict):
    def size(res):
        w, h = DEFAULT_SIZES[figure]
        if figure == "four-spheres" and h is None:
            h = 300 * max(1, len(res.points())) + 60
        if figure == "snapshots" and h is None:
            h = 330 * -(-int(options.get("count", 6)) // 6)
        return int(width or w), int(height or h)
    return size


def make_figure(results_path: str | os.PathLike | None, figure: str, width: int | None = None,
                height: int | None = None, dpi: int = DEFAULT_DPI, style: str | None = None, **options):
    """Draw a named figure from a results file into a matplotlib figure.

    Raises :class:`PlotError` for an unknown name, an option the figure does not take, a size beyond
    :data:`MAX_SIDE` / :data:`MAX_PIXELS`, or a file that lacks what the figure needs.

    Parameters
    ----------
    results_path : str, os.PathLike or None
        A results file (a sweep's, ``run -o``, ``cycle -o``); None only for a figure of :data:`NO_FILE`.
    figure : str
        A name of :data:`FIGURES`.
    width : int or None, default None
        Pixels at ``dpi`` (None: :data:`DEFAULT_SIZES`).
    height : int or None, default None
        Pixels at ``dpi`` (None: :data:`DEFAULT_SIZES`).
    dpi : int, default DEFAULT_DPI
        Dots per inch, ``>= 1``.
    style : {None, "paper", "talk"}, default None
        A preset of :data:`STYLES` (font sizes, line widths) with short titles.
    **options
        What the figure takes (:data:`OPTIONS`): ``point``, ``ensemble``, ``start``, ``stop`` (tau),
        ``count``, ``frame`` (``"lab"`` or ``"corotating"``); None values are left out.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (with a ``pixel_size`` attribute, ``(width, height)``).
    """
    _check_name(figure)
    check_style(style)
    given = _options(figure, options)
    if results_path is None and figure not in NO_FILE:
        raise PlotError(f"figure {figure!r} needs a results file")
    return render(FIGURES[figure][0], results_path, _sizer(figure, width, height, given), dpi, style, **given)


def plot(results_path: str | os.PathLike | None, figure: str, output: str | os.PathLike, width: int | None = None,
         height: int | None = None, dpi: int = DEFAULT_DPI, style: str | None = None, **options):
    """Draw a named figure from a results file into a PNG, PDF or SVG file (the format from the suffix).

    A PNG is exactly ``width x height`` pixels.  The output, the size and the style are checked before the
    results file is read.

    Parameters
    ----------
    results_path : str, os.PathLike or None
        A results file (a sweep's, ``run -o``, ``cycle -o``); None only for a figure of :data:`NO_FILE`.
    figure : str
        A name of :data:`FIGURES`.
    output : str or os.PathLike
        The file to write, ending in ``.png``, ``.pdf`` or ``.svg`` (its folder must exist).
    width : int or None, default None
        Pixels (None: per figure, :data:`DEFAULT_SIZES`).
    height : int or None, default None
        Pixels (None: per figure, :data:`DEFAULT_SIZES`).
    dpi : int, default DEFAULT_DPI
        Dots per inch, ``>= 1``.
    style : {None, "paper", "talk"}, default None
        A preset of :data:`STYLES` with short titles.
    **options
        What the figure takes (:data:`OPTIONS`), as for :func:`make_figure`.

    Returns
    -------
    matplotlib.figure.Figure
        The figure drawn (its axes can be inspected).
    """
    out, fmt = check_figure_output(output)
    _check_name(figure)
    check_style(style)
    if width is not None and height is not None:
        check_size(width, height)
    fig = make_figure(results_path, figure, width, height, dpi, style, **options)
    fig.savefig(out, dpi=dpi, format=fmt)
    return fig


__all__ = ["CLUSTER_SIZES", "DEFAULT_DPI", "DEFAULT_SIZES", "FIGURES", "FORMATS", "FRAMES", "MAX_FRAMES",
           "MAX_PIXELS", "MAX_SIDE", "MOVIE_FORMATS", "NO_FILE", "OPTIONS", "STYLES", "PlotError", "angles_figure",
           "animation", "check_movie_output", "clusters_figure", "drafting_figure", "gaps_figure", "make_figure",
           "mode_theory", "neighbour_gaps", "paper_mode_counts", "plot", "save_animation", "snapshots_figure",
           "spectrum_figure", "velocity_table"]
