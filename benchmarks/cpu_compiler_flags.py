"""RK4 kernels on the CPU built with Warp's CPU compiler flags against the same flags less the SLP cap.

    python benchmarks/cpu_compiler_flags.py OUT.json [--n 3,4,5,6,7,8,10,12,16] [--precision float64,float32]
                                                     [--model rpy] [--layout registers]
                                                     [--ensembles 1024] [--threads 1] [--rounds 2]

"capped": every module inherits ``wp.config.cpu_compiler_flags`` (Warp's default caps the recursion
depth of LLVM's SLP vectoriser at 4); "uncapped": every module builds with the same flags less that cap
(``warp_vortex.device.runtime.cpu_flags_without_slp_cap``).  For the register layout, "uncapped" is what
``warp_vortex.device.layouts.registers`` builds with; the other modules (arrays, stokesian) build with Warp's flags, so
their "uncapped" rows show what dropping the cap there would gain.  Each
variant runs in its own process (the flags are fixed when a kernel is built), the two alternating
for ``--rounds`` rounds so that a change of the host's load shows in both.  One JSON record of every
row (``warp_vortex.bench.harness.run_bench``, RPY, median of 5) with the host's CPU and both flag strings.
"""

import argparse
import datetime
import json
import os
import subprocess
import sys

import warp

from warp_vortex.bench.harness import BENCH_LAYOUTS, host_cpu, run_bench
from warp_vortex.device import runtime as _warp
from warp_vortex.device.layouts import registers as fast
from warp_vortex.model.scene import MOBILITY_MODELS

VARIANTS = ("capped", "uncapped")


def _variant(name: str, ns, precisions, models, layout: str, e: int, threads: int) -> list[dict]:
    if name == "capped":
        _warp.cpu_flags_without_slp_cap = lambda: None  # None: the module inherits Warp's flags
    else:
        warp.config.cpu_compiler_flags = _warp.cpu_flags_without_slp_cap()
    record = run_bench(ns=tuple(ns), es=(e,), precisions=tuple(precisions), models=tuple(models), device="cpu",
                       numpy_peer=False, repeats=5, progress=None, layouts=(layout,), threads=threads)
    return [{**row, "flags": name} for row in record["rows"]]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("out", help="JSON record to write")
    p.add_argument("--n", default="3,4,5,6,7,8,10,12,16",
                   help=f"comma-separated sphere counts, 2 <= N <= {fast.MAX_N} (default 3,4,5,6,7,8,10,12,16)")
    p.add_argument("--precision", default="float64,float32", help="float64 and/or float32 (default both)")
    p.add_argument("--model", default="rpy", help="comma-separated mobility models (default rpy)")
    p.add_argument("--layout", default="registers", choices=BENCH_LAYOUTS,
                   help="kernel layout (default registers)")
    p.add_argument("--ensembles", type=int, default=1024, help="ensembles E (default 1024)")
    p.add_argument("--threads", type=int, default=1, help="host threads (default 1)")
    p.add_argument("--rounds", type=int, default=2, help="rounds of both variants (default 2)")
    p.add_argument("--variant", choices=VARIANTS, help=argparse.SUPPRESS)  # one child process
    a = p.parse_args(argv)
    ns = [int(v) for v in a.n.split(",")]
    bad = [n for n in ns if n < 2 or (a.layout == "registers" and n > fast.MAX_N)]
    if bad:
        p.error(f"--n {bad} is invalid: at least 2, and the register kernel exists for N <= {fast.MAX_N}")
    precisions = a.precision.split(",")
    if set(precisions) - {"float64", "float32"}:
        p.error(f"--precision {a.precision!r} is invalid: float64 and/or float32")
    models = a.model.split(",")
    if set(models) - set(MOBILITY_MODELS):
        p.error(f"--model {a.model!r} is invalid: comma-separated names from {', '.join(MOBILITY_MODELS)}")
    if a.rounds < 1:
        p.error(f"--rounds {a.rounds} is invalid: at least 1")
    if a.variant:
        json.dump(_variant(a.variant, ns, precisions, models, a.layout, a.ensembles, a.threads), sys.stdout)
        return 0
    rows = []
    for r in range(a.rounds):
        for variant in VARIANTS:
            print(f"round {r + 1}/{a.rounds}: {variant}", file=sys.stderr, flush=True)
            child = subprocess.run([sys.executable, __file__, a.out, "--n", a.n, "--precision", a.precision,
                                    "--model", a.model, "--layout", a.layout,
                                    "--ensembles", str(a.ensembles), "--threads", str(a.threads),
                                    "--variant", variant], capture_output=True, text=True, check=True)
            rows += [{**row, "round": r} for row in json.loads(child.stdout.strip().splitlines()[-1])]
    with open(a.out, "w") as fh:
        json.dump({"date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
                   "command": " ".join(sys.argv), **host_cpu(), "cpu_count": os.cpu_count(),
                   "warp_version": warp.__version__, "warp_cpu_compiler_flags": warp.config.cpu_compiler_flags,
                   "uncapped_flags": _warp.cpu_flags_without_slp_cap(), "rows": rows}, fh, indent=1)
    for precision, model, n in [(p_, m, n) for p_ in precisions for m in models for n in ns]:
        rate = {v: [x["rk4_steps_per_s"] for x in rows if (x["n"], x["precision"], x["model"], x["flags"]) ==
                    (n, precision, model, v)] for v in VARIANTS}
        print(f"{precision} {model} N={n:3d}: capped {', '.join(f'{x:.3g}' for x in rate['capped'])}; uncapped "
              f"{', '.join(f'{x:.3g}' for x in rate['uncapped'])} ensemble-steps/s "
              f"(uncapped / capped {min(rate['uncapped']) / max(rate['capped']):.2f}"
              f"-{max(rate['uncapped']) / min(rate['capped']):.2f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
