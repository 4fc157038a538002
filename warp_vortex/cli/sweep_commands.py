"""Command-line front end of sweeps: ``sweep FILE.toml -o OUT.h5`` and ``show OUT.h5 [GROUP]``.

:func:`add_commands` adds both to an ``argparse`` sub-parser collection
(``warp-vortex``'s); ``python -m warp_vortex.cli.sweep_commands`` runs them alone.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ..checks import at_least

_SKIP_ATTRS = {"DIMENSION_LIST", "REFERENCE_LIST", "DIMENSION_LABELS", "CLASS", "NAME", "description", "units",
              "reduced_units", "flag_values", "flag_meanings"}


def _sweep(args) -> int:
    from ..experiments.sweeps import SweepError, load_sweep, run_sweep

    try:
        sweep = load_sweep(args.file)
        print(f"sweep {args.file}: {sweep.describe()}")
        report = run_sweep(sweep, args.output, device=args.device, progress=not args.quiet)
    except SweepError as err:
        print(f"warp-vortex: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        from ..experiments.sweeps import unfinished_points

        partial = "".join(f" and {path}" for path in unfinished_points(args.output))
        print(f"\ninterrupted: the finished points are kept in {args.output}{partial}; run the same command "
              "again to resume", file=sys.stderr)
        return 130
    print(f"wrote {report}")
    return 0


# --------------------------------------------------------------------------- show

def _fmt(value) -> str:
    from ..io.results import describe_attribute

    return describe_attribute(value)


def _dataset_line(name: str, ds, indent: str, descriptions: bool) -> list[str]:
    parts = [f"{indent}{name:<18} {str(ds.shape):<16} {str(ds.dtype):<12}"]
    units = ds.attrs.get("reduced_units", ds.attrs.get("units"))   # layout 2: a, tau, Omega_1 are reduced units
    if units is not None:
        parts.append(f"[{units}]")
    if ds.attrs.get("CLASS") == b"DIMENSION_SCALE":
        parts.append(f"scale {ds.attrs.get('NAME', b'').decode()!r}")
    labels = [d.label for d in ds.dims]
    if any(labels) and ds.ndim > 1:
        parts.append("dims (" + ", ".join(label or "-" for label in labels) + ")")
    scales = [d[0].name.rsplit("/", 1)[-1] for d in ds.dims if len(d)]
    if scales:
        parts.append("scaled by " + ", ".join(scales))
    if ds.chunks is not None and ds.compression:
        parts.append(f"chunks {ds.chunks} {ds.compression}")
    for key, value in ds.attrs.items():
        if key not in _SKIP_ATTRS and key not in ("codes", "names"):
            parts.append(f"{key}={_fmt(value)}")
    lines = ["  ".join(parts)]
    if descriptions and "description" in ds.attrs:
        lines.append(f"{indent}    {ds.attrs['description']}")
    return lines


def _group_lines(group, indent: str, descriptions: bool, all_attrs: bool) -> list[str]:
    import h5py

    lines = []
    for name, item in group.items():
        if isinstance(item, h5py.Dataset):
            lines += _dataset_line(name, item, indent, descriptions)
        else:
            attrs = [f"{k}={_fmt(v)}" for k, v in item.attrs.items()
                     if k != "description" and (all_attrs or k not in ("allowed",))]
            lines.append(f"{indent}{name}/  {'  '.join(attrs)}".rstrip())
            if descriptions and "description" in item.attrs:
                lines.append(f"{indent}    {item.attrs['description']}")
            lines += _group_lines(item, indent + "  ", descriptions, all_attrs)
    return lines


def _scene_keys():
    import dataclasses

    from ..model.scene import Scene

    return [f.name for f in dataclasses.fields(Scene)]


def _summary_table(res, max_rows: int) -> list[str]:
    from ..engine.simulate import Status

    table = res.summary()
    if table.size == 0:
        return ["summary: no finished points yet"]
    axes = [name for name, _ in res.provenance.get("grid_axes", [])] or ["n", "radius", "stiffness"]
    summ = [c for c in table.dtype.names if c not in set(_scene_keys()) | {"point", "ensemble", "status",
                                                                           "fail_time"}]
    units = res.summary_units()
    cols = ["point", *axes, "ensemble", "status", *summ]
    head = [c if units.get(c, "none") in ("none", "1") else f"{c} [{units[c]}]" for c in cols]

    def cell(col, v):
        if col == "status":
            try:
                return Status(int(v)).name
            except ValueError:
                return str(int(v))
        if isinstance(v, (float, np.floating)):
            return f"{v:.6g}"
        return str(v)

    rows = [[cell(c, r[c]) for c in cols] for r in table[:max_rows]]
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    lines = [f"summary ({table.size} rows: one per finished point and ensemble)",
             "  " + "  ".join(h.rjust(w) for h, w in zip(head, widths))]
    lines += ["  " + "  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in rows]
    if table.size > max_rows:
        lines.append(f"  ... {table.size - max_rows} more rows (--rows)")
    return lines


STUDY_VALUES = 48
"""Datasets of a study file up to this many elements are printed with their values."""


def _study_lines(f, path, descriptions: bool, study_text: bool) -> list[str]:
    """``show`` for a file of ``warp-vortex study`` (root attribute ``study``): its datasets and their values."""
    import h5py

    complete = bool(f.attrs.get("complete", True))
    cases = f.get("cases")
    state = "complete" if complete else f"UNFINISHED, {len(cases.attrs) if cases is not None else 0} cases kept"
    out = [f"{path}: warp_vortex study {_fmt(f.attrs['study'])} ({state})"]
    for k, v in f.attrs.items():
        if k not in ("study", "study_text", "complete"):
            out.append(f"  @{k} = {_fmt(v)}")
    text = str(f.attrs.get("study_text", ""))
    out.append(f"  @study_text = {len(text.splitlines())} lines" + ("" if study_text else " (--sweep prints it)"))
    if study_text:
        out += ["    | " + line for line in text.splitlines()]
    for name, item in f.items():
        if isinstance(item, h5py.Group):
            keys = list(item.attrs)
            out.append(f"  {name}/  {len(keys)} kept: " + ", ".join(keys[:3]) + (", ..." if len(keys) > 3 else "")
                       if name == "cases" else f"  {name}/")
            continue
        out += _dataset_line(name, item, "  ", descriptions)
        if item.size <= STUDY_VALUES:
            values = item[()]
            if values.dtype.kind == "S":
                values = values.astype(str)
            out += ["      " + line for line in np.array2string(values, precision=6, max_line_width=100).splitlines()
                    if line.strip()]
    return out


def _checkpoint_lines(f, path) -> list[str]:
    """``show`` for the checkpoint of an unfinished run (of ``cycle -o`` or a sweep point;
    :func:`warp_vortex.io.checkpoints.save_checkpoint`)."""
    from ..io.checkpoints import checkpoint_extent

    a, got = f.attrs, checkpoint_extent(f)
    return [f"{path}: unfinished run ({a['unfinished']})",
            f"  tau {got['tau_start']:g}..{got['tau_end']:g} in {got['frames']} frames, "
            f"{got['ensembles']} ensembles of N = {got['n']}, "
            f"integrator {a['integrator']}, git_revision {a.get('git_revision', '?')}",
            (f"  frames in {got['parts']} part files {path}.frames-{got['first_part']}.."
             f"{got['first_part'] + got['parts'] - 1}" if got["parts"]
             else "  frames in this file (the one-file layout)"),
            f"  options: {a['checkpoint_of']}"]


def show_lines(path, group: str | None = None, points: int = 1, rows: int = 40, descriptions: bool = False,
               sweep_text: bool = False) -> list[str]:
    """The text that ``show`` prints (a list of lines): a sweep results file, or a study file."""
    import h5py

    from ..io.results import POINTS, is_complete, open_results, point_name

    def item_lines(f, key):
        if key not in f:
            raise KeyError(f"no group or dataset {group!r} in {path}")
        item = f[key]
        lines = [f"{path}:/{key.strip('/')}"]
        if isinstance(item, h5py.Dataset):
            lines += _dataset_line(item.name.rsplit("/", 1)[-1], item, "  ", True)
            if item.size <= 24:
                lines.append(f"  values: {item[()]}")
        else:
            lines += [f"  @{k} = {_fmt(v)}" for k, v in item.attrs.items()]
            lines += _group_lines(item, "  ", True, True)
        return lines

    from ..io.files import check_input

    check_input(path, "results file")
    try:
        f = h5py.File(path, "r", locking=False)
    except OSError as err:
        raise ValueError(f"{path} is not a readable HDF5 file ({err})") from None
    with f:
        if "study" in f.attrs:
            return _study_lines(f, path, descriptions, sweep_text) if group is None else \
                item_lines(f, group.strip("/") or "/")
        if "checkpoint_of" in f.attrs:
            return _checkpoint_lines(f, path)
    out = []
    with open_results(path) as res:
        f = res.file
        if group is not None:
            return item_lines(f, f"{POINTS}/{point_name(int(group))}" if group.isdigit() else group.strip("/") or "/")
        prov = res.provenance
        n_done, total = len(res.points()), res.points_total
        out.append(f"{path}: warp_vortex results, layout_version {prov.get('layout_version')}, "
                   f"{n_done} of {total} points complete")
        if "points_stored_in" in prov:
            out.append(f"  an unfinished sweep: its points are in {prov['points_stored_in']}/, packed into this file "
                       "when the sweep is complete")
        from ..experiments.sweeps import unfinished_points
        from ..io.checkpoints import checkpoint_extent

        for partial in unfinished_points(path):
            with h5py.File(partial, "r", locking=False) as kept:
                reached = checkpoint_extent(kept)["tau_end"]
                out.append(f"  running when interrupted: {partial} keeps tau 0..{reached:g} "
                           "(the same sweep command goes on from it)")
        keys = ("created", "warp_vortex_version", "warp_version", "device", "device_name", "precision",
                "integrator", "git_revision", "source_sha256", "h5py_version", "hdf5_version", "numpy_version",
                "sweep_sha256")
        for k in keys:
            if k in prov:
                out.append(f"  @{k} = {prov[k]}")
        axes = prov.get("grid_axes", [])
        out.append("  @grid_axes = " + (", ".join(f"{n} {v}" for n, v in axes) if axes else "(a single scene)"))
        out.append(f"  @sessions = {len(prov.get('sessions', []))} run(s) "
                   + ", ".join(f"{s['started']} on {s['device']} from point {s['first_point']}"
                               for s in prov.get("sessions", [])))
        text = prov.get("sweep_text", "")
        out.append(f"  @sweep_text = {len(text.splitlines())} lines" + ("" if sweep_text else " (--sweep prints it)"))
        if sweep_text:
            out += ["    | " + line for line in text.splitlines()]
        pts = f.get(POINTS)
        names = sorted(pts.keys(), key=int) if pts is not None else []
        out.append(f"/{POINTS}/  {len(names)} groups")
        scene_keys = _scene_keys()
        for j, name in enumerate(names):
            g = pts[name]
            state = "complete" if is_complete(g) else "UNFINISHED"
            scene = "  ".join(f"{k}={_fmt(g.attrs[k])}" for k in scene_keys if k in g.attrs)
            out.append(f"  {name}/  {state}  {scene}")
            if j < points:
                others = [f"{k}={_fmt(v)}" for k, v in g.attrs.items()
                          if k not in scene_keys and k not in ("complete", "description")]
                if descriptions and "description" in g.attrs:
                    out.append(f"    {g.attrs['description']}")
                out.append("    @ " + "  ".join(others))
                out += _group_lines(g, "    ", descriptions, False)
            elif j == points:
                out.append(f"    (same layout; `show {path} {name}` lists it)")
        out += _summary_table(res, rows)
    return out


def _show(args) -> int:
    try:
        lines = show_lines(args.file, args.group, points=args.points, rows=args.rows,
                           descriptions=args.descriptions, sweep_text=args.sweep)
    except (OSError, KeyError, ValueError) as err:
        msg = err.args[0] if isinstance(err, KeyError) and err.args else err
        print(f"warp-vortex: error: {msg}", file=sys.stderr)
        return 2
    print("\n".join(lines))
    return 0


def add_commands(subparsers) -> None:
    """Add ``sweep`` and ``show`` to ``subparsers`` (from ``ArgumentParser.add_subparsers()``)."""
    sw = subparsers.add_parser(
        "sweep", help="run (or resume) a parameter sweep from a TOML file into an HDF5 file",
        description="Run every grid point of a sweep file (tables [scene], [ensembles], [run], [analysis]; "
                    "see warp_vortex.experiments.sweeps) and write one group per point to OUT.h5, flushed as "
                    "each point finishes. Running the same command again resumes an interrupted sweep; an output made "
                    "from a different sweep file is refused. Example: sweeps/example_small.toml.")
    sw.add_argument("file", metavar="FILE.toml", help="the sweep file")
    sw.add_argument("-o", "--output", required=True, metavar="OUT.h5", help="results file (created or resumed)")
    sw.add_argument("--device", default=None, help="Warp device, e.g. cpu or cuda:0 (default: [run] device, else cpu)")
    sw.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    sw.set_defaults(func=_sweep)

    sh = subparsers.add_parser(
        "show", help="list a results or study file: provenance, groups, datasets with shapes and units, summaries",
        description="Print the provenance, the tree of groups and datasets (shape, dtype, units, key "
                    "attributes) and a summary table of a results file written by `sweep` or `run -o`; "
                    "for a file of `study`, its datasets with their values. With GROUP "
                    "(a point index such as 3, or a path such as points/000003/summary) list only that "
                    "group or dataset with all its attributes and descriptions.")
    sh.add_argument("file", metavar="OUT.h5", help="results file")
    sh.add_argument("group", metavar="GROUP", nargs="?", default=None, help="a point index or a path in the file")
    sh.add_argument("--points", type=at_least(0), default=1, help="list the datasets of this many points (default 1)")
    sh.add_argument("--rows", type=at_least(1), default=40, help="rows of the summary table, >= 1 (default 40)")
    sh.add_argument("--descriptions", action="store_true", help="print every dataset's description")
    sh.add_argument("--sweep", action="store_true", help="print the stored sweep (or study) file text")
    sh.set_defaults(func=_show)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m warp_vortex.cli.sweep_commands",
                                     description="Parameter sweeps of warp_vortex into HDF5 files.")
    add_commands(parser.add_subparsers(dest="command", metavar="COMMAND"))
    return parser


def main(argv=None) -> int:
    from .dispatch import dispatch

    return dispatch(build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
