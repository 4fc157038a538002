"""On a CUDA machine: the CUDA path equals the NumPy peer, then the throughput table.

(The device machine has no CPU compiler for Warp, so the reference is the
vectorised NumPy transcription of the same RK4 step, warp_vortex.peers.)

Usage: PYTHONPATH=/tmp/devwarp:. python3 benchmarks/gpu_check.py OUTDIR
(numpy and warp only; writes OUTDIR/gpu_check.json and OUTDIR/bench_gpu.json)
"""

import json
import sys

import numpy as np

import warp_vortex as wv
from warp_vortex import peers
from warp_vortex.bench import format_row, run_bench, write_record

out = sys.argv[1]
checks = {}
for precision in ("float64", "float32"):
    scene = wv.Scene(5, 10.0, 10.0, precision=precision)
    x0 = wv.perturbed_clusters(scene, 64, 0.05, seed=1)
    gpu = wv.simulate(scene, x0, 2.0, dt=0.02, record_every=100, device="cuda:0")
    ref = peers.rk4(x0[..., :2], 0.02 * scene.radius, 100, scene.radius, scene.trap_constant,
                    scene.repulsion_strength, scene.repulsion_exponent, scene.mobility)
    v_gpu = wv.velocities(scene, x0, device="cuda:0")[..., :2]
    v_ref = peers.velocities(x0[..., :2], scene.radius, scene.trap_constant, scene.repulsion_strength,
                             scene.repulsion_exponent, scene.mobility)
    checks[precision] = {
        "trajectory_max_abs_diff_vs_numpy": float(np.abs(gpu.positions[-1, ..., :2] - ref).max()),
        "velocity_max_abs_diff_vs_numpy": float(np.abs(v_gpu - v_ref).max()),
        "all_ok": bool(gpu.ok.all()),
    }
    print(precision, checks[precision], flush=True)
with open(f"{out}/gpu_check.json", "w") as fh:
    json.dump(checks, fh, indent=1)
record = run_bench(ns=(3, 8, 16, 32), es=(1000, 100000, 1000000), precisions=("float64", "float32"),
                   models=("rpy",), device="cuda:0", numpy_peer=False, progress=lambda r: print(r, flush=True),
                   layouts=("auto", "arrays"), jax_peer=True)
write_record(record, f"{out}/bench_gpu.json")
