"""Studies of the methods and models: where each method fails (stability map), what accuracy costs
(speed-accuracy), and how close each mobility model comes to exact results and at what cost (model accuracy).

Each reads a TOML study file (``sweeps/stability_map.toml``, ``sweeps/speed_accuracy.toml``,
``sweeps/model_accuracy.toml``), writes one HDF5 file (every dataset with ``units`` and ``description``)
and draws one figure.  Run them with ``warp-vortex study FILE.toml -o OUT.h5 [--png FIG.png]``.  Each
finished case goes into ``OUT.h5.unfinished`` as it completes (:class:`~warp_vortex.io.resumable.Cases`);
the same command again computes only the cases it lacks, and OUT.h5 is written (and the unfinished file
removed) when all are done.

**Stability map.**  For N spheres in the limit cycle (the state at the
cycle's start, prepared per repulsion strength W by a converged adaptive ``rk45``
run at rtol 1e-7), each method runs ``probe_time`` (rounded to whole frames of
:data:`~warp_vortex.experiments.cycle_runs.RECORD_INTERVAL`, at least 6) from that state at fixed steps
``dt = base_dt * 2^-k``, k = 0, 1, ...; the largest step whose run ends with
status ``OK`` is the method's largest stable step, and the next one up is the
step at which it fails (with the status name it reported).  The edge depends on the start
(``docs/results/stable_edge.py``): with ``starts = S`` (opt-in, default 1) every step probes S starts
at once, the cycle's state and S - 1 copies moved by ``start_spread`` (a, default 1e-9; :func:`probe_starts`),
a step is stable when all of them survive, and the failing step stores how many did.  Stable is not
accurate: each stable run's phase error, the largest ``|phi_i(T) - phi_i,ref(T)|``
at the probe's end against an adaptive ``rk45`` run at :data:`REFERENCE_RTOL`
from the same state (whose own error, against rtol / 10, is stored too), is
stored with the largest stable step; with ``phase_tolerance`` (radians,
opt-in) the ladder goes on halving to the largest step within it.  W is chosen by
the gap at which the repulsion balances a contact force ``F_phi``
(``default_repulsion_strength(gap=...)``); the smallest gap reached in the
prepared run is stored beside it.

**Speed-accuracy.**  For each scene, every configuration (integrator x step
or tolerance x precision) runs the same ensembles into the limit cycle; the
errors of <Omega> and omega* against a reference run (``reference_integrator``,
default rk45, at ``rtol_ref``; its own convergence is measured against
``rtol_ref / 10`` and stored) are
plotted against the cost per ensemble in CPU seconds (process time of a
one-thread run: robust to other jobs sharing the machine).  The
Pareto front (no other point both cheaper and more accurate in <Omega>) is
marked.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from .. import analysis
from ..checks import positive_integer, positive_real
from ..engine.simulate import DEFAULT_DT, EnsembleFailureWarning, Status, simulate
from ..io.attributes import annotate
from ..io.durable import exclusive, written_h5
from ..io.files import check_input, check_output
from ..io.resumable import Cases
from ..io.toml_input import check_keys, load_toml
from ..model.scene import Scene, default_repulsion_strength
from .cycle_runs import RECORD_INTERVAL, limit_cycle_run

WARM_UP_WINDOW = 16 * RECORD_INTERVAL
"""Reduced time of the short run of each speed-accuracy configuration before the timed one (the fewest
frames the harmonic fit takes, and more): the timed cost excludes compiling and loading the kernels."""

REFERENCE_RTOL = 1e-10
"""rtol of the stability map's adaptive rk45 reference over the probe (atol = rtol / 100, in a)."""


def _scene(spec: dict, **changes) -> Scene:
    fields = {k: spec[k] for k in ("n", "radius", "stiffness", "mobility") if k in spec}
    fields.update(changes)
    return Scene(**fields)


def _final_angles(traj) -> np.ndarray:
    """(E, N) angles phi_i(T) at the last frame (radians, unwrapped along the frames)."""
    return analysis.angle(traj)[-1]


def _phase_error(traj, reference_angles: np.ndarray) -> float:
    """Largest |phi_i(T) - phi_i,ref(T)| over the ensembles and spheres (radians); ``traj`` from the
    reference's starts on its frame grid, ``reference_angles`` its :func:`_final_angles`."""
    return float(np.max(np.abs(_final_angles(traj) - reference_angles)))


def probe_starts(state: np.ndarray, count: int, spread: float) -> np.ndarray:
    """(count, N, 3) starts of a stability probe: ``state`` ((N, 3) or (1, N, 3), units a) itself, then
    ``count - 1`` copies moved in the ring plane by independent Gaussian offsets of standard deviation
    ``spread`` (a) per coordinate (seed 0, so a study is reproducible)."""
    state = np.asarray(state, dtype=float).reshape(1, -1, 3)
    offsets = np.random.default_rng(0).standard_normal((count - 1, state.shape[1], 3))
    offsets[..., 2] = 0.0
    return np.concatenate([state, state + spread * offsets])


def stability_map(study: dict, progress=print, cases: Cases | None = None) -> dict:
    """Largest stable fixed step per (model, method, gap), and how accurate it is; see the module docstring.

    ``cases``: where finished (model, gap) cases are kept and found again (:class:`Cases`).
    """
    cases = cases or Cases()
    spec = study["scene"]
    gaps = [float(g) for g in study["map"]["gaps"]]
    methods = list(study["map"]["methods"])
    models = list(study["map"].get("models", [spec.get("mobility", "rpy")]))
    base_dt = positive_real("map.base_dt", study["map"].get("base_dt", DEFAULT_DT), "must be a reduced step > 0")
    levels = positive_integer("map.levels", study["map"].get("levels", 13), "the step is halved levels - 1 times")
    probe = positive_real("map.probe_time", study["map"].get("probe_time", 100.0), "must be a reduced time > 0")
    starts = positive_integer("map.starts", study["map"].get("starts", 1),
                              "must be a whole number >= 1 of starts probed at every step")
    spread = positive_real("map.start_spread", study["map"].get("start_spread", 1e-9),
                           "the spread of the starts in a, > 0")
    tolerance = study["map"].get("phase_tolerance")
    if tolerance is not None:
        tolerance = positive_real("map.phase_tolerance", tolerance, "a phase error in radians > 0")
    for name, values in (("map.gaps", gaps), ("map.methods", methods), ("map.models", models)):
        if not values:
            raise ValueError(f"{name} is empty: a stability map needs at least one")
    every = max(1, round(RECORD_INTERVAL / base_dt))        # frames every `every` top-level steps
    frames = max(6, round(probe / (every * base_dt)))
    duration = frames * every * base_dt                       # the same for every step of the ladder

    def ladder(model, gap):
        """Per method: the largest stable step, its phase error, the largest step within the tolerance,
        the failing step and its status; and the reference's min gap."""
        nan = float("nan")
        out = {key: [nan] * len(methods) for key in ("largest", "phase_error", "accurate", "accurate_error",
                                                     "failing", "failing_survivors")}
        out.update(fail_status=[""] * len(methods), min_gap=nan, reference_error=nan)
        scene = _scene(spec, mobility=model, repulsion_strength=default_repulsion_strength(gap=gap))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", EnsembleFailureWarning)
            prep = limit_cycle_run(scene, cycle_window=probe, rtol=1e-7, atol=1e-9)
            x0 = probe_starts(prep.traj.positions[np.searchsorted(prep.traj.t, prep.start)], starts, spread)
            reference, finer = (simulate(scene, x0, duration, dt=every * base_dt, integrator="rk45", rtol=rtol,
                                         atol=rtol * 1e-2) for rtol in (REFERENCE_RTOL, REFERENCE_RTOL / 10))
        if not (prep.traj.ok.all() and reference.ok.all()):
            failed = prep.traj if not prep.traj.ok.all() else reference
            status = Status(failed.status[~failed.ok][0]).name
            out["fail_status"] = ["model: " + status] * len(methods)
            if progress:
                progress(f"  {model:8s} contact gap {gap:.0e}: the converged reference run itself fails "
                         f"({status}): no step is stable")
            return out
        out["min_gap"] = prep.traj.min_distance[0] - 2.0
        reference_angles = _final_angles(reference)
        out["reference_error"] = _phase_error(finer, reference_angles) if finer.ok.all() else nan
        for b, method in enumerate(methods):
            for k in range(levels):
                dt = base_dt * 2.0**-k
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", EnsembleFailureWarning)
                    traj = simulate(scene, x0, duration, dt=dt, integrator=method, record_every=every * 2**k,
                                    adaptive=False)
                if not traj.ok.all():
                    if np.isnan(out["largest"][b]):
                        out["failing"][b], out["failing_survivors"][b] = dt, int(traj.ok.sum())
                        out["fail_status"][b] = Status(traj.status[~traj.ok][0]).name
                    continue
                error = _phase_error(traj, reference_angles)
                if np.isnan(out["largest"][b]):
                    out["largest"][b], out["phase_error"][b] = dt, error
                if tolerance is None or error <= tolerance:
                    if tolerance is not None:
                        out["accurate"][b], out["accurate_error"][b] = dt, error
                    break
            if progress:
                accurate = "" if tolerance is None else f"; within {tolerance:g} rad at {out['accurate'][b]:.3g}"
                survived = "" if starts == 1 or np.isnan(out["failing"][b]) else \
                    f" ({out['failing_survivors'][b]} of {starts} starts survive it)"
                progress(f"  {model:8s} {method:6s} contact gap {gap:.0e}: largest stable dtau "
                         f"{out['largest'][b]:.3g} ({out['largest'][b] / DEFAULT_DT:.3g} degree, phase error "
                         f"{out['phase_error'][b]:.2g} rad), fails at {out['failing'][b]:.3g} with "
                         f"{out['fail_status'][b] or '-'}{survived}{accurate}")
        return out

    done = [[cases.case(f"{model} gap {gap!r}", lambda: ladder(model, gap)) for gap in gaps] for model in models]
    field = lambda name: np.moveaxis(np.array([[c.get(name, [np.nan] * len(methods)) for c in row] for row in done],
                                              dtype=float), 1, 2)
    return {"models": models, "methods": methods, "gaps": np.array(gaps), "largest": field("largest"),
            "failing": field("failing"), "failing_survivors": field("failing_survivors"),
            "starts": starts, "start_spread": spread, "phase_error": field("phase_error"),
            "accurate": field("accurate"), "accurate_error": field("accurate_error"), "phase_tolerance": tolerance,
            "fail_status": np.moveaxis(np.array([[c["fail_status"] for c in row] for row in done], dtype=str), 1, 2),
            "min_gap": np.array([[c["min_gap"] for c in row] for row in done], dtype=float),
            "reference_error": np.array([[c.get("reference_error", np.nan) for c in row] for row in done], dtype=float),
            "probe_time": duration}


def _worst(difference) -> float:
    """Largest |difference| over the ensembles where both runs have a value (NaN if none has)."""
    d = np.abs(np.asarray(difference, dtype=float))
    return float(np.nanmax(d)) if np.isfinite(d).any() else float("nan")


def speed_accuracy(study: dict, progress=print, cases: Cases | None = None) -> dict:
    """Errors of <Omega> and omega* vs cost per ensemble; see the module docstring.

    ``cases``: where the finished references and runs are kept and found again (:class:`Cases`).
    """
    cases = cases or Cases()
    spec = study["scene"]
    cfg = study["chart"]
    count = int(cfg.get("ensembles", 2))
    rtol_ref = float(cfg.get("rtol_ref", 1e-10))
    ref_method = cfg.get("reference_integrator", "rk45")
    rows = []

    def reference(base):
        ref = limit_cycle_run(base, count=count, integrator=ref_method, rtol=rtol_ref, atol=rtol_ref * 1e-2,
                              threads=1)
        ref2 = limit_cycle_run(base, count=count, t_end=ref.traj.t[-1], integrator=ref_method,
                               rtol=rtol_ref / 10, atol=rtol_ref * 1e-3, threads=1)
        ref_error = (_worst(ref2.mean_frequency - ref.mean_frequency), _worst(ref2.omega_star - ref.omega_star))
        if progress:
            progress(f"  {base.mobility} K={base.stiffness:g} reference {ref_method} rtol {rtol_ref:g}: <Omega> "
                     f"{ref.mean_frequency}, omega* {ref.omega_star}; against rtol/10: {ref_error[0]:.1e}, "
                     f"{ref_error[1]:.1e}; cost {ref.cpu_time / count:.1f} CPU s/ensemble")
        return {"mean_frequency": ref.mean_frequency, "omega_star": ref.omega_star, "error": ref_error,
                "t_end": float(ref.traj.t[-1])}

    def chart_row(base, ref, entry, value):
        opts = {"integrator": entry["integrator"]}
        precision = entry.get("precision", "float64")
        if entry.get("mode", "rtol") == "rtol":
            opts.update(rtol=float(value), atol=float(value) * 1e-2)
        else:
            opts.update(dt=DEFAULT_DT / float(value), adaptive=False)
        scene = base.replace(precision=precision)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", EnsembleFailureWarning)
            limit_cycle_run(scene, count=count, t_end=2 * WARM_UP_WINDOW, cycle_window=WARM_UP_WINDOW, threads=1,
                            **opts)  # compiles and loads the kernels, which the timed run would count
            run = limit_cycle_run(scene, count=count, t_end=ref["t_end"], threads=1, **opts)
        ok = bool(run.traj.ok.all())
        cost = run.cpu_time / count
        err_w = _worst(run.mean_frequency - np.array(ref["mean_frequency"], dtype=float)) if ok else np.nan
        err_s = _worst(run.omega_star - np.array(ref["omega_star"], dtype=float)) if ok else np.nan
        label = f"{entry['integrator']} {'rtol' if entry.get('mode', 'rtol') == 'rtol' else 'dt=1/'}{value:g}"
        if progress:
            progress(f"  {base.mobility} K={base.stiffness:g} {label:18s} {precision}: {'ok' if ok else 'FAILED':6s} "
                     f"cost {cost:8.3f} CPU s/ensemble  err <Omega> {err_w:.2e}  err omega* {err_s:.2e}")
        return {"stiffness": float(base.stiffness), "mobility": base.mobility, "integrator": entry["integrator"],
                "mode": entry.get("mode", "rtol"), "value": float(value), "precision": precision, "ok": ok,
                "cost": cost, "error_mean_frequency": err_w, "error_omega_star": err_s, "label": label,
                "reference_error": ref["error"], "steps": float(np.mean(run.traj.steps))}

    for mobility in cfg.get("mobility", [spec.get("mobility", "rpy")]):
        for stiffness in map(float, cfg["stiffness"]):
            base = _scene(spec, stiffness=stiffness, mobility=mobility)
            ref = cases.case(f"reference {mobility} K={stiffness!r}", lambda: reference(base))
            for entry in cfg["runs"]:
                for value in entry["values"]:
                    key = (f"{mobility} K={stiffness!r} {entry['integrator']} {entry.get('mode', 'rtol')} "
                           f"{float(value)!r} {entry.get('precision', 'float64')}")
                    rows.append(cases.case(key, lambda: chart_row(base, ref, entry, value)))
    return {"rows": rows, "rtol_ref": rtol_ref, "ensembles": count}


# Multipole-converged speeds of three spheres in a line with equal gaps g, pushed along the line
# (front = back, middle), and the touching doublet (Stimson & Jeffery 1926: drag factor 0.645141).
TRIPLET_REFERENCE = {0.01: (1.9421, 1.9485), 0.1: (1.9092, 1.9571), 1.0: (1.6899, 1.8381)}
DOUBLET_REFERENCE = 1.0 / 0.645141


def line_speeds(model: str, gaps, n: int, device=None) -> np.ndarray:
    """Speeds along the line of n spheres with equal gaps, all pushed by (1, 0, 0): (len(gaps), n)."""
    from ..device.evaluate import mobility_matrix

    out = []
    for g in gaps:
        pos = np.zeros((n, 3))
        pos[:, 0] = np.arange(n) * (2.0 + g)
        v = mobility_matrix(pos, model, device=device) @ np.tile([1.0, 0.0, 0.0], n)
        out.append(v[0::3])
    return np.array(out)


def ring_radius_for_gap(n: int, gap: float) -> float:
    """Ring radius (units a) at which neighbours of the regular N-cluster are ``gap`` apart."""
    return (2.0 + gap) / (2.0 * np.sin(np.pi / n))


def _cost_ensembles(cfg: dict, dev) -> int:
    value = cfg.get("cost_ensembles", 1024)
    if isinstance(value, dict):
        value = value.get(str(dev), value.get("cuda" if dev.is_cuda else "cpu", 1024))
    return int(value)


def model_accuracy(study: dict, progress=print, cases: Cases | None = None) -> dict:
    """Errors of the doublet, triplet and ring speeds per model, and the cost of a velocity evaluation.

    ``[accuracy]``: ``models``; ``cost_n`` (N of the cost measurements); ``devices``
    (those not present here are skipped, with a note); ``cost_ensembles`` (an int, or a
    table by device name or by "cpu"/"cuda"); ``ring_n`` and ``ring_gap`` (regular
    clusters whose neighbours are ``ring_gap`` apart: Omega_N is compared with
    ``ring_reference``, default "stokesian", the most complete model here).
    ``cases``: where the finished models are kept and found again (:class:`Cases`).
    """
    from ..device import runtime as _warp
    from ..device.evaluate import regular_frequency
    from ..engine.timing import TimedEnsembles, calibrated_times

    cases = cases or Cases()
    cfg = study["accuracy"]
    models = list(cfg["models"])
    gaps = sorted(TRIPLET_REFERENCE)
    devices = []
    for name in cfg.get("devices", ["cpu"]):
        try:
            devices.append(_warp.device(name))
        except ValueError:
            if progress:
                progress(f"  device {name} is not available here: its costs are not measured")
    ring_n = [int(n) for n in cfg.get("ring_n", [3, 6, 12])]
    ring_gap = float(cfg.get("ring_gap", 0.1))
    ring_reference = cfg.get("ring_reference", "stokesian")

    if not devices:
        raise ValueError(f"accuracy.devices = {cfg.get('devices')!r} is invalid: none of them is present here")
    here = devices[0]  # the speeds are evaluated on the first device present

    def ring_frequencies(model):
        return np.array([regular_frequency(Scene(n, ring_radius_for_gap(n, ring_gap), 10.0, mobility=model),
                                           device=here) for n in ring_n])

    def measure(model):
        doublet = line_speeds(model, [float(cfg.get("doublet_gap", 1e-6))], 2, here)[0, 0]
        triplet = line_speeds(model, gaps, 3, here)
        want = np.array([TRIPLET_REFERENCE[g] for g in gaps])
        rings = ring_frequencies(model)
        costs = {}
        for dev in devices:
            costs[str(dev)] = {}
            for n in cfg.get("cost_n", [3, 8, 12]):
                scene = Scene(n, max(10.0, 0.4 * n), 10.0, mobility=model)
                run = TimedEnsembles(scene, _cost_ensembles(cfg, dev), dev, 1)
                m, times = calibrated_times(lambda count: [run.velocity() for _ in range(count)], 5)
                costs[str(dev)][n] = float(np.median(times)) / (m * run.xy.shape[0])
        row = {"model": model, "doublet": float(doublet),
               "error_doublet": abs(doublet - DOUBLET_REFERENCE) / DOUBLET_REFERENCE,
               "triplet": triplet, "error_triplet": np.abs(triplet[:, :2] - want) / want, "cost": costs,
               "ring": rings, "error_ring": np.abs(rings - reference_rings) / reference_rings}
        if progress:
            progress(f"  {model:9s} doublet {doublet:.4f} (err {row['error_doublet']:.2e}); triplet front/middle "
                     + ", ".join(f"g={g:g}: {t[0]:.4f}/{t[1]:.4f}" for g, t in zip(gaps, triplet))
                     + f"; ring Omega_N (gap {ring_gap:g}) "
                     + ", ".join(f"N={n}: {w:.5f}" for n, w in zip(ring_n, rings))
                     + "; s per velocity evaluation per ensemble: "
                     + "; ".join(f"{d} " + ", ".join(f"N={n}: {c:.2e}" for n, c in per.items())
                                 for d, per in costs.items()))
        return row

    reference_rings = np.array(cases.case(f"ring reference {ring_reference}",
                                          lambda: ring_frequencies(ring_reference)))
    on = ", ".join(str(d) for d in devices)
    rows = []
    for model in models:
        row = cases.case(f"{model} on {on}", lambda: measure(model))
        rows.append({**row, **{k: np.array(row[k]) for k in ("triplet", "error_triplet", "ring", "error_ring")},
                     "cost": {d: {int(n): c for n, c in per.items()} for d, per in row["cost"].items()}})
    return {"rows": rows, "gaps": np.array(gaps), "devices": [str(d) for d in devices],
            "device_names": [d.name for d in devices],
            "cost_ensembles": [_cost_ensembles(cfg, d) for d in devices],
            "ring_n": np.array(ring_n), "ring_gap": ring_gap, "ring_reference": ring_reference}


def pareto(cost: np.ndarray, error: np.ndarray) -> np.ndarray:
    """Mask of points no other point beats in both cost and error (NaN errors never on the front)."""
    cost, error = np.asarray(cost), np.asarray(error)
    front = np.isfinite(error)
    for i in np.flatnonzero(front):
        others = np.isfinite(error) & (np.arange(len(cost)) != i)
        if np.any(others & (cost <= cost[i]) & (error <= error[i]) & ((cost < cost[i]) | (error < error[i]))):
            front[i] = False
    return front


_AXES = {
    "stability_map": {3: ("model", "method", "contact_gap"), 2: ("model", "contact_gap")},
    "model_accuracy": {"triplet_reference": ("triplet_gap", "front_middle"),
                       "triplet_speed": ("model", "triplet_gap", "triplet_sphere"),
                       "triplet_error": ("model", "triplet_gap", "front_middle"),
                       "doublet_speed": ("model",), "doublet_error": ("model",),
                       "ring_frequency": ("model", "ring_n"), "ring_error": ("model", "ring_n"),
                       "cost_ensembles": ("device",), "cost": ("model", "device", "cost_n")},
}
"""The axes of each study's datasets by the names of their dimension scales (by dataset or by rank)."""


def _scale_axes(f, kind: str, labels: dict) -> None:
    """Give every axis of every root dataset of a study file a dimension scale, so that netCDF tools and xarray
    open it: the scales of :data:`_AXES` (``labels``: name -> coordinate values, else the existing dataset of
    that name, else an index), and an index scale ``<dataset>_axis<k>`` for an axis that none fits."""
    import h5py

    axes = _AXES.get(kind, {})
    names = [k for k, v in f.items() if isinstance(v, h5py.Dataset)]

    def scale(name: str, length: int):
        if name not in f:
            values = labels.get(name)
            if values is None or len(values) != length:
                values = np.arange(length)
            data = np.array([str(v) for v in values], dtype=h5py.string_dtype()) \
                if any(isinstance(v, str) for v in values) else np.asarray(values)
            annotate(f.create_dataset(name, data=data), "none", f"coordinate {name}")
        ds = f[name]
        if ds.shape != (length,):
            return None
        if not ds.is_scale:
            ds.make_scale(name)
        return ds

    for name in {n for want in axes.values() for n in want if n in f and f[n].ndim == 1}:
        scale(name, f[name].shape[0])   # coordinates that are datasets of their own first
    for name in names:
        ds = f[name]
        if ds.is_scale or ds.ndim == 0:
            continue
        wanted = axes.get(name, axes.get(ds.ndim, ("row",) if kind not in _AXES else ()))
        for k in range(ds.ndim):
            sc = scale(wanted[k], ds.shape[k]) if k < len(wanted) else None
            if sc is None or sc == ds:
                sc = scale(f"{name}_axis{k}", ds.shape[k])
            ds.dims[k].attach_scale(sc)
            ds.dims[k].label = sc.name.rsplit("/", 1)[-1]


def write(result: dict, kind: str, study_text: str, path: str, cases: dict | None = None) -> None:
    """Store a study's result in HDF5 (needs h5py), with ``complete = True``, and the ``cases`` it came from
    (:attr:`Cases.done`, JSON each, as attributes of ``/cases``).

    The file is written beside ``path`` and then renamed onto it, so an interruption here leaves ``path``
    as it was (an unfinished study's finished cases stay).
    """
    from ..provenance import provenance

    with written_h5(path) as f:
        f.attrs.update({"study": kind, "study_text": study_text, "complete": True, **provenance()})
        if cases:
            f.create_group("cases").attrs.update({k: json.dumps(v) for k, v in cases.items()})
        if kind == "stability_map":
            f.attrs["models"] = result["models"]
            f.attrs["methods"] = result["methods"]
            annotate(f.create_dataset("contact_gap", data=result["gaps"]), "a",
                      "gap at which the repulsion balances a contact force F_phi (sets W)")
            annotate(f.create_dataset("largest_stable_dt", data=result["largest"]), "tau",
                      ("largest fixed step (models x methods x gaps) that ran probe_time from the cycle with status OK "
                       "from every start"))
            annotate(f.create_dataset("failing_dt", data=result["failing"]), "tau",
                      "the next larger step tried, which failed (NaN: none failed)")
            f.attrs["starts"], f.attrs["start_spread"] = result["starts"], result["start_spread"]
            annotate(f.create_dataset("failing_survivors", data=result["failing_survivors"]), "none",
                      "how many of the starts (attribute starts, spread start_spread in a) survived the failing "
                      "step (NaN: none failed)")
            annotate(f.create_dataset("phase_error", data=result["phase_error"]), "rad",
                      "largest |phi_i - phi_i,ref| over the spheres and starts at the probe's end at the largest "
                      f"stable step, against adaptive rk45 at rtol {REFERENCE_RTOL:g} from the same starts")
            if result["phase_tolerance"] is not None:
                f.attrs["phase_tolerance"] = result["phase_tolerance"]
                annotate(f.create_dataset("largest_accurate_dt", data=result["accurate"]), "tau",
                          "largest step of the ladder stable with phase error <= phase_tolerance (NaN: none)")
                annotate(f.create_dataset("accurate_phase_error", data=result["accurate_error"]), "rad",
                          "phase error at largest_accurate_dt")
            annotate(f.create_dataset("fail_status", data=np.char.encode(result["fail_status"], "ascii")), "none",
                      "status name of the failing step ('model: ...' when the reference run itself failed)")
            annotate(f.create_dataset("reference_phase_error", data=result["reference_error"]), "rad",
                      f"the reference's own phase error: rtol {REFERENCE_RTOL:g} against {REFERENCE_RTOL / 10:g} "
                      "(models x gaps)")
            annotate(f.create_dataset("min_gap", data=result["min_gap"]), "a",
                      "smallest gap reached in the converged reference run (models x gaps)")
            f.attrs["probe_time"] = result["probe_time"]
        elif kind == "model_accuracy":
            rows = result["rows"]
            f.attrs["models"] = [r["model"] for r in rows]
            f.attrs["devices"] = result["devices"]
            f.attrs["device_names"] = result["device_names"]
            annotate(f.create_dataset("triplet_gap", data=result["gaps"]), "a", "equal gaps of the triplet")
            annotate(f.create_dataset("triplet_reference",
                                      data=np.array([TRIPLET_REFERENCE[g] for g in result["gaps"]])),
                      "mu_t F", "multipole-converged speeds (front, middle) of the pushed triplet")
            annotate(f.create_dataset("triplet_speed", data=np.array([r["triplet"] for r in rows])), "mu_t F",
                      "speeds of the three spheres (models x gaps x spheres)")
            annotate(f.create_dataset("triplet_error", data=np.array([r["error_triplet"] for r in rows])), "1",
                      "relative error of front and middle speeds (models x gaps x 2)")
            annotate(f.create_dataset("doublet_speed", data=np.array([r["doublet"] for r in rows])), "mu_t F",
                      "speed of the pushed touching doublet (gap 1e-6)")
            annotate(f.create_dataset("doublet_error", data=np.array([r["error_doublet"] for r in rows])), "1",
                      "relative error against Stimson & Jeffery, 1/0.645141")
            annotate(f.create_dataset("ring_n", data=result["ring_n"]), "none", "N of the regular ring clusters")
            annotate(f.create_dataset("ring_frequency", data=np.array([r["ring"] for r in rows])), "Omega_1",
                      f"Omega_N of the regular cluster with neighbour gap {result['ring_gap']:g} a (models x ring_n)")
            annotate(f.create_dataset("ring_error", data=np.array([r["error_ring"] for r in rows])), "1",
                      f"relative deviation of Omega_N from the {result['ring_reference']} model (models x ring_n)")
            f.attrs["ring_gap"] = result["ring_gap"]
            f.attrs["ring_reference"] = result["ring_reference"]
            ns = sorted(next(iter(rows[0]["cost"].values()), {}))
            annotate(f.create_dataset("cost_n", data=np.array(ns)), "none", "N of the cost measurements")
            annotate(f.create_dataset("cost_ensembles", data=np.array(result["cost_ensembles"])), "none",
                      "ensembles per timed launch, per device")
            cost = np.array([[[r["cost"][d][n] for n in ns] for d in result["devices"]] for r in rows])
            annotate(f.create_dataset("cost", data=cost), "s",
                      "wall time of one velocity evaluation per ensemble (models x devices x cost_n; "
                      "CPU: one thread), median of 5 synchronised repetitions")
        else:
            rows = result["rows"]
            for key, units, desc in (("stiffness", "F_phi / R", "reduced trap stiffness K"),
                                     ("value", "none", "rtol, or the step divisor (dt = pi/180 / value)"),
                                     ("cost", "s", "CPU time per ensemble (process time, one thread)"),
                                     ("error_mean_frequency", "Omega_1",
                                      "|<Omega> - reference|, max over ensembles with a value"),
                                     ("error_omega_star", "Omega_1",
                                      "|omega* - reference|, max over ensembles with a value (omega* is NaN where "
                                      "the fit did not converge in the window)"),
                                     ("steps", "none", "mean accepted steps per ensemble")):
                annotate(f.create_dataset(key, data=np.array([r[key] for r in rows], dtype=float)), units, desc)
            for key in ("mobility", "integrator", "mode", "precision", "label"):
                annotate(f.create_dataset(key, data=np.array([r[key] for r in rows], dtype="S32")), "none", key)
            annotate(f.create_dataset("ok", data=np.array([r["ok"] for r in rows])), "none", "run ended with status OK")
            annotate(f.create_dataset("reference_error", data=np.array([r["reference_error"] for r in rows])),
                      "Omega_1", "reference (rtol_ref) minus a run at rtol_ref/10: <Omega>, omega*")
            f.attrs["rtol_ref"] = result["rtol_ref"]
        _scale_axes(f, kind, {"model": result.get("models") or [r.get("model") for r in result.get("rows", [])],
                              "method": result.get("methods"), "device": result.get("devices"),
                              "front_middle": ["front", "middle"]})


def plot(result: dict, kind: str, png: str, title: str = "") -> None:
    """Draw the map or the chart (matplotlib, Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if kind == "stability_map":
        by_model = len(result["methods"]) == 1  # one panel, a line per model
        panels = 1 if by_model else len(result["models"])
        fig, axes = plt.subplots(1, panels, figsize=(5.5 * panels + (1.5 if by_model else 0), 4.2), squeeze=False)
        for a, model in enumerate(result["models"]):
            ax = axes[0, 0 if by_model else a]
            for b, method in enumerate(result["methods"]):
                steps = result["largest"][a, b] / DEFAULT_DT
                failed = str(result["fail_status"][a, b, 0]).startswith("model:")
                label = f"{model}: reference run fails" if failed and by_model else (model if by_model else method)
                line, = ax.loglog(result["gaps"], steps, "-", label=label)
                capped = np.isnan(result["failing"][a, b])  # the ladder's top step already ran: a lower bound
                ax.loglog(result["gaps"][~capped], steps[~capped], "o", color=line.get_color())
                ax.loglog(result["gaps"][capped], steps[capped], "^", color=line.get_color())
                if result.get("phase_tolerance") is not None:
                    ax.loglog(result["gaps"], result["accurate"][a, b] / DEFAULT_DT, "--", marker="o", mfc="none",
                              color=line.get_color())
        tolerance = result.get("phase_tolerance")
        note = "" if tolerance is None else f"; dashed: within {tolerance:g} rad"
        starts = result.get("starts", 1)
        names = [result["methods"][0]] if by_model else result["models"]
        for ax, name in zip(axes[0], names):
            ax.axhline(1.0, color="k", ls=":", lw=1)
            ax.text(result["gaps"][0], 1.1, f"paper: 1 degree (triangles: stable at the top step{note})", fontsize=7)
            ax.set_xlabel("contact gap set by W (units a)")
            ax.set_ylabel("largest stable step (degrees of orbit)" if tolerance is None else
                          "largest stable / accurate step (degrees)")
            ax.set_title(f"{name}: {title}" + (f" (stable: all {starts} starts)" if starts > 1 else ""))
            ax.legend(fontsize=8)
    elif kind == "model_accuracy":
        rows = result["rows"]
        fig, axes = plt.subplots(1, 3, figsize=(16, 4.6))
        markers = ["o", "s", "^", "D"]
        for i, r in enumerate(rows):
            errors = (r["error_doublet"], r["error_triplet"].max(), r["error_ring"].max())
            for k, dev in enumerate(result["devices"]):
                label = r["model"] if k == 0 else None
                for ax, err in zip(axes, errors):
                    if ax is axes[2] and r["model"] == result["ring_reference"]:
                        continue
                    ax.loglog(r["cost"][dev][3], max(err, 1e-12), markers[k % 4], color=f"C{i}", label=label)
        axes[0].set_title("touching doublet along its axis (vs Stimson & Jeffery)", fontsize=9)
        axes[1].set_title("pushed triplet, gaps 0.01-1 (vs multipole), worst sphere", fontsize=9)
        axes[2].set_title(f"ring Omega_N, neighbour gap {result['ring_gap']:g} a, N = "
                          f"{', '.join(str(n) for n in result['ring_n'])} (vs {result['ring_reference']})", fontsize=9)
        shapes = ", ".join(f"{markers[k % 4]} {name}" for k, name in enumerate(result["device_names"]))
        for ax in axes:
            ax.set_xlabel(f"s per velocity evaluation per ensemble, N = 3 ({shapes})", fontsize=8)
            ax.set_ylabel("relative error of the speed")
            ax.legend(fontsize=8)
    else:
        from matplotlib.ticker import NullFormatter

        from .cycle_runs import LIMIT_CYCLE_RUN

        rows = result["rows"]
        cases = list(dict.fromkeys((r.get("mobility", "rpy"), r["stiffness"]) for r in rows))
        fig, axes = plt.subplots(len(cases), 2, figsize=(12, 4.8 * len(cases)), squeeze=False)
        colors = {"rk4": "C0", "rk45": "C1", "rk23": "C2", "ros2": "C3"}
        for i, (model, k) in enumerate(cases):
            sub = [r for r in rows if r["stiffness"] == k and r.get("mobility", "rpy") == model and r["ok"]]
            cost = np.array([r["cost"] for r in sub])
            for j, (key, name) in enumerate((("error_mean_frequency", "<Omega>"), ("error_omega_star", "omega*"))):
                ax = axes[i, j]
                err = np.array([max(r[key], 1e-16) for r in sub])
                for r, c, e in zip(sub, cost, err):
                    default = (r["integrator"] == LIMIT_CYCLE_RUN["integrator"] and r["mode"] == "rtol"
                               and r["value"] == LIMIT_CYCLE_RUN["rtol"] and r["precision"] == "float64")
                    ax.loglog(c, e, "*" if default else ("o" if r["precision"] == "float64" else "s"),
                              color=colors.get(r["integrator"], "k"), ms=14 if default else 6,
                              mfc="none" if r["precision"] == "float32" else None)
                    ax.annotate(r["label"] + (" f32" if r["precision"] == "float32" else ""), (c, e), fontsize=6,
                                xytext=(3, 3), textcoords="offset points")
                front = pareto(cost, err)
                order = np.argsort(cost[front])
                ax.loglog(cost[front][order], err[front][order], "k--", lw=1, label="Pareto front")
                ax.plot([], [], "k*", ms=10, label="package default (runs.LIMIT_CYCLE_RUN)")
                ax.plot([], [], "ks", mfc="none", label="float32")
                ax.xaxis.set_minor_formatter(NullFormatter())
                ax.set_xlabel("cost per ensemble (CPU seconds, one thread)")
                ax.set_ylabel(f"error of {name} (units Omega_1)")
                ax.set_title(f"{title} K = {k:g} {model}: {name} in the limit cycle")
                ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)


KINDS = {"stability_map": stability_map, "speed_accuracy": speed_accuracy, "model_accuracy": model_accuracy}


def model_accuracy_costs(path: str) -> dict:
    """Per-device costs of a written model-accuracy file: {"devices", "device_names", "cost_ensembles",
    "cost": {model: {device: {n: s}}}}."""
    import h5py

    with h5py.File(path, "r", locking=False) as f:
        if f.attrs.get("study") != "model_accuracy":
            raise ValueError(f"{path} is not a model_accuracy study file (study = {f.attrs.get('study')!r})")
        if not f.attrs.get("complete", True):
            raise ValueError(f"{path} is an unfinished study (complete = False): run it again to finish it")
        devices = [str(d) for d in f.attrs["devices"]]
        ns = [int(n) for n in f["cost_n"][()]]
        cost = f["cost"][()]
        return {"devices": devices, "device_names": [str(d) for d in f.attrs["device_names"]],
                "cost_ensembles": [int(c) for c in f["cost_ensembles"][()]],
                "cost": {str(m): {d: dict(zip(ns, map(float, cost[i, k]))) for k, d in enumerate(devices)}
                         for i, m in enumerate(f.attrs["models"])}}


def _add_costs(result: dict, path: str) -> None:
    """Add the devices of another model-accuracy file (e.g. measured on a GPU machine) to ``result``."""
    other = model_accuracy_costs(path)
    for d, name, count in zip(other["devices"], other["device_names"], other["cost_ensembles"]):
        if d in result["devices"]:
            continue
        result["devices"].append(d)
        result["device_names"].append(name)
        result["cost_ensembles"].append(count)
        for row in result["rows"]:
            if row["model"] not in other["cost"]:
                raise ValueError(f"{path} has no costs for model {row['model']!r}")
            row["cost"][d] = other["cost"][row["model"]][d]


_SCENE_KEYS = ("n", "radius", "stiffness", "mobility")
SCHEMA = {
    "stability_map": {"scene": _SCENE_KEYS, "map": ("gaps", "methods", "models", "base_dt", "levels", "probe_time",
                                                    "phase_tolerance", "starts", "start_spread")},
    "speed_accuracy": {"scene": _SCENE_KEYS,
                       "chart": ("ensembles", "rtol_ref", "reference_integrator", "mobility", "stiffness", "runs")},
    "model_accuracy": {"accuracy": ("models", "cost_n", "devices", "ring_n", "ring_gap", "ring_reference",
                                    "doublet_gap", "cost_ensembles")},
}
"""The tables (besides [study], whose one key is ``kind``) that a study file of each kind must have, and the
keys each may hold."""
RUN_KEYS = ("integrator", "values", "precision", "mode")
"""Keys of each ``[[chart.runs]]`` entry of a speed_accuracy study."""


def _check_keys(study: dict, kind: str, path: str) -> None:
    """Refuse a missing table, an unknown table and an unknown (e.g. misspelt) key, naming it."""
    tables = SCHEMA[kind]
    missing = [name for name in tables if not isinstance(study.get(name), dict)]
    if missing:
        raise ValueError(f"{path} is a {kind} study without its [{'] ['.join(missing)}] table"
                         f"{'s' if len(missing) > 1 else ''}: a {kind} study needs [{'] ['.join(tables)}]")
    allowed = {"study": ("kind",), **tables}
    for name in study:
        if name not in allowed:
            raise ValueError(f"[{name}] in {path} is unknown for a {kind} study; allowed tables: "
                             f"{', '.join(allowed)}")
        check_keys(name, study[name], allowed[name], path)
    for entry in study.get("chart", {}).get("runs", []) if kind == "speed_accuracy" else []:
        check_keys("chart.runs", entry, RUN_KEYS, path)


def _check_paths(path: str, output: str, png: str | None, add_costs: str | None) -> None:
    """Refuse, before any computing, inputs that are missing and outputs that cannot be written or would
    overwrite something that is not a study result."""
    check_input(path, "study file")
    if add_costs is not None:
        check_input(add_costs, "--add-costs file")
    out = check_output(output, "output")
    if png is not None:
        check_output(png, "--png", suffix=".png")
    if out.exists():
        import h5py

        try:
            with h5py.File(out, "r", locking=False) as f:
                is_study = "study" in f.attrs
        except OSError:
            is_study = False
        if not is_study:
            raise ValueError(f"output {output} exists and is not a study result: refusing to overwrite it")


def run_study(path: str, output: str, png: str | None = None, progress: Callable[[str], Any] | None = print,
              add_costs: str | None = None) -> dict:
    """Run a study file, write its HDF5 output and optionally its figure.

    Paths are checked before anything runs; an existing ``output`` is overwritten only if it is a study
    result.  Each finished case is kept in ``output.unfinished`` as it completes (:class:`Cases`); running
    the same study file again with the same ``output`` computes only the cases it lacks.

    Parameters
    ----------
    path : str
        The study (TOML) file: ``[study] kind`` is ``stability_map``, ``speed_accuracy``, ``model_steps``
        or ``model_accuracy`` (``sweeps/*.toml``).
    output : str
        The HDF5 file written at the end.
    png : str or None, default None
        Where to draw the figure (None: no figure).
    progress : callable or None, default print
        Called with a line of text per step of the study.
    add_costs : str or None, default None
        For a model_accuracy study only: an earlier result whose per-device costs join this one's.

    Returns
    -------
    dict
        The study's result, as written to ``output`` (its keys depend on the kind).
    """
    _check_paths(path, output, png, add_costs)
    text, study = load_toml(path, "study file")
    kind = study.get("study", {}).get("kind")
    if kind not in KINDS:
        raise ValueError(f"study.kind = {kind!r} in {path} is invalid: allowed are {', '.join(KINDS)}")
    _check_keys(study, kind, path)
    if add_costs and kind != "model_accuracy":
        raise ValueError(f"--add-costs is for model_accuracy studies; {path} is a {kind} study")
    with exclusive(output, f"study {path}"):
        cases = Cases(output, text, kind, progress)
        result = KINDS[kind](study, progress=progress, cases=cases)
        if add_costs:
            _add_costs(result, add_costs)
        write(result, kind, text, output, cases.done)
        cases.finish()
    if png:
        spec = study.get("scene", {})
        plot(result, kind, png, f"N={spec['n']} R/a={spec['radius']:g}"
             + (f" K={spec['stiffness']:g}" if "stiffness" in spec else "") if spec else "")
    return result
