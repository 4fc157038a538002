"""Sweep results in HDF5: one file per sweep, one group per grid point, readable without this package.

Every dataset carries a ``description`` and, unless it is a label, ``units``, so a file can be understood
with plain ``h5py`` (or ``h5dump``) alone, and every axis of every dataset has an HDF5 dimension scale, so
netCDF-4 tools, ``xarray.open_dataset(path, engine="h5netcdf", group="points/000017")`` and h5web open it.
Groups and attributes keep their creation order.

Units (CF conventions, layout 2).  ``units`` is a UDUNITS string: ``"1"`` for a dimensionless number,
``"rad"`` for angles, ``"s"`` for wall times.  The package's scaled units are not UDUNITS units: lengths in
the sphere radius ``a``, reduced time ``tau = Omega_1 t`` and frequencies in ``Omega_1`` (the angular
velocity of a lone sphere, ``1/R``) are stored as ``units = "1"``, with the scale's short name in
``reduced_units`` (``"a"``, ``"tau"``, ``"Omega_1"``, see :data:`~.attributes.REDUCED_UNITS`) and named at
the end of ``description`` ("; in units of a (sphere radius)").  Labels (strings) carry no ``units``;
``status`` is a CF flag variable (``flag_values``, ``flag_meanings``).  :meth:`Results.summary_units` gives
the reduced units in both layouts.

Layout version 1 (files before this change) differs only in its attributes and scales: ``units`` was free
text (``"a (sphere radius)"``, ``"tau = Omega_1 t"``, ``"Omega_1"``, ``"radians"``, ``"none"`` for labels),
only ``t`` and ``omega`` were dimension scales, and there were no ``ensemble``, ``sphere``, ``xyz``,
``mode``, ``coordinate``, ``rate`` or root grid-axis datasets.  :func:`open_results` and ``warp-vortex show``
read both; a sweep accepts a complete version-1 file of its text (computing nothing) and refuses to add
points to an unfinished one.

Layout (``layout_version = 2``)
-------------------------------
::

    /                                 root attributes: provenance
        layout_version       int      2 (this layout; 1: see above)
        creator              str      "warp_vortex.results"
        warp_vortex_version  str      package version that created the file
        warp_version         str      NVIDIA Warp version
        h5py_version, hdf5_version, numpy_version   str
        device, device_name  str      Warp device of the creating session ("cpu", "cuda:0") and its name
        git_revision         str      `git rev-parse HEAD` of the source tree, "" if unavailable
        source_sha256        str      SHA-256 of the package's Python sources (revision.source_sha256)
        precision            str      kernel precision(s) of the sweep, comma-separated if several
        integrator           str      time-stepping method ("rk4")
        created              str      ISO 8601 UTC time the file was created
        sweep_text           str      the full text of the sweep (TOML) file; a resumed run must match it
        sweep_sha256         str      its SHA-256
        points_total         int      number of grid points of the sweep
        grid_axes            str      JSON [[field, [values...]], ...]: the scene axes in expansion order
        grid_shape           int[]    length of every axis (empty: a single point)
        sessions             str      JSON list, one entry per run that computed points: started,
                                      first_point, versions, device, device_name, git_revision
    /radius, /stiffness, ...          (G_k,) one dataset per grid axis, named by its Scene field: its values,
                                      a dimension scale (not attached to the points' datasets)
    /points                           group; attributes points_total, description
    /points/000017                    one grid point: flat row-major index over grid_axes, 6+ digits
        attributes                    (and description)
          n, radius, stiffness, mobility, repulsion_strength, repulsion_exponent, precision
                                      every Scene field (Scene.as_dict(): the repulsion strength
                                      resolved; a field that is None would be the string "None")
          index, grid_index           flat index; per-axis indices into grid_axes
          t_end, dt, record_every     reduced end time and step (tau), steps per stored frame
          integrator, steps_total     method; steps of all ensembles together
          rtol, atol, h_min, max_steps, adaptive
                                      adaptive integrators only, where the sweep gives them
          device, device_name, threads, warp_vortex_version, warp_version
                                      where the point was computed (a resumed run may differ)
          ensembles, perturbation, amplitude, seed, mode, phase
                                      how the E initial states were made (mode = -1 for "random")
          analyses                    str[]: the analyses computed for this point
          simulated_at, written_at, wall_time_s
                                      volatile: when and how long (VOLATILE_ATTRIBUTES)
          complete = True             written LAST, after every dataset below; a group without it is
                                      unfinished: readers skip it, a resumed sweep deletes and redoes it
        t             (T,) float64          tau; dimension scale (HDF5 scale name "tau", netCDF dimension t)
        ensemble      (E,) int64            0 .. E-1; dimension scale of every per-ensemble axis below
        sphere        (N,) int64            0 .. N-1; dimension scale
        xyz           (3,) str              "x", "y", "z"; dimension scale
        positions     (T, E, N, 3) float64  a; chunked, gzip level 4 + shuffle; scaled (and labelled) by
                                            t / ensemble / sphere / xyz; frame 0 is the initial state
        status        (E,) int32            Status codes, a CF flag variable: flag_values, flag_meanings;
                                            also codes int[], names str[], meaning
        fail_time     (E,) float64          tau of the failing step, NaN where OK
        min_distance  (E,) float64          smallest centre distance reached, a
        steps, rejected (E,) int64          steps taken / rejected per ensemble (if the engine says)
        next_step     (E,) float64          adaptive methods: the controller's next trial step, tau
                                            (``simulate(..., first_step=...)`` continues the run)
        summary/      (E,) datasets, one per ensemble summary, each with units, description, the
                      analysis that made it and its settings (window [start, stop] in tau,
                      tolerance, particle):
            min_gap           float64  a        min_distance - 2 (always present)
            mean_frequency    float64  Omega_1  <Omega>/Omega_1            ("mean_frequency")
            limit_cycle       bool     1        periodic relative motion   ("limit_cycle")
            regular           bool     1        rigid rotation, no relative motion
            period            float64  tau      labelled period of the limit cycle
            cycle_frequency   float64  Omega_1  <Omega> over whole periods
            transition_time   float64  tau      approach to the limit cycle
            onset             float64  tau      start of the periodic tail
            omega_star        float64  Omega_1  fundamental of phi_p - <Omega> tau ("characteristic_frequency")
            harmonic_ratio_2, harmonic_ratio_3
                              float64  1        2nd / 3rd harmonic over the fundamental ("harmonic_ratios")
            cycle_type        S9       none     regular / drafting / passing / worm / irregular / failed
            passings          int64    1        order changes along the ring ("passings")
        stability/    ("stability") the regular cluster of this scene; attributes method, tolerance,
                      count_i .. count_v, max_growth_rate (largest Re lambda but type i, Omega_1)
            mode        (2N,) int64                  dimension scale: index of the eigenvalue
            coordinate  (2N,) str                    dimension scale: "delta rho_1" .. "delta phi_N"
            rate        (2N,) str                    dimension scale: "d delta rho_1/d tau" .. (Jacobian rows)
            eigenvalues (mode,) complex128           Omega_1  sorted by type, then real and imaginary part
            types       (mode,) S3                   label    "i".."v" (Reichert & Stark's table)
            modes       (coordinate, mode) complex128  1      unit eigenvectors as columns
            jacobian    (rate, coordinate) float64   Omega_1
        spectrum/     ("spectrum") of phi_p(tau) - <Omega> tau; attributes particle, window
            omega (F,) float64 Omega_1 (dimension scale "omega"); a, b (omega, ensemble) float64 rad

Writing: :func:`create_results` writes the root attributes into a new file; :func:`write_point` adds one
finished point, setting ``complete`` last.  A sweep writes each point into a file of its own and keeps
``OUT.h5`` an index of external links over them until it packs them into one file
(:mod:`warp_vortex.io.sweep_store`); every file is written beside its name and moved into place when whole
(:mod:`warp_vortex.io.durable`), so a failed or killed write never costs a finished point.

Reading: :func:`open_results` gives a read-only :class:`Results` browser::

    with open_results("out.h5") as res:
        res.provenance                 # root attributes, JSON ones parsed
        res.scenes()                   # [("000000", Scene(...)), ...] of the finished points
        table = res.summary()          # structured array, one row per (point, ensemble)
        traj = res.trajectory(3)       # lazy: traj.positions[:, 0] reads one ensemble
        res.trajectory(3).load()       # a warp_vortex.Trajectory in memory
        res.stability(3)               # dict: eigenvalues, types, modes, jacobian, counts
        res.to_xarray()                # xarray.Dataset: (grid axes..., ensemble), grid values as coordinates
        res.to_dataframe()             # pandas.DataFrame of summary(), units in df.attrs["units"]

The browser opens the file without HDF5 file locking and never blocks a
sweep that is still writing; it sees the points finished when it was opened
(those of an index stay readable after the sweep packs them).
"""

from __future__ import annotations

import dataclasses
import datetime
import hashlib
import json
import numbers
import os
from collections.abc import Iterable, Mapping, Sequence
from typing import TYPE_CHECKING

import h5py
import numpy as np

from ..checks import checked
from ..provenance import provenance
from .attributes import annotate, plain, reduced_units

if TYPE_CHECKING:
    from ..analysis.linear_stability import Stability
    from ..engine.trajectory import Trajectory
    from ..model.scene import Scene

LAYOUT_VERSION = 2
READABLE_LAYOUTS = (1, 2)
"""Layout versions :class:`Results` reads: 1 (free-text units, scales on t and omega only) and 2 (this one)."""
CREATOR = "warp_vortex.results"
"""The ``creator`` of every results file, every layout version: a name of the format (files written before the
package moved into subpackages carry it too), not the path of this module."""
POINTS = "points"
INDEX_DIGITS = 6

UNITS_TIME = "tau"
UNITS_LENGTH = "a"
UNITS_FREQUENCY = "Omega_1"
"""The package's scaled units (:data:`~.attributes.REDUCED_UNITS`): stored as ``units = "1"`` with the scale in
``reduced_units`` and ``description``."""

VOLATILE_ATTRIBUTES = frozenset({"created", "sessions", "simulated_at", "written_at", "wall_time_s"})
"""Attributes that record when or how fast, not what: they differ between otherwise equal files."""

_HDF5_INTERNAL = frozenset({"DIMENSION_LIST", "REFERENCE_LIST", "DIMENSION_LABELS", "CLASS", "NAME"})


@dataclasses.dataclass(frozen=True)
class Field:
    """Metadata of one per-ensemble summary dataset."""

    units: str
    description: str
    dtype: str = "float64"


SUMMARY_FIELDS: dict[str, Field] = {
    "min_gap": Field("a", "smallest surface gap min_distance - 2a reached during the run (negative: overlap)"),
    "mean_frequency": Field(UNITS_FREQUENCY, "mean orbital frequency <Omega>/Omega_1: least-squares slope of the "
                            "mean unwrapped polar angle over the window (warp_vortex.analysis.mean_frequency); "
                            "NaN for failed ensembles"),
    "limit_cycle": Field("1", "True where the relative coordinates (r_i/R - 1, phi_i - mean phi) return "
                         "periodically within the tolerance (warp_vortex.analysis.limit_cycle)", "bool"),
    "regular": Field("1", "True where no relative coordinate moves by more than the tolerance over the second "
                     "half of the window: a rigidly rotating cluster", "bool"),
    "period": Field("tau", "labelled period of the limit cycle (every sphere back in its own role); "
                    "NaN where not periodic"),
    "cycle_frequency": Field(UNITS_FREQUENCY, "<Omega>/Omega_1 averaged over a whole number of periods of the "
                             "limit cycle (LimitCycle.mean_frequency; the second-half slope for regular clusters)"),
    "transition_time": Field("tau", "first time the one-period sliding mean of dPhi/dtau passes halfway from "
                             "Omega_N to the limit-cycle frequency; NaN where not periodic or not seen"),
    "onset": Field("tau", "first Poincare-section crossing of the periodic tail; NaN where not periodic"),
    "omega_star": Field(UNITS_FREQUENCY, "characteristic frequency omega* of phi_p(tau) - <Omega> tau: fundamental "
                        "of a harmonic least-squares fit (warp_vortex.analysis.characteristic_frequency); NaN where "
                        "no relative motion or fundamental is found"),
    "harmonic_ratio_2": Field("1", "amplitude of the 2nd harmonic of phi_p(tau) - <Omega> tau over the fundamental's "
                              "(warp_vortex.analysis.harmonic_ratios)"),
    "harmonic_ratio_3": Field("1", "amplitude of the 3rd harmonic over the fundamental's"),
    "cycle_type": Field("none", "kind of long-time motion: regular, drafting, passing, worm, irregular or failed "
                        "(warp_vortex.analysis.cycle_type)", "S9"),
    "passings": Field("1", "number of order changes along the ring (pairs crossing equal polar angle) in the "
                      "window (warp_vortex.analysis.passings)", "int64"),
}
"""Every per-ensemble summary field this layout knows, in the order of :meth:`Results.summary` columns."""


@dataclasses.dataclass
class Summary:
    """One per-ensemble summary to write: (E,) values and their metadata (defaults from SUMMARY_FIELDS)."""

    values: np.ndarray
    units: str | None = None
    description: str | None = None
    attrs: dict = dataclasses.field(default_factory=dict)


# --------------------------------------------------------------------------- provenance

def _now() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="microseconds")


def session_provenance(device: str | None = None) -> dict:
    """Versions, device and revision of the running session (plain str values)."""
    from ..device import runtime as _warp

    return provenance(_warp.device(device), stamp=None, h5py_version=h5py.version.version,
                      hdf5_version=h5py.version.hdf5_version)


# --------------------------------------------------------------------------- writing

def point_name(index: int) -> str:
    """Group name of grid point ``index`` (an integer >= 0) below ``/points`` (zero-padded)."""
    if isinstance(index, bool) or not isinstance(index, numbers.Integral) or index < 0:
        raise ValueError(f"point index {index!r} is invalid: must be an integer >= 0")
    return f"{int(index):0{INDEX_DIGITS}d}"


def _summary_values(key: str, item, ensembles: int):
    """(values in the stored dtype, units, description, attrs) of one summary; refuses a lossy cast."""
    item = item if isinstance(item, Summary) else Summary(np.asarray(item))
    meta = SUMMARY_FIELDS.get(key)
    units = item.units if item.units is not None else (meta.units if meta else None)
    desc = item.description if item.description is not None else (meta.description if meta else None)
    if units is None or desc is None:
        raise ValueError(f"summary {key!r} is not in SUMMARY_FIELDS: pass Summary(values, units, description)")
    values = np.asarray(item.values)
    if values.shape != (ensembles,):
        raise ValueError(f"summary {key!r} has shape {values.shape}; expected ({ensembles},), one value per ensemble")
    if meta is not None:
        kind = np.dtype(meta.dtype).kind
        too_long = kind == "S" and values.dtype.kind in "USO" and \
            max((len(str(v).encode()) for v in values.ravel()), default=0) > np.dtype(meta.dtype).itemsize
        lossy = too_long or (kind == "S" and values.dtype.kind not in "USO") or \
            (kind in "fiub" and values.dtype.kind == "c" and np.any(values.imag != 0)) or \
            (kind == "b" and not (values.dtype.kind == "b" or np.isin(values, (0, 1)).all())) or \
            (kind in "iu" and not (values.dtype.kind in "iub" or (np.isfinite(values).all()
                                                                  and (values == np.round(values)).all())))
        if lossy:
            raise ValueError(f"summary {key!r} = {values!r} cannot be stored as {meta.dtype} without loss")
        values = np.char.encode(values.astype(str), "utf-8").astype(meta.dtype) if kind == "S" \
            else values.astype(meta.dtype)
    return values, units, desc, item.attrs


def _dataset(g, name: str, data, units: str, description: str, attrs=None, **kwargs):
    """Create dataset ``name`` in ``g`` (attribute order kept) with its ``units`` and ``description``."""
    return annotate(g.create_dataset(name, data=data, track_order=True, **kwargs), units, description,
                     **(attrs or {}))


def str_array(values) -> np.ndarray:
    return np.array([str(v) for v in values], dtype=h5py.string_dtype())


def _scale(g, name: str, data, units: str | None, description: str) -> h5py.Dataset:
    """A coordinate dataset ``name`` in ``g`` made an HDF5 dimension scale (netCDF-4 dimension) of that name."""
    ds = _dataset(g, name, data, units, description)
    ds.make_scale(name)
    return ds


def _attach(ds: h5py.Dataset, *scales: h5py.Dataset) -> h5py.Dataset:
    """Attach one scale per axis of ``ds`` and label the axis by the scale's name; returns ``ds``."""
    if len(scales) != ds.ndim:
        raise ValueError(f"{ds.name} has {ds.ndim} axes; {len(scales)} scales given")
    for axis, scale in enumerate(scales):
        if scale.shape != (ds.shape[axis],):
            raise ValueError(f"scale {scale.name} {scale.shape} does not fit axis {axis} of {ds.name} {ds.shape}")
        ds.dims[axis].attach_scale(scale)
        ds.dims[axis].label = scale.name.rsplit("/", 1)[-1]
    return ds


def write_grid_axes(f: h5py.Group, grid_axes: Sequence) -> None:
    """Write each grid axis ``(field, values)`` as a root dataset ``field`` made a dimension scale (layout 2)."""
    from ..model.scene import Scene

    units = {"radius": "a", "stiffness": "F_phi / R", "repulsion_strength": "F_phi a"}
    known = {fld.name for fld in dataclasses.fields(Scene)}
    for name, values in grid_axes:
        if name not in known or name in f:
            continue
        values = list(values)
        data = str_array(values) if any(isinstance(v, str) for v in values) else np.asarray(values)
        _scale(f, name, data, units.get(name, "none" if data.dtype.kind in "OSU" else "1"),
               f"grid axis {name}: the Scene field {name} of the points along this axis of grid_shape")


def create_results(path: str | os.PathLike | h5py.File, sweep_text: str, *, device: str | None = None,
                   precision: str = "", integrator: str = "", grid_axes: Iterable[tuple[str, Sequence]] = (),
                   points_total: int = 1) -> None:
    """Create a new results file with the root provenance attributes (the module docstring's layout).

    Parameters
    ----------
    path : str, os.PathLike or h5py.File
        The new HDF5 file (an existing file is refused), or a new file open for writing.
    sweep_text : str
        The full text of the sweep file (or a note in its place).
    device : str or None, default None
        Warp device of the creating session (None: ``"cpu"``).
    precision : str, default ""
        Kernel precision(s) of the sweep, comma-separated if several.
    integrator : str, default ""
        The time-stepping method.
    grid_axes : iterable of (str, sequence), default ()
        ``(field, values)`` of each scene axis, in expansion order.
    points_total : int, default 1
        Number of grid points of the sweep, ``>= 1``.

    Examples
    --------
    >>> import warp_vortex as wv
    >>> from warp_vortex.io.results import create_results, write_point
    >>> scene = wv.Scene(3, 10.0, 10.0)
    >>> traj = wv.simulate(scene, wv.perturbed_clusters(scene, 2, 0.01), 10.0, dt=0.05, record_every=20)
    >>> create_results("out.h5", "a note in place of the sweep text")
    >>> write_point("out.h5", 0, scene, traj, {"mean_frequency": wv.mean_frequency(traj)})
    '000000'
    >>> with wv.open_results("out.h5") as res:
    ...     res.points_total, res.sweep_text
    (1, 'a note in place of the sweep text')
    """
    if not isinstance(sweep_text, str):
        raise ValueError(f"sweep_text = {sweep_text!r} is invalid: must be the sweep file's text (str)")
    checked("points_total", points_total, numbers.Integral, lambda v: v >= 1, "must be an integer >= 1")
    if not isinstance(path, h5py.File):
        with h5py.File(path, "w-", track_order=True) as f:
            create_results(f, sweep_text, device=device, precision=precision, integrator=integrator,
                           grid_axes=grid_axes, points_total=points_total)
        return
    prov = session_provenance(device)
    f = path
    f.attrs["layout_version"] = LAYOUT_VERSION
    f.attrs["creator"] = CREATOR
    for key, value in prov.items():
        f.attrs[key] = value
    f.attrs["precision"] = precision
    f.attrs["integrator"] = integrator
    f.attrs["created"] = _now()
    f.attrs["sweep_text"] = sweep_text
    f.attrs["sweep_sha256"] = hashlib.sha256(sweep_text.encode()).hexdigest()
    f.attrs["points_total"] = int(points_total)
    axes = [[name, list(values)] for name, values in grid_axes]
    f.attrs["grid_axes"] = json.dumps(axes)
    f.attrs["grid_shape"] = np.array([len(v) for _, v in axes], dtype=np.int64)
    f.attrs["sessions"] = "[]"
    write_grid_axes(f, axes)
    pts = f.create_group(POINTS, track_order=True)
    pts.attrs["points_total"] = int(points_total)
    pts.attrs["description"] = ("one group per grid point, named by its zero-padded index; a group is "
                                "finished only when its attribute complete = True")
    f.flush()


def session_entry(first_point: int, device: str | None = None) -> dict:
    """The entry of the root ``sessions`` attribute for a run that starts computing at ``first_point``."""
    return {"started": _now(), "first_point": int(first_point), **session_provenance(device)}


def _positions_chunks(shape, itemsize: int = 8, target: int = 1 << 19) -> tuple:
    t, e, n, c = shape
    ec = min(e, 16)
    tc = max(1, min(t, target // max(1, ec * n * c * itemsize)))
    return (tc, ec, n, c)


def write_point(file: h5py.File | str | os.PathLike, index: int, scene: Scene, traj: Trajectory,
                summaries: Mapping[str, np.ndarray | Summary] | None, stability: Stability | None = None, *,
                spectrum: tuple | None = None, attrs: dict | None = None, grid_index: Sequence[int] = (),
                compression: str = "gzip") -> str:
    """Write one finished grid point as ``/points/<index>`` and flush; ``complete = True`` goes last.

    A finished point is never rewritten (``ValueError``); an unfinished group
    of the same name (no ``complete``) is deleted first.

    Parameters
    ----------
    file : h5py.File, str or os.PathLike
        An ``h5py.File`` open for writing, or a path (opened with mode ``"a"``).
    index : int
        Flat grid index of the point.
    scene : Scene
        The scene of the point (all fields become attributes).
    traj : Trajectory
        The run of its E ensembles, positions (T, E, N, 3) in ``a``.
    summaries : mapping of str to numpy.ndarray or Summary, or None
        Name -> (E,) array (a name of :data:`SUMMARY_FIELDS`, with its units) or :class:`Summary`.
        ``min_gap`` is added from ``traj.min_distance`` when absent.
    stability : Stability or None, default None
        The regular cluster's :class:`~warp_vortex.analysis.linear_stability.Stability`, for the
        ``stability`` group.
    spectrum : tuple or None, default None
        ``(omega (F,) in Omega_1, a (F, E), b (F, E) in radians, attrs)`` for the ``spectrum`` group.
    attrs : dict or None, default None
        Extra point attributes (run settings, ensemble recipe).
    grid_index : sequence of int, default ()
        Per-axis indices of the point.
    compression : {"gzip", "lzf"}, default "gzip"
        Compression of ``positions`` (gzip: level 4, with shuffle).

    Returns
    -------
    str
        The group name, the zero-padded index (``"000003"``).

    Examples
    --------
    >>> import warp_vortex as wv
    >>> from warp_vortex.io.results import create_results, write_point
    >>> scene = wv.Scene(3, 10.0, 10.0)
    >>> traj = wv.simulate(scene, wv.perturbed_clusters(scene, 2, 0.01), 10.0, dt=0.05, record_every=20)
    >>> create_results("out.h5", "a note in place of the sweep text")
    >>> write_point("out.h5", 0, scene, traj, {"mean_frequency": wv.mean_frequency(traj)})
    '000000'
    >>> with wv.open_results("out.h5") as res:
    ...     sorted(res.point_summary(0))
    ['mean_frequency', 'min_gap']
    """
    if not isinstance(file, h5py.File):
        with h5py.File(file, "a") as f:
            return write_point(f, index, scene, traj, summaries, stability, spectrum=spectrum, attrs=attrs,
                               grid_index=grid_index, compression=compression)
    from ..engine.simulate import Status

    name = point_name(index)
    pos = np.asarray(traj.positions, dtype=np.float64)
    if pos.ndim != 4 or pos.shape[2:] != (scene.n, 3):
        raise ValueError(f"trajectory positions have shape {pos.shape}; expected (T, E, {scene.n}, 3) for "
                         f"the N = {scene.n} spheres of the scene")
    e = pos.shape[1]
    summaries = dict(summaries or {})
    summaries.setdefault("min_gap", np.asarray(traj.min_distance, dtype=np.float64) - 2.0)
    stored = {key: _summary_values(key, item, e) for key, item in summaries.items()}
    if spectrum is not None:
        omega, a, b = (np.asarray(x) for x in spectrum[:3])
        if omega.ndim != 1 or np.shape(a) != (omega.size, e) or np.shape(b) != (omega.size, e):
            raise ValueError(f"spectrum has omega {omega.shape}, a {np.shape(a)}, b {np.shape(b)}; expected "
                             f"(F,), (F, {e}), (F, {e})")
    pts = file.require_group(POINTS)
    if name in pts:
        if pts[name].attrs.get("complete", False):
            raise ValueError(f"point {name} of {file.filename} is complete; finished points are never rewritten")
        del pts[name]
    g = pts.create_group(name, track_order=True)
    for key, value in scene.as_dict().items():
        g.attrs[key] = "None" if value is None else value
    g.attrs["description"] = ("one grid point of the sweep: the Scene in the attributes n .. precision, E "
                              "ensembles simulated from tau = 0 to t_end; complete = True once fully written")
    g.attrs["index"] = int(index)
    g.attrs["grid_index"] = np.asarray(grid_index, dtype=np.int64)
    prov = dict(traj.provenance or {})
    g.attrs["dt"] = float(traj.dt)
    g.attrs["integrator"] = str(traj.integrator)
    for key in ("device", "device_name", "warp_vortex_version", "warp_version"):
        if key in prov:
            g.attrs[key] = str(prov[key])
    if "steps" in prov:
        g.attrs["steps_total"] = int(prov["steps"])
    if "threads" in prov:
        g.attrs["threads"] = int(prov["threads"])
    for key in ("rtol", "atol"):
        if prov.get(key) is not None:
            g.attrs[key] = float(prov[key])
    if "created" in prov:
        g.attrs["simulated_at"] = str(prov["created"])
    if "wall_time" in prov:
        g.attrs["wall_time_s"] = float(prov["wall_time"])
    for key, value in (attrs or {}).items():
        g.attrs[key] = value

    t = np.asarray(traj.t, dtype=np.float64)
    ts = _dataset(g, "t", t, UNITS_TIME, "reduced time tau = Omega_1 t of each frame "
                  "(Omega_1 = 1/R: angular velocity of a lone sphere)")
    ts.make_scale("tau")
    ens = _scale(g, "ensemble", np.arange(e, dtype=np.int64), "1", "index of the ensemble (initial state)")
    sph = _scale(g, "sphere", np.arange(scene.n, dtype=np.int64), "1", "index of the sphere")
    xyz = _scale(g, "xyz", str_array("xyz"), None, "Cartesian component of a position")
    if compression == "gzip":
        comp = {"compression": "gzip", "compression_opts": 4, "shuffle": True}
    else:
        comp = {"compression": compression}
    ps = _dataset(g, "positions", pos, UNITS_LENGTH,
                  "sphere centres (x, y, z) of every frame, ensemble and sphere; axes (frame, ensemble, sphere, "
                  "xyz); z = 0; frame 0 is the initial state; a failed ensemble keeps its last valid state "
                  "from fail_time on", chunks=_positions_chunks(pos.shape), **comp)
    _attach(ps, ts, ens, sph, xyz)
    codes = list(Status)
    per_ensemble = [
        ("status", np.asarray(traj.status, dtype=np.int32), None,
         "outcome of each ensemble as an int32 Status code (see attributes flag_values / flag_meanings)",
         {"flag_values": np.array([int(c) for c in codes], dtype=np.int32),
          "flag_meanings": " ".join(c.name for c in codes),
          "codes": np.array([int(c) for c in codes], dtype=np.int32), "names": str_array(c.name for c in codes),
          "meaning": ", ".join(f"{int(c)} = {c.name}" for c in codes)}),
        ("fail_time", np.asarray(traj.fail_time, dtype=np.float64), "tau",
         "reduced time of the step at which the ensemble failed (see status); NaN where OK", None),
        ("min_distance", np.asarray(traj.min_distance, dtype=np.float64), UNITS_LENGTH,
         "smallest centre distance between any two spheres reached during the run", None),
    ]
    for key, what in (("steps", "integration steps taken (accepted steps for adaptive methods)"),
                      ("rejected", "rejected trial steps of adaptive methods (0 for fixed-step methods)")):
        if getattr(traj, key, None) is not None:
            per_ensemble.append((key, np.asarray(getattr(traj, key), dtype=np.int64), "1", what, None))
    if getattr(traj, "next_step", None) is not None:
        per_ensemble.append(("next_step", np.asarray(traj.next_step, dtype=np.float64), "tau",
                             "the adaptive controller's next trial step: simulate(..., first_step=next_step) "
                             "from the last frame continues the run as a longer one would have gone on", None))
    for key, data, units, desc, extra in per_ensemble:
        _attach(_dataset(g, key, data, units, desc, extra), ens)

    sg = g.create_group("summary", track_order=True)
    sg.attrs["description"] = "per-ensemble summaries, one (E,) dataset each, axis = ensemble"
    for key, (values, units, desc, extra) in stored.items():
        _attach(_dataset(sg, key, values, units, desc, extra), ens)

    if stability is not None:
        _write_stability(g, stability)
    if spectrum is not None:
        _write_spectrum(g, *spectrum)
    mark_complete(file, g)
    return name


def mark_complete(file, group) -> None:
    """Flush what a point's group holds, then stamp it ``written_at`` and ``complete = True`` and flush again:
    a point is complete only once everything else of it is on disk."""
    file.flush()
    group.attrs["written_at"] = _now()
    group.attrs["complete"] = True
    file.flush()


def _write_stability(g, res) -> None:
    from ..analysis.linear_stability import TYPES

    sg = g.create_group("stability", track_order=True)
    sg.attrs["description"] = ("linear stability of the regular cluster of this scene (warp_vortex.stability): "
                               "Jacobian of d/dtau (delta rho_1..N, delta phi_1..N), delta rho_i = r_i/R - 1")
    sg.attrs["method"] = str(res.method)
    sg.attrs["tolerance"] = float(res.tolerance)
    for kind, count in res.counts.items():
        sg.attrs[f"count_{kind}"] = int(count)
    lam = np.asarray(res.eigenvalues, dtype=np.complex128)
    growth = lam.real[np.asarray(res.types) != "i"]
    sg.attrs["max_growth_rate"] = float(growth.max()) if growth.size else float("nan")
    n2 = lam.size
    mode = _scale(sg, "mode", np.arange(n2, dtype=np.int64), "1", "index of the eigenvalue (mode)")
    half = n2 // 2
    names = [f"rho_{i + 1}" for i in range(half)] + [f"phi_{i + 1}" for i in range(n2 - half)]
    coord = _scale(sg, "coordinate", str_array(f"delta {c}" for c in names), None,
                   "coordinate of the linearisation: delta rho_i = r_i/R - 1, delta phi_i")
    rate = _scale(sg, "rate", str_array(f"d delta {c}/d tau" for c in names), None,
                  "rate of change of each coordinate, d/dtau (rows of the Jacobian)")
    _attach(_dataset(sg, "eigenvalues", lam, UNITS_FREQUENCY,
                     "eigenvalues of the Jacobian (rates per unit tau), ordered by type (i..v), then by decreasing "
                     "real and imaginary part"), mode)
    _attach(_dataset(sg, "types", np.asarray(res.types).astype("S3"), "none",
                     "mode type of each eigenvalue: i zero, ii real < 0, iii real > 0, iv complex Re < 0, "
                     "v complex Re > 0", {"allowed": str_array(TYPES)}), mode)
    _attach(_dataset(sg, "modes", np.asarray(res.modes, dtype=np.complex128), "1",
                     "unit-norm eigenvectors as columns (same order as eigenvalues), rows (delta rho_1..N, "
                     "delta phi_1..N); largest component real and positive"), coord, mode)
    _attach(_dataset(sg, "jacobian", np.asarray(res.jacobian, dtype=np.float64), UNITS_FREQUENCY,
                     "Jacobian J[k, l] = d(rate_k)/d(coordinate_l) at the regular cluster, coordinates "
                     "(delta rho_1..N, delta phi_1..N)"), rate, coord)


def _write_spectrum(g, omega, a, b, attrs=None) -> None:
    sg = g.create_group("spectrum", track_order=True)
    sg.attrs["description"] = ("Fourier cosine/sine coefficients of phi_p(tau) - <Omega> tau "
                               "(warp_vortex.analysis.spectrum), phase referred to tau = 0")
    for key, value in (attrs or {}).items():
        sg.attrs[key] = value
    om = _dataset(sg, "omega", np.asarray(omega, dtype=np.float64), UNITS_FREQUENCY,
                  "angular frequency of each bin, per unit tau")
    om.make_scale("omega")
    for key, data, what in (("a", a, "cosine"), ("b", b, "sine")):
        _attach(_dataset(sg, key, np.asarray(data, dtype=np.float64), "rad",
                         f"{what} coefficients per frequency bin and ensemble, axes (omega, ensemble)"),
                om, g["ensemble"])


# --------------------------------------------------------------------------- reading

def read_scene(group):
    """The Scene stored in a point group's attributes."""
    from ..model.scene import Scene

    kwargs = {}
    for f in dataclasses.fields(Scene):
        if f.name in group.attrs:   # files written before a Scene field existed get its default
            v = plain(group.attrs[f.name])
            kwargs[f.name] = None if v == "None" else v
    try:
        return Scene(**kwargs)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{group.file.filename}:{group.name} holds no valid scene ({err}); it was not written by "
                         "warp_vortex, or is damaged") from None


def is_complete(group) -> bool:
    """Whether a point group was fully written (its ``complete`` attribute is set last)."""
    return bool(group.attrs.get("complete", False))


@dataclasses.dataclass
class LazyTrajectory:
    """A stored trajectory whose arrays are h5py datasets, read only when sliced.

    Same attribute names as :class:`~warp_vortex.engine.simulate.Trajectory` (``t``,
    ``positions``, ``status``, ``fail_time``, ``min_distance`` as datasets;
    ``positions[:, 0]`` reads one ensemble).  Valid while the file is open;
    :meth:`load` reads everything into a Trajectory.
    """

    scene: object
    t: h5py.Dataset
    positions: h5py.Dataset
    status: h5py.Dataset
    fail_time: h5py.Dataset
    min_distance: h5py.Dataset
    dt: float
    integrator: str
    provenance: dict
    group: h5py.Group
    steps: h5py.Dataset | None = None
    rejected: h5py.Dataset | None = None
    next_step: h5py.Dataset | None = None

    @property
    def shape(self) -> tuple:
        """(T, E, N, 3) of the stored positions."""
        return self.positions.shape

    def load(self):
        """A :class:`~warp_vortex.engine.simulate.Trajectory` with every array in memory."""
        from ..engine.simulate import Trajectory

        extra = {}
        names = {f.name for f in dataclasses.fields(Trajectory)}
        for key in ("steps", "rejected", "next_step"):
            if key in names and getattr(self, key) is not None:
                extra[key] = getattr(self, key)[()]
        return Trajectory(scene=self.scene, t=self.t[()], positions=self.positions[()], status=self.status[()],
                          fail_time=self.fail_time[()], min_distance=self.min_distance[()], dt=self.dt,
                          integrator=self.integrator, provenance=dict(self.provenance), **extra)


def read_trajectory(group, lazy: bool = True):
    """The trajectory of a point group: a :class:`LazyTrajectory`, or (``lazy=False``) a Trajectory: t (T,) in
    tau, positions (T, E, N, 3) in a, status / fail_time (tau) / min_distance (a), each (E,)."""
    attrs = {k: plain(v) for k, v in group.attrs.items()}
    prov = {k: attrs[k] for k in ("device", "device_name", "warp_vortex_version", "warp_version", "steps_total",
                                  "threads", "rtol", "atol", "simulated_at", "wall_time_s") if k in attrs}
    lt = LazyTrajectory(scene=read_scene(group), t=group["t"], positions=group["positions"], status=group["status"],
                        fail_time=group["fail_time"], min_distance=group["min_distance"], dt=float(attrs["dt"]),
                        integrator=str(attrs["integrator"]), provenance=prov, group=group,
                        steps=group.get("steps"), rejected=group.get("rejected"), next_step=group.get("next_step"))
    return lt if lazy else lt.load()


def read_summary(group) -> dict[str, np.ndarray]:
    """The per-ensemble summaries of a point group: name -> (E,) array (strings decoded); units in each
    dataset's ``units`` attribute and :data:`SUMMARY_FIELDS`."""
    out = {}
    if "summary" not in group:
        return out
    for key, ds in group["summary"].items():
        v = ds[()]
        if v.dtype.kind == "S":
            v = np.char.decode(v, "utf-8")
        out[key] = v
    return out


def read_stability(group) -> dict | None:
    """Stability of a point group as a dict, or None: eigenvalues (2N,) complex and jacobian (2N, 2N) in
    Omega_1, types (2N,), modes (2N, 2N) over (delta rho, delta phi), method, tolerance, counts."""
    if "stability" not in group:
        return None
    g = group["stability"]
    out = {k: plain(v) for k, v in g.attrs.items() if k != "description"}
    out.update(eigenvalues=g["eigenvalues"][()], types=np.char.decode(g["types"][()], "utf-8"),
               modes=g["modes"][()], jacobian=g["jacobian"][()])
    return out


def read_spectrum(group) -> dict | None:
    """Spectrum of a point group as a dict, or None: omega (F,) in Omega_1, a and b (F, E) in radians, and the
    group's attributes (particle, window)."""
    if "spectrum" not in group:
        return None
    g = group["spectrum"]
    out = {k: plain(v) for k, v in g.attrs.items() if k != "description"}
    out.update(omega=g["omega"][()], a=g["a"][()], b=g["b"][()])
    return out


class Results:
    """Read-only browser of a results file (see the module docstring for the layout).

    Opened with mode ``"r"`` and without HDF5 file locking, so that browsing
    never blocks a sweep that is still writing the file; points finished
    after opening are seen only after reopening.  Use as a context manager
    or call :meth:`close`.

    Parameters
    ----------
    path : str or os.PathLike
        A file written by this module; a ValueError for any other.

    Examples
    --------
    >>> import warp_vortex as wv
    >>> from warp_vortex.io.results import create_results, write_point
    >>> scene = wv.Scene(3, 10.0, 10.0)
    >>> traj = wv.simulate(scene, wv.perturbed_clusters(scene, 2, 0.01), 10.0, dt=0.05, record_every=20)
    >>> create_results("out.h5", "a note in place of the sweep text")
    >>> write_point("out.h5", 0, scene, traj, {"mean_frequency": wv.mean_frequency(traj)})
    '000000'
    >>> from warp_vortex.io.results import Results
    >>> with Results("out.h5") as res:
    ...     res.points(), res.missing(), res.scene(0).n
    ([0], [], 3)
    """

    def __init__(self, path: str | os.PathLike):
        self.path = str(path)
        for attempt in range(5):
            self.file = h5py.File(self.path, "r", locking=False)
            if self.file.attrs.get("creator") != CREATOR:
                self.file.close()
                raise ValueError(f"{self.path} is not a warp_vortex results file (no creator = {CREATOR!r})")
            self._linked: dict[str, h5py.Group] = {}
            if "points_stored_in" not in self.file.attrs:
                break
            try:   # the index of a running sweep: hold its point files open, so that they stay readable
                pts = self.file[POINTS]   # once the sweep packs them into one file
                self._linked = {name: pts[name] for name in pts}
                break
            except KeyError:   # packed and removed since the index was opened: the file is whole now
                self.file.close()
                if attempt == 4:
                    raise

    # context manager
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self) -> None:
        """Close the file (``with open_results(...)`` does this)."""
        self.file.close()

    def __repr__(self) -> str:
        state = "closed" if not self.file else f"{len(self.points())} of {self.points_total} points complete"
        return f"<Results {self.path}: {state}>"

    # provenance
    @property
    def provenance(self) -> dict:
        """Root attributes as plain Python values (``grid_axes`` and ``sessions`` parsed from JSON)."""
        out = {k: plain(v) for k, v in self.file.attrs.items()}
        for key in ("grid_axes", "sessions"):
            if key in out:
                out[key] = json.loads(out[key])
        return out

    @property
    def sweep_text(self) -> str:
        """The full text of the sweep file that made this file."""
        return plain(self.file.attrs["sweep_text"])

    @property
    def points_total(self) -> int:
        """Number of grid points of the sweep (finished or not)."""
        return int(self.file.attrs.get("points_total", 0))

    # points
    def _names(self) -> list[str]:
        if POINTS not in self.file:
            return []
        return sorted(self.file[POINTS].keys(), key=int)

    def _point(self, name: str) -> h5py.Group:
        return self._linked[name] if name in self._linked else self.file[POINTS][name]

    def points(self, complete_only: bool = True) -> list[int]:
        """List the indices of the stored points.

        Parameters
        ----------
        complete_only : bool, default True
            Only the finished points (False: also unfinished groups).

        Returns
        -------
        list of int
            Flat grid indices, ascending.
        """
        return [int(n) for n in self._names() if not complete_only or is_complete(self._point(n))]

    def missing(self) -> list[int]:
        """List the indices of grid points not (or not completely) written yet.

        Returns
        -------
        list of int
            Flat grid indices, ascending.
        """
        have = set(self.points())
        return [i for i in range(self.points_total) if i not in have]

    def group(self, point: int | str) -> h5py.Group:
        """Return the h5py group of ``point``.

        Parameters
        ----------
        point : int or str
            A flat grid index, its digits as a string, or a group name such as ``"000003"``.

        Returns
        -------
        h5py.Group
            The point's group (a KeyError names the stored ones if there is none).
        """
        name = point_name(int(point)) if isinstance(point, str) and point.isdigit() and len(point) < INDEX_DIGITS \
            else (point if isinstance(point, str) else point_name(point))
        try:
            return self._point(name)
        except KeyError:
            raise KeyError(f"no point {name!r} in {self.path}; stored: {', '.join(self._names()) or 'none'}") from None

    def __len__(self) -> int:
        return len(self.points())

    def scenes(self, complete_only: bool = True) -> list[tuple[str, Scene]]:
        """List the scenes of the points.

        Parameters
        ----------
        complete_only : bool, default True
            Only the finished points.

        Returns
        -------
        list of (str, Scene)
            ``(group name, Scene)`` of every (finished) point.
        """
        return [(point_name(i), read_scene(self.group(i))) for i in self.points(complete_only)]

    def scene(self, point: int | str) -> Scene:
        """Return the scene of ``point``.

        Parameters
        ----------
        point : int or str
            A flat grid index, its digits as a string, or a group name such as ``"000003"``.

        Returns
        -------
        Scene
            The :class:`~warp_vortex.model.scene.Scene` stored in the group's attributes.
        """
        return read_scene(self.group(point))

    def trajectory(self, point: int | str, lazy: bool = True) -> LazyTrajectory | Trajectory:
        """Return the trajectory of ``point``.

        Parameters
        ----------
        point : int or str
            A flat grid index, its digits as a string, or a group name such as ``"000003"``.
        lazy : bool, default True
            Keep the arrays as h5py datasets, read on slicing (valid while the file is open).

        Returns
        -------
        LazyTrajectory or Trajectory
            The run: t (T,) in tau, positions (T, E, N, 3) in ``a``, status / fail_time (tau) / min_distance
            (``a``), each (E,); a :class:`LazyTrajectory`, or a Trajectory in memory with ``lazy=False``.
        """
        return read_trajectory(self.group(point), lazy=lazy)

    def stability(self, point: int | str) -> dict | None:
        """Return the stored stability of ``point``.

        Parameters
        ----------
        point : int or str
            A flat grid index, its digits as a string, or a group name such as ``"000003"``.

        Returns
        -------
        dict or None
            Eigenvalues (2N,) and jacobian (2N, 2N) in ``Omega_1``, types (2N,), modes (2N, 2N),
            method, tolerance and counts (:func:`read_stability`); None if not computed.
        """
        return read_stability(self.group(point))

    def spectrum(self, point: int | str) -> dict | None:
        """Return the stored spectrum of ``point``.

        Parameters
        ----------
        point : int or str
            A flat grid index, its digits as a string, or a group name such as ``"000003"``.

        Returns
        -------
        dict or None
            The spectrum: omega (F,) in ``Omega_1``, a and b (F, E) in radians and the group's attributes
            (:func:`read_spectrum`); None if not computed.
        """
        return read_spectrum(self.group(point))

    def point_summary(self, point: int | str) -> dict[str, np.ndarray]:
        """Return the per-ensemble summaries of ``point``.

        Parameters
        ----------
        point : int or str
            A flat grid index, its digits as a string, or a group name such as ``"000003"``.

        Returns
        -------
        dict of str to numpy.ndarray
            Name -> (E,) values (strings decoded; units in :data:`SUMMARY_FIELDS`, :func:`read_summary`).
        """
        return read_summary(self.group(point))

    def summary_units(self) -> dict[str, str]:
        """Return the units of every column of :meth:`summary`.

        Returns
        -------
        dict of str to str
            Column name -> units (``"a"``, ``"tau"``, ``"Omega_1"``, ``"1"``, ``"none"``, ...).
        """
        from ..model.scene import Scene

        units = {"point": "none", "ensemble": "none", "status": "none", "fail_time": "tau"}
        units.update({f.name: "1" for f in dataclasses.fields(Scene)})
        units.update(radius="a", mobility="none", precision="none", repulsion_strength="F_phi a")
        for i in self.points()[:1]:
            for key, ds in self.group(i).get("summary", {}).items():
                units[key] = reduced_units(ds)
        return units

    def summary(self) -> np.ndarray:
        """Tabulate every finished point's ensembles, one row per (point, ensemble).

        Returns
        -------
        numpy.ndarray
            A structured array with the columns ``point`` (index), every Scene field, ``ensemble``,
            ``status`` (int32 code), ``fail_time``, then the stored summary
            fields in :data:`SUMMARY_FIELDS` order (others after them).  Units:
            :meth:`summary_units`.  Missing values are NaN / False / -1 / "".
        """
        from ..model.scene import Scene

        rows_scene, rows_status, rows_fail, rows_sum, rows_pt = [], [], [], [], []
        keys: list[str] = []
        for i in self.points():
            g = self.group(i)
            scene = read_scene(g)
            status = g["status"][()]
            summ = read_summary(g)
            for k in summ:
                if k not in keys:
                    keys.append(k)
            rows_pt.append(np.full(status.shape, i, dtype=np.int64))
            rows_scene.append((scene, status.size))
            rows_status.append(status)
            rows_fail.append(g["fail_time"][()])
            rows_sum.append(summ)
        order = [k for k in SUMMARY_FIELDS if k in keys] + [k for k in keys if k not in SUMMARY_FIELDS]
        fields = dataclasses.fields(Scene)
        total = sum(s for _, s in rows_scene)

        def str_len(values):
            return max([1] + [len(str(v)) for v in values])

        dtype = [("point", np.int64)]
        for f in fields:
            vals = [getattr(s, f.name) for s, _ in rows_scene]
            sample = vals[0] if vals else getattr(Scene(1, 1.0, 0.0), f.name)
            if isinstance(sample, str):
                dtype.append((f.name, f"U{str_len(vals)}"))
            elif isinstance(sample, int):
                dtype.append((f.name, np.int64))
            else:
                dtype.append((f.name, np.float64))
        dtype += [("ensemble", np.int64), ("status", np.int32), ("fail_time", np.float64)]
        for k in order:
            vals = [r[k] for r in rows_sum if k in r]
            kind = vals[0].dtype if vals else np.dtype(np.float64)
            if kind.kind in "US":
                dtype.append((k, f"U{max([1] + [str_len(v) for v in vals])}"))
            else:
                dtype.append((k, kind))
        out = np.zeros(total, dtype=dtype)
        for k in order:
            kind = out.dtype[k].kind
            out[k] = np.nan if kind == "f" else (-1 if kind in "iu" else (False if kind == "b" else ""))
        pos = 0
        for pt, (scene, size), status, fail, summ in zip(rows_pt, rows_scene, rows_status, rows_fail, rows_sum):
            sl = slice(pos, pos + size)
            out["point"][sl] = pt
            for f in fields:
                out[f.name][sl] = getattr(scene, f.name)
            out["ensemble"][sl] = np.arange(size)
            out["status"][sl] = status
            out["fail_time"][sl] = fail
            for k, v in summ.items():
                out[k][sl] = v
            pos += size
        return out

    # tables for pandas and xarray
    def to_dataframe(self):
        """Return :meth:`summary` as a pandas DataFrame, one row per (point, ensemble).

        Needs pandas (``pip install "warp_vortex[xarray]"``).

        Returns
        -------
        pandas.DataFrame
            The columns of :meth:`summary` (strings as ``str``); ``df.attrs["units"]`` maps every column to
            its units (:meth:`summary_units`), ``df.attrs["path"]`` is the file.

        Examples
        --------
        >>> import warp_vortex as wv
        >>> from warp_vortex.io.results import create_results, write_point
        >>> scene = wv.Scene(3, 10.0, 10.0)
        >>> traj = wv.simulate(scene, wv.perturbed_clusters(scene, 2, 0.01), 10.0, dt=0.05, record_every=20)
        >>> create_results("out.h5", "a note in place of the sweep text")
        >>> write_point("out.h5", 0, scene, traj, {"mean_frequency": wv.mean_frequency(traj)})
        '000000'
        >>> with wv.open_results("out.h5") as res:
        ...     df = res.to_dataframe()
        >>> list(df["ensemble"]), df.attrs["units"]["mean_frequency"]
        ([0, 1], 'Omega_1')
        """
        pd = _optional("pandas")
        table = self.summary()
        df = pd.DataFrame({name: table[name] for name in table.dtype.names})
        units = self.summary_units()
        df.attrs["units"] = {name: units.get(name, "none") for name in table.dtype.names}
        df.attrs["path"] = self.path
        return df

    def to_xarray(self, trajectories: bool = False):
        """Return the whole sweep as one xarray Dataset over the grid axes and the ensembles.

        Every per-ensemble dataset of the points (status, fail_time, min_distance, steps, rejected, the
        summaries) becomes a variable of dimensions (grid axes..., ``ensemble``); the grid parameters are
        coordinates (``point`` holds the flat index).  Points not finished, and ensembles a point lacks, are
        NaN / -1 / False / ``""``; ``complete`` says which points are finished.  Units and descriptions are
        the datasets' attributes (``units`` in UDUNITS, ``reduced_units`` naming the scale).  Needs xarray
        (``pip install "warp_vortex[xarray]"``).

        Parameters
        ----------
        trajectories : bool, default False
            Also ``positions`` (grid axes..., t, ensemble, sphere, xyz), read into memory; only where every
            finished point has the same frame times and N (a ValueError otherwise).

        Returns
        -------
        xarray.Dataset
            The sweep; the root attributes (provenance) as its attributes.

        Examples
        --------
        >>> import warp_vortex as wv
        >>> from warp_vortex.io.results import create_results, write_point
        >>> scene = wv.Scene(3, 10.0, 10.0)
        >>> traj = wv.simulate(scene, wv.perturbed_clusters(scene, 2, 0.01), 10.0, dt=0.05, record_every=20)
        >>> create_results("out.h5", "a note in place of the sweep text", grid_axes=[("radius", [10.0])])
        >>> write_point("out.h5", 0, scene, traj, {"mean_frequency": wv.mean_frequency(traj)}, grid_index=[0])
        '000000'
        >>> with wv.open_results("out.h5") as res:
        ...     ds = res.to_xarray()
        >>> ds["mean_frequency"].dims, ds["mean_frequency"].attrs["reduced_units"]
        (('radius', 'ensemble'), 'Omega_1')
        """
        xr = _optional("xarray")
        prov = self.provenance
        axes = [(str(name), list(values)) for name, values in prov.get("grid_axes", [])]
        shape = tuple(len(v) for _, v in axes)
        dims = tuple(name for name, _ in axes)
        done = self.points()
        groups = {i: self.group(i) for i in done}
        ens = max([g["status"].shape[0] for g in groups.values()] or [0])
        fields: dict[str, tuple[h5py.Dataset, np.dtype]] = {}
        for g in groups.values():
            for key in ("status", "fail_time", "min_distance", "steps", "rejected", "next_step"):
                if key in g and key not in fields:
                    fields[key] = (g[key], g[key].dtype)
            for key, ds in g.get("summary", {}).items():
                if key not in fields:
                    fields[key] = (ds, np.dtype(object) if ds.dtype.kind in "SO" else ds.dtype)
        total = int(np.prod(shape)) if shape else 1

        def empty(dtype, extra=()):
            kind = dtype.kind
            fill = np.nan if kind in "fc" else (-1 if kind in "iu" else (False if kind == "b" else ""))
            return np.full((total, *extra), fill, dtype=dtype)

        data = {key: empty(dtype, (ens,)) for key, (_, dtype) in fields.items()}
        complete = np.zeros(total, dtype=bool)
        for i, g in groups.items():
            if i >= total:
                continue
            complete[i] = True
            for key in data:
                ds = g[key] if key in g and key in ("status", "fail_time", "min_distance", "steps", "rejected",
                                                     "next_step") else g.get("summary", {}).get(key)
                if ds is None:
                    continue
                v = ds[()]
                if v.dtype.kind == "S":
                    v = np.char.decode(v, "utf-8").astype(object)
                data[key][i, :v.shape[0]] = v
        out = xr.Dataset(coords={"ensemble": ("ensemble", np.arange(ens, dtype=np.int64),
                                              {"units": "1", "description": "index of the ensemble"})})
        for name, values in axes:
            out.coords[name] = (name, np.asarray(values, dtype=object if any(isinstance(v, str) for v in values)
                                                 else None), {"description": f"grid axis: the Scene field {name}"})
        out.coords["point"] = (dims, np.arange(total, dtype=np.int64).reshape(shape),
                               {"description": "flat row-major index of the grid point (its group name)"})
        out["complete"] = (dims, complete.reshape(shape), {"description": "whether the point is finished"})
        skip = {"DIMENSION_LIST", "REFERENCE_LIST", "DIMENSION_LABELS", "CLASS", "NAME"}
        for key, (ds, _) in fields.items():
            attrs = {k: plain(v) for k, v in ds.attrs.items() if k not in skip}
            out[key] = ((*dims, "ensemble"), data[key].reshape(*shape, ens), attrs)
        if trajectories and groups:
            first = next(iter(groups.values()))
            t = first["t"][()]
            if any(g["t"].shape != t.shape or not np.array_equal(g["t"][()], t)
                   or g["positions"].shape[2] != first["positions"].shape[2] for g in groups.values()):
                raise ValueError(f"the points of {self.path} differ in frame times or N: read their "
                                 "trajectories one by one (Results.trajectory)")
            pos = np.full((total, t.size, ens, first["positions"].shape[2], 3), np.nan)
            for i, g in groups.items():
                if i < total:
                    pos[i, :, :g["positions"].shape[1]] = g["positions"][()]
            out.coords["t"] = ("t", t, {k: plain(v) for k, v in first["t"].attrs.items() if k not in skip})
            out.coords["sphere"] = ("sphere", np.arange(pos.shape[3], dtype=np.int64), {"units": "1"})
            out.coords["xyz"] = ("xyz", np.array(list("xyz"), dtype=object))
            out["positions"] = ((*dims, "t", "ensemble", "sphere", "xyz"), pos.reshape(*shape, *pos.shape[1:]),
                                {k: plain(v) for k, v in first["positions"].attrs.items() if k not in skip})
        out.attrs.update({k: (json.dumps(v) if isinstance(v, (list, dict)) else v) for k, v in prov.items()
                          if isinstance(v, (str, int, float, bool, list, dict))})
        out.attrs["path"] = self.path
        return out


def _optional(module: str):
    """Import an optional dependency, or an ImportError saying how to install it."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as err:
        raise ImportError(f"{module} is needed for this (pip install \".[xarray]\" or "
                          f"pip install xarray h5netcdf pandas): {err}") from None


def open_results(path: str | os.PathLike) -> Results:
    """Open a results file read-only for browsing.

    Parameters
    ----------
    path : str or os.PathLike
        A results file (of :func:`create_results`, a sweep, ``warp-vortex run -o`` or
        :meth:`~warp_vortex.CycleRun.write`).

    Returns
    -------
    Results
        The browser; use it as a context manager.

    Examples
    --------
    >>> import warp_vortex as wv
    >>> from warp_vortex.io.results import create_results, write_point
    >>> scene = wv.Scene(3, 10.0, 10.0)
    >>> traj = wv.simulate(scene, wv.perturbed_clusters(scene, 2, 0.01), 10.0, dt=0.05, record_every=20)
    >>> create_results("out.h5", "a note in place of the sweep text")
    >>> write_point("out.h5", 0, scene, traj, {"mean_frequency": wv.mean_frequency(traj)})
    '000000'
    >>> from warp_vortex.io.results import open_results
    >>> with open_results("out.h5") as res:
    ...     res.trajectory(0).shape, res.summary()["mean_frequency"].shape
    ((11, 2, 3, 3), (2,))
    """
    return Results(path)


def describe_attribute(value) -> str:
    """A short one-line rendering of an attribute value (for listings)."""
    v = plain(value)
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, str):
        line = v.splitlines()[0] if v else ""
        return repr(line if len(v.splitlines()) <= 1 and len(v) <= 100 else line[:97] + "...")
    if isinstance(v, list) and len(v) > 8:
        return f"[{', '.join(map(str, v[:8]))}, ... ({len(v)} values)]"
    return str(v)
