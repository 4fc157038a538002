"""What every figure shares: the error, the file formats and size limits, the styles, opening a results file and
choosing one run (point and ensemble) of it, and the geometry of the ring (angles, the co-rotating frame).

Units as everywhere in the package: lengths in ``a``, reduced time ``tau = Omega_1 t``, frequencies in
``Omega_1``.  matplotlib is imported only inside the functions.
"""

from __future__ import annotations

import contextlib
import math
import os
import pathlib

import numpy as np

TWO_PI = 2.0 * math.pi

FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg"}
"""Figure file suffix -> matplotlib format."""
MAX_SIDE = 10_000
"""Largest width or height of a figure, in pixels."""
MAX_PIXELS = 50_000_000
"""Largest width x height of a figure, in pixels."""
DEFAULT_DPI = 100

STYLES = {
    "paper": {"font.size": 8.0, "axes.titlesize": 8.0, "axes.labelsize": 8.0, "xtick.labelsize": 7.0,
              "ytick.labelsize": 7.0, "legend.fontsize": 7.0, "figure.titlesize": 9.0, "lines.linewidth": 1.0,
              "axes.linewidth": 0.6, "font.family": "serif"},
    "talk": {"font.size": 16.0, "axes.titlesize": 16.0, "axes.labelsize": 16.0, "xtick.labelsize": 14.0,
             "ytick.labelsize": 14.0, "legend.fontsize": 13.0, "figure.titlesize": 18.0, "lines.linewidth": 2.5,
             "axes.linewidth": 1.5, "lines.markersize": 8.0},
}
"""``--style`` name -> matplotlib rcParams; either style also shortens every title to its first clause."""


class PlotError(ValueError):
    """A figure that cannot be drawn from the given file (unknown name, missing analysis, ...)."""


def check_style(style: str | None) -> None:
    """Refuse a style that is not None or a key of :data:`STYLES`."""
    if style is not None and style not in STYLES:
        raise PlotError(f"style {style!r} is unknown; allowed: {', '.join(STYLES)}")


def style_context(style: str | None):
    """A context manager that applies :data:`STYLES` ``[style]`` (None: matplotlib's defaults as they are)."""
    check_style(style)
    if style is None:
        return contextlib.nullcontext()
    import matplotlib

    return matplotlib.rc_context(STYLES[style])


def short_title(text: str) -> str:
    """The first clause of a title: its first line, cut before the first ": ", "; " or " (" past 12 characters."""
    text = text.split("\n", 1)[0]
    cuts = [k for k in (text.find(s, 12) for s in (": ", "; ", " (")) if k > 0]
    return text[:min(cuts)] if cuts else text


def shorten_titles(fig) -> None:
    """Replace every axes title and the figure's (and subfigures') suptitles by :func:`short_title`."""
    for ax in fig.axes:
        for loc in ("center", "left", "right"):
            title = ax.get_title(loc)
            if title:
                ax.set_title(short_title(title), loc=loc)
    stack = [fig]
    while stack:
        f = stack.pop()
        if getattr(f, "_suptitle", None) is not None and f._suptitle.get_text():
            f._suptitle.set_text(short_title(f._suptitle.get_text()))
        stack.extend(getattr(f, "subfigs", []))


def check_size(width: int, height: int) -> None:
    """Refuse a figure beyond :data:`MAX_SIDE` pixels a side or :data:`MAX_PIXELS` in all."""
    if width > MAX_SIDE or height > MAX_SIDE or width * height > MAX_PIXELS:
        raise PlotError(f"size {width}x{height} px is too large: at most {MAX_SIDE} px a side and "
                        f"{MAX_PIXELS // 1_000_000} Mpx in all")
    if width < 1 or height < 1:
        raise PlotError(f"size {width}x{height} px is invalid: width and height must be >= 1")


def check_dpi(dpi) -> None:
    """Refuse dots per inch that are not an integer >= 1."""
    if isinstance(dpi, bool) or not (isinstance(dpi, int) and dpi >= 1):
        raise PlotError(f"dpi = {dpi!r} is invalid: dots per inch must be an integer >= 1")


def check_figure_output(path, formats=None) -> tuple[pathlib.Path, str]:
    """(path, format) of a figure file: the format from the suffix (:data:`FORMATS`), its folder existing."""
    formats = FORMATS if formats is None else formats
    p = pathlib.Path(path)
    fmt = formats.get(p.suffix.lower())
    if fmt is None:
        raise PlotError(f"output {path} is invalid: the name must end in one of {', '.join(formats)} "
                        "(the format follows the suffix)")
    if not p.parent.is_dir():
        raise PlotError(f"output {path} is invalid: its directory {p.parent} does not exist")
    return p, fmt


def new_figure(width: int, height: int, dpi: int):
    """A matplotlib Figure of ``width x height`` pixels on an Agg canvas (no pyplot, no global state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    check_size(width, height)
    check_dpi(dpi)
    fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi, layout="constrained")
    FigureCanvasAgg(fig)
    fig.pixel_size = (int(width), int(height))
    return fig


def open_file(path):
    """Open a results file for reading; a one-line :class:`PlotError` naming the file and the cause."""
    from ...io.results import open_results

    p = pathlib.Path(path)
    if not p.exists():
        raise PlotError(f"no results file {p}")
    try:
        res = open_results(p)
        res.points()
    except (OSError, ValueError, KeyError, TypeError) as err:
        cause = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise PlotError(f"{p} is not a readable warp_vortex results file ({cause})") from None
    return res


@contextlib.contextmanager
def opened(results):
    """Yield an open :class:`~warp_vortex.io.results.Results`: ``results`` itself, or the file it names (closed
    at the end)."""
    if isinstance(results, (str, os.PathLike)):
        res = open_file(results)
        try:
            yield res
        finally:
            res.close()
    else:
        yield results


def choose_run(res, point: int | None = None, ensemble: int | None = None, figure: str = ""):
    """(point index, Scene, h5py group, ensemble) of one stored run, checked.

    ``point`` None: the first finished point; ``ensemble`` None: the first periodic ensemble (a
    ``limit_cycle`` summary), else the first that did not fail, else 0.
    """
    what = f"figure {figure!r}" if figure else "the figure"
    try:
        points = res.points()
    except (KeyError, ValueError, OSError) as err:
        raise PlotError(f"{res.path} has no readable points ({err})") from None
    if not points:
        raise PlotError(f"{what} needs a finished point with a trajectory; {res.path} holds none")
    if point is None:
        point = points[0]
    if point not in points:
        raise PlotError(f"--point {point} is not a finished point of {res.path}; finished: "
                        f"{', '.join(map(str, points[:20]))}{' ...' if len(points) > 20 else ''}")
    try:
        g = res.group(point)
        scene = res.scene(point)
    except (KeyError, ValueError, TypeError) as err:
        raise PlotError(f"point {point} of {res.path} is unreadable ({err})") from None
    if "positions" not in g or "t" not in g or g["positions"].ndim != 4:
        raise PlotError(f"{what} needs trajectories; point {point} of {res.path} holds none "
                        "(no t and positions datasets)")
    frames, count = g["positions"].shape[:2]
    if frames < 2:
        raise PlotError(f"{what} needs at least 2 frames; point {point} of {res.path} holds {frames}")
    if ensemble is None:
        ensemble = 0
        lc = g["summary"]["limit_cycle"][()] if "summary" in g and "limit_cycle" in g["summary"] else None
        status = g["status"][()] if "status" in g else np.zeros(count, int)
        if lc is not None and np.any(lc):
            ensemble = int(np.argmax(lc))
        elif np.any(status == 0):
            ensemble = int(np.nonzero(status == 0)[0][0])
    if not 0 <= ensemble < count:
        raise PlotError(f"--ensemble {ensemble} is out of range: point {point} of {res.path} holds {count} "
                        f"ensembles (0..{count - 1})")
    return point, scene, g, int(ensemble)


def load_run(group, ensemble: int, start: float | None = None, stop: float | None = None):
    """(t (T,), positions (T, N, 3)) of one ensemble over the frames with start <= t <= stop."""
    t = group["t"][()]
    lo = t[0] if start is None else start
    hi = t[-1] if stop is None else stop
    m = np.nonzero((t >= lo) & (t <= hi))[0]
    if m.size < 2:
        raise PlotError(f"the window [{lo:g}, {hi:g}] tau holds {m.size} frames of the stored "
                        f"[{t[0]:g}, {t[-1]:g}]; choose --start/--stop with at least 2")
    return t[m], group["positions"][m[0]:m[-1] + 1, ensemble]


def ring_angles(positions) -> np.ndarray:
    """Unwrapped polar angles (T, N) of positions (T, N, 3): ``numpy.unwrap`` along time, the branch at the first
    frame cut in the middle of the largest gap between neighbours (as :func:`warp_vortex.angle`)."""
    from ...analysis.frames import largest_gap_middle

    pos = np.asarray(positions, dtype=np.float64)
    phi0 = np.arctan2(pos[..., 1], pos[..., 0])
    cut = largest_gap_middle(phi0[0])                    # (1,): the branch of frame 0
    first = cut + np.mod(phi0[0] - cut, TWO_PI)
    phi = np.unwrap(phi0, axis=0)
    return phi + (first - phi[0])


def mean_rotation(t, phi) -> float:
    """The least-squares slope (Omega_1) of the mean angle ``mean_i phi_i(tau)`` over the frames given."""
    return float(np.polyfit(np.asarray(t, float), np.asarray(phi, float).mean(axis=-1), 1)[0])


def rotate(positions, angle):
    """Positions (..., N, >=2) turned by ``angle`` (radians, one per leading index) about the ring's axis: x, y
    arrays of shape (..., N)."""
    ang = np.asarray(angle, dtype=np.float64)[..., None]
    c, s = np.cos(ang), np.sin(ang)
    x, y = positions[..., 0], positions[..., 1]
    return c * x - s * y, s * x + c * y


def corotating_angle(t, phi, omega: float | None = None) -> np.ndarray:
    """The angle (T,) by which the frame co-rotating at ``omega`` (None: :func:`mean_rotation`) turns the lab:
    ``pi/2 - Phi(t0) - omega (t - t0)``, so the mean angle of the first frame is at the top."""
    t = np.asarray(t, float)
    w = mean_rotation(t, phi) if omega is None else float(omega)
    return 0.5 * math.pi - float(np.mean(phi[0])) - w * (t - t[0])


def draw_ring(ax, scene, spheres_xy=None, labels: bool = True, colors=None):
    """Draw the trap circle (dotted) and spheres of radius a at ``spheres_xy`` (x, y arrays); return the circles."""
    from matplotlib.patches import Circle

    th = np.linspace(0.0, TWO_PI, 400)
    ax.plot(scene.radius * np.cos(th), scene.radius * np.sin(th), ":", color="0.5", lw=0.8)
    ax.plot([0.0], [0.0], "+", color="0.5")
    circles = []
    if spheres_xy is not None:
        x, y = spheres_xy
        shades = colors or [f"C{j % 10}" for j in range(len(x))]
        for j in range(len(x)):
            c = Circle((float(x[j]), float(y[j])), 1.0, facecolor=shades[j % len(shades)], edgecolor="k", lw=0.6)
            ax.add_patch(c)
            circles.append(c)
            if labels and len(x) <= 12:
                ax.text(float(x[j]), float(y[j]), str(j), ha="center", va="center", fontsize=6, color="w")
    lim = scene.radius + 2.0
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal", adjustable="box")
    return circles


def render(builder, results, size, dpi: int = DEFAULT_DPI, style: str | None = None, **options):
    """Build a figure: ``builder(res, fig, **options)`` on a new :func:`new_figure` of ``size`` pixels
    ``(width, height)`` (or ``size(res)``), under :func:`style_context`; ``results`` a path, an open Results or
    None (a figure that needs no file).  Returns the Figure, its titles shortened by a style."""
    check_style(style)
    check_dpi(dpi)
    with contextlib.ExitStack() as stack:
        res = None if results is None else stack.enter_context(opened(results))
        width, height = size(res) if callable(size) else size
        check_size(int(width), int(height))
        stack.enter_context(style_context(style))
        fig = new_figure(int(width), int(height), dpi)
        builder(res, fig, **options)
        if style is not None:
            shorten_titles(fig)
    fig.style = style
    return fig


__all__ = ["DEFAULT_DPI", "FORMATS", "MAX_PIXELS", "MAX_SIDE", "STYLES", "PlotError", "check_dpi",
           "check_figure_output", "check_size", "check_style", "choose_run", "corotating_angle", "draw_ring",
           "load_run", "mean_rotation", "new_figure", "open_file", "opened", "render", "ring_angles", "rotate",
           "short_title", "shorten_titles", "style_context"]
