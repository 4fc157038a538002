"""Per-step cost of the JAX peer alone, per layout and unroll, float64 and float32, on whatever device JAX picks.

    python benchmarks/jax_peer_rates.py [--n 3,16] [--ensembles 1,100,10000] [--batch leading,trailing]
        [--unroll 1,4] [--static 0,1] [--steps 100] [--out rows.jsonl] [--hlo DIR]

Each precision runs in its own process (float64 switches JAX to x64 for the
whole process).  Per (N, E, batch, unroll) it checks the peer against the NumPy
peer, warms up, and prints the median of three timed calls of ``--steps`` RK4
steps on a device-resident state; ``--out`` appends one JSON line per row and
``--hlo`` writes each compiled module's text (the kernels XLA made of a step).
``JAX_PLATFORMS=cpu`` for the CPU.
"""

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")


def _states(n: int, e: int) -> np.ndarray:
    """E perturbed rings of the bench scene (R = max(10, N) a: no two spheres overlap)."""
    phi = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    ring = max(10.0, n) * np.stack([np.cos(phi), np.sin(phi)], axis=-1)
    return ring[None].repeat(e, 0) + 1e-2 * np.random.default_rng(0).standard_normal((e, n, 2))


def rates(a) -> None:
    import jax

    from warp_vortex.bench.peers_jax import make_rk4
    from warp_vortex.model import reference as peers

    for n in a.n:
        for e in a.ensembles:
            q = _states(n, e)
            radius = max(10.0, n)
            want = peers.rk4(q[:8], 0.17, 5, radius, 10.0, 1.0, 12, "rpy")
            for batch in a.batch:
                for unroll, static in [(u, st) for u in a.unroll for st in a.static]:
                    run = make_rk4(n, "rpy", a.precision, radius, 10.0, 1.0, 12, batch, unroll, static)
                    err = float(np.abs(run.get(run(q[:8], 0.17, 5)) - want).max())
                    state = run.put(q)
                    run(state, 0.17, a.steps)
                    times = []
                    for _ in range(3):
                        start = time.perf_counter()
                        run(state, 0.17, a.steps)
                        times.append(time.perf_counter() - start)
                    t = float(np.median(times)) / a.steps
                    row = {"precision": a.precision, "n": n, "ensembles": e, "batch": batch, "unroll": unroll,
                           "static_steps": static,
                           "seconds_per_step": t, "ensemble_steps_per_s": e / t, "max_abs_diff_vs_numpy": err,
                           "device": str(jax.devices()[0]), "jax_version": jax.__version__}
                    print(f"{a.precision} N={n} E={e} {batch} unroll={unroll}{' static' if static else ''}: "
                          f"{t * 1e6:.1f} us/step, "
                          f"{e / t:.3g} ensemble-steps/s (|JAX - NumPy| {err:.1e})", flush=True)
                    if a.out:
                        with open(a.out, "a") as fh:
                            fh.write(json.dumps(row) + "\n")
                    if a.hlo:
                        os.makedirs(a.hlo, exist_ok=True)
                        text = run.jitted.lower(state, 0.17, a.steps).compile().as_text()
                        name = f"{a.precision}_n{n}_e{e}_{batch}_u{unroll}{'_static' if static else ''}.txt"
                        with open(f"{a.hlo}/{name}", "w") as fh:
                            fh.write(text)


def _ints(text: str) -> list[int]:
    return [int(float(v)) for v in text.split(",")]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--n", type=_ints, default=[3, 16], help="spheres N, comma-separated (default 3,16)")
    p.add_argument("--ensembles", type=_ints, default=[1, 100, 10000],
                   help="E values, comma-separated (default 1,100,10000)")
    p.add_argument("--batch", type=lambda s: s.split(","), default=["leading", "trailing"],
                   help="peer layouts, comma-separated (default leading,trailing)")
    p.add_argument("--unroll", type=_ints, default=[1], help="RK4 steps per loop iteration (default 1)")
    p.add_argument("--static", type=lambda s: [v == "1" for v in s.split(",")], default=[False],
                   help="0: step count a traced loop bound, 1: compiled in (XLA knows the trip count); "
                        "comma-separated (default 0)")
    p.add_argument("--steps", type=int, default=100, help="RK4 steps per timed call (default 100)")
    p.add_argument("--out", help="append one JSON line per row to this file")
    p.add_argument("--hlo", help="write each compiled module's text into this folder")
    p.add_argument("--precision", default=None, help="one precision only, in this process")
    a = p.parse_args(argv)
    if a.precision:
        rates(a)
        return 0
    for precision in ("float64", "float32"):
        rest = argv if argv is not None else sys.argv[1:]
        subprocess.run([sys.executable, __file__, "--precision", precision] + rest, check=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
