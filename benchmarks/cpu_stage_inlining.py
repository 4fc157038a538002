"""The register RK4 kernel on the CPU with its four stages rolled (its default for N > 6) against inlined.

    python benchmarks/cpu_stage_inlining.py OUT.json [--n 7,8,10,12,16] [--ensembles 1024] [--threads 2]

Each variant runs in its own process (the stage threshold is read when a kernel is built), with the
repulsion exponent read at run time in both, as the default kernels for N > 6 do.  One JSON record
of both variants' rows (``warp_vortex.bench.harness.run_bench``, float64 RPY, median of 5).
"""

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys

import warp

from warp_vortex.bench.harness import run_bench
from warp_vortex.device.layouts import registers as fast


def _variant(inline: bool, ns, e: int, threads: int) -> list[dict]:
    if inline:
        fast.UNROLLED_STAGES_MAX_N = fast.MAX_N  # simulate's compiled-in exponent keeps its own threshold
    record = run_bench(ns=tuple(ns), es=(e,), precisions=("float64",), models=("rpy",), device="cpu",
                       numpy_peer=False, repeats=5, progress=None, layouts=("registers",), threads=threads)
    return [{**row, "stages": "inlined" if inline else "rolled"} for row in record["rows"]]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("out", help="JSON record to write")
    p.add_argument("--n", default="7,8,10,12,16",
                   help=f"comma-separated sphere counts, {fast.UNROLLED_STAGES_MAX_N} < N <= {fast.MAX_N} "
                        "(default 7,8,10,12,16)")
    p.add_argument("--ensembles", type=int, default=1024, help="ensembles E (default 1024)")
    p.add_argument("--threads", type=int, default=2, help="host threads (default 2)")
    p.add_argument("--variant", choices=("rolled", "inlined"), help=argparse.SUPPRESS)  # one child process
    a = p.parse_args(argv)
    ns = [int(v) for v in a.n.split(",")]
    bad = [n for n in ns if not fast.UNROLLED_STAGES_MAX_N < n <= fast.MAX_N]
    if bad:
        p.error(f"--n {bad} is invalid: the register kernel rolls its stages only for "
                f"{fast.UNROLLED_STAGES_MAX_N} < N <= {fast.MAX_N}")
    if a.variant:
        json.dump(_variant(a.variant == "inlined", ns, a.ensembles, a.threads), sys.stdout)
        return 0
    rows = []
    for variant in ("rolled", "inlined"):
        child = subprocess.run([sys.executable, __file__, a.out, "--n", a.n, "--ensembles", str(a.ensembles),
                                "--threads", str(a.threads), "--variant", variant],
                               capture_output=True, text=True, check=True)
        rows += json.loads(child.stdout.strip().splitlines()[-1])
    with open(a.out, "w") as fh:
        json.dump({"date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
                   "command": " ".join(sys.argv), "machine": platform.machine(), "cpu_count": os.cpu_count(),
                   "warp_version": warp.__version__, "rows": rows}, fh, indent=1)
    for n in ns:
        rate = {r["stages"]: r["rk4_steps_per_s"] for r in rows if r["n"] == n}
        print(f"N={n:3d}: rolled {rate['rolled']:.3g}, inlined {rate['inlined']:.3g} ensemble-steps/s "
              f"({rate['inlined'] / rate['rolled']:.2f}x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
