"""Figures of Reichert & Stark (2004) drawn from results files (sweeps, ``run -o``, ``cycle -o``).

Every figure is built from one HDF5 file written by :func:`warp_vortex.experiments.sweeps.run_sweep`
(the sweep files ``sweeps/fig_*.toml`` make them; their headers give the commands)::

    from warp_vortex.experiments.figures import plot
    plot("/tmp/figs/spectrum.h5", "spectrum", "docs/figures/spectrum.png")

or on the command line (``warp-vortex plot``, :mod:`warp_vortex.cli.experiment_commands`)::

    warp-vortex plot OUT.h5 --figure spectrum -o FIG.png [--size 1200x800 --dpi 100]

Figures (:data:`FIGURES`; the paper's figures named by their LaTeX labels):

``mode-table``            counts of the mode types (i)-(v) versus N next to the paper's table
                          (tab:linear_modes); needs ``analysis.compute = ["stability"]``.
``unstable-mode``         delta phi(tau) of one sphere started on an eigenmode versus the linear
                          theory Re(c v exp(lambda tau)) (fig:unstable_mode); needs
                          ``perturbation = "mode"`` and ``"stability"``.
``dynamic-transition``    phi(tau) - Omega_N tau through the transition to the limit cycle and
                          phi(tau) - <Omega> tau in the cycle (fig:dynamic_transition); needs
                          ``"limit_cycle"``.
``spectrum``              Fourier coefficients a(omega), b(omega) of phi - <Omega> tau with
                          omega*, 2 omega*, 3 omega* (fig:fourier-spectrum); needs ``"spectrum"``
                          (and ``"characteristic_frequency"`` for the markers).
``omega-star``            omega* versus R/a, one curve per K (fig:characteristic_frequency); needs
                          ``"characteristic_frequency"``.
``cluster-frequencies``   Omega_N/Omega_1 of regular clusters versus N and versus N/(2 pi R)
                          (fig:cluster-velocities); needs ``"mean_frequency"``.
``limit-cycle-velocity``  <Omega>/Omega_1 in the limit cycle versus R/a per K, the range of
                          dPhi/dtau as error bars, Omega_3/Omega_1 below (fig:limit-cycle-velocity);
                          needs ``"limit_cycle"`` (the velocity range is recomputed from the stored
                          trajectories over the analysis window).
``four-spheres``          snapshots of N = 4 relative to the mean rotation over one period, one
                          row per point (fig:worm-dynamics); uses ``"limit_cycle"`` if present.

Units as everywhere in the package: lengths in ``a``, reduced time ``tau = Omega_1 t``,
frequencies in ``Omega_1 = mu_t F_phi / R``.  matplotlib is imported only inside the
functions, and only its Agg canvas is used (no pyplot, no global state).
"""

from __future__ import annotations

import math

import numpy as np

from .common import DEFAULT_DPI, PlotError, choose_run, draw_ring, render, ring_angles, rotate

TWO_PI = 2.0 * math.pi

DEFAULT_SIZES = {
    "mode-table": (1500, 1100),
    "unstable-mode": (1100, 800),
    "dynamic-transition": (1500, 1050),
    "spectrum": (1100, 800),
    "omega-star": (1300, 560),
    "cluster-frequencies": (1400, 600),
    "limit-cycle-velocity": (1000, 750),
    "four-spheres": (1800, None),   # height: 300 px per row + 60
    "clusters": (1500, 380),
    "drafting": (1800, 420),
}


# --------------------------------------------------------------------------- helpers

def _scene_label(scene, keys=("n", "radius", "stiffness", "mobility")) -> str:
    names = {"n": "N", "radius": "R/a", "stiffness": "K", "mobility": ""}
    parts = []
    for k in keys:
        v = getattr(scene, k)
        if k == "mobility":
            parts.append(str(v).upper())
        else:
            parts.append(f"{names[k]} = {v:g}")
    return ", ".join(parts)


def _points(res, need: str | None = None, figure: str = "") -> list[tuple[int, object, object]]:
    """(index, Scene, h5py group) of every finished point; ``need``: an analysis the points must hold."""
    out = []
    for i in res.points():
        g = res.group(i)
        if need is not None and not _holds(g, need):
            continue
        out.append((i, res.scene(i), g))
    if not out:
        what = f" with the analysis {need!r}" if need else ""
        raise PlotError(f"figure {figure!r} needs finished points{what} in {res.path}; "
                        f"it holds {len(res.points())} finished points"
                        + (f" (analyses: {_analyses(res)})" if res.points() else "")
                        + (f"; add {need!r} to [analysis] compute of the sweep" if need else ""))
    return out


STORED_AS = {"stability": "stability", "spectrum": "spectrum", "limit_cycle": "summary/limit_cycle",
             "mean_frequency": "summary/mean_frequency", "characteristic_frequency": "summary/omega_star"}
"""Analysis -> what it stores in a point: a point holds the analysis where it lists it in its ``analyses``
attribute or holds this (``cycle -o`` files store their numbers without listing analyses)."""


def _holds(group, need: str) -> bool:
    analyses = [a.decode() if isinstance(a, bytes) else str(a) for a in group.attrs.get("analyses", [])]
    return need in analyses or (need in STORED_AS and STORED_AS[need] in group)


def _analyses(res) -> str:
    names = set()
    for i in res.points():
        g = res.group(i)
        names |= {a for a in STORED_AS if _holds(g, a)}
        for a in g.attrs.get("analyses", []):
            names.add(a.decode() if isinstance(a, bytes) else str(a))
    return ", ".join(sorted(names)) or "none"


def _summary(group, field: str):
    if "summary" not in group or field not in group["summary"]:
        return None
    v = group["summary"][field][()]
    if v.dtype.kind == "S":
        v = np.char.decode(v, "utf-8")
    return v


def _window(group, field: str = "limit_cycle", t=None) -> tuple[float, float]:
    """The analysis window [start, stop] stored with a summary field (else the whole run)."""
    if "summary" in group and field in group["summary"] and "window" in group["summary"][field].attrs:
        w = group["summary"][field].attrs["window"]
        return float(w[0]), float(w[1])
    t = group["t"][()] if t is None else t
    return float(t[0]), float(t[-1])


def _tolerance(group, field: str = "limit_cycle", default: float = 1e-3) -> float:
    if "summary" in group and field in group["summary"]:
        return float(group["summary"][field].attrs.get("tolerance", default))
    return default


def _attr(group, key, default=None):
    v = group.attrs.get(key, default)
    if isinstance(v, bytes):
        return v.decode()
    if isinstance(v, np.generic):
        return v.item()
    return v


def _pick_ensemble(group, earliest: bool = False) -> int:
    """The first ensemble found periodic by limit_cycle (``earliest``: the periodic one with the earliest
    transition_time); else the first one that did not fail, else 0."""
    lc = _summary(group, "limit_cycle")
    status = group["status"][()]
    if lc is not None and np.any(lc):
        tr = _summary(group, "transition_time")
        if earliest and tr is not None and np.any(lc & np.isfinite(tr)):
            return int(np.nanargmin(np.where(lc & np.isfinite(tr), tr, np.nan)))
        return int(np.argmax(lc))
    ok = np.nonzero(status == 0)[0]
    return int(ok[0]) if ok.size else 0


def _panel_letter(ax, letter: str) -> None:
    """Prefix the axes title with "(letter)"; call after set_title."""
    ax.set_title(f"({letter}) {ax.get_title()}", fontsize=ax.title.get_fontsize())


# --------------------------------------------------------------------------- 1. mode table

TYPES = ("i", "ii", "iii", "iv", "v")


def paper_mode_counts(n: int) -> list[int]:
    """Reichert & Stark's table: counts of types (i)-(v) for N spheres."""
    return [1, 1, 0, n - 1, n - 1] if n % 2 else [1, 2, 1, n - 2, n - 2]


def _fig_mode_table(res, fig):
    pts = _points(res, "stability", "mode-table")
    rows = {}
    for _i, scene, g in pts:
        st = g["stability"]
        counts = [int(st.attrs[f"count_{k}"]) for k in TYPES]
        rows.setdefault((scene.mobility, scene.radius, scene.stiffness), {})[scene.n] = counts
    ns = sorted({s.n for _, s, _ in pts})
    keys = sorted(rows)
    match = sum(rows[k][n] == paper_mode_counts(n) for k in keys for n in rows[k])
    total = sum(len(rows[k]) for k in keys)

    gs = fig.add_gridspec(2, 1, height_ratios=[1.0, max(1.2, 0.09 * len(keys) + 0.5)])
    ax = fig.add_subplot(gs[0])
    colors = {"i": "C0", "ii": "C1", "iii": "C2", "iv": "C3", "v": "C4"}
    labels = {"i": r"(i) $\lambda = 0$", "ii": r"(ii) $\lambda \in \mathbb{R}_-$",
              "iii": r"(iii) $\lambda \in \mathbb{R}_+$", "iv": r"(iv) Re $\lambda < 0$",
              "v": r"(v) Re $\lambda > 0$"}
    nn = np.arange(min(ns), max(ns) + 1)
    offsets = np.linspace(-0.24, 0.24, len(TYPES))
    for t_i, (kind, dx) in enumerate(zip(TYPES, offsets)):
        paper = np.array([paper_mode_counts(int(n))[t_i] for n in nn])
        ax.plot(nn + dx, paper, "-", color=colors[kind], lw=1.0, alpha=0.6)
        xs, ys = [], []
        for k in keys:
            for n, c in rows[k].items():
                xs.append(n + dx)
                ys.append(c[t_i])
        ax.plot(xs, ys, "o", ms=5, mfc="none", color=colors[kind], label=labels[kind])
    ax.plot([], [], "-", color="0.4", label="paper's table (lines)")
    ax.plot([], [], "o", mfc="none", color="0.4", label="this package, every scene (circles)")
    ax.set_xlabel("number of spheres $N$")
    ax.set_ylabel("number of eigenmodes")
    ax.set_xticks(nn)
    ax.set_ylim(-0.5, max(paper_mode_counts(int(nn[-1]))) + 1.0)
    ax.grid(alpha=0.3)
    ax.legend(ncol=4, fontsize=9, loc="upper left")
    ax.set_title("Linear stability of regular clusters: eigenmodes by type vs $N$ "
                 f"({match} of {total} scenes agree with the paper's table)")

    ax2 = fig.add_subplot(gs[1])
    ok = np.full((len(keys), len(ns)), np.nan)
    for r, k in enumerate(keys):
        for c, n in enumerate(ns):
            if n in rows[k]:
                ok[r, c] = float(rows[k][n] == paper_mode_counts(n))
                txt = " ".join(str(v) for v in rows[k][n])
                ax2.text(c, r, txt, ha="center", va="center", fontsize=7)
    from matplotlib.colors import ListedColormap

    ax2.imshow(ok, cmap=ListedColormap(["#f4a6a6", "#c9eac9"]), vmin=0, vmax=1, aspect="auto",
               interpolation="nearest")
    ax2.set_xticks(range(len(ns)))
    ax2.set_xticklabels([str(n) for n in ns])
    ax2.set_yticks(range(len(keys)))
    ax2.set_yticklabels([f"{m.upper()}  R/a = {r:g}  K = {k:g}" for m, r, k in keys], fontsize=8)
    ax2.set_xlabel("number of spheres $N$")
    ax2.set_title("counts (i) (ii) (iii) (iv) (v) per scene; green: equal to the paper's table "
                  "(odd N: 1 1 0 N-1 N-1, even N: 1 2 1 N-2 N-2), red: different", fontsize=10)
    return fig


# --------------------------------------------------------------------------- 2. unstable mode

def mode_theory(scene, eigenvalue, mode_vector, amplitude: float, phase: float, t: np.ndarray) -> np.ndarray:
    """Linear theory (T, 2N) of a run started by :func:`warp_vortex.mode_perturbation`.

    The start is ``Re(exp(i phase) v) * amplitude / scale``; the linear solution is
    ``Re(c v exp(lambda tau))`` with ``c = exp(i phase) amplitude / scale``.
    """
    n = scene.n
    v = np.asarray(mode_vector, dtype=np.complex128)
    d = np.real(np.exp(1j * phase) * v)
    scale = np.max(np.abs(np.concatenate([d[:n], d[n:] / (TWO_PI / n)])))
    c = np.exp(1j * phase) * amplitude / scale
    return np.real(c * v[None, :] * np.exp(eigenvalue * np.asarray(t))[:, None])


def _fig_unstable_mode(res, fig):
    from ...analysis.linear_stability import co_rotating_coordinates

    pts = [p for p in _points(res, "stability", "unstable-mode") if _attr(p[2], "perturbation") == "mode"]
    if not pts:
        raise PlotError(f"figure 'unstable-mode' needs a point with perturbation = \"mode\" and the "
                        f"'stability' analysis in {res.path}")
    i, scene, g = pts[0]
    mode = int(_attr(g, "mode"))
    amplitude, phase = float(_attr(g, "amplitude")), float(_attr(g, "phase", 0.0))
    st = res.stability(i)
    lam = complex(st["eigenvalues"][mode])
    kind = str(st["types"][mode])
    t = g["t"][()]
    pos = g["positions"][:, 0]
    _, dphi = co_rotating_coordinates(scene, t, pos)
    theory = mode_theory(scene, lam, st["modes"][:, mode], amplitude, phase, t)
    n = scene.n
    sphere = 0
    sim, lin = dphi[:, sphere], theory[:, n + sphere]
    z = complex(np.exp(1j * phase) * st["modes"][n + sphere, mode])
    d0 = np.real(np.exp(1j * phase) * st["modes"][:, mode])
    scale = np.max(np.abs(np.concatenate([d0[:n], d0[n:] / (TWO_PI / n)])))
    amp0 = abs(z) * amplitude / scale
    envelope = amp0 * np.exp(lam.real * t)
    p = np.angle(z)

    ax = fig.add_subplot(2, 1, 1)
    ax2 = fig.add_subplot(2, 1, 2, sharex=ax)
    dense = np.linspace(t[0], t[-1], 4000)
    ax.plot(dense, amp0 * np.exp(lam.real * dense) * np.cos(lam.imag * dense + p), "-", color="C0", lw=1.2,
            label=r"linear theory $A\,e^{\mathrm{Re}\lambda\,\tau}\cos(\mathrm{Im}\lambda\,\tau + p)$")
    ax.plot(dense, amp0 * np.exp(lam.real * dense), "--", color="0.5", lw=0.8)
    ax.plot(dense, -amp0 * np.exp(lam.real * dense), "--", color="0.5", lw=0.8,
            label=r"envelope $\pm A\,e^{\mathrm{Re}\lambda\,\tau}$")
    every = max(1, len(t) // 120)
    ax.plot(t[::every], sim[::every], "o", ms=4, mfc="none", color="C3",
            label=f"simulation (every {every}th frame)")
    ax.set_ylabel(rf"$\delta\phi_{sphere}(\tau)$ (rad)")
    ax.legend(fontsize=9, loc="upper left")
    ax.grid(alpha=0.3)
    ax.set_title(f"Unstable oscillating mode, {_scene_label(scene)}: mode {mode} (type {kind}), "
                 f"$\\lambda$ = {lam.real:.6g} + {lam.imag:.6g} i $\\Omega_1$, start amplitude {amplitude:g}",
                 fontsize=11)
    ax.text(0.99, 0.03, f"A = {amp0:.3g} rad, p = {p:.3f}", transform=ax.transAxes, ha="right", va="bottom",
            fontsize=9)
    dev = (sim - lin) / envelope
    ax2.plot(t, dev, "-", color="C3", lw=1.0)
    ax2.set_xlabel(r"reduced time $\tau = \Omega_1 t$")
    ax2.set_ylabel(r"(simulation $-$ theory) / $A\,e^{\mathrm{Re}\lambda\,\tau}$")
    ax2.grid(alpha=0.3)
    ax2.set_xlim(t[0], t[-1])
    ax2.set_title(f"relative deviation: max {np.max(np.abs(dev)):.2e} (regular rotation removed with "
                  r"$\Omega_N$ = warp_vortex.regular_frequency)", fontsize=10)
    return fig


# --------------------------------------------------------------------------- 3. dynamic transition

def _transition_data(res, i, scene, g):
    from ...analysis import angle
    from ...device.evaluate import regular_frequency

    e = _pick_ensemble(g, earliest=True)
    traj = res.trajectory(i).load()
    t = traj.t
    phi = angle(traj)[:, e, 0]
    omega_n = regular_frequency(scene)
    freq = _summary(g, "cycle_frequency")
    freq = float(freq[e]) if freq is not None and np.isfinite(freq[e]) else float("nan")
    if not np.isfinite(freq):
        mf = _summary(g, "mean_frequency")
        freq = float(mf[e]) if mf is not None else float("nan")
    trans = _summary(g, "transition_time")
    trans = float(trans[e]) if trans is not None else float("nan")
    period = _summary(g, "period")
    period = float(period[e]) if period is not None else float("nan")
    periodic = bool(_summary(g, "limit_cycle")[e]) if _summary(g, "limit_cycle") is not None else False
    lo, hi = _window(g, "limit_cycle", t)
    onset = _summary(g, "onset")
    if onset is not None and np.isfinite(onset[e]) and onset[e] < hi:
        lo = max(lo, float(onset[e]))      # the periodic tail only
    return dict(e=e, t=t, phi=phi, omega_n=omega_n, freq=freq, trans=trans, period=period, periodic=periodic,
                window=(lo, hi), traj=traj)


def _cycle_line(d):
    """Intercept of the limit-cycle trend phi ~ c + <Omega> tau, fitted over the analysis window."""
    t, phi = d["t"], d["phi"]
    lo, hi = d["window"]
    m = (t >= lo) & (t <= hi)
    return float(np.mean(phi[m] - d["freq"] * t[m]))


def _transition_panel(ax, d, scene, span, letter, dashed=True):
    t, phi = d["t"], d["phi"]
    y = phi - d["omega_n"] * t
    m = (t >= span[0]) & (t <= span[1])
    ax.plot(t[m], y[m], "-", color="C0", lw=1.0, label=rf"$\phi_0(\tau) - \Omega_N\tau$, ensemble {d['e']}")
    if dashed and d["periodic"] and np.isfinite(d["freq"]):
        c = _cycle_line(d)
        t_from = d["trans"] - 0.2 * (span[1] - span[0]) if np.isfinite(d["trans"]) else span[0]
        md = m & (t >= t_from)
        ax.plot(t[md], c + (d["freq"] - d["omega_n"]) * t[md], "--", color="C3", lw=1.0,
                label=rf"limit cycle, $\langle\Omega\rangle$ = {d['freq']:.5f} $\Omega_1$")
    if np.isfinite(d["trans"]) and span[0] <= d["trans"] <= span[1]:
        ax.axvline(d["trans"], color="0.5", ls=":", lw=1.0)
        ax.text(d["trans"], 0.03, f" transition {d['trans']:.0f}", transform=ax.get_xaxis_transform(),
                fontsize=8, color="0.3", ha="left")
    ax.set_xlim(*span)
    ax.set_xlabel(r"reduced time $\tau = \Omega_1 t$")
    ax.set_ylabel(r"$\phi_0 - \Omega_N \tau$ (rad)")
    ax.grid(alpha=0.3)
    ax.set_title(f"{_scene_label(scene)}, ensemble {d['e']}: $\\Omega_N$ = {d['omega_n']:.5f} $\\Omega_1$",
                 fontsize=10)
    _panel_letter(ax, letter)


def _fig_dynamic_transition(res, fig):
    pts = _points(res, "limit_cycle", "dynamic-transition")
    pts = sorted(pts, key=lambda p: (p[1].stiffness, p[0]))
    weak, stiff = pts[0], pts[-1]
    dw = _transition_data(res, *weak)
    ds = _transition_data(res, *stiff) if stiff is not weak else dw
    axes = fig.subplots(2, 2)
    tw = dw["t"]
    tr = dw["trans"] if np.isfinite(dw["trans"]) else 0.5 * tw[-1]
    # (a): the whole linear regime and the start of the cycle
    end_a = min(tw[-1], tr + max(300.0, 0.5 * tr))
    _transition_panel(axes[0, 0], dw, weak[1], (tw[0], end_a), "a")
    axes[0, 0].legend(fontsize=8, loc="lower right")
    ins = axes[0, 0].inset_axes([0.07, 0.42, 0.45, 0.45])
    early = (tw >= tw[0]) & (tw <= max(tw[0] + 1.0, tr - 0.15 * tr))
    ins.plot(tw[early], (dw["phi"] - dw["omega_n"] * tw)[early], lw=0.6, color="C0")
    ins.set_title(r"linear regime, $\phi_0 - \Omega_N\tau$", fontsize=8)
    ins.tick_params(labelsize=7)
    ins.grid(alpha=0.3)
    # (b): the transition, weak trap
    per = dw["period"] if np.isfinite(dw["period"]) else 30.0
    _transition_panel(axes[0, 1], dw, weak[1], (max(tw[0], tr - 5 * per), min(tw[-1], tr + 4 * per)), "b")
    axes[0, 1].legend(fontsize=8, loc="lower right")
    # (c): phi - <Omega> tau in the cycle
    ax = axes[1, 0]
    lo, hi = dw["window"]
    if np.isfinite(dw["freq"]):
        m = (tw >= lo) & (tw <= min(hi, lo + 3 * per))
        y = dw["phi"][m] - dw["freq"] * tw[m]
        ax.plot(tw[m], y - y.mean(), "-", color="C2", lw=1.0)
    ax.set_xlabel(r"reduced time $\tau = \Omega_1 t$")
    ax.set_ylabel(r"$\phi_0 - \langle\Omega\rangle \tau$ (rad, mean removed)")
    ax.grid(alpha=0.3)
    ax.set_title(f"{_scene_label(weak[1])}: in the limit cycle, $\\langle\\Omega\\rangle$ = "
                 f"{dw['freq']:.5f} $\\Omega_1$, labelled period {dw['period']:.3f} $\\tau$", fontsize=10)
    _panel_letter(ax, "c")
    # (d): transition of the stiffest trap
    ts = ds["t"]
    trs = ds["trans"] if np.isfinite(ds["trans"]) else 0.5 * ts[-1]
    pers = ds["period"] if np.isfinite(ds["period"]) else 30.0
    span = (max(ts[0], trs - max(20 * pers, 0.25 * trs)), min(ts[-1], trs + 10 * pers))
    _transition_panel(axes[1, 1], ds, stiff[1], span, "d")
    axes[1, 1].legend(fontsize=8, loc="upper left")
    if stiff is weak:
        axes[1, 1].set_title(axes[1, 1].get_title() + " (the file holds one stiffness only)", fontsize=10)
    amplitude = _attr(weak[2], "amplitude")
    start = f", random start amplitude {float(amplitude):g}" if amplitude is not None else ""
    fig.suptitle("Dynamic transition from the unstable linear mode to the periodic limit cycle "
                 f"(N = {weak[1].n}, sphere 0{start})", fontsize=12)
    return fig


# --------------------------------------------------------------------------- 4. spectrum

def _fig_spectrum(res, fig):
    pts = _points(res, "spectrum", "spectrum")
    i, scene, g = pts[0]
    sp = res.spectrum(i)
    e = _pick_ensemble(g)
    omega, a, b = sp["omega"], sp["a"][:, e], sp["b"][:, e]
    ws = _summary(g, "omega_star")
    wstar = float(ws[e]) if ws is not None else float("nan")
    freq = _summary(g, "cycle_frequency")
    if freq is None or not np.isfinite(freq[e]):
        freq = _summary(g, "mean_frequency")
    freq = float(freq[e]) if freq is not None else float("nan")
    if np.isfinite(wstar):
        hi = 4.5 * wstar
    else:
        amp = np.hypot(a, b)
        hi = float(omega[min(len(omega) - 1, int(np.nonzero(amp > 1e-3 * np.nanmax(amp))[0].max()) + 5)])
    m = omega <= hi
    axes = fig.subplots(2, 1, sharex=True)
    for ax, data, name, col in ((axes[0], a, "a", "C0"), (axes[1], b, "b", "C3")):
        ax.plot(omega[m], data[m], "-", color=col, lw=1.0)
        ax.axhline(0.0, color="0.3", lw=0.5)
        ax.set_ylabel(rf"${name}(\omega)$ (rad)")
        ax.grid(alpha=0.3)
        if np.isfinite(wstar):
            for h in (1, 2, 3):
                ax.axvline(h * wstar, color="0.4", ls=":", lw=1.0)
                if ax is axes[0]:
                    ax.text(h * wstar, 0.97, f" {'' if h == 1 else h}$\\omega^*$", transform=ax.get_xaxis_transform(),
                            va="top", ha="left", fontsize=11)
    axes[0].set_xlim(0.0, hi)
    axes[1].set_xlabel(r"$\omega / \Omega_1$ (frequency of $\phi_0 - \langle\Omega\rangle\tau$, i.e. relative "
                       r"to the mean rotation $\langle\Omega\rangle$)")
    w0, w1 = sp.get("window", [np.nan, np.nan])
    r2, r3 = _summary(g, "harmonic_ratio_2"), _summary(g, "harmonic_ratio_3")
    extra = f", |2nd|/|1st| = {r2[e]:.2f}, |3rd|/|1st| = {r3[e]:.2f}" if r2 is not None and r3 is not None else ""
    axes[0].set_title(f"Fourier spectrum of the limit cycle, {_scene_label(scene)}, sphere "
                      f"{int(sp.get('particle', 0))}, window [{w0:g}, {w1:g}] $\\tau$ ({sp.get('window_function', '')})"
                      f"\n$\\langle\\Omega\\rangle$ = {freq:.5f} $\\Omega_1$, $\\omega^*$ = {wstar:.5f} "
                      f"$\\Omega_1$ (harmonic fit){extra}", fontsize=10)
    return fig


# --------------------------------------------------------------------------- 5. omega*

def _by_stiffness(pts, field):
    out = {}
    for _i, scene, g in pts:
        v = _summary(g, field)
        lc = _summary(g, "limit_cycle")
        ok = np.isfinite(v) if v is not None else np.zeros(0, bool)
        if lc is not None:
            ok &= lc.astype(bool)
        out.setdefault(scene.stiffness, []).append((scene.radius, v[ok] if v is not None else np.zeros(0)))
    return {k: sorted(v, key=lambda p: p[0]) for k, v in sorted(out.items())}


def _fig_omega_star(res, fig):
    pts = _points(res, "characteristic_frequency", "omega-star")
    data = _by_stiffness(pts, "omega_star")
    axes = fig.subplots(1, 2)
    missing = []
    for c, (k, rows) in enumerate(data.items()):
        rs = np.array([r for r, v in rows if v.size])
        mean = np.array([np.mean(v) for r, v in rows if v.size])
        lo = np.array([np.mean(v) - np.min(v) for r, v in rows if v.size])
        hi = np.array([np.max(v) - np.mean(v) for r, v in rows if v.size])
        missing += [f"R/a = {r:g}, K = {k:g}" for r, v in rows if not v.size]
        if not rs.size:
            continue
        for ax, f in ((axes[0], 1.0), (axes[1], 1.0 / rs)):
            ax.errorbar(rs, mean * f, yerr=[lo * f, hi * f], fmt="o-", color=f"C{c}", capsize=3, ms=5,
                        label=f"K = {k:g}")
    axes[0].set_ylabel(r"$\omega^* / \Omega_1$")
    axes[1].set_ylabel(r"$\omega^*\,a / (\mu_t F^\phi)$  (= $\omega^*/\Omega_1 \cdot a/R$)")
    axes[0].set_title("in units of the lone-sphere frequency $\\Omega_1 = \\mu_t F^\\phi/R$", fontsize=10)
    axes[1].set_title("in units of $\\mu_t F^\\phi / a$ (fixed drive and sphere size)", fontsize=10)
    for ax, letter in zip(axes, "ab"):
        ax.set_xlabel("ring radius $R/a$")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=9)
        _panel_letter(ax, letter)
    s0 = pts[0][1]
    note = f"; no periodic cycle/omega* at {', '.join(missing)}" if missing else ""
    fig.suptitle(f"Characteristic frequency $\\omega^*$ of the three-sphere limit cycle "
                 f"(N = {s0.n}, {s0.mobility.upper()}; mean over periodic ensembles, bars: min-max){note}",
                 fontsize=11)
    return fig


# --------------------------------------------------------------------------- 6. cluster frequencies

def _fig_cluster_frequencies(res, fig):
    from ...device.evaluate import regular_frequency

    pts = _points(res, "mean_frequency", "cluster-frequencies")
    by_r = {}
    check = 0.0
    for _i, scene, g in pts:
        w = float(np.nanmean(_summary(g, "mean_frequency")))
        by_r.setdefault(scene.radius, []).append((scene.n, w))
        check = max(check, abs(w - regular_frequency(scene)))
    axes = fig.subplots(1, 2)
    for c, (r, rows) in enumerate(sorted(by_r.items())):
        rows.sort()
        n = np.array([p[0] for p in rows], dtype=float)
        w = np.array([p[1] for p in rows])
        axes[0].plot(n, w, "o-", color=f"C{c}", ms=4, label=f"R/a = {r:g}")
        axes[1].plot(n / (TWO_PI * r), w, "o-", color=f"C{c}", ms=4, label=f"R/a = {r:g}")
    for ax, _letter in zip(axes, "ab"):
        ax.axhline(1.0, color="0.4", lw=0.8, ls="--")
        ax.set_ylabel(r"$\Omega_N / \Omega_1$")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=9, loc="upper left")
    axes[0].set_xlabel("number of spheres $N$")
    axes[1].set_xlabel(r"line density $N / (2\pi R)$  (1/a)")
    # arrow: direction of increasing ring radius at constant line density
    rs = sorted(by_r)
    if len(rs) > 1:
        dens = min(max(p[0] for p in by_r[r]) / (TWO_PI * r) for r in rs) * 0.8
        ys = []
        for r in (rs[0], rs[-1]):
            rows = sorted(by_r[r])
            x = np.array([p[0] for p in rows]) / (TWO_PI * r)
            ys.append(np.interp(dens, x, [p[1] for p in rows]))
        axes[1].annotate("", xy=(dens, ys[1]), xytext=(dens, ys[0]),
                         arrowprops=dict(arrowstyle="->", color="k", lw=1.2))
        axes[1].text(dens, 0.5 * (ys[0] + ys[1]), "  increasing $R/a$", fontsize=9, va="center")
    s0 = pts[0][1]
    fig.suptitle(f"Circling frequencies of regular N-sphere clusters ({s0.mobility.upper()}, simulated: "
                 "slope of the mean angle of the unperturbed cluster), in units of the lone-sphere "
                 f"$\\Omega_1$\nlargest difference to warp_vortex.regular_frequency: {check:.1e}", fontsize=11)
    axes[0].set_title("versus particle number", fontsize=10)
    axes[1].set_title("versus line density (same data)", fontsize=10)
    for ax, letter in zip(axes, "ab"):
        _panel_letter(ax, letter)
    return fig


# --------------------------------------------------------------------------- 7. limit-cycle velocity

def velocity_table(res, pts):
    """Per point: (R, K, <Omega> mean, velocity min, velocity max, periodic ensembles) from the trajectories."""
    from ...analysis import limit_cycle

    rows = []
    for i, scene, g in pts:
        traj = res.trajectory(i).load()
        lo, hi = _window(g, "limit_cycle", traj.t)
        lc = limit_cycle(traj, lo, hi, tolerance=_tolerance(g))
        ok = lc.periodic
        if ok.any():
            rows.append((scene.radius, scene.stiffness, float(np.mean(lc.mean_frequency[ok])),
                         float(np.min(lc.velocity_range[ok, 0])), float(np.max(lc.velocity_range[ok, 1])),
                         int(ok.sum())))
        else:
            rows.append((scene.radius, scene.stiffness, np.nan, np.nan, np.nan, 0))
    return rows


def _fig_limit_cycle_velocity(res, fig):
    from ...device.evaluate import regular_frequency
    from ...model.scene import Scene

    pts = _points(res, "limit_cycle", "limit-cycle-velocity")
    rows = velocity_table(res, pts)
    ks = sorted({r[1] for r in rows})
    rs_all = sorted({r[0] for r in rows})
    ax = fig.add_subplot(1, 1, 1)
    span = (max(rs_all) - min(rs_all)) or 1.0
    shift = np.linspace(-0.012, 0.012, len(ks)) * span if len(ks) > 1 else [0.0]
    for c, (k, dx) in enumerate(zip(ks, shift)):
        sel = sorted([r for r in rows if r[1] == k and np.isfinite(r[2])])
        if not sel:
            continue
        r = np.array([s[0] for s in sel])
        w = np.array([s[2] for s in sel])
        lo = np.array([s[3] for s in sel])
        hi = np.array([s[4] for s in sel])
        ax.errorbar(r + dx, w, yerr=[w - lo, hi - w], fmt="o-", color=f"C{c}", capsize=4, ms=5,
                    label=f"limit cycle, K = {k:g}")
    s0 = pts[0][1]
    dense = np.linspace(min(rs_all), max(rs_all), 40) if len(rs_all) > 1 else np.array(rs_all)
    om3 = [regular_frequency(Scene(s0.n, float(r), 10.0, mobility=s0.mobility)) for r in dense]
    ax.plot(dense, om3, "k-", lw=1.5, label=f"regular {s0.n}-sphere cluster $\\Omega_{s0.n}/\\Omega_1$")
    ax.axhline(1.0, color="0.5", ls="--", lw=0.8, label=r"lone sphere $\Omega_1$")
    ax.set_xlabel("ring radius $R/a$")
    ax.set_ylabel(r"$\langle\Omega\rangle / \Omega_1$")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=9, loc="center right", bbox_to_anchor=(1.0, 0.3))
    lo, hi = _window(pts[0][2], "limit_cycle")
    ax.set_title(f"Mean circling frequency in the limit cycle (N = {s0.n}, {s0.mobility.upper()}, mean over periodic "
                 f"ensembles); bars: range of $d\\Phi/d\\tau$\nover whole periods in [{lo:g}, {hi:g}] $\\tau$ "
                 f"($\\Phi$: mean angle of the spheres); $\\Omega_{s0.n}$ of the regular cluster does not depend on K",
                 fontsize=10)
    return fig


# --------------------------------------------------------------------------- 8. four spheres

def _snapshots(res, i, scene, g, count):
    from ...analysis import angle, limit_cycle

    traj = res.trajectory(i).load()
    t = traj.t
    e = _pick_ensemble(g)
    lo, hi = _window(g, "limit_cycle", t)
    lc = limit_cycle(traj, lo, hi, tolerance=_tolerance(g, default=1e-2))
    periodic = bool(lc.periodic[e])
    period = float(lc.period[e]) if periodic else min(30.0, 0.5 * (t[-1] - t[0]))
    freq = float(lc.mean_frequency[e]) if periodic else float("nan")
    phi = angle(traj)[:, e]
    big = phi.mean(axis=-1)
    if not np.isfinite(freq):
        m = t >= t[-1] - period
        freq = float(np.polyfit(t[m], big[m], 1)[0])
    t0 = float(lc.span[e, 1]) - period if periodic else float(t[-1] - period)
    t0 = max(t0, float(t[0]))
    k0 = int(np.argmin(np.abs(t - t0)))
    centre0 = float(np.angle(np.exp(1j * phi[k0]).sum()))
    times = t0 + period * np.arange(count) / count
    idx = np.clip(np.searchsorted(t, times), 0, len(t) - 1)
    pos = traj.positions[:, e]
    shots = []
    for k in idx:
        ref = centre0 + freq * (t[k] - t[k0])        # the mean rotation
        rot = 0.5 * math.pi - ref                     # put it at the top: the centre of the ring is below
        c, s = math.cos(rot), math.sin(rot)
        x = c * pos[k, :, 0] - s * pos[k, :, 1]
        y = s * pos[k, :, 0] + c * pos[k, :, 1]
        shots.append((float(t[k]), x, y))
    ctype = _summary(g, "cycle_type")
    return dict(shots=shots, period=period, freq=freq, periodic=periodic, e=e,
                ctype=str(ctype[e]) if ctype is not None else "", t0=t0)


def _fig_four_spheres(res, fig, columns: int = 8):
    from matplotlib.patches import Circle

    pts = _points(res, None, "four-spheres")
    pts = sorted(pts, key=lambda p: (p[1].radius, p[1].stiffness, p[0]))
    subs = fig.subfigures(len(pts), 1, squeeze=False)[:, 0]
    shades = ["#1f3b73", "#4f7cc4", "#9dbbe8", "#f2f5fb", "#f0c987", "#c8873a"]
    for sub, (i, scene, g) in zip(subs, pts):
        d = _snapshots(res, i, scene, g, columns)
        axes = sub.subplots(1, columns, squeeze=False)[0]
        xs = np.concatenate([s[1] for s in d["shots"]])
        ys = np.concatenate([s[2] for s in d["shots"]])
        spread = np.abs(np.arctan2(xs, ys)).max()          # angle from the reference direction (the top)
        compact = spread * scene.radius < 0.6 * scene.radius + 6.0 and spread < 1.2
        if compact:
            half = max(3.5, np.abs(xs).max() + 1.5)
            yc, hy = scene.radius, max(3.0, np.abs(ys - scene.radius).max() + 1.5)
            th = np.linspace(0.5 * math.pi - 1.3 * half / scene.radius, 0.5 * math.pi + 1.3 * half / scene.radius,
                             200)
            xlim, ylim = (-half, half), (yc - hy, yc + hy)
        else:                                               # spread over the ring: show all of it
            lim = scene.radius + 2.0
            th = np.linspace(0.0, TWO_PI, 400)
            xlim, ylim = (-lim, lim), (-lim, lim)
        for col, (ax, (_tk, x, y)) in enumerate(zip(axes, d["shots"])):
            ax.plot(scene.radius * np.cos(th), scene.radius * np.sin(th), ":", color="0.5", lw=0.8)
            if not compact:
                ax.plot([0.0], [0.0], "+", color="0.5")
            for j in range(scene.n):
                ax.add_patch(Circle((x[j], y[j]), 1.0, facecolor=shades[j % len(shades)], edgecolor="k", lw=0.8))
                ax.text(x[j], y[j], str(j), ha="center", va="center", fontsize=8 if compact else 6,
                        color="w" if j < 2 else "k")
            ax.set_xlim(*xlim)
            ax.set_ylim(*ylim)
            ax.set_aspect("equal", adjustable="box")
            ax.set_title(f"$\\tau_0$ + {col}/{columns} P", fontsize=9)
            ax.tick_params(labelsize=7)
            ax.set_xlabel("x / a", fontsize=8)
            if col == 0:
                ax.set_ylabel("y / a", fontsize=8)
        what = f"periodic, labelled period P = {d['period']:.3f} $\\tau$" if d["periodic"] else \
            f"not periodic in the window; P := {d['period']:.3g} $\\tau$ shown"
        view = "" if compact else "; the spheres spread over the ring: whole ring shown"
        sub.suptitle(f"{_scene_label(scene)}: {what}, $\\langle\\Omega\\rangle$ = {d['freq']:.4f} $\\Omega_1$"
                     + (f", cycle type '{d['ctype']}'" if d["ctype"] else "")
                     + f", $\\tau_0$ = {d['t0']:.1f}{view}", fontsize=10)
    fig.suptitle("Four spheres in weak traps: snapshots in the frame rotating at $\\langle\\Omega\\rangle$ over one "
                 "period (ring centre below, motion from right to left; dotted: the trap circle)", fontsize=12)
    return fig


# --------------------------------------------------------------------------- fig. 2: regular clusters

CLUSTER_SIZES = (2, 3, 4, 5, 6)
"""The N of the regular clusters drawn by default (fig:clusters)."""


def _fig_clusters(res, fig, ns=CLUSTER_SIZES, radius: float | None = None, frequencies: bool = True):
    from ...model.scene import Scene, regular_cluster

    base = None
    if res is not None:
        pts = res.points()
        if not pts:
            raise PlotError(f"figure 'clusters' takes R/a and the mobility from a finished point of {res.path}; "
                            "it holds none (or draw it without a file)")
        base = res.scene(pts[0])
    r = float(radius if radius is not None else (base.radius if base is not None else 10.0))
    stiffness = base.stiffness if base is not None else 10.0
    mobility = base.mobility if base is not None else "rpy"
    axes = fig.subplots(1, len(ns), squeeze=False)[0]
    for ax, n in zip(axes, ns):
        scene = Scene(int(n), r, stiffness, mobility=mobility)
        pos = regular_cluster(scene)
        draw_ring(ax, scene, (pos[:, 0], pos[:, 1]))
        for j in range(scene.n):   # the drive: every sphere moves along the ring (increasing phi)
            ph = TWO_PI * j / scene.n
            ax.annotate("", xy=(pos[j, 0] - 2.5 * math.sin(ph), pos[j, 1] + 2.5 * math.cos(ph)),
                        xytext=(pos[j, 0], pos[j, 1]), arrowprops=dict(arrowstyle="->", color="0.3", lw=0.8))
        title = f"N = {scene.n}"
        if frequencies:
            from ...device.evaluate import regular_frequency

            title += f": $\\Omega_{{{scene.n}}}$ = {regular_frequency(scene):.4f} $\\Omega_1$"
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("x / a", fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0].set_ylabel("y / a", fontsize=8)
    fig.suptitle(f"Regular N-sphere clusters (fig. 2): equally spaced on the ring R/a = {r:g}, "
                 f"r_i = R, $\\phi_i = 2\\pi i/N$; they rotate rigidly at $\\Omega_N$ ({mobility.upper()})",
                 fontsize=11)
    return fig


def clusters_figure(results=None, ns=CLUSTER_SIZES, radius: float | None = None, frequencies: bool = True,
                    width: int = 1500, height: int = 380, dpi: int = DEFAULT_DPI, style: str | None = None):
    """Draw the paper's figure 2: the regular N-sphere clusters, to scale, on the ring.

    Each panel shows ``warp_vortex.regular_cluster`` of one N (spheres of radius ``a`` at ``phi_i = 2 pi i / N``),
    the trap circle and the direction of the drive.

    Parameters
    ----------
    results : str, os.PathLike, Results or None, default None
        A results file (or an open one) whose first point gives R/a, K and the mobility; None: R/a = 10, RPY.
    ns : sequence of int, default CLUSTER_SIZES
        The numbers of spheres, one panel each.
    radius : float or None, default None
        Ring radius R/a (None: the file's, else 10).
    frequencies : bool, default True
        Give Omega_N / Omega_1 (:func:`warp_vortex.regular_frequency`) in the titles.
    width : int, default 1500
        Pixels at ``dpi``.
    height : int, default 380
        Pixels at ``dpi``.
    dpi : int, default DEFAULT_DPI
        Dots per inch.
    style : {None, "paper", "talk"}, default None
        A preset of :data:`~warp_vortex.experiments.figures.STYLES`.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per N; each holds the N circles (``ax.patches``) of the spheres.

    Examples
    --------
    >>> from warp_vortex.experiments.figures import clusters_figure
    >>> fig = clusters_figure(ns=(2, 3), frequencies=False)
    >>> [len(ax.patches) for ax in fig.axes]
    [2, 3]
    """
    return render(_fig_clusters, results, (width, height), dpi, style, ns=tuple(ns), radius=radius,
                  frequencies=frequencies)


# --------------------------------------------------------------------------- fig. 5: drafting

def _fig_drafting(res, fig, point=None, ensemble=None, count: int = 8):
    from ...analysis import limit_cycle

    if count < 2:
        raise PlotError(f"count = {count!r} is invalid: the drafting figure needs at least 2 snapshots")
    i, scene, g, e = choose_run(res, point, ensemble, "drafting")
    t = g["t"][()]
    pos = g["positions"][:, e]
    period = _summary(g, "period")
    freq = _summary(g, "cycle_frequency")
    lc = _summary(g, "limit_cycle")
    period = float(period[e]) if period is not None else float("nan")
    freq = float(freq[e]) if freq is not None else float("nan")
    periodic = bool(lc[e]) if lc is not None else False
    source = "stored"
    if not (periodic and np.isfinite(period) and np.isfinite(freq)):
        traj = res.trajectory(i).load()
        lo, hi = _window(g, "limit_cycle", t)
        cyc = limit_cycle(traj, lo, hi, tolerance=_tolerance(g, default=1e-2))
        periodic, period, freq = bool(cyc.periodic[e]), float(cyc.period[e]), float(cyc.mean_frequency[e])
        source = "computed"
    if not periodic or not np.isfinite(period):
        raise PlotError(f"figure 'drafting' needs a periodic limit cycle: ensemble {e} of point {i} in {res.path} "
                        "is not periodic (run `warp-vortex cycle -o` into the limit cycle)")
    if t[-1] - t[0] < period:
        raise PlotError(f"figure 'drafting' needs one period ({period:g} tau) of frames; point {i} of {res.path} "
                        f"holds [{t[0]:g}, {t[-1]:g}]")
    t0 = float(t[-1] - period)
    times = t0 + period * np.arange(count) / count
    idx = np.clip(np.searchsorted(t, times), 0, len(t) - 1)
    phi = ring_angles(pos)
    k0 = int(idx[0])
    ref = float(np.mean(phi[k0]))
    angles = 0.5 * math.pi - ref - freq * (t[idx] - t[k0])        # the co-moving frame: cluster at the top
    x, y = rotate(pos[idx], angles)
    spread = float(np.abs(np.arctan2(x, y)).max())        # angle from the top
    if spread < 1.0:                                       # a compact cluster: zoom on it
        half = max(4.0, float(np.abs(x).max()) + 1.5)
        hy = max(3.0, float(np.abs(y - scene.radius).max()) + 1.5)
        th = np.linspace(0.5 * math.pi - 1.3 * half / scene.radius, 0.5 * math.pi + 1.3 * half / scene.radius, 200)
    else:                                                  # spread over the ring: all of it
        half = hy = scene.radius + 2.0
        th = np.linspace(0.0, TWO_PI, 400)
    yc = scene.radius if spread < 1.0 else 0.0
    axes = fig.subplots(1, count, squeeze=False)[0]
    shades = ["#1f3b73", "#4f7cc4", "#c8873a", "#9dbbe8", "#f0c987", "#6b4c9a"]
    for c, ax in enumerate(axes):
        ax.plot(scene.radius * np.cos(th), scene.radius * np.sin(th), ":", color="0.5", lw=0.8)
        from matplotlib.patches import Circle

        for j in range(scene.n):
            ax.add_patch(Circle((x[c, j], y[c, j]), 1.0, facecolor=shades[j % len(shades)], edgecolor="k", lw=0.8))
            ax.text(x[c, j], y[c, j], str(j), ha="center", va="center", fontsize=8, color="w")
        ax.annotate("", xy=(-half + 0.6, yc - hy + 0.8), xytext=(-half + 3.0, yc - hy + 0.8),
                    arrowprops=dict(arrowstyle="->", color="0.3", lw=0.8))
        ax.set_xlim(-half, half)
        ax.set_ylim(yc - hy, yc + hy)
        ax.set_aspect("equal", adjustable="box")
        ax.set_title(f"$\\tau_0$ + {c}/{count} P", fontsize=9)
        ax.set_xlabel("x / a", fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0].set_ylabel("y / a", fontsize=8)
    fig.suptitle(f"Drafting mechanism of the limit cycle (fig. 5), {_scene_label(scene)}, ensemble {e}: one period "
                 f"P = {period:.3f} $\\tau$ ({source}) in the frame co-moving at $\\langle\\Omega\\rangle$ = "
                 f"{freq:.4f} $\\Omega_1$, $\\tau_0$ = {t0:.1f}\na close pair moves faster than a lone sphere, "
                 "catches up with the third, forms a triplet, and the front two escape as a new pair "
                 "(arrow: direction of motion at the top; mean angle at the top)", fontsize=10)
    fig.snapshot_times = t[idx]
    fig.frame_angles = angles
    fig.run = (i, e)
    return fig


def drafting_figure(results, point: int | None = None, ensemble: int | None = None, count: int = 8,
                    width: int = 1800, height: int = 420, dpi: int = DEFAULT_DPI, style: str | None = None):
    """Draw the paper's figure 5: snapshots of one period of the limit cycle in the co-moving frame.

    The frames are the last period ``P`` of the stored run (the stored ``period`` and ``cycle_frequency``
    of a ``cycle -o`` file, else :func:`warp_vortex.limit_cycle` of the trajectory), each turned by
    ``pi/2 - Phi(tau_0) - <Omega> (tau - tau_0)`` so that the cluster stays at the top of the ring.

    Parameters
    ----------
    results : str, os.PathLike or Results
        A results file with trajectories in the limit cycle (``warp-vortex cycle -o``, a sweep).
    point : int or None, default None
        The point (None: the first finished one).
    ensemble : int or None, default None
        The ensemble (None: the first periodic one).
    count : int, default 8
        Snapshots over the period, ``>= 2``.
    width : int, default 1800
        Pixels at ``dpi``.
    height : int, default 420
        Pixels at ``dpi``.
    dpi : int, default DEFAULT_DPI
        Dots per inch.
    style : {None, "paper", "talk"}, default None
        A preset of :data:`~warp_vortex.experiments.figures.STYLES`.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per snapshot; ``fig.snapshot_times`` (tau of each) and ``fig.frame_angles`` (the turn of each,
        radians) give what was drawn.
    """
    return render(_fig_drafting, results, (width, height), dpi, style, point=point, ensemble=ensemble, count=count)


PAPER_FIGURES = {
    "clusters": (_fig_clusters, "the regular N-sphere clusters on the ring (Fig. 2; no file needed)"),
    "mode-table": (_fig_mode_table, "mode counts (i)-(v) vs N against the paper's table"),
    "unstable-mode": (_fig_unstable_mode, "delta phi(tau) on an unstable eigenmode vs linear theory (Fig. 3)"),
    "dynamic-transition": (_fig_dynamic_transition, "phi - Omega_N tau through the transition (Fig. 4)"),
    "drafting": (_fig_drafting, "one period of the limit cycle in the co-moving frame: the drafting mechanism "
                                "(Fig. 5)"),
    "spectrum": (_fig_spectrum, "Fourier spectrum a(omega), b(omega) of the limit cycle (Fig. 6)"),
    "omega-star": (_fig_omega_star, "omega* vs R/a for several K (Fig. 7)"),
    "four-spheres": (_fig_four_spheres, "N = 4 snapshots relative to the mean rotation (Fig. 8)"),
    "cluster-frequencies": (_fig_cluster_frequencies, "Omega_N/Omega_1 vs N and vs N/(2 pi R) (Fig. 9)"),
    "limit-cycle-velocity": (_fig_limit_cycle_velocity, "<Omega> in the limit cycle vs R/a (Fig. 10)"),
}
"""The paper's figures: name -> (builder(res, fig, **options), description)."""

PAPER_OPTIONS = {"clusters": {"ns", "radius", "frequencies"}, "drafting": {"point", "ensemble", "count"}}
"""Options a paper figure takes (the others draw every point of the file)."""


__all__ = ["CLUSTER_SIZES", "DEFAULT_SIZES", "PAPER_FIGURES", "PAPER_OPTIONS", "clusters_figure", "drafting_figure",
           "mode_theory", "paper_mode_counts", "velocity_table"]
