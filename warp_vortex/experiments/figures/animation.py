"""Animations of a stored run: the spheres on the ring, frame by frame, in the lab or the co-rotating frame.

:func:`animation` gives a ``matplotlib.animation.FuncAnimation`` for a notebook; :func:`save_animation` writes
it as GIF (Pillow) or MP4 (ffmpeg, where it is on PATH).
"""

from __future__ import annotations

import pathlib

import numpy as np

from .common import (
    DEFAULT_DPI,
    PlotError,
    check_dpi,
    check_figure_output,
    check_size,
    choose_run,
    corotating_angle,
    draw_ring,
    load_run,
    new_figure,
    opened,
    ring_angles,
    rotate,
    style_context,
)
from .generic import FRAMES

MOVIE_FORMATS = {".gif": "pillow", ".mp4": "ffmpeg"}
"""Animation file suffix -> matplotlib writer."""
MAX_FRAMES = 400
"""Frames of an animation unless ``max_frames`` says otherwise."""


def animation(results, point: int | None = None, ensemble: int | None = None, frame: str = "lab", every: int = 1,
              max_frames: int | None = MAX_FRAMES, fps: int = 20, start: float | None = None,
              stop: float | None = None, width: int = 640, height: int = 640, dpi: int = DEFAULT_DPI,
              style: str | None = None):
    """Animate the spheres of one stored run on the ring.

    Every ``every``-th stored frame in ``[start, stop]`` is drawn, at most ``max_frames`` of them (spread evenly
    over the run); in the co-rotating frame frame ``k`` is turned by ``pi/2 - Phi(tau_0) - <Omega> (tau_k -
    tau_0)`` (``Phi``: the mean angle; ``<Omega>``: its least-squares slope over the frames drawn).

    Parameters
    ----------
    results : str, os.PathLike or Results
        A results file with trajectories (a sweep, ``run -o``, ``cycle -o``) or an open one; the frames are
        read into memory, so the file may be closed afterwards.
    point : int or None, default None
        The point (None: the first finished one).
    ensemble : int or None, default None
        The ensemble (None: the first periodic, else the first that did not fail).
    frame : {"lab", "corotating"}, default "lab"
        The frame of reference.
    every : int, default 1
        Draw every ``every``-th stored frame, ``>= 1``.
    max_frames : int or None, default MAX_FRAMES
        At most this many frames (None: all).
    fps : int, default 20
        Frames per second of the animation's interval.
    start : float or None, default None
        First reduced time (None: the first frame).
    stop : float or None, default None
        Last reduced time (None: the last frame).
    width : int, default 640
        Pixels at ``dpi``.
    height : int, default 640
        Pixels at ``dpi``.
    dpi : int, default DEFAULT_DPI
        Dots per inch.
    style : {None, "paper", "talk"}, default None
        A preset of :data:`~warp_vortex.experiments.figures.STYLES`.

    Returns
    -------
    matplotlib.animation.FuncAnimation
        The animation; besides matplotlib's attributes it carries ``figure`` (the Figure), ``frame_times``
        (tau of each frame), ``frame_angles`` (the turn of each, radians), ``spheres`` (the circles) and
        ``show(k)``, which draws frame ``k`` (returns the changed artists).
    """
    from matplotlib.animation import FuncAnimation

    if frame not in FRAMES:
        raise PlotError(f"frame {frame!r} is unknown; allowed: {', '.join(FRAMES)}")
    if isinstance(every, bool) or not isinstance(every, int) or every < 1:
        raise PlotError(f"every = {every!r} is invalid: an integer >= 1")
    if max_frames is not None and (isinstance(max_frames, bool) or not isinstance(max_frames, int) or max_frames < 1):
        raise PlotError(f"max_frames = {max_frames!r} is invalid: an integer >= 1 (or None)")
    if isinstance(fps, bool) or not isinstance(fps, int) or fps < 1:
        raise PlotError(f"fps = {fps!r} is invalid: an integer >= 1")
    check_size(width, height)
    check_dpi(dpi)
    with opened(results) as res:
        i, scene, g, e = choose_run(res, point, ensemble, "animation")
        t, pos = load_run(g, e, start, stop)
        path = res.path
    idx = np.arange(0, len(t), every)
    if max_frames is not None and len(idx) > max_frames:
        idx = idx[np.unique(np.linspace(0, len(idx) - 1, max_frames).round().astype(int))]
    if frame == "corotating":
        turn = corotating_angle(t[idx], ring_angles(pos)[idx])   # unwrapped over every stored frame
    else:
        turn = np.zeros(len(idx))
    x, y = rotate(pos[idx], turn)
    with style_context(style):
        fig = new_figure(width, height, dpi)
        ax = fig.add_subplot(1, 1, 1)
        spheres = draw_ring(ax, scene, (x[0], y[0]), labels=False)
        labels = [ax.text(x[0, j], y[0, j], str(j), ha="center", va="center", fontsize=6, color="w")
                  for j in range(scene.n)] if scene.n <= 12 else []
        clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, ha="left", va="top", fontsize=10)
        ax.set_xlabel("x / a")
        ax.set_ylabel("y / a")
        where = "co-rotating frame" if frame == "corotating" else "lab frame"
        ax.set_title(f"N = {scene.n}, R/a = {scene.radius:g}, K = {scene.stiffness:g} ({pathlib.Path(path).name}, "
                     f"point {i}, ensemble {e}), {where}", fontsize=9)

    def show(k):
        for j, c in enumerate(spheres):
            c.set_center((float(x[k, j]), float(y[k, j])))
        for j, lb in enumerate(labels):
            lb.set_position((float(x[k, j]), float(y[k, j])))
        clock.set_text(f"$\\tau$ = {t[idx[k]]:.2f}")
        return [*spheres, *labels, clock]

    show(0)
    anim = FuncAnimation(fig, show, frames=len(idx), interval=1000.0 / fps, blit=False, repeat=True,
                         cache_frame_data=False)
    anim.figure = fig
    anim.frame_times = t[idx]
    anim.frame_angles = turn
    anim.spheres = spheres
    anim.show = show
    anim.fps = fps
    return anim


def check_movie_output(path) -> tuple[pathlib.Path, str]:
    """(path, writer name) of an animation file: GIF or MP4 from the suffix; MP4 only where ffmpeg is found."""
    from matplotlib.animation import writers

    p, writer = check_figure_output(path, MOVIE_FORMATS)
    if writer == "ffmpeg" and not writers.is_available("ffmpeg"):
        raise PlotError(f"output {path}: writing MP4 needs ffmpeg, which is not on PATH; install it or write a "
                        ".gif (Pillow) instead")
    if writer == "pillow" and not writers.is_available("pillow"):
        raise PlotError(f"output {path}: writing GIF needs Pillow, which is not installed")
    return p, writer


def save_animation(results, output, point: int | None = None, ensemble: int | None = None, frame: str = "lab",
                   every: int = 1, max_frames: int | None = MAX_FRAMES, fps: int = 20, start: float | None = None,
                   stop: float | None = None, width: int = 640, height: int = 640, dpi: int = DEFAULT_DPI,
                   style: str | None = None):
    """Write the animation of one stored run (:func:`animation`) as a GIF (Pillow) or an MP4 (ffmpeg).

    The output is checked (suffix, folder, writer) before anything is read.

    Parameters
    ----------
    results : str, os.PathLike or Results
        A results file with trajectories or an open one.
    output : str or os.PathLike
        The file to write: ``.gif`` (Pillow) or ``.mp4`` (ffmpeg on PATH).
    point : int or None, default None
        The point (None: the first finished one).
    ensemble : int or None, default None
        The ensemble (None: the first periodic, else the first that did not fail).
    frame : {"lab", "corotating"}, default "lab"
        The frame of reference.
    every : int, default 1
        Draw every ``every``-th stored frame.
    max_frames : int or None, default MAX_FRAMES
        At most this many frames (None: all).
    fps : int, default 20
        Frames per second.
    start : float or None, default None
        First reduced time (None: the first frame).
    stop : float or None, default None
        Last reduced time (None: the last frame).
    width : int, default 640
        Pixels at ``dpi``.
    height : int, default 640
        Pixels at ``dpi``.
    dpi : int, default DEFAULT_DPI
        Dots per inch.
    style : {None, "paper", "talk"}, default None
        A preset of :data:`~warp_vortex.experiments.figures.STYLES`.

    Returns
    -------
    matplotlib.animation.FuncAnimation
        The animation written.
    """
    from matplotlib.animation import FFMpegWriter, PillowWriter

    out, writer = check_movie_output(output)
    anim = animation(results, point, ensemble, frame, every, max_frames, fps, start, stop, width, height, dpi, style)
    w = PillowWriter(fps=fps) if writer == "pillow" else FFMpegWriter(fps=fps)
    anim.save(str(out), writer=w, dpi=dpi)
    return anim


__all__ = ["MAX_FRAMES", "MOVIE_FORMATS", "animation", "check_movie_output", "save_animation"]
