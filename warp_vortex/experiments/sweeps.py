"""Declarative parameter sweeps: a TOML file in, one resumable HDF5 results file out.

Sweep file format
-----------------
Four tables, parsed with :mod:`tomllib`; every key is checked before any
work starts (unknown tables or keys, wrong types, empty grids and invalid
scenes raise :class:`SweepError` naming the key)::

    [scene]            # any Scene field; a list makes it a grid axis
    n = 3
    radius = [10.0, 20.0]
    stiffness = 10.0
    mobility = "rpy"   # also: repulsion_strength, repulsion_exponent, precision

    [ensembles]        # the E initial states of every grid point
    count = 2          # E (default 1)
    perturbation = "random"   # "random" (default) or "mode"
    amplitude = 0.01   # default 0.01, in [0, 1)
    seed = 0           # "random" only (default 0); the same seed at every point
    # mode = 4         # "mode" only, required: index in [0, 2N) into stability(scene).modes
    # phase = 0.0      # "mode" only: ensemble e starts at phase + 2 pi e / count
                       # (warp_vortex.mode_perturbation; "random": perturbed_clusters)

    [run]
    t_end = 20.0       # required: reduced end time tau = Omega_1 t
    # dt = 0.01        # reduced step; omitted: warp_vortex.DEFAULT_DT = pi/180
    integrator = "rk4" # default rk4
    record_every = 10  # steps between stored frames (default 10)
    # record_from = 500.0  # keep only the frames from this reduced time on (default 0: all);
                       # for many ensembles with long transients (see warp_vortex.engine.simulate)
    device = "cpu"     # default cpu; run_sweep(device=...) / --device overrides it
    # rtol, atol, h_min (numbers), max_steps (integer), adaptive (true/false):
    # for the adaptive integrators only, passed on to simulate (defaults there)

    [analysis]
    compute = ["stability", "mean_frequency"]   # names of ANALYSES (default: none)
    # start = 10.0     # window of the trajectory analyses, tau (default: the whole run)
    # stop = 20.0
    # tolerance = 1e-3 # limit_cycle / cycle_type return tolerance (default 1e-3)
    # particle = 0     # sphere analysed by characteristic_frequency, harmonic_ratios, spectrum
    # stability_method = "numeric"   # or "oseen-analytic"

Types: integers for ``n``, ``repulsion_exponent``, ``count``, ``seed``,
``mode``, ``record_every``, ``particle``; numbers (integer or float) for
the real fields; strings for names.  Only ``[scene]`` values may be lists.

Grid order: the list-valued Scene fields are the grid axes, taken in the
order of the Scene fields (``n, radius, stiffness, mobility,
repulsion_strength, repulsion_exponent, precision``), whatever their order
in the file, and expanded as a Cartesian product with the *last* axis
varying fastest (row-major, like nested for loops); values in the order
listed.  Point ``i`` is the flat row-major index; ``/points/<i>`` in the file.

Analyses (:data:`ANALYSES`; :func:`register_analysis` adds more):
``stability`` (per scene), ``mean_frequency``, ``limit_cycle``,
``characteristic_frequency``, ``harmonic_ratios``, ``cycle_type``,
``passings`` (per ensemble, into ``summary/``) and ``spectrum``.  All but
``stability`` use :mod:`warp_vortex.analysis`, imported only when such an
analysis is requested; if it is missing, the sweep is refused before any
work.  ``min_gap`` is always stored.

Running and resuming
--------------------
:func:`run_sweep` (command line: ``sweep FILE.toml -o OUT.h5``) computes
one grid point at a time; each finished point is written into a file of
its own and named in the index ``OUT.h5`` before the next starts, and the
finished sweep is packed into one file (:mod:`warp_vortex.io.sweep_store`),
so neither a killed process nor a failed write (no space, an I/O error)
costs a finished point.  Running the same sweep again on the same output
resumes: finished points are skipped, never rewritten.  A file made from a
different sweep text (compared exactly, comments and spacing included) is
refused and left untouched; so is a file that is not a results file.  One
process at a time writes an output: a second sweep on it is refused at once
(:func:`warp_vortex.io.durable.exclusive`).
A progress line over the grid points is redrawn on stderr.
"""

from __future__ import annotations

import dataclasses
import difflib
import inspect
import itertools
import json
import math
import os
import pathlib
import time
import tomllib
import warnings
from collections.abc import Callable

import numpy as np

from ..engine.memory import memory_estimate, require_memory
from ..engine.progress import Progress
from ..engine.simulate import Status, simulate
from ..io.toml_input import check_keys
from ..model.scene import Scene, perturbed_clusters


class SweepError(ValueError):
    """A sweep file or output that cannot be used; the message names the key or the reason."""


class OtherSweepError(SweepError):
    """The output was made by a different sweep text: it is neither resumed nor overwritten."""


# --------------------------------------------------------------------------- schema

SCENE_FIELDS = tuple(f.name for f in dataclasses.fields(Scene))
_INT, _REAL, _STR, _BOOL, _ANY = "an integer", "a number", "a string", "true or false", "a value"
_SCENE_TYPES = {"n": _INT, "radius": _REAL, "stiffness": _REAL, "mobility": _STR, "repulsion_strength": _REAL,
                "repulsion_exponent": _INT, "precision": _STR}
_TABLES = {
    "scene": {name: _SCENE_TYPES.get(name, _ANY) for name in SCENE_FIELDS},
    "ensembles": {"count": _INT, "perturbation": _STR, "amplitude": _REAL, "seed": _INT, "mode": _INT,
                  "phase": _REAL},
    "run": {"t_end": _REAL, "dt": _REAL, "integrator": _STR, "record_every": _INT, "device": _STR,
            "rtol": _REAL, "atol": _REAL, "h_min": _REAL, "max_steps": _INT, "adaptive": _BOOL,
            "checkpoint_every": _REAL, "record_from": _REAL},
    "analysis": {"compute": "a list of strings", "start": _REAL, "stop": _REAL, "tolerance": _REAL,
                 "particle": _INT, "stability_method": _STR},
}
PERTURBATIONS = ("random", "mode")
ADAPTIVE_KEYS = ("rtol", "atol", "h_min", "max_steps", "adaptive")


def _is_type(value, kind) -> bool:
    if kind == _INT:
        return isinstance(value, int) and not isinstance(value, bool)
    if kind == _REAL:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind == _BOOL:
        return isinstance(value, bool)
    if kind == _ANY:
        return isinstance(value, (bool, int, float, str))
    return isinstance(value, str)


def _typename(value) -> str:
    return type(value).__name__


@dataclasses.dataclass(frozen=True)
class Ensembles:
    count: int = 1
    perturbation: str = "random"
    amplitude: float = 0.01
    seed: int = 0
    mode: int | None = None
    phase: float = 0.0

    def initial(self, scene: Scene) -> np.ndarray:
        """The (E, N, 3) initial positions for ``scene``."""
        if self.perturbation == "random":
            return perturbed_clusters(scene, self.count, self.amplitude, self.seed)
        from ..analysis.linear_stability import mode_perturbation

        out = []
        for e in range(self.count):
            phase = self.phase + 2.0 * math.pi * e / self.count
            try:
                out.append(mode_perturbation(scene, self.mode, self.amplitude, phase=phase))
            except ValueError as err:
                raise SweepError(f"[ensembles] ensemble {e} starts at phase + 2 pi e / count = {phase:.6g}: {err} "
                                 "(a real mode has only the directions +v and -v: count <= 2)") from None
        return np.stack(out)

    def attrs(self) -> dict:
        return {"ensembles": self.count, "perturbation": self.perturbation, "amplitude": float(self.amplitude),
                "seed": int(self.seed), "mode": -1 if self.mode is None else int(self.mode),
                "phase": float(self.phase)}


@dataclasses.dataclass(frozen=True)
class RunSettings:
    t_end: float
    dt: float | None = None
    integrator: str = "rk4"
    record_every: int = 10
    device: str = "cpu"
    engine_options: tuple[tuple[str, object], ...] = ()
    """Options of the adaptive integrators given in the file (rtol, atol, h_min, max_steps, adaptive),
    passed on to simulate."""
    checkpoint_every: float | None = None
    """Reduced time between checkpoints of a running point (None: a point runs in one go)."""
    record_from: float = 0.0
    """Reduced time from which frames are kept (simulate's ``record_from``)."""

    def frames(self) -> tuple[int, float]:
        """(number of frames after the first, reduced step actually used)."""
        from ..engine.simulate import step_plan

        return step_plan(self.t_end, self.dt, self.record_every)

    def times(self) -> np.ndarray:
        """(T,) the reduced times of the frames kept."""
        from ..engine.simulate import first_kept

        frames, dtau = self.frames()
        frame = dtau * self.record_every
        return np.arange(first_kept(self.record_from, frame, frames, self.t_end), frames + 1) * frame


@dataclasses.dataclass(frozen=True)
class AnalysisSettings:
    compute: tuple[str, ...] = ()
    start: float | None = None
    stop: float | None = None
    tolerance: float = 1e-3
    particle: int = 0
    stability_method: str = "numeric"

    def window(self, t: np.ndarray) -> list[float]:
        return [float(t[0] if self.start is None else self.start), float(t[-1] if self.stop is None else self.stop)]


@dataclasses.dataclass(frozen=True)
class Sweep:
    """A parsed, validated sweep: the grid of scenes and how to run and analyse each point."""

    text: str
    axes: tuple[tuple[str, tuple], ...]
    scenes: tuple[Scene, ...]
    grid_indices: tuple[tuple[int, ...], ...]
    ensembles: Ensembles
    run: RunSettings
    analysis: AnalysisSettings
    source: str = "<text>"

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(v) for _, v in self.axes)

    def __len__(self) -> int:
        return len(self.scenes)

    @property
    def precision(self) -> str:
        return ",".join(sorted({s.precision for s in self.scenes}))

    def describe(self) -> str:
        axes = " x ".join(f"{name} ({len(v)})" for name, v in self.axes) or "a single scene"
        an = ", ".join(self.analysis.compute) or "none"
        e = self.ensembles
        how = f"random amplitude {e.amplitude:g}, seed {e.seed}" if e.perturbation == "random" else \
            f"mode {e.mode} amplitude {e.amplitude:g}"
        dt = "default" if self.run.dt is None else f"{self.run.dt:g}"
        return (f"{len(self)} points over {axes}; {e.count} ensembles each ({how}); t_end = {self.run.t_end:g} tau, "
                f"dt = {dt}, {self.run.integrator}, every {self.run.record_every} steps; analyses: {an}")


def _check_scalar(table: str, key: str, value, kind):
    if not _is_type(value, kind):
        raise SweepError(f"[{table}] {key} = {value!r} ({_typename(value)}) is invalid: expected {kind}")
    if kind == _REAL and not math.isfinite(value):
        raise SweepError(f"[{table}] {key} = {value!r} is invalid: must be finite")
    return value


def parse_sweep(text: str, source: str = "<text>") -> Sweep:
    """Parse and validate a sweep's TOML text; every scene of the grid is built.

    Parameters
    ----------
    text : str
        The sweep file's text (the module docstring's format).
    source : str, default "<text>"
        Where the text came from, for the messages.

    Returns
    -------
    Sweep
        The grid of scenes and the ensemble, run and analysis settings.

    Raises
    ------
    SweepError
        For invalid TOML, an unknown table or key, a wrong type, an empty grid or an invalid scene,
        naming the key.

    Examples
    --------
    >>> from warp_vortex.experiments.sweeps import parse_sweep
    >>> sweep = parse_sweep("[scene]\\nn = 3\\nradius = [10.0, 20.0]\\nstiffness = 10.0\\n[run]\\nt_end = 20.0")
    >>> len(sweep), [s.radius for s in sweep.scenes]
    (2, [10.0, 20.0])
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SweepError(f"{source} is not valid TOML: {err}") from None
    for key, value in data.items():
        if key not in _TABLES:
            what = f"table [{key}]" if isinstance(value, dict) else f"top-level key {key!r}"
            raise SweepError(f"unknown {what}; allowed tables: {', '.join('[' + t + ']' for t in _TABLES)}")
        if not isinstance(value, dict):
            raise SweepError(f"{key} must be a table [{key}], got {_typename(value)}")
    if "scene" not in data:
        raise SweepError("the table [scene] is required (with at least n, radius and stiffness)")
    if "run" not in data:
        raise SweepError("the table [run] is required (with at least t_end)")
    for table, allowed in _TABLES.items():
        check_keys(table, data.get(table, {}), allowed, source, SweepError)

    # [scene]: scalars or non-empty lists; the grid axes in Scene field order
    scene = data["scene"]
    for key in ("n", "radius", "stiffness"):
        if key not in scene:
            raise SweepError(f"[scene] {key} is required")
    fixed, axes = {}, []
    for key in SCENE_FIELDS:
        if key not in scene:
            continue
        value, kind = scene[key], _TABLES["scene"][key]
        if isinstance(value, list):
            if not value:
                raise SweepError(f"[scene] {key} = [] is an empty list: the grid would have no points")
            for item in value:
                if isinstance(item, list):
                    raise SweepError(f"[scene] {key}: nested lists are not allowed")
                _check_scalar("scene", f"{key} (list element)", item, kind)
            axes.append((key, tuple(value)))
        else:
            fixed[key] = _check_scalar("scene", key, value, kind)
    scenes, indices = [], []
    for idx in itertools.product(*(range(len(v)) for _, v in axes)):
        kwargs = dict(fixed)
        kwargs.update({name: values[i] for (name, values), i in zip(axes, idx)})
        try:
            scenes.append(Scene(**kwargs))
        except ValueError as err:
            where = ", ".join(f"{name} = {values[i]!r}" for (name, values), i in zip(axes, idx))
            point = f"grid point {len(scenes)} ({where})" if axes else "the scene"
            raise SweepError(f"[scene] {point} is invalid: {err}") from None
        indices.append(tuple(idx))

    # [ensembles]
    ens = data.get("ensembles", {})
    for key, value in ens.items():
        _check_scalar("ensembles", key, value, _TABLES["ensembles"][key])
    count = ens.get("count", 1)
    if count < 1:
        raise SweepError(f"[ensembles] count = {count} is invalid: must be >= 1")
    pert = ens.get("perturbation", "random")
    if pert not in PERTURBATIONS:
        raise SweepError(f"[ensembles] perturbation = {pert!r} is invalid; allowed: {', '.join(PERTURBATIONS)}")
    amplitude = float(ens.get("amplitude", 0.01))
    if not 0.0 <= amplitude < 1.0:
        raise SweepError(f"[ensembles] amplitude = {amplitude!r} is invalid: must be in [0, 1)")
    if pert == "random":
        for key in ("mode", "phase"):
            if key in ens:
                raise SweepError(f"[ensembles] {key} is only for perturbation = \"mode\"")
        seed = ens.get("seed", 0)
        if seed < 0:
            raise SweepError(f"[ensembles] seed = {seed} is invalid: must be >= 0")
        ensembles = Ensembles(count, pert, amplitude, seed)
    else:
        if "seed" in ens:
            raise SweepError("[ensembles] seed is only for perturbation = \"random\"")
        if "mode" not in ens:
            raise SweepError("[ensembles] mode (an eigenmode index) is required with perturbation = \"mode\"")
        mode = ens["mode"]
        for i, s in enumerate(scenes):
            if not 0 <= mode < 2 * s.n:
                raise SweepError(f"[ensembles] mode = {mode} is invalid at grid point {i} (n = {s.n}): "
                                 f"must be in [0, {2 * s.n})")
        ensembles = Ensembles(count, pert, amplitude, 0, mode, float(ens.get("phase", 0.0)))

    # [run]
    run = data["run"]
    for key, value in run.items():
        _check_scalar("run", key, value, _TABLES["run"][key])
    if "t_end" not in run:
        raise SweepError("[run] t_end is required")
    if run["t_end"] <= 0:
        raise SweepError(f"[run] t_end = {run['t_end']!r} is invalid: must be > 0")
    if "dt" in run and run["dt"] <= 0:
        raise SweepError(f"[run] dt = {run['dt']!r} is invalid: must be > 0 (omit it for the default pi/180)")
    if run.get("record_every", 10) < 1:
        raise SweepError(f"[run] record_every = {run['record_every']} is invalid: must be >= 1")
    from ..engine.tableaus import TABLEAUS

    if run.get("integrator", "rk4") not in TABLEAUS:
        raise SweepError(f"[run] integrator = {run['integrator']!r} is unknown; allowed: {', '.join(TABLEAUS)}")
    adaptive = []
    integrator = run.get("integrator", "rk4")
    for key in ADAPTIVE_KEYS:
        if key not in run:
            continue
        if key not in inspect.signature(_engine_simulate()).parameters:
            raise SweepError(f"[run] {key} is not supported by this version of warp_vortex.engine.simulate")
        if not getattr(TABLEAUS[integrator], "adaptive", False):
            raise SweepError(f"[run] {key} is only for adaptive integrators; "
                             f"integrator = {integrator!r} has a fixed step")
        if key != "adaptive" and run[key] <= 0:
            raise SweepError(f"[run] {key} = {run[key]!r} is invalid: must be > 0")
        adaptive.append((key, run[key]))
    every = run.get("checkpoint_every")
    if every is not None and not 0 < every < math.inf:
        raise SweepError(f"[run] checkpoint_every = {every!r} is invalid: must be a reduced time > 0")
    if every is not None and "max_steps" in run:
        raise SweepError("[run] max_steps is invalid with checkpoint_every: the step budget counts per segment")
    record_from = run.get("record_from", 0.0)
    if not 0 <= record_from <= run["t_end"]:
        raise SweepError(f"[run] record_from = {record_from!r} is invalid: frames are kept from a reduced time in "
                         f"[0, t_end = {run['t_end']:g}]")
    settings = RunSettings(t_end=float(run["t_end"]), dt=None if "dt" not in run else float(run["dt"]),
                           integrator=integrator, record_every=run.get("record_every", 10),
                           device=run.get("device", "cpu"), engine_options=tuple(adaptive),
                           checkpoint_every=None if every is None else float(every), record_from=float(record_from))
    t = settings.times()

    # [analysis]
    an = data.get("analysis", {})
    compute = an.get("compute", [])
    if not isinstance(compute, list) or not all(isinstance(c, str) for c in compute):
        raise SweepError(f"[analysis] compute = {compute!r} is invalid: expected a list of analysis names")
    for name in compute:
        if name not in ANALYSES:
            raise SweepError(f"[analysis] compute: unknown analysis {name!r}; known: {', '.join(ANALYSES)}")
    if len(set(compute)) != len(compute):
        raise SweepError(f"[analysis] compute = {compute!r} names an analysis twice")
    for key, value in an.items():
        if key != "compute":
            _check_scalar("analysis", key, value, _TABLES["analysis"][key])
    start, stop = an.get("start"), an.get("stop")
    lo, hi = float(t[0]) if start is None else float(start), float(t[-1]) if stop is None else float(stop)
    if not 0.0 <= lo < hi:
        raise SweepError(f"[analysis] start = {start!r}, stop = {stop!r}: the window must satisfy 0 <= start < stop")
    if lo < float(t[0]) - 1e-9 * float(t[-1]):
        raise SweepError(f"[analysis] start = {start!r} is before the first frame kept, tau = {float(t[0]):g} "
                         f"([run] record_from = {settings.record_from:g}): start later or keep more frames")
    if stop is not None and hi > float(t[-1]) * (1 + 1e-12):
        raise SweepError(f"[analysis] stop = {stop!r} is after [run] t_end = {settings.t_end:g}")
    tol = an.get("tolerance", 1e-3)
    if tol <= 0:
        raise SweepError(f"[analysis] tolerance = {tol!r} is invalid: must be > 0")
    particle = an.get("particle", 0)
    for i, s in enumerate(scenes):
        if not 0 <= particle < s.n:
            raise SweepError(f"[analysis] particle = {particle} is invalid at grid point {i} (n = {s.n})")
    from ..analysis.linear_stability import METHODS

    method = an.get("stability_method", "numeric")
    if method not in METHODS:
        raise SweepError(f"[analysis] stability_method = {method!r} is unknown; allowed: {', '.join(METHODS)}")
    analysis = AnalysisSettings(tuple(compute), None if start is None else float(start),
                                None if stop is None else float(stop), float(tol), particle, method)
    frames_in = int(np.sum((t >= lo - 1e-9) & (t <= hi + 1e-9)))
    for name in compute:
        spec = ANALYSES[name]
        if frames_in < spec.min_frames:
            raise SweepError(f"[analysis] compute: {name!r} needs at least {spec.min_frames} frames in the window, "
                             f"which holds {frames_in} (t_end = {settings.t_end:g}, record_every = "
                             f"{settings.record_every}); lengthen the run or record more often")
        _require(spec)
    return Sweep(text=text, axes=tuple(axes), scenes=tuple(scenes), grid_indices=tuple(indices),
                 ensembles=ensembles, run=settings, analysis=analysis, source=source)


def _engine_simulate():
    """The engine's simulate (the module's, whatever this module's name ``simulate`` is bound to)."""
    import importlib

    return importlib.import_module("warp_vortex.engine.simulate").simulate


def load_sweep(path: str | os.PathLike) -> Sweep:
    """Read and parse a sweep file.

    Parameters
    ----------
    path : str or os.PathLike
        A sweep (TOML) file, UTF-8.

    Returns
    -------
    Sweep
        As :func:`parse_sweep` gives it, with ``source`` the path.
    """
    path = pathlib.Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise SweepError(f"cannot read the sweep file {path}: {err.strerror or err}") from None
    except UnicodeDecodeError as err:
        raise SweepError(f"{path} is not a UTF-8 text file (byte {err.start}: {err.reason}); sweep files are "
                         "UTF-8 TOML") from None
    return parse_sweep(text, source=str(path))


def _coerce(path_or_text) -> Sweep:
    if isinstance(path_or_text, Sweep):
        return path_or_text
    if isinstance(path_or_text, pathlib.Path):
        return load_sweep(path_or_text)
    text = str(path_or_text)
    if "\n" in text or "[" in text:
        return parse_sweep(text)
    return load_sweep(text)


# --------------------------------------------------------------------------- analyses

@dataclasses.dataclass(frozen=True)
class Analysis:
    """A named analysis a sweep can request.

    ``kind``: ``"summary"`` (``compute`` returns field -> (E,) array for the
    ``summary/`` group, fields named in ``fields``), ``"stability"`` (returns
    a :class:`~warp_vortex.analysis.linear_stability.Stability`) or ``"spectrum"`` (returns
    ``(omega, a, b, attrs)``).  ``compute(traj, settings, device)``.
    ``requires`` names functions of :mod:`warp_vortex.analysis` it needs.
    """

    name: str
    description: str
    kind: str
    compute: Callable
    fields: tuple[str, ...] = ()
    requires: tuple[str, ...] = ()
    min_frames: int = 2
    window_attrs: tuple[str, ...] = ("window",)


ANALYSES: dict[str, Analysis] = {}


def register_analysis(analysis: Analysis) -> Analysis:
    """Add (or replace) an analysis of the registry."""
    ANALYSES[analysis.name] = analysis
    return analysis


def _analysis_module():
    import importlib

    return importlib.import_module("warp_vortex.analysis")


def _require(spec: Analysis) -> None:
    if not spec.requires:
        return
    try:
        mod = _analysis_module()
    except ImportError as err:
        raise SweepError(f"[analysis] compute: {spec.name!r} needs the module warp_vortex.analysis, which cannot "
                         f"be imported ({err})") from None
    missing = [f for f in spec.requires if not hasattr(mod, f)]
    if missing:
        raise SweepError(f"[analysis] compute: {spec.name!r} needs warp_vortex.analysis."
                         f"{', '.join(missing)}, which is not available")


def _mean_frequency(traj, s, device):
    return {"mean_frequency": _analysis_module().mean_frequency(traj, s.start, s.stop)}


def _limit_cycle(traj, s, device):
    from ..device.evaluate import regular_frequency

    omega_n = regular_frequency(traj.scene, device=device)   # the sweep's device: a GPU host may lack a CPU compiler
    lc = _analysis_module().limit_cycle(traj, s.start, s.stop, tolerance=s.tolerance, omega_n=omega_n)
    return {"limit_cycle": lc.periodic, "regular": lc.regular, "period": lc.period,
            "cycle_frequency": lc.mean_frequency, "transition_time": lc.transition_time, "onset": lc.onset}


def _characteristic(traj, s, device):
    return {"omega_star": _analysis_module().characteristic_frequency(traj, s.start, s.stop, particle=s.particle)}


def _harmonics(traj, s, device):
    r = _analysis_module().harmonic_ratios(traj, s.start, s.stop, particle=s.particle)
    return {"harmonic_ratio_2": r[:, 0], "harmonic_ratio_3": r[:, 1]}


def _cycle_type(traj, s, device):
    return {"cycle_type": _analysis_module().cycle_type(traj, s.start, s.stop, tolerance=s.tolerance)}


def _passings(traj, s, device):
    return {"passings": _analysis_module().passings(traj, s.start, s.stop)}


def _spectrum(traj, s, device):
    omega, a, b = _analysis_module().spectrum(traj, particle=s.particle, start=s.start, stop=s.stop)
    return omega, a, b, {"particle": s.particle, "window_function": "hann", "window": s.window(traj.t)}


def _stability(traj, s, device):
    from ..analysis.linear_stability import stability

    return stability(traj.scene, s.stability_method, device=device)


for _a in (
    Analysis("stability", "eigenvalues and modes of the regular cluster (warp_vortex.stability)", "stability",
             _stability, min_frames=1),
    Analysis("mean_frequency", "mean orbital frequency <Omega>/Omega_1", "summary", _mean_frequency,
             ("mean_frequency",), ("mean_frequency",), 2),
    Analysis("limit_cycle", "limit-cycle flag, period, frequency, transition time", "summary", _limit_cycle,
             ("limit_cycle", "regular", "period", "cycle_frequency", "transition_time", "onset"),
             ("limit_cycle",), 6, ("window", "tolerance")),
    Analysis("characteristic_frequency", "omega*, fundamental of the relative motion", "summary", _characteristic,
             ("omega_star",), ("characteristic_frequency",), 14, ("window", "particle")),
    Analysis("harmonic_ratios", "2nd and 3rd harmonic over the fundamental", "summary", _harmonics,
             ("harmonic_ratio_2", "harmonic_ratio_3"), ("harmonic_ratios",), 14, ("window", "particle")),
    Analysis("cycle_type", "regular / drafting / passing / worm / irregular / failed", "summary", _cycle_type,
             ("cycle_type",), ("cycle_type",), 6, ("window", "tolerance")),
    Analysis("passings", "order changes along the ring", "summary", _passings, ("passings",), ("passings",), 2),
    Analysis("spectrum", "Fourier coefficients of phi_p - <Omega> tau", "spectrum", _spectrum, (),
             ("spectrum",), 3),
):
    register_analysis(_a)


def analyse_point(sweep: Sweep, traj, device=None):
    """Run the sweep's analyses on one trajectory: (summaries, stability or None, spectrum or None)."""
    from ..io.results import SUMMARY_FIELDS, Summary

    s = sweep.analysis
    summaries, stab, spec = {}, None, None
    window = s.window(traj.t)
    for name in s.compute:
        a = ANALYSES[name]
        out = a.compute(traj, s, device)
        if a.kind == "stability":
            stab = out
        elif a.kind == "spectrum":
            spec = out
        else:
            extra = {"window": np.array(window), "tolerance": s.tolerance, "particle": s.particle}
            attrs = {k: extra[k] for k in a.window_attrs if k in extra}
            attrs["analysis"] = name
            for key, values in out.items():
                meta = SUMMARY_FIELDS.get(key)
                summaries[key] = Summary(np.asarray(values), meta.units if meta else None,
                                         meta.description if meta else None, attrs)
    return summaries, stab, spec


# --------------------------------------------------------------------------- running

@dataclasses.dataclass
class SweepReport:
    """What :func:`run_sweep` did."""

    output: str
    total: int
    computed: list[int]
    skipped: int
    failed_ensembles: int
    wall_time_s: float

    def __str__(self) -> str:
        return (f"{self.output}: {len(self.computed)} points computed, {self.skipped} already complete, "
                f"{self.total} in all; {self.failed_ensembles} ensembles failed (see status) "
                f"[{self.wall_time_s:.1f} s]")


def _point_label(sweep: Sweep, i: int) -> str:
    s = sweep.scenes[i]
    parts = [f"{name}={getattr(s, name)}" for name, _ in sweep.axes]
    return f"point {i}" + (f" ({', '.join(parts)})" if parts else "")


def _check_existing(attrs: dict, where: str, sweep: Sweep, complete: bool = False) -> None:
    """Refuse to go on from results (root attributes ``attrs``, kept in ``where``) of another sweep, or to add
    points to a file of an older layout (a ``complete`` one of the same sweep is accepted as it is)."""
    from ..io.results import CREATOR, LAYOUT_VERSION, READABLE_LAYOUTS

    if attrs.get("creator") != CREATOR or "sweep_text" not in attrs:
        raise SweepError(f"{where} exists and is not a warp_vortex sweep results file; refusing to touch it")
    version = int(attrs.get("layout_version", -1))
    if version not in READABLE_LAYOUTS:
        raise SweepError(f"{where} has layout_version {version}; this version writes {LAYOUT_VERSION}; "
                         "use a new output file")
    stored = attrs["sweep_text"]
    stored = stored.decode() if isinstance(stored, bytes) else str(stored)
    if stored != sweep.text:
        diff = list(difflib.unified_diff(stored.splitlines(), sweep.text.splitlines(), "stored in " + str(where),
                                         sweep.source, lineterm="", n=0))
        shown = "\n".join(diff[:12]) + ("\n..." if len(diff) > 12 else "")
        raise OtherSweepError(f"{where} was made by a different sweep text; refusing to resume or overwrite it "
                              f"(use another output file, or the sweep file it was made from):\n{shown}")
    if version != LAYOUT_VERSION and not complete:
        raise SweepError(f"{where} is an unfinished sweep of layout_version {version}; this version writes "
                         f"layout_version {LAYOUT_VERSION} and does not add points to an older file: use a new output "
                         "file (the finished points stay readable with open_results)")


def _root_attributes(path: pathlib.Path) -> dict:
    import h5py

    try:
        with h5py.File(path, "r", locking=False) as f:
            return dict(f.attrs)
    except OSError as err:
        raise SweepError(f"{path} exists but cannot be read as HDF5 ({err}); refusing to touch it") from None


def _open_store(output: pathlib.Path, sweep: Sweep, dev: str):
    """The store of the sweep into ``output``, created, resumed or adopted from a results file; and the
    indices of the points it holds finished.  Other sweeps' results are refused before anything changes."""
    from ..io.results import create_results
    from ..io.resumable import other_code
    from ..io.sweep_store import SweepStore

    store = SweepStore(output)
    if store.running:
        attrs = store.header_attributes()
        _check_existing(attrs, str(output), sweep)
        store.recover()
        done = set(store.finished())
    elif output.exists():
        attrs = _root_attributes(output)
        _check_existing(attrs, str(output), sweep, complete=True)
        done = set(_whole_file_points(output))
        _check_existing(attrs, str(output), sweep, complete=not set(range(len(sweep))) - done)
        store.remove()   # a leftover of a sweep that was packed
        if set(range(len(sweep))) - done:
            store.adopt()
    else:
        store.remove()
        store.start(lambda f: create_results(f, sweep.text, device=dev, precision=sweep.precision,
                                             integrator=sweep.run.integrator, grid_axes=sweep.axes,
                                             points_total=len(sweep)))
        attrs, done = {}, set()
    sessions = json.loads(attrs.get("sessions", "[]"))
    changed = other_code(sessions[-1]) if done and sessions else []
    if changed:
        warnings.warn(f"resuming {output}: its {len(done)} finished points were computed by other code "
                      f"({'; '.join(changed)}); use a new output file to compute every point with this one",
                      stacklevel=4)
    return store, done


def _whole_file_points(path: pathlib.Path) -> list[int]:
    import h5py

    from ..io.results import POINTS, is_complete

    with h5py.File(path, "r", locking=False) as f:
        return [int(k) for k, g in f.get(POINTS, {}).items() if is_complete(g)]


def _write_failed(err: OSError, what: str, output, finished: int | None) -> SweepError:
    """The error of a failed write: what failed, why, and what is kept (``finished`` points; None: unknown)."""
    from ..io.durable import describe_os_error

    kept = "whatever was finished is kept" if finished is None else (
        f"the {finished} finished points are kept in {output}" if finished else "no point was finished yet")
    return SweepError(f"{what} failed ({describe_os_error(err)}); {kept}: run the same command again to go on")


def run_sweep(path_or_text: str | os.PathLike | Sweep, output: str | os.PathLike, device: str | None = None,
              progress: bool = True, batched: bool = True) -> SweepReport:
    """Run (or resume) a sweep into an HDF5 results file.

    Everything is validated before any work: a bad sweep, an unavailable device or an output made from a
    different sweep raise :class:`SweepError` and leave the output as it was.  Points that share what the
    kernels compile in run together in launches of many points (:func:`batches`), one batch after the other;
    then each point is analysed, written and flushed, ``complete`` last, in index order, so the same call
    resumes an interrupted sweep (an interruption loses the batch's points not yet written).

    Parameters
    ----------
    path_or_text : str, os.PathLike or Sweep
        A path to a sweep file, the TOML text itself (a ``str`` with a newline or ``[``), or a
        :class:`Sweep`.
    output : str or os.PathLike
        The results file (:mod:`warp_vortex.io.results`), created or resumed.
    device : str or None, default None
        Warp device name; overrides ``[run] device``.
    progress : bool or "always", default True
        A progress bar over the points where someone watches (:mod:`warp_vortex.engine.progress`).
    batched : bool, default True
        Run the points that share N, the model, the precision and the repulsion exponent in launches of many
        points (:func:`batches`; the results are bit for bit those of one point a launch, on the CPU); False:
        one point a launch.  A checkpointed sweep always runs one point at a time.

    Returns
    -------
    SweepReport
        The points computed and skipped, the failed ensembles and the wall time.

    Examples
    --------
    Two grid points (R/a = 10, 20), two perturbed clusters each, to tau = 20:

    >>> import warp_vortex as wv
    >>> from warp_vortex.experiments.sweeps import run_sweep
    >>> text = '''
    ... [scene]
    ... n = 3
    ... radius = [10.0, 20.0]
    ... stiffness = 10.0
    ... [ensembles]
    ... count = 2
    ... [run]
    ... t_end = 20.0
    ... [analysis]
    ... compute = ["mean_frequency"]
    ... '''
    >>> report = run_sweep(text, "sweep.h5", progress=False)
    >>> report.computed, report.failed_ensembles
    ([0, 1], 0)
    >>> run_sweep(text, "sweep.h5", progress=False).skipped
    2
    >>> with wv.open_results("sweep.h5") as res:
    ...     res.summary()[["point", "radius", "ensemble"]].tolist()
    [(0, 10.0, 0), (0, 10.0, 1), (1, 20.0, 0), (1, 20.0, 1)]
    """
    from ..device import runtime as _warp
    from ..io.durable import exclusive
    from ..io.results import session_entry

    start = time.perf_counter()
    sweep = _coerce(path_or_text)
    dev_name = device if device is not None else sweep.run.device
    try:
        dev = str(_warp.device(dev_name))
    except ValueError as err:
        raise SweepError(f"[run] device: {err}") from None
    output = pathlib.Path(output)
    total = len(sweep)
    run = sweep.run
    for i in range(total):  # every point's memory, before the output is made or a point runs
        require_memory(memory_estimate(sweep.scenes[i], sweep.ensembles.count, run.t_end, run.dt, run.integrator,
                                       run.record_every, run.record_from, dev,
                                       adaptive=dict(run.engine_options).get("adaptive"),
                                       analyses=sweep.analysis.compute, segment_time=run.checkpoint_every),
                       _point_label(sweep, i))
    with exclusive(output, f"sweep {sweep.source}"):
        try:
            store, done = _open_store(output, sweep, dev)
            todo = [i for i in range(total) if i not in done]
            if todo:
                store.update_header(lambda a: {**a, "sessions": json.dumps(
                    json.loads(a.get("sessions", "[]")) + [session_entry(todo[0], dev)])})
        except OSError as err:
            raise _write_failed(err, f"starting the sweep into {output}", output, None) from None
        report = SweepReport(str(output), total, [], total - len(todo), 0, 0.0)
        if todo:
            _run_points(sweep, store, todo, dev, report, progress, batched)
        if store.running:
            try:
                store.pack()
            except OSError as err:
                raise SweepError(f"packing the finished sweep into one file failed ({err.strerror or err}); "
                                 f"every point is kept in {output} (an index over {store.work}): run the same "
                                 "command again to pack them") from None
    report.wall_time_s = time.perf_counter() - start
    return report


MAX_BATCH_ENSEMBLES = 65536
"""Most ensembles of one batched launch of a sweep's points (their memory bounds it further)."""


def batches(sweep: Sweep, todo: list[int], dev: str, max_ensembles: int = MAX_BATCH_ENSEMBLES) -> list[list[int]]:
    """Cut the points ``todo`` of ``sweep`` into the batches that run as one launch each.

    Points go together where their scenes share what the kernels compile in
    (:func:`warp_vortex.model.batch.shared_key`: N, the mobility model, the precision, the repulsion exponent
    m and whether the repulsion is on; a sweep's integrator settings are every point's), in groups in the
    order of their first point and each group's points in index order, cut into chunks of at most
    ``max_ensembles`` ensembles whose memory estimate fits what is free now.  A checkpointed sweep
    (``checkpoint_every``) runs its points one at a time.

    Parameters
    ----------
    sweep : Sweep
        The sweep.
    todo : list of int
        The indices of the points to run.
    dev : str
        Warp device name.
    max_ensembles : int, default MAX_BATCH_ENSEMBLES
        Most ensembles in one launch.

    Returns
    -------
    list of list of int
        The point indices of each launch, every point of ``todo`` once.
    """
    from ..engine.memory import InsufficientMemoryError
    from ..model.batch import shared_key

    run, count = sweep.run, sweep.ensembles.count
    if run.checkpoint_every is not None:
        return [[i] for i in todo]
    groups: dict[tuple, list[int]] = {}
    for i in todo:
        groups.setdefault(shared_key(sweep.scenes[i]), []).append(i)
    per_launch = max(1, int(max_ensembles) // count)
    out = []
    for points in groups.values():
        size = min(per_launch, len(points))
        while size > 1:  # the largest chunk whose memory fits (a lone point was checked before the sweep began)
            try:
                require_memory(memory_estimate(sweep.scenes[points[0]], size * count, run.t_end, run.dt,
                                               run.integrator, run.record_every, run.record_from, dev,
                                               adaptive=dict(run.engine_options).get("adaptive"),
                                               analyses=sweep.analysis.compute))
                break
            except InsufficientMemoryError:
                size = max(1, size // 2)
        out.extend(points[lo:lo + size] for lo in range(0, len(points), size))
    return out


def _run_points(sweep: Sweep, store, todo: list[int], dev: str, report: SweepReport, progress: bool,
                batched: bool = True) -> None:
    """Compute the points ``todo`` of ``sweep``, each written into ``store`` as it finishes: the points of one
    :func:`batches` chunk in one launch (``batched``; else one at a time), then analysed and written one by
    one in index order."""
    from ..io.results import str_array, write_point
    from ..model.batch import SceneBatch

    bar = Progress(report.total, progress, "points", name="sweep", done=report.skipped)
    finished = report.skipped
    options = dict(dt=sweep.run.dt, integrator=sweep.run.integrator, record_every=sweep.run.record_every,
                   device=dev, progress=False, record_from=sweep.run.record_from, **dict(sweep.run.engine_options))
    try:
        for k, chunk in enumerate(batches(sweep, todo, dev) if batched else [[i] for i in todo]):
            first = _point_label(sweep, chunk[0])
            bar.update_to(finished, "running " + (first if len(chunk) == 1 else
                                                  f"{first} and {len(chunk) - 1} more"))
            t0 = time.perf_counter()
            scenes = [sweep.scenes[i] for i in chunk]
            initials = [sweep.ensembles.initial(scene) for scene in scenes]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", category=_failure_warning())
                if sweep.run.checkpoint_every is not None:
                    trajs = [_checkpointed_point(sweep, store, chunk[0], scenes[0], initials[0], options)]
                elif len(chunk) == 1:
                    trajs = [simulate(scenes[0], initials[0], sweep.run.t_end, **options)]
                else:
                    batch = SceneBatch(scenes, [len(x) for x in initials])
                    trajs = simulate(batch, np.concatenate(initials), sweep.run.t_end, **options).split()
            simulated = (time.perf_counter() - t0) / len(chunk)  # a batch's wall time shared by its points
            for i, scene, traj in zip(chunk, scenes, trajs):
                t1 = time.perf_counter()
                try:
                    summaries, stab, spec = analyse_point(sweep, traj, device=dev)
                except Exception as err:
                    raise SweepError(f"{_point_label(sweep, i)}: an analysis failed ({type(err).__name__}: {err}); "
                                     f"the {finished} finished points are kept in {store.output}") from err
                traj.provenance["wall_time"] = simulated + time.perf_counter() - t1
                attrs = {"t_end": sweep.run.t_end, "record_every": sweep.run.record_every,
                         **({"record_from": sweep.run.record_from} if sweep.run.record_from else {}),
                         "analyses": str_array(sweep.analysis.compute), **dict(sweep.run.engine_options),
                         **sweep.ensembles.attrs()}
                try:
                    store.write_point(i, lambda f, i=i, scene=scene, traj=traj, summaries=summaries, stab=stab,
                                      spec=spec, attrs=attrs: write_point(
                                          f, i, scene, traj, summaries, stab, spectrum=spec, attrs=attrs,
                                          grid_index=sweep.grid_indices[i]))
                except OSError as err:
                    raise _write_failed(err, f"writing {_point_label(sweep, i)} to {store.point_file(i)}",
                                        store.output, finished) from None
                report.computed.append(i)
                report.failed_ensembles += int(np.sum(traj.status != Status.OK))
                if sweep.run.checkpoint_every is not None:
                    from ..io.checkpoints import remove_checkpoint

                    remove_checkpoint(store.checkpoint(i))
                finished += 1
                bar.update_to(finished, "done " + _point_label(sweep, i))
            if k == 0:
                bar.restart()   # the first launch compiled the kernels
    finally:
        bar.close()


def unfinished_points(output) -> list[str]:
    """The checkpoint files of the points that an interrupted sweep into ``output`` left running."""
    from ..io.sweep_store import SweepStore

    return SweepStore(output).checkpoints()


def _checkpointed_point(sweep: Sweep, store, i: int, scene, initial, options: dict):
    """Point ``i``'s trajectory, run in segments of ``checkpoint_every`` with a checkpoint after each, resumed
    from the checkpoint an interrupted run left."""
    import hashlib

    from ..engine.continuation import simulate_in_segments
    from ..io.checkpoints import keeper, load_checkpoint

    path = store.checkpoint(i)
    identity = f"point {i} of the sweep text with sha256 {hashlib.sha256(sweep.text.encode()).hexdigest()}"
    try:
        resume = load_checkpoint(path, identity, scene)
    except ValueError as err:
        raise SweepError(f"{err} (another sweep's point)") from None
    return simulate_in_segments(scene, initial, sweep.run.t_end, sweep.run.checkpoint_every,
                                checkpoint=keeper(path, identity), resume=resume, **options)


def _failure_warning():
    from ..engine.simulate import EnsembleFailureWarning

    return EnsembleFailureWarning


__all__ = ["ANALYSES", "Analysis", "Ensembles", "RunSettings", "AnalysisSettings",
           "Sweep", "SweepError", "SweepReport", "analyse_point", "load_sweep", "parse_sweep", "register_analysis",
           "run_sweep"]
