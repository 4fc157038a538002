"""Per-step cost of the JAX peer alone, float64 against float32, on whatever device JAX picks.

    python benchmarks/jax_peer_rates.py [--n 3] [--ensembles 1,100,10000] [--steps 100]

Each precision runs in its own process (float64 switches JAX to x64 for the
whole process); per E it prints steps/s and ensemble-steps/s of one call of
``--steps`` RK4 steps after a warm-up call.  ``JAX_PLATFORMS=cpu`` for the CPU.
"""

import argparse
import subprocess
import sys
import time

import numpy as np


def rates(precision: str, n: int, es: list[int], steps: int) -> None:
    from warp_vortex.peers_jax import make_rk4

    for e in es:
        run = make_rk4(n, "rpy", precision, 10.0, 10.0, 1.0, 12)
        phi = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
        ring = np.stack([10.0 * np.cos(phi), 10.0 * np.sin(phi)], axis=-1)
        q = ring[None].repeat(e, 0) + 1e-3 * np.random.default_rng(0).standard_normal((e, n, 2))
        run(q, 0.17, steps)
        start = time.perf_counter()
        run(q, 0.17, steps)
        elapsed = time.perf_counter() - start
        print(f"{precision} N={n} E={e}: {steps / elapsed:.3g} steps/s, {e * steps / elapsed:.3g} ensemble-steps/s",
              flush=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--n", type=int, default=3, help="spheres N (default 3)")
    p.add_argument("--ensembles", default="1,100,10000", help="E values, comma-separated (default 1,100,10000)")
    p.add_argument("--steps", type=int, default=100, help="RK4 steps per timed call (default 100)")
    p.add_argument("--precision", default=None, help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    es = [int(float(v)) for v in a.ensembles.split(",")]
    if a.precision:
        rates(a.precision, a.n, es, a.steps)
        return 0
    for precision in ("float64", "float32"):
        subprocess.run([sys.executable, __file__, "--precision", precision, "--n", str(a.n), "--ensembles",
                        a.ensembles, "--steps", str(a.steps)], check=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
