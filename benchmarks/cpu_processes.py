"""What the host gives two cores: one one-thread process alone, then two started together.

    python benchmarks/cpu_processes.py [--n 16] [--ensembles 512] [--seconds 6] [--threads]

Each process times RK4 launches of its own E ensembles on one host thread
(from the same initial states every launch) for ``--seconds`` and prints its
median rate; the two-process total over the lone rate is the scaling the
machine allows, the reference for the in-process figure of
``benchmarks/cpu_scaling.py``.  ``--threads``: the same workers as host
threads of one process (each its own ensembles and arrays), which separates
what one process costs from what the host gives.
"""

import argparse
import subprocess
import sys
import time

import numpy as np


def _runner(n: int, e: int):
    from warp_vortex.bench.harness import _Runner, bench_scene
    from warp_vortex.device import runtime as _warp

    run = _Runner(bench_scene(n, "rpy", "float64"), e, _warp.device("cpu"), 1)
    run.rk4(1)
    return run


def _median_rate(run, e: int, seconds: float, start: float) -> float:
    """Median rate of 40-step launches from the initial states, from wall time ``start`` for ``seconds``."""
    steps = 40
    time.sleep(max(0.0, start - time.time()))
    rates, stop = [], time.time() + seconds
    while time.time() < stop:
        run.reset()
        t = time.perf_counter()
        run.rk4(steps)
        rates.append(e * steps / (time.perf_counter() - t))
    return float(np.median(rates))


def worker(n: int, e: int, seconds: float, start: float) -> None:
    print(_median_rate(_runner(n, e), e, seconds, start), flush=True)


def launch_threads(count: int, n: int, e: int, seconds: float) -> list[float]:
    import concurrent.futures

    runs = [_runner(n, e) for _ in range(count)]
    start = time.time() + 0.5
    with concurrent.futures.ThreadPoolExecutor(max_workers=count) as pool:
        return list(pool.map(lambda run: _median_rate(run, e, seconds, start), runs))


def launch(count: int, n: int, e: int, seconds: float) -> list[float]:
    start = time.time() + 5.0  # after every process has compiled or loaded its kernels
    procs = [subprocess.Popen([sys.executable, __file__, "--worker", str(start), "--n", str(n), "--ensembles", str(e),
                               "--seconds", str(seconds)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                              text=True) for _ in range(count)]
    return [float(p.communicate()[0].split()[-1]) for p in procs]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--n", type=int, default=16, help="spheres N (default 16)")
    p.add_argument("--ensembles", type=int, default=512, help="ensembles per process (default 512)")
    p.add_argument("--seconds", type=float, default=6.0, help="timing window (default 6 s)")
    p.add_argument("--threads", action="store_true", help="host threads of one process instead of processes")
    p.add_argument("--worker", type=float, default=None, help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.worker is not None:
        worker(a.n, a.ensembles, a.seconds, a.worker)
        return 0
    run = launch_threads if a.threads else launch
    alone = run(1, a.n, a.ensembles, a.seconds)[0]
    pair = run(2, a.n, a.ensembles, a.seconds)
    unit = "thread" if a.threads else "process"
    print(f"N={a.n} E={a.ensembles} per {unit}: alone {alone:.3g}, two together {pair[0]:.3g} + {pair[1]:.3g} "
          f"ensemble-steps/s = {sum(pair) / alone:.2f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
