"""CPU core scaling of the RK4 step, robust to a shared machine: 1 and T host threads interleaved.

    python benchmarks/cpu_scaling.py OUT.json [--n 3,8,16,32] [--ensembles 1024] [--threads 2]
                                     [--rounds 9] [--sample 0.3]

A single 1-thread run followed by a single T-thread run mixes the scaling with
whatever else the machine did in between.  Here each round times both, in
alternating order, on the same states (one launch of ``m`` steps per host
thread from the same initial states, ``m`` calibrated so that one 1-thread
sample lasts ``--sample`` seconds; a run whose ensembles froze is an error); the record holds every
sample and, per N, the median over rounds of
the per-round ratio (T-thread rate / 1-thread rate) with its min and max.
"""

import argparse
import datetime
import json
import os
import platform
import sys
import time

import numpy as np

from warp_vortex.bench.harness import _Runner, bench_scene, host_cpu
from warp_vortex.device import runtime as _warp
from warp_vortex.provenance import source_provenance


def _rate(run: _Runner, e: int, steps: int) -> float:
    run.reset()
    start = time.perf_counter()
    run.rk4(steps)
    return e * steps / (time.perf_counter() - start)


def scaling(n: int, e: int, threads: int, rounds: int, sample: float, model: str = "rpy") -> dict:
    dev = _warp.device("cpu")
    scene = bench_scene(n, model, "float64")
    runs = {1: _Runner(scene, e, dev, 1), threads: _Runner(scene, e, dev, threads)}
    for run in runs.values():
        run.rk4(1)
    start = time.perf_counter()
    runs[1].rk4(4)
    steps = max(1, int(4 * sample / (time.perf_counter() - start)))
    rates = {1: [], threads: []}
    for r in range(rounds):
        order = (1, threads) if r % 2 == 0 else (threads, 1)
        for t in order:
            rates[t].append(_rate(runs[t], e, steps))
    fractions = [run.running_fraction() for run in runs.values()]
    if min(fractions) < 1:
        raise RuntimeError(f"N={n}: ensembles froze within {steps} steps (running fractions {fractions}): "
                           "a frozen ensemble costs nothing; use a shorter --sample")
    ratios = np.asarray(rates[threads]) / np.asarray(rates[1])
    return {"n": n, "ensembles": e, "model": model, "precision": "float64", "threads": threads,
            "steps_per_sample": steps, "layout": runs[1].layout, "rates_1": rates[1],
            f"rates_{threads}": rates[threads],
            "ratio_median": float(np.median(ratios)), "ratio_min": float(ratios.min()),
            "ratio_max": float(ratios.max())}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("out", help="JSON record to write")
    p.add_argument("--n", default="3,8,16,32", help="comma-separated sphere counts (default 3,8,16,32)")
    p.add_argument("--ensembles", type=int, default=1024, help="ensembles E (default 1024)")
    p.add_argument("--threads", type=int, default=2, help="host threads T compared with 1 (default 2)")
    p.add_argument("--rounds", type=int, default=9, help="interleaved rounds (default 9)")
    p.add_argument("--sample", type=float, default=0.3, help="seconds of one 1-thread sample (default 0.3)")
    a = p.parse_args(argv)
    rows = []
    for n in (int(v) for v in a.n.split(",")):
        row = scaling(n, a.ensembles, a.threads, a.rounds, a.sample)
        rows.append(row)
        print(f"N={n:3d} E={a.ensembles}: {a.threads}/1 threads = {row['ratio_median']:.2f} "
              f"[{row['ratio_min']:.2f}, {row['ratio_max']:.2f}] over {a.rounds} rounds; 1 thread "
              f"{np.median(row['rates_1']):.3g} ens-steps/s", flush=True)
    record = {"date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
              "platform": platform.platform(), "processor": platform.processor() or platform.machine(),
              "cpu_count": os.cpu_count(), **host_cpu(), "load_average": os.getloadavg(), **source_provenance(),
              "command": " ".join(sys.argv), "rows": rows}
    with open(a.out, "w") as fh:
        json.dump(record, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
