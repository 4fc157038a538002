"""Figures of any stored run (a sweep's point, ``run -o``, ``cycle -o``): computed from the trajectory alone.

* ``angles``: ``phi_i(tau) - <Omega> tau`` of every sphere (unwrapped), ``<Omega>`` the least-squares slope
  of the mean angle over the frames shown;
* ``gaps``: surface gaps ``r - 2a`` between neighbours along the ring against tau (log scale);
* ``spectrum``: a(omega), b(omega) of ``phi_p - <Omega> tau`` (stored, else computed);
* ``snapshots``: the spheres, to scale, on the ring at a few times, in the lab or the co-rotating frame.

Choose the run with ``point`` and ``ensemble`` (None: the first finished point, its first periodic or else
first unfailed ensemble) and the frames with ``start`` / ``stop`` (tau).
"""

from __future__ import annotations

import numpy as np

from .common import (
    DEFAULT_DPI,
    PlotError,
    choose_run,
    corotating_angle,
    draw_ring,
    load_run,
    mean_rotation,
    render,
    ring_angles,
    rotate,
)

FRAMES = ("lab", "corotating")
"""The frames of reference of snapshots and animations."""


def _label(scene, i, e) -> str:
    return (f"N = {scene.n}, R/a = {scene.radius:g}, K = {scene.stiffness:g}, {scene.mobility.upper()}; "
            f"point {i}, ensemble {e}")


# --------------------------------------------------------------------------- angles

def cycle_start(group) -> float | None:
    """Start (tau) of the limit-cycle window stored with a point's ``limit_cycle`` summary (None if there is none)."""
    if "summary" in group and "limit_cycle" in group["summary"] and "window" in group["summary"]["limit_cycle"].attrs:
        return float(group["summary"]["limit_cycle"].attrs["window"][0])
    return None


def _fig_angles(res, fig, point=None, ensemble=None, start=None, stop=None):
    i, scene, g, e = choose_run(res, point, ensemble, "angles")
    start = cycle_start(g) if start is None else start
    t, pos = load_run(g, e, start, stop)
    phi = ring_angles(pos)
    omega = mean_rotation(t, phi)
    relative = phi - omega * t[:, None]
    relative -= 2.0 * np.pi * np.round(relative.mean() / (2.0 * np.pi))   # whole turns: near 0, same picture
    ax = fig.add_subplot(1, 1, 1)
    for j in range(scene.n):
        ax.plot(t, relative[:, j], "-", lw=1.0, color=f"C{j % 10}", label=f"sphere {j}")
    ax.set_xlabel(r"reduced time $\tau = \Omega_1 t$")
    ax.set_ylabel(r"$\phi_i(\tau) - \langle\Omega\rangle\tau$ (rad, modulo whole turns)")
    ax.grid(alpha=0.3)
    if scene.n <= 12:
        ax.legend(fontsize=8, loc="best")
    ax.set_title(f"Angles relative to the mean rotation: {_label(scene, i, e)};\n"
                 f"$\\langle\\Omega\\rangle$ = {omega:.6f} $\\Omega_1$ (slope of the mean angle over "
                 f"[{t[0]:g}, {t[-1]:g}] $\\tau$)", fontsize=10)
    fig.mean_rotation = omega
    return fig


def angles_figure(results, point: int | None = None, ensemble: int | None = None, start: float | None = None,
                  stop: float | None = None, width: int = 1100, height: int = 700, dpi: int = DEFAULT_DPI,
                  style: str | None = None):
    """Draw the angles of the spheres relative to the mean rotation, ``phi_i(tau) - <Omega> tau``.

    ``phi_i`` is unwrapped in time; ``<Omega>`` is the least-squares slope of ``mean_i phi_i`` over the
    frames shown (``fig.mean_rotation``, units ``Omega_1``).

    Parameters
    ----------
    results : str, os.PathLike or Results
        A results file with trajectories (a sweep, ``run -o``, ``cycle -o``) or an open one.
    point : int or None, default None
        The point (None: the first finished one).
    ensemble : int or None, default None
        The ensemble (None: the first periodic, else the first that did not fail).
    start : float or None, default None
        First reduced time shown (None: the start of a stored limit-cycle window, as in ``cycle -o`` files,
        else the first frame).
    stop : float or None, default None
        Last reduced time shown (None: the last frame).
    width : int, default 1100
        Pixels at ``dpi``.
    height : int, default 700
        Pixels at ``dpi``.
    dpi : int, default DEFAULT_DPI
        Dots per inch.
    style : {None, "paper", "talk"}, default None
        A preset of :data:`~warp_vortex.experiments.figures.STYLES`.

    Returns
    -------
    matplotlib.figure.Figure
        One axes, a line per sphere.
    """
    return render(_fig_angles, results, (width, height), dpi, style, point=point, ensemble=ensemble, start=start,
                  stop=stop)


# --------------------------------------------------------------------------- gaps

def neighbour_gaps(positions) -> np.ndarray:
    """Surface gaps (T, G) between neighbours along the ring: ``|x_b - x_a| - 2`` (units a) for the spheres in
    order of their polar angle at each frame (G = N, the last between the last and the first; G = 1 for
    N = 2, none for N = 1)."""
    pos = np.asarray(positions, dtype=np.float64)
    n = pos.shape[-2]
    if n < 2:
        return np.zeros(pos.shape[:-2] + (0,))
    order = np.argsort(np.arctan2(pos[..., 1], pos[..., 0]), axis=-1)
    ring = np.take_along_axis(pos, order[..., None], axis=-2)
    gaps = np.linalg.norm(np.roll(ring, -1, axis=-2) - ring, axis=-1) - 2.0
    return gaps[..., :1] if n == 2 else gaps


def _fig_gaps(res, fig, point=None, ensemble=None, start=None, stop=None):
    i, scene, g, e = choose_run(res, point, ensemble, "gaps")
    if scene.n < 2:
        raise PlotError(f"figure 'gaps' needs at least 2 spheres; point {i} of {res.path} has N = 1")
    t, pos = load_run(g, e, start, stop)
    gaps = neighbour_gaps(pos)
    ax = fig.add_subplot(1, 1, 1)
    for k in range(gaps.shape[1]):
        ax.plot(t, gaps[:, k], "-", lw=1.0, color=f"C{k % 10}", label=f"gap {k}")
    ax.set_yscale("log")
    ax.set_xlabel(r"reduced time $\tau = \Omega_1 t$")
    ax.set_ylabel(r"surface gap $r_{ij} - 2a$ (a)")
    ax.grid(alpha=0.3, which="both")
    if gaps.shape[1] <= 12:
        ax.legend(fontsize=8, loc="best")
    ax.set_title(f"Gaps between neighbours along the ring (in order of the polar angle at each frame): "
                 f"{_label(scene, i, e)}; smallest {np.min(gaps):.3g} a", fontsize=10)
    return fig


def gaps_figure(results, point: int | None = None, ensemble: int | None = None, start: float | None = None,
                stop: float | None = None, width: int = 1100, height: int = 700, dpi: int = DEFAULT_DPI,
                style: str | None = None):
    """Draw the surface gaps between neighbouring spheres against time, on a log scale.

    Gap ``k`` is ``|x_b - x_a| - 2`` (units a) between the spheres ``k`` and ``k + 1`` in order of their polar
    angle at each frame (:func:`neighbour_gaps`).

    Parameters
    ----------
    results : str, os.PathLike or Results
        A results file with trajectories (a sweep, ``run -o``, ``cycle -o``) or an open one.
    point : int or None, default None
        The point (None: the first finished one).
    ensemble : int or None, default None
        The ensemble (None: the first periodic, else the first that did not fail).
    start : float or None, default None
        First reduced time shown (None: the first frame).
    stop : float or None, default None
        Last reduced time shown (None: the last frame).
    width : int, default 1100
        Pixels at ``dpi``.
    height : int, default 700
        Pixels at ``dpi``.
    dpi : int, default DEFAULT_DPI
        Dots per inch.
    style : {None, "paper", "talk"}, default None
        A preset of :data:`~warp_vortex.experiments.figures.STYLES`.

    Returns
    -------
    matplotlib.figure.Figure
        One axes, a line per gap.
    """
    return render(_fig_gaps, results, (width, height), dpi, style, point=point, ensemble=ensemble, start=start,
                  stop=stop)


# --------------------------------------------------------------------------- spectrum of any run

def _fig_run_spectrum(res, fig, point=None, ensemble=None, start=None, stop=None, particle: int = 0):
    from ...analysis import spectrum

    i, scene, g, e = choose_run(res, point, ensemble, "spectrum")
    if not 0 <= particle < scene.n:
        raise PlotError(f"particle {particle} is out of range: N = {scene.n}")
    traj = res.trajectory(i).load()
    t = traj.t
    if start is None:
        start = cycle_start(g)
        start = 0.5 * (t[0] + t[-1]) if start is None else start
    stop = float(t[-1]) if stop is None else stop
    m = (t >= start) & (t <= stop)
    if m.sum() < 8:
        raise PlotError(f"figure 'spectrum' needs at least 8 frames in [{start:g}, {stop:g}] tau; point {i} of "
                        f"{res.path} holds {int(m.sum())} there")
    omega, a, b = spectrum(traj, particle=particle, start=start, stop=stop)
    a, b = a[:, e], b[:, e]
    ws = g["summary"]["omega_star"][()] if "summary" in g and "omega_star" in g["summary"] else None
    wstar = float(ws[e]) if ws is not None else float("nan")
    amp = np.hypot(a, b)
    big = np.nonzero(amp[1:] > 1e-3 * np.nanmax(amp[1:]))[0] if amp.size > 1 and np.nanmax(amp[1:]) > 0 else []
    hi = 4.5 * wstar if np.isfinite(wstar) else float(omega[min(len(omega) - 1, (int(big[-1]) + 6) if len(big)
                                                                  else len(omega) - 1)])
    sel = omega <= hi
    axes = fig.subplots(2, 1, sharex=True)
    for ax, data, name, col in ((axes[0], a, "a", "C0"), (axes[1], b, "b", "C3")):
        ax.plot(omega[sel], data[sel], "-", color=col, lw=1.0)
        ax.axhline(0.0, color="0.3", lw=0.5)
        ax.set_ylabel(rf"${name}(\omega)$ (rad)")
        ax.grid(alpha=0.3)
        if np.isfinite(wstar):
            for h in (1, 2, 3):
                ax.axvline(h * wstar, color="0.4", ls=":", lw=1.0)
    axes[0].set_xlim(0.0, hi)
    axes[1].set_xlabel(r"$\omega / \Omega_1$ (frequency of $\phi_p - \langle\Omega\rangle\tau$)")
    mark = f", dotted: stored $\\omega^*$ = {wstar:.5f} and its harmonics" if np.isfinite(wstar) else ""
    axes[0].set_title(f"Fourier spectrum of sphere {particle} (computed from the trajectory, Hann window "
                      f"[{start:g}, {stop:g}] $\\tau$): {_label(scene, i, e)}{mark}", fontsize=10)
    return fig


def spectrum_figure(results, point: int | None = None, ensemble: int | None = None, start: float | None = None,
                    stop: float | None = None, particle: int = 0, width: int = 1100, height: int = 800,
                    dpi: int = DEFAULT_DPI, style: str | None = None):
    """Draw the Fourier spectrum of one sphere's angle relative to the mean rotation, computed from the trajectory.

    The coefficients are :func:`warp_vortex.spectrum` (Hann taper) of ``phi_particle - <Omega> tau``; a stored
    ``omega_star`` and its harmonics are marked.

    Parameters
    ----------
    results : str, os.PathLike or Results
        A results file with trajectories (a sweep, ``run -o``, ``cycle -o``) or an open one.
    point : int or None, default None
        The point (None: the first finished one).
    ensemble : int or None, default None
        The ensemble (None: the first periodic, else the first that did not fail).
    start : float or None, default None
        Start of the window in tau (None: the stored limit-cycle window's, else the middle of the run).
    stop : float or None, default None
        End of the window in tau (None: the last frame).
    particle : int, default 0
        The sphere.
    width : int, default 1100
        Pixels at ``dpi``.
    height : int, default 800
        Pixels at ``dpi``.
    dpi : int, default DEFAULT_DPI
        Dots per inch.
    style : {None, "paper", "talk"}, default None
        A preset of :data:`~warp_vortex.experiments.figures.STYLES`.

    Returns
    -------
    matplotlib.figure.Figure
        Two axes: a(omega) above, b(omega) below.
    """
    return render(_fig_run_spectrum, results, (width, height), dpi, style, point=point, ensemble=ensemble,
                  start=start, stop=stop, particle=particle)


# --------------------------------------------------------------------------- snapshots

def _fig_snapshots(res, fig, point=None, ensemble=None, start=None, stop=None, count: int = 6, frame="corotating"):
    if frame not in FRAMES:
        raise PlotError(f"frame {frame!r} is unknown; allowed: {', '.join(FRAMES)}")
    if not 1 <= count <= 48:
        raise PlotError(f"count = {count!r} is invalid: 1 to 48 snapshots")
    i, scene, g, e = choose_run(res, point, ensemble, "snapshots")
    t, pos = load_run(g, e, start, stop)
    idx = np.unique(np.linspace(0, len(t) - 1, count).round().astype(int))
    if frame == "corotating":
        phi = ring_angles(pos)
        turn = corotating_angle(t, phi)[idx]
        omega = mean_rotation(t, phi)
    else:
        turn, omega = np.zeros(len(idx)), float("nan")
    x, y = rotate(pos[idx], turn)
    columns = min(len(idx), 6)
    rows = -(-len(idx) // columns)
    axes = fig.subplots(rows, columns, squeeze=False).ravel()
    for k, ax in enumerate(axes):
        if k >= len(idx):
            ax.set_axis_off()
            continue
        draw_ring(ax, scene, (x[k], y[k]))
        ax.set_title(f"$\\tau$ = {t[idx[k]]:.4g}", fontsize=9)
        ax.set_xlabel("x / a", fontsize=8)
        ax.tick_params(labelsize=7)
        if k % columns == 0:
            ax.set_ylabel("y / a", fontsize=8)
    how = (f"co-rotating at $\\langle\\Omega\\rangle$ = {omega:.5f} $\\Omega_1$ (mean angle of the first frame at "
           "the top)") if frame == "corotating" else "lab frame"
    fig.suptitle(f"The spheres on the ring, to scale: {_label(scene, i, e)}; {how}", fontsize=11)
    fig.snapshot_times = t[idx]
    fig.frame_angles = turn
    return fig


def snapshots_figure(results, point: int | None = None, ensemble: int | None = None, start: float | None = None,
                     stop: float | None = None, count: int = 6, frame: str = "corotating", width: int = 1500,
                     height: int = 330, dpi: int = DEFAULT_DPI, style: str | None = None):
    """Draw the spheres, to scale, on the ring at a few times, in the lab or the co-rotating frame.

    The ``count`` frames are spread evenly over ``[start, stop]``; in the co-rotating frame frame ``k`` is
    turned by ``pi/2 - Phi(tau_0) - <Omega> (tau_k - tau_0)`` (``Phi``: the mean angle, ``<Omega>``: its
    least-squares slope over the frames), so the cluster's mean starts at the top.

    Parameters
    ----------
    results : str, os.PathLike or Results
        A results file with trajectories (a sweep, ``run -o``, ``cycle -o``) or an open one.
    point : int or None, default None
        The point (None: the first finished one).
    ensemble : int or None, default None
        The ensemble (None: the first periodic, else the first that did not fail).
    start : float or None, default None
        First reduced time (None: the first frame).
    stop : float or None, default None
        Last reduced time (None: the last frame).
    count : int, default 6
        Snapshots, 1 to 48 (six a row).
    frame : {"corotating", "lab"}, default "corotating"
        The frame of reference.
    width : int, default 1500
        Pixels at ``dpi``.
    height : int, default 330
        Pixels at ``dpi`` (per row of six).
    dpi : int, default DEFAULT_DPI
        Dots per inch.
    style : {None, "paper", "talk"}, default None
        A preset of :data:`~warp_vortex.experiments.figures.STYLES`.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per snapshot, the spheres as circles of radius a (``ax.patches``); ``fig.snapshot_times`` and
        ``fig.frame_angles`` (radians) say what was drawn.
    """
    rows = -(-count // 6) if count >= 1 else 1
    return render(_fig_snapshots, results, (width, height * rows), dpi, style, point=point, ensemble=ensemble,
                  start=start, stop=stop, count=count, frame=frame)


COMPUTED_SPECTRUM = _fig_run_spectrum
"""The builder of the spectrum computed from a trajectory (`spectrum` uses it where none is stored)."""

GENERIC_FIGURES = {
    "angles": (_fig_angles, "phi_i(tau) - <Omega> tau of every sphere, any run"),
    "gaps": (_fig_gaps, "surface gaps between neighbours vs tau (log scale), any run"),
    "snapshots": (_fig_snapshots, "the spheres on the ring at a few times, lab or co-rotating frame, any run"),
}
"""Figures of any stored run: name -> (builder(res, fig, **options), description)."""

GENERIC_OPTIONS = {"angles": {"point", "ensemble", "start", "stop"},
                   "gaps": {"point", "ensemble", "start", "stop"},
                   "snapshots": {"point", "ensemble", "start", "stop", "count", "frame"}}
"""Options each generic figure takes."""

__all__ = ["COMPUTED_SPECTRUM", "FRAMES", "GENERIC_FIGURES", "GENERIC_OPTIONS", "angles_figure", "cycle_start",
           "gaps_figure",
           "neighbour_gaps", "snapshots_figure", "spectrum_figure"]
