"""The runs of the paper's sections 4 and 5: limit cycles from perturbed regular clusters.

Each function simulates, analyses and returns a :class:`CycleRun` (the
trajectory plus per-ensemble numbers); the sweep files of ``sweeps/`` run the
same physics declaratively.  Defaults are the measured cheapest settings
that get the numbers right:

* RPY with the default repulsion is stiff in contact: fixed-step RK4 at the
  paper's one degree per step fails (``OVERLAP``) as soon as a drafting pair
  forms, and needs 1/128 degree.  The default here is the point of the
  speed-accuracy chart (``sweeps/speed_accuracy.toml``) on its Pareto front at
  an error of ~4e-8 in <Omega> and ~1e-8 in omega*: adaptive Dormand-Prince
  ``rk45`` at ``rtol = 1e-8`` (N = 3, R/a = 10, K = 10: 0.8 CPU s per ensemble
  to tau = 985).  The Rosenbrock ``ros2`` is cheapest at loose tolerances
  (3e-5 at 0.15 s with rtol = 1e-3) and the method of choice for stiffer
  repulsions (see the stability map).
* Frames every 6 degrees, 0.105 tau (:data:`RECORD_INTERVAL`; the analysis
  interpolates Poincare crossings linearly between frames, which limits
  <Omega> and omega* to ~2e-7 when two runs use different frame grids).
* ``t_end``: by default the transition time estimated from the fastest
  linear growth rate, ``1.5 ln(0.3 / amplitude) / max Re(lambda)``, plus
  ``cycle_window`` (600 tau: ~18 periods at R/a = 10); the analysis starts
  where that window begins.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from .. import analysis
from ..analysis.linear_stability import stability
from ..checks import positive_real
from ..device.evaluate import regular_frequency
from ..display import compact_repr
from ..engine.continuation import compacted, extended, frames_done, kept_from, resumable, simulate_in_segments
from ..engine.memory import memory_estimate, require_memory
from ..engine.simulate import DEFAULT_DT, Trajectory, simulate, step_plan
from ..engine.tableaus import tableau
from ..io.durable import written_h5
from ..model.scene import Scene, perturbed_clusters

LIMIT_CYCLE_RUN = {"integrator": "rk45", "rtol": 1e-8, "atol": 1e-10}
CYCLE_ANALYSES = ("limit_cycle", "cycle_type", "characteristic_frequency", "harmonic_ratios")
"""The analyses of a limit-cycle run, for its memory estimate."""
RECORD_INTERVAL = 6 * DEFAULT_DT
"""Frames every 6 degrees of a lone sphere's orbit (0.105 tau): a whole number of steps for
``dt = DEFAULT_DT / k``, so runs at different steps share one frame grid and the analysis
(which interpolates between frames) compares like with like."""


@dataclasses.dataclass
class CycleRun:
    """A limit-cycle run and its numbers, (E,) arrays unless noted.

    What :func:`limit_cycle_run` returns; each parameter is kept as the attribute of the same name.

    Parameters
    ----------
    traj : Trajectory
        The run, positions (T, E, N, 3) in ``a``.
    start : float
        Reduced time tau where the analysed window begins (it ends at ``traj.t[-1]``).
    omega_n : float
        ``Omega_N / Omega_1`` of the regular cluster.
    periodic : numpy.ndarray
        (E,) bool, a limit cycle was found in the window (:func:`~warp_vortex.limit_cycle`).
    cycle_type : numpy.ndarray
        (E,) strings of :func:`~warp_vortex.cycle_type`.
    mean_frequency : numpy.ndarray
        (E,) ``<Omega> / Omega_1`` over whole periods.
    period : numpy.ndarray
        (E,) labelled period, reduced time tau (NaN where not periodic).
    omega_star : numpy.ndarray
        (E,) characteristic frequency ``omega*``, units ``Omega_1``.
    harmonic_ratios : numpy.ndarray
        (E, 2): ``|2nd| / |1st|`` and ``|3rd| / |1st|`` (dimensionless).
    transition_time : numpy.ndarray
        (E,) reduced time tau of the transition into the cycle (NaN where not seen or not kept).
    velocity_range : numpy.ndarray
        (E, 2): min, max of the mean angular velocity in the cycle, units ``Omega_1``.
    wall_time : float
        Seconds the run took.
    cpu_time : float
        Process CPU seconds: robust to other jobs on the machine.

    Examples
    --------
    >>> import warp_vortex as wv
    >>> run = wv.limit_cycle_run(wv.Scene(3, 10.0, 10.0), count=2)
    >>> run.cycle_type.tolist(), run.harmonic_ratios.shape
    (['drafting', 'drafting'], (2, 2))
    >>> print(run.table()[0])
      ensemble 0: drafting  <Omega> = 1.4741... period = 32.84... omega* = 0.191...
    >>> run.write("cycle.h5", "limit_cycle_run(Scene(3, 10.0, 10.0), count=2)")
    >>> with wv.open_results("cycle.h5") as res:
    ...     res.point_summary(0)["cycle_type"].tolist()
    ['drafting', 'drafting']
    """

    __repr__ = compact_repr

    traj: Trajectory
    start: float
    omega_n: float
    periodic: np.ndarray
    cycle_type: np.ndarray
    mean_frequency: np.ndarray
    period: np.ndarray
    omega_star: np.ndarray
    harmonic_ratios: np.ndarray        # (E, 2): |2nd| / |1st| and |3rd| / |1st|
    transition_time: np.ndarray
    velocity_range: np.ndarray         # (E, 2): min, max of the mean angular velocity in the cycle
    wall_time: float
    cpu_time: float                    # process CPU seconds: robust to other jobs on the machine

    def write(self, path: str | os.PathLike, note: str) -> None:
        """Store the run and its numbers as a one-point results file.

        ``warp-vortex show`` and :func:`warp_vortex.open_results` read it.  The summaries carry the names
        and units of :data:`warp_vortex.io.results.SUMMARY_FIELDS` (``cycle_frequency`` is the <Omega>
        printed here, over whole periods).  Needs h5py.

        Parameters
        ----------
        path : str or os.PathLike
            The new HDF5 file (written beside and moved into place when complete).
        note : str
            Takes the place of the sweep text (e.g. the command line).
        """
        from ..io.results import Summary, create_results, write_point

        scene, traj = self.traj.scene, self.traj
        window = {"window": np.array([self.start, traj.t[-1]]), "analysis": "limit_cycle_run"}
        summaries = {key: Summary(np.asarray(values), attrs=window) for key, values in (
            ("limit_cycle", self.periodic), ("cycle_frequency", self.mean_frequency), ("period", self.period),
            ("omega_star", self.omega_star), ("harmonic_ratio_2", self.harmonic_ratios[:, 0]),
            ("harmonic_ratio_3", self.harmonic_ratios[:, 1]), ("transition_time", self.transition_time),
            ("cycle_type", self.cycle_type))}
        for k, which in enumerate(("min", "max")):
            summaries[f"velocity_{which}"] = Summary(self.velocity_range[:, k], "Omega_1",
                                                     f"{which} of the mean angular velocity dPhi/dtau in the cycle",
                                                     window)
        with written_h5(path, track_order=True) as f:
            create_results(f, note, device=traj.provenance.get("device"), precision=scene.precision,
                           integrator=traj.integrator, points_total=1)
            write_point(f, 0, scene, traj, summaries,
                        attrs={"t_end": float(traj.t[-1]), "omega_n": self.omega_n, "cycle_start": self.start})

    def table(self) -> list[str]:
        """Format the numbers of each ensemble as a line of text.

        Returns
        -------
        list of str
            One line per ensemble: cycle type, <Omega> and its range, period, omega*, harmonic ratios and
            transition time (units ``Omega_1`` and tau).
        """
        lines = []
        for e in range(len(self.periodic)):
            lines.append(
                f"  ensemble {e}: {self.cycle_type[e]:9s} <Omega> = {self.mean_frequency[e]:.6f}  "
                f"range [{self.velocity_range[e, 0]:.4f}, {self.velocity_range[e, 1]:.4f}]  "
                f"period = {self.period[e]:.4f}  omega* = {self.omega_star[e]:.6f}  "
                f"ratios 2nd/1st = {self.harmonic_ratios[e, 0]:.4f} 3rd/1st = {self.harmonic_ratios[e, 1]:.4f}  "
                f"transition at tau = {self.transition_time[e]:.1f}")
        return lines


def transition_estimate(scene: Scene, amplitude: float) -> float:
    """Reduced time by which perturbations of relative size ``amplitude`` reach ~0.3 (linear theory)."""
    if not 0.0 < amplitude < 0.3:
        raise ValueError(f"amplitude = {amplitude!r} is invalid for the transition estimate: the time for a "
                         f"perturbation to grow to ~0.3 needs 0 < amplitude < 0.3 (or give t_end)")
    result = stability(scene)
    growth = float(np.max(result.eigenvalues.real))
    if growth <= result.tolerance:
        raise ValueError(f"the regular cluster of {scene} is linearly stable or marginal (largest growth rate "
                         f"{growth:.3g} <= tolerance {result.tolerance:.3g}): no limit cycle to reach")
    return 1.5 * math.log(0.3 / amplitude) / growth


def limit_cycle_run(scene: Scene, count: int = 1, amplitude: float = 0.01, seed: int = 0,
                    t_end: float | None = None, cycle_window: float = 600.0, initial: ArrayLike | None = None,
                    device: str | None = None, progress: bool | None = None, extensions: int = 4,
                    checkpoint: Callable[[Trajectory], None] | None = None, resume: Trajectory | None = None,
                    keep_transient: bool = True, **run) -> CycleRun:
    """Simulate ``count`` randomly perturbed regular clusters into the limit cycle and analyse it.

    Without ``t_end`` the run lasts :func:`transition_estimate` + ``cycle_window`` and is continued by
    another ``cycle_window`` (up to ``extensions`` times; the adaptive controller
    starts afresh, and failed ensembles are not simulated again) while some running
    ensemble is not yet periodic over the last window (its periodic tail must
    begin in the window's first quarter): random starts project
    differently on the unstable modes, so some take longer than the estimate.
    The analysis always uses the last ``cycle_window``.

    ``checkpoint``: a callable that is given the trajectory so far after every segment: with it the run
    to ``t_end`` goes in segments of about ``cycle_window``, each continued from the last frame with the
    adaptive controller's next step (``Trajectory.next_step``), which agrees with one unsegmented run to
    rounding (1e-14 in the positions).  ``resume``: such a trajectory, from a checkpoint of the same call;
    the run goes on from it and ends as the uninterrupted checkpointed run would have, bit for bit.

    ``keep_transient``: False keeps only the frames of the analysed window (from ``t_end - cycle_window`` on;
    an extension drops the frames that leave it), for many ensembles with long transients whose frames
    would not fit in memory.  The numbers are the same to rounding (measured: 4e-12 relative in
    ``velocity_range``, 1e-13 in the others; the phases unwrap from another frame) but ``transition_time``
    (NaN: the transition is not kept); ``traj.t`` starts at the last frame at or before the window's start.

    Parameters
    ----------
    scene : Scene
        The ring.
    count : int, default 1
        The number E of ensembles.
    amplitude : float, default 0.01
        Relative random displacement of the regular clusters (:func:`perturbed_clusters`).
    seed : int, default 0
        Seed of the random displacements.
    t_end : float or None, default None
        Reduced end time tau (None: the transition estimate + ``cycle_window``, extended as above).
    cycle_window : float, default 600.0
        Length of the analysed window at the end of the run, reduced time tau.
    initial : array_like or None, default None
        (E, N, 3) or (N, 3) starting positions in units ``a``, replacing the random perturbation.
    device : str or None, default None
        Warp device name (None: ``"cpu"``).
    progress : bool or None, default None
        Show a progress bar on stderr (None: when stderr is a tty).
    extensions : int, default 4
        Most extensions by ``cycle_window`` without ``t_end``.
    checkpoint : callable or None, default None
        ``checkpoint(traj)`` after every segment (see above).
    resume : Trajectory or None, default None
        A trajectory from a checkpoint of the same call, to go on from.
    keep_transient : bool, default True
        False keeps only the frames of the analysed window (see above).
    **run
        Overrides of :data:`LIMIT_CYCLE_RUN` (``rk45``, ``rtol = 1e-8``, ``atol = 1e-10``): any
        :func:`simulate` keyword, e.g. ``integrator``, ``dt``, ``record_every``.

    Returns
    -------
    CycleRun
        The trajectory and the (E,) numbers of the last ``cycle_window``.

    Examples
    --------
    >>> import warp_vortex as wv
    >>> run = wv.limit_cycle_run(wv.Scene(3, 10.0, 10.0), count=2)
    >>> run.traj.positions.shape[1:], run.cycle_type.tolist()
    ((2, 3, 3), ['drafting', 'drafting'])
    >>> run.mean_frequency.round(4), run.omega_star.round(3)
    (array([1.4741, 1.4741]), array([0.191, 0.191]))
    """
    cycle_window = positive_real("cycle_window", cycle_window, "the analysed window must be a finite reduced time > 0")
    if t_end is not None:
        t_end = positive_real("t_end", t_end, "must be a finite reduced time > 0")
    if "dt" in run:
        run["dt"] = positive_real("dt", run["dt"], "must be a finite reduced step > 0")
    if t_end is not None and not t_end > cycle_window:
        raise ValueError(f"t_end = {t_end!r} is invalid: the cycle is analysed over the last cycle_window = "
                         f"{cycle_window:g} tau, so t_end must exceed it (or leave t_end out for the "
                         f"estimated transition time + cycle_window)")
    options = {**LIMIT_CYCLE_RUN, **run}
    if not (tableau(options["integrator"]).adaptive and options.get("adaptive") in (None, True)):
        for name in ("rtol", "atol"):  # the defaults' tolerances do not apply to a fixed step
            if name not in run:
                options.pop(name)
    automatic = t_end is None
    if automatic:
        t_end = transition_estimate(scene, amplitude) + cycle_window
    dt = options.pop("dt", DEFAULT_DT)
    every = max(1, round(RECORD_INTERVAL / dt)) if "record_every" not in options else options.pop("record_every")
    if cycle_window < 6 * every * dt:
        raise ValueError(f"cycle_window = {cycle_window!r} is invalid: the analysis needs at least 6 frames and "
                         f"frames come every {every * dt:.4g} tau, so cycle_window >= {6 * every * dt:.4g}")
    longest = t_end + (extensions * cycle_window if automatic else 0.0)  # the run with every extension
    require_memory(memory_estimate(
        scene, count if initial is None else len(np.reshape(initial, (-1, scene.n, 3))), longest, dt,
        options["integrator"], every, 0.0 if keep_transient is True else max(0.0, longest - cycle_window), device,
        options.get("threads"), options.get("adaptive"), options.get("kernel_layout", "auto"), CYCLE_ANALYSES,
        cycle_window if automatic or checkpoint is not None or resume is not None else None), "the cycle run")
    x0 = perturbed_clusters(scene, count, amplitude, seed) if initial is None else initial
    if not isinstance(keep_transient, (bool, np.bool_)):
        raise ValueError(f"keep_transient = {keep_transient!r} is invalid: must be True (all frames) or False "
                         "(only the analysed window's)")
    clock, cpu = time.perf_counter(), time.process_time()
    frames, dtau = step_plan(t_end, dt, every)
    frame = every * dtau
    segment = max(1, round(cycle_window / frame))  # frames of a checkpointed segment and of an extension
    common = {"record_every": every, "device": device, "progress": progress, **options}
    window = lambda end: 0.0 if keep_transient else max(0.0, end - cycle_window)  # record_from, run to end
    if resume is not None and frames_done(resume, frame) > frames:  # interrupted in the extensions
        traj = resumable(resume, x0, frames + (extensions if automatic else 0) * segment, frame)
    elif checkpoint is None and resume is None:
        traj = simulate(scene, x0, t_end, dt=dt, record_from=window(frames * frame), **common)
    else:
        traj = simulate_in_segments(scene, x0, t_end, cycle_window, checkpoint, resume, dt=dt,
                                    record_from=window(frames * frame), **common)
    omega_n = regular_frequency(scene)
    lc = analysis.limit_cycle(traj, start=traj.t[-1] - cycle_window, omega_n=omega_n)
    for _ in range(extensions - (frames_done(traj, frame) - frames) // segment if automatic else 0):
        window_start = traj.t[-1] - cycle_window
        settled = lc.periodic & (lc.onset <= window_start + 0.25 * cycle_window)
        if not np.any(~settled & traj.ok):
            break
        traj = extended(scene, traj, segment * frame, frame / every,
                        record_from=window((frames_done(traj, frame) + segment) * frame), **common)
        if checkpoint is not None:
            checkpoint(traj)
        lc = analysis.limit_cycle(traj, start=traj.t[-1] - cycle_window, omega_n=omega_n)
    traj = compacted(kept_from(traj, window(float(traj.t[-1]))))  # a resumed checkpoint may keep more
    start = traj.t[-1] - cycle_window
    return CycleRun(
        traj=traj, start=start, omega_n=omega_n, periodic=lc.periodic,
        cycle_type=analysis.cycle_type(traj, start=start),
        mean_frequency=lc.mean_frequency, period=lc.period,
        omega_star=analysis.characteristic_frequency(traj, start=start),
        harmonic_ratios=analysis.harmonic_ratios(traj, start=start),
        transition_time=lc.transition_time if keep_transient else np.full(len(lc.periodic), np.nan),
        velocity_range=lc.velocity_range,
        wall_time=time.perf_counter() - clock, cpu_time=time.process_time() - cpu,
    )


def dynamic_transition(stiffness: float, radius: float = 10.0, mobility: str = "rpy", **kwargs) -> CycleRun:
    """N = 3 from a perturbed regular cluster into the limit cycle (the paper's Fig. 4: K = 10, 100).

    ``stiffness``: K = K_r R / F_phi; ``radius``: R/a; ``kwargs`` go to :func:`limit_cycle_run`.
    """
    return limit_cycle_run(Scene(3, radius, stiffness, mobility=mobility), **kwargs)


def omega_star_vs_radius(radii, stiffnesses, mobility: str = "rpy", **kwargs) -> np.ndarray:
    """omega* (units Omega_1) of the N = 3 limit cycle, (len(stiffnesses), len(radii)), ensemble 0 of each run
    (``radii`` R/a, ``stiffnesses`` K)."""
    return np.array([[dynamic_transition(k, r, mobility, **kwargs).omega_star[0] for r in radii]
                     for k in stiffnesses])


def limit_cycle_velocity_vs_radius(radii, stiffnesses, mobility: str = "rpy", **kwargs) -> dict:
    """<Omega> in the N = 3 limit cycle with its range, and Omega_3 of the regular cluster, vs R/a.

    Returns ``mean_frequency`` (len(stiffnesses), len(radii)), ``velocity_range`` (len(stiffnesses),
    len(radii), 2) (min and max of dPhi/dtau) and ``omega_3`` (len(radii),), all in Omega_1.
    """
    runs = [[dynamic_transition(k, r, mobility, **kwargs) for r in radii] for k in stiffnesses]
    return {
        "mean_frequency": np.array([[c.mean_frequency[0] for c in row] for row in runs]),
        "velocity_range": np.array([[c.velocity_range[0] for c in row] for row in runs]),
        "omega_3": np.array([regular_frequency(Scene(3, r, 10.0, mobility=mobility)) for r in radii]),
    }


def four_spheres(stiffness: float, radius: float = 10.0, **kwargs) -> CycleRun:
    """N = 4 in weak (K ~ 1) and medium traps: compact rotating clusters, passing and worm cycles.

    ``stiffness``: K; ``radius``: R/a; ``kwargs`` go to :func:`limit_cycle_run`.
    """
    return limit_cycle_run(Scene(4, radius, stiffness), **kwargs)
