"""The packed CPU kernel at several lane counts and unroll limits, rounds interleaved, one thread.

    python benchmarks/pack_width.py OUT.json [--n 3,8,32,64] [--precision float64] [--rounds 2]
                                    [--widths 4:4,8:8]

``warp_vortex.device.layouts.packed.PACK`` is 4 float64 / 8 float32 ensembles a thread, the lanes of a 256-bit
register.  On a host with 512-bit vectors (``avx512f``; Warp compiles with ``-march=native``) twice
that may pay.  ``--widths`` lists ``LANES:UNROLL`` pairs: ``PACK`` set to LANES and Warp's ``max_unroll``
(:func:`warp_vortex.device.layouts.packed.loop_unroll_limit`, which is the lane count) to UNROLL.  Each round runs one
subprocess per pair (the kernels are built once per process), RPY, E = 1024, and the record keeps every
rate with the host's CPU features.
"""

import argparse
import datetime
import json
import subprocess
import sys

CHILD = """
import json, sys
from warp_vortex.device.layouts import packed
packed.PACK[sys.argv[2]] = int(sys.argv[3])
packed.loop_unroll_limit = lambda precision: int(sys.argv[4])
from warp_vortex.bench.harness import run_bench
rows = run_bench(ns=tuple(int(v) for v in sys.argv[1].split(",")), es=(1024,), precisions=(sys.argv[2],),
                 models=("rpy",), device="cpu", threads=1, layouts=("packed",), repeats=5, numpy_peer=False,
                 progress=None)["rows"]
print(json.dumps([{"n": r["n"], "rate": r["rk4_steps_per_s"], "min": r["rk4_min"], "max": r["rk4_max"]} for r in rows]))
"""


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("out", help="JSON record to write")
    p.add_argument("--n", default="3,8,32,64", help="comma-separated sphere counts (default 3,8,32,64)")
    p.add_argument("--precision", default="float64", choices=("float64", "float32"))
    p.add_argument("--rounds", type=int, default=2, help="interleaved rounds (default 2)")
    p.add_argument("--widths", default=None,
                   help="comma-separated LANES:UNROLL pairs (default: the lane count and twice it, each unrolled to "
                        "its lanes)")
    a = p.parse_args(argv)
    from warp_vortex.bench.harness import host_cpu
    from warp_vortex.device.layouts.packed import PACK
    from warp_vortex.provenance import source_provenance

    if a.widths is None:
        widths = [(PACK[a.precision] * k, PACK[a.precision] * k) for k in (1, 2)]
    else:
        try:
            widths = [(int(lanes), int(unroll)) for lanes, unroll in (w.split(":") for w in a.widths.split(","))]
        except ValueError:
            p.error(f"--widths {a.widths!r}: expected comma-separated LANES:UNROLL pairs of integers, e.g. 4:4,8:8")

    rounds = []
    for k in range(a.rounds):
        rates = {}
        for lanes, unroll in widths:
            res = subprocess.run([sys.executable, "-c", CHILD, a.n, a.precision, str(lanes), str(unroll)],
                                 capture_output=True, text=True, check=True)
            key = f"{lanes}:{unroll}"
            rates[key] = json.loads(res.stdout.strip().splitlines()[-1])
            for row in rates[key]:
                print(f"round {k + 1}: {lanes:2d} lanes, unroll {unroll:2d}, N={row['n']:3d} {row['rate']:.3g} "
                      "ens-steps/s", flush=True)
        rounds.append(rates)
    record = {"date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"), "precision": a.precision,
              "ensembles": 1024, "model": "rpy", "threads": 1, **host_cpu(), **source_provenance(),
              "command": " ".join(sys.argv), "rounds": rounds}
    with open(a.out, "w") as fh:
        json.dump(record, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
