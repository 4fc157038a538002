"""A sweep run in batches of grid points (one launch a batch) against one point a launch.

    python benchmarks/batched_sweep.py [--sweep sweeps/fig_omega_star.toml] [--t-end T] [--rounds R]
                                       [--device cpu] [-o benchmarks/records/batched_sweep_HOST_DATE.json]

``--t-end`` shortens the run (and moves the analysis window's start to the same fraction of it) for a
small host.  Each round runs the sweep point by point and batched (the order alternating), into fresh
files (kernels compiled before, by a short warm-up sweep of both kinds); the files must hold the same
data and attributes (the volatile ones left out, as in tests/test_sweep.py's ``assert_same_contents``),
else the benchmark fails.
Writes a JSON record with the command, the host, the date and the wall times, and prints the speed-up.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import pathlib
import platform
import re
import sys
import tempfile
import time

import h5py
import numpy as np

from warp_vortex.device import runtime
from warp_vortex.experiments.sweeps import batches, parse_sweep, run_sweep
from warp_vortex.io.durable import written_beside
from warp_vortex.io.results import VOLATILE_ATTRIBUTES
from warp_vortex.provenance import provenance

ROOT = pathlib.Path(__file__).resolve().parents[1]


def shortened(text: str, t_end: float | None) -> str:
    """The sweep text with ``[run] t_end`` set to ``t_end`` and ``[analysis] start`` at the same fraction."""
    if t_end is None:
        return text
    old = float(re.search(r"^t_end\s*=\s*([0-9.eE+-]+)", text, re.M).group(1))
    text = re.sub(r"^t_end\s*=.*$", f"t_end = {t_end!r}", text, count=1, flags=re.M)
    start = re.search(r"^start\s*=\s*([0-9.eE+-]+)", text, re.M)
    if start:
        text = re.sub(r"^start\s*=.*$", f"start = {float(start.group(1)) * t_end / old!r}", text, count=1,
                      flags=re.M)
    return text


def contents(path) -> dict:
    """Every object's data and attributes, without the volatile ones and HDF5's references."""
    skip = VOLATILE_ATTRIBUTES | {"DIMENSION_LIST", "REFERENCE_LIST", "git_revision"}
    out = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            out[name] = (obj[()] if isinstance(obj, h5py.Dataset) else None,
                         {k: v for k, v in obj.attrs.items() if k not in skip})
        visit("/", f)
        f.visititems(visit)
    return out


def same_contents(a, b) -> bool:
    ca, cb = contents(a), contents(b)
    if sorted(ca) != sorted(cb):
        return False
    try:
        for key in ca:
            np.testing.assert_equal(ca[key], cb[key], err_msg=key)
    except AssertionError as err:
        print(f"files differ: {str(err).splitlines()[0]}", file=sys.stderr)
        return False
    return True


def timed(text: str, out: pathlib.Path, device: str, batched: bool) -> float:
    clock = time.perf_counter()
    run_sweep(text, out, device=device, progress=False, batched=batched)
    return time.perf_counter() - clock


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sweep", default=str(ROOT / "sweeps" / "fig_omega_star.toml"))
    parser.add_argument("--t-end", type=float, default=None, help="shorter [run] t_end (reduced time)")
    parser.add_argument("--rounds", type=int, default=1)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("-o", "--output", default=None)
    args = parser.parse_args(argv)
    text = shortened(pathlib.Path(args.sweep).read_text(), args.t_end)
    sweep = parse_sweep(text)
    dev = runtime.device(args.device)
    chunks = batches(sweep, list(range(len(sweep))), str(dev))
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        warm = shortened(text, 30.0)
        for batched in (False, True):  # compile and load every kernel before the clock runs
            timed(warm, tmp / f"warm_{batched}.h5", str(dev), batched)
        for r in range(args.rounds):
            alone, together = tmp / f"alone_{r}.h5", tmp / f"batched_{r}.h5"
            if r % 2 == 0:  # the order alternates: a host shared with other work drifts within minutes
                t_alone = timed(text, alone, str(dev), False)
                t_batched = timed(text, together, str(dev), True)
            else:
                t_batched = timed(text, together, str(dev), True)
                t_alone = timed(text, alone, str(dev), False)
            same = same_contents(alone, together)
            rows.append({"round": r, "first": "point_by_point" if r % 2 == 0 else "batched",
                         "point_by_point_s": t_alone, "batched_s": t_batched,
                         "speedup": t_alone / t_batched, "identical_files": same})
            print(f"round {r}: point by point {t_alone:.2f} s, batched {t_batched:.2f} s "
                  f"({t_alone / t_batched:.2f}x), files identical: {same}")
            if not same:
                return 1
    cpu = next((line.split(":", 1)[1].strip() for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines()
                if line.startswith("model name")), platform.processor()) if os.path.exists("/proc/cpuinfo") else ""
    record = {
        "benchmark": "batched_sweep", "command": " ".join(["python", "benchmarks/batched_sweep.py", *argv]),
        "sweep": os.path.relpath(args.sweep, ROOT), "t_end": sweep.run.t_end, "points": len(sweep),
        "ensembles_per_point": sweep.ensembles.count, "launches_batched": len(chunks),
        "host": {"node": platform.node(), "cpu": cpu, "cores": os.cpu_count()},
        "date": datetime.date.today().isoformat(), "provenance": provenance(dev), "rows": rows,
        "median_speedup": float(np.median([row["speedup"] for row in rows])),
        "speedup_of_medians": float(np.median([row["point_by_point_s"] for row in rows])
                                    / np.median([row["batched_s"] for row in rows])),
        "load_average_after": os.getloadavg() if hasattr(os, "getloadavg") else None,
    }
    out = pathlib.Path(args.output or ROOT / "benchmarks" / "records" /
                       f"batched_sweep_{'cpu' if dev.is_cpu else 'gpu'}{os.cpu_count()}_{record['date']}.json")
    with written_beside(out) as tmp_path, open(tmp_path, "w") as fh:
        json.dump(record, fh, indent=1)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
