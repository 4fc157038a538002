"""GPU measurements of one session, in parts small enough for one device call each.

Usage (on the device machine; numpy, warp and, for the peers, jax):

    PYTHONPATH=/tmp/devwarp:. python3 benchmarks/gpu_session.py OUTDIR check
    PYTHONPATH=/tmp/devwarp:. python3 benchmarks/gpu_session.py OUTDIR accuracy
    PYTHONPATH=/tmp/devwarp:. python3 benchmarks/gpu_session.py OUTDIR bench N[,N..] E[,E..] PRECISION[,..] \
        LAYOUT[,..] [MODEL,..]
    PYTHONPATH=/tmp/devwarp:. python3 benchmarks/gpu_session.py OUTDIR readme
    PYTHONPATH=/tmp/devwarp:. python3 benchmarks/gpu_session.py OUTDIR ab N[,N..] E[,E..] PRECISION[,..] \
        [BLOCK,..] [LAYOUT]
    PYTHONPATH=/tmp/devwarp:. python3 benchmarks/gpu_session.py OUTDIR split N[,N..] E[,E..] PRECISION[,..] [K,..]

``check``: the CUDA paths against the NumPy peers (the machine has no CPU
compiler for Warp): lanes and register RK4 against ``peers.rk4``, the
stokesian velocities against :func:`warp_vortex.model.stokesian.planar_mobility`.
``accuracy``: ``sweeps/model_accuracy_gpu.toml``.  ``bench``: RK4 rows of
:func:`warp_vortex.bench.harness.run_bench` (RPY unless models are given; ``sweeps/bench_gpu.toml``'s grid is
``bench 3,8,16,32,64 1,100,10000,1000000 float64,float32 auto none,oseen,rpy``, one N per call to stay
within a device call) with the JAX peer (and the CuPy peer where CuPy imports), one JSON line per row
appended to OUTDIR/bench_rows.jsonl as soon as it is measured.  ``readme``: every row of the first GPU
table of docs/performance.md, once the README's (:data:`README_TABLE`).  ``ab``: the kernels of earlier
commits against this one, same run (:func:`ab`).  ``split``: the lane kernel at each forced
lanes-per-sphere K (:func:`split`).
"""

import json
import os
import sys
import time

import numpy as np

import warp_vortex as wv
from warp_vortex.bench.harness import bench_scene, peer_versions, record_header, run_bench
from warp_vortex.model import reference as peers
from warp_vortex.model import stokesian

os.environ.setdefault("XLA_PYTHON_CLIENT_PREALLOCATE", "false")  # JAX would hold 75 % of the card, CuPy runs out
DEVICE = os.environ.get("GPU_SESSION_DEVICE", "cuda:0")
"""Where the parts run (``cpu`` for a dry run of ``bench`` and ``ab`` here)."""


def check(out: str) -> None:
    result = {}
    for precision in ("float64", "float32"):
        for n, layout in ((3, "lanes"), (3, "auto"), (8, "lanes"), (8, "arrays"), (40, "lanes")):
            scene = bench_scene(n, "rpy", precision)
            x0 = wv.perturbed_clusters(scene, 37, 0.01, seed=1)
            gpu = wv.simulate(scene, x0, 2.0, dt=0.005, record_every=400, device="cuda:0", kernel_layout=layout)
            ref = peers.rk4(x0[..., :2], 0.005 * scene.radius, 400, scene.radius, scene.trap_constant,
                            scene.repulsion_strength, scene.repulsion_exponent, scene.mobility)
            key = f"{precision} N={n} {layout}"
            result[key] = {"trajectory_max_abs_diff_vs_numpy": float(np.abs(gpu.positions[-1, ..., :2] - ref).max()),
                           "all_ok": bool(gpu.ok.all())}
            print(key, result[key], flush=True)
    for n in (3, 8, 12):
        scene = wv.Scene(n, max(4.0, 0.4 * n), 10.0, mobility="stokesian")
        x = wv.perturbed_clusters(scene, 16, 0.05, seed=2)
        v = wv.velocities(scene, x, device="cuda:0")[..., :2]
        f = wv.velocities(scene.replace(mobility="none"), x, device="cuda:0")[..., :2]
        want = np.stack([(stokesian.planar_mobility(x[e, :, :2]) @ f[e].ravel()).reshape(-1, 2) for e in range(16)])
        m = wv.mobility_matrix(x[0], "stokesian", device="cuda:0")
        key = f"stokesian N={n}"
        result[key] = {"velocity_max_rel_diff_vs_numpy": float(np.abs(v - want).max() / np.abs(want).max()),
                       "mobility_matrix_max_rel_diff_vs_numpy":
                           float(np.abs(m - stokesian.mobility_matrix(x[0])).max() / np.abs(m).max())}
        print(key, result[key], flush=True)
    for integrator in ("rk4", "rk45"):  # record_from on CUDA: the tail of the full run, bit for bit
        scene = bench_scene(3, "rpy", "float64")
        x0 = wv.perturbed_clusters(scene, 37, 0.01, seed=1)
        run = lambda **more: wv.simulate(scene, x0, 2.0, dt=0.005, record_every=4, device="cuda:0",
                                         integrator=integrator, **more)
        whole, kept = run(), run(record_from=1.23)
        key = f"record_from {integrator}"
        result[key] = {"tail_equal": bool(np.array_equal(kept.positions, whole.positions[-len(kept.t):])),
                       "first_kept": float(kept.t[0])}
        print(key, result[key], flush=True)
    with open(f"{out}/gpu_check.json", "w") as fh:
        json.dump(result, fh, indent=1)


def accuracy(out: str) -> None:
    from warp_vortex.experiments.studies import run_study

    run_study("sweeps/model_accuracy_gpu.toml", f"{out}/model_accuracy_gpu.h5")


def _has_cupy() -> bool:
    """Whether the CuPy peer runs: CuPy imports and ``GPU_SESSION_CUPY=0`` does not turn it off (it is the
    slowest peer, ~1e3x below Warp: a short device call may skip it)."""
    if os.environ.get("GPU_SESSION_CUPY", "1") == "0":
        return False
    try:
        import cupy  # noqa: F401
    except ImportError:
        return False
    return True


def bench(out: str, ns: str, es: str, precisions: str, layouts: str, models: str = "rpy") -> None:
    import datetime

    cupy, repeats = _has_cupy(), 3
    stamp = record_header(DEVICE, repeats)

    def save(row):  # each row as soon as it is measured: a timeout or crash mid-call keeps those measured
        date = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
        with open(f"{out}/bench_rows.jsonl", "a") as fh:
            fh.write(json.dumps({**row, **stamp, **peer_versions(True, cupy), "date": date}) + "\n")

    for n in (int(v) for v in ns.split(",")):  # N outer: a call cut short keeps every precision of the first N
        for precision in precisions.split(","):
            start = time.time()
            run_bench(ns=(n,), es=tuple(int(float(v)) for v in es.split(",")), precisions=(precision,),
                      models=tuple(models.split(",")), device=DEVICE, numpy_peer=False, repeats=repeats,
                      progress=lambda r: print(r, flush=True), layouts=tuple(layouts.split(",")),
                      jax_peer=True, cupy_peer=cupy, on_row=save)
            print(f"# N={n} {precision}: {time.time() - start:.0f} s", flush=True)


def ab(out: str, ns: str, es: str, precisions: str, blocks: str = "", layout: str = "registers") -> None:
    """Copies of the package from earlier commits against this one in the same run, RK4 in ``layout``,
    interleaved per configuration; ``blocks`` (e.g. "32,256") adds this package with each forced
    threads-per-block.  Rows go to OUTDIR/ab_rows.jsonl with a "variant".

    A copy: ``mkdir -p ab_base/tmp && git archive COMMIT warp_vortex | tar -x -C ab_base/tmp &&
    mv ab_base/tmp/warp_vortex ab_base/warp_vortex_LABEL`` (``ab_base`` is git-ignored: name it in the
    device call's ``carry``).  ``AB_LABELS=a,b`` in the environment keeps only those copies.  In float64
    each variant is first checked against the NumPy peer (5 steps, 8 ensembles; ``max_abs_diff_vs_numpy``)."""
    import glob
    import importlib

    import warp as wp

    from warp_vortex.bench import harness as new_bench

    sim = importlib.import_module("warp_vortex.device.runtime")  # where every layout reads its block size
    sys.path.insert(0, "ab_base")
    only = [v for v in os.environ.get("AB_LABELS", "").split(",") if v]
    bases = [(path.split("warp_vortex_")[-1], importlib.import_module(path.split("/")[-1] + ".bench"))
             for path in sorted(glob.glob("ab_base/warp_vortex_*"))
             if not only or path.split("warp_vortex_")[-1] in only]
    chosen = sim.ensemble_block_dim
    for precision in precisions.split(","):
        for n in (int(v) for v in ns.split(",")):
            for e in (int(float(v)) for v in es.split(",")):
                variants = [(label, module, None) for label, module in bases] + [("new", new_bench, None)]
                variants += [(f"new-block{b}", new_bench, int(b)) for b in blocks.split(",") if b]
                for variant, module, block in variants:
                    sim.ensemble_block_dim = chosen if block is None else (lambda count, dev, b=block: b)
                    start = time.time()
                    check = None
                    if precision == "float64":
                        check = module.check_against_numpy(module.bench_scene(n, "rpy", precision), device=DEVICE,
                                                           layout=layout)
                    record = module.run_bench(ns=(n,), es=(e,), precisions=(precision,), models=("rpy",),
                                              device=DEVICE, numpy_peer=False, repeats=3, progress=None,
                                              layouts=(layout,))
                    row = {**record["rows"][0], "variant": variant, "device_name": record["device_name"],
                           "date": record["date"], "warp_version": record["warp_version"],
                           "max_abs_diff_vs_numpy": check}
                    if module is new_bench:
                        row["block_dim"] = sim.ensemble_block_dim(e, wp.get_device(DEVICE))
                    with open(f"{out}/ab_rows.jsonl", "a") as fh:
                        fh.write(json.dumps(row) + "\n")
                    print(f"{variant:14s} {new_bench.format_row(row)} ({time.time() - start:.0f} s)", flush=True)
    sim.ensemble_block_dim = chosen


def split(out: str, ns: str, es: str, precisions: str, splits: str = "") -> None:
    """RK4 in the lane layout with each lanes-per-sphere K forced (every power of two up to
    :func:`warp_vortex.device.layouts.lanes.split_cap`, or those of ``splits`` within it); rows to
    OUTDIR/split_rows.jsonl."""
    import warp as wp

    from warp_vortex.bench.harness import format_row
    from warp_vortex.device.layouts import lanes

    chosen = lanes.split_for
    for precision in precisions.split(","):
        for n in (int(v) for v in ns.split(",")):
            cap = lanes.split_cap(n)
            ks = [int(v) for v in splits.split(",") if v and int(v) <= cap] or [2**b for b in range(cap.bit_length())]
            for e in (int(float(v)) for v in es.split(",")):
                for k in ks:
                    lanes.split_for = lambda n_, e_, sm_, k=k: k
                    try:
                        record = run_bench(ns=(n,), es=(e,), precisions=(precision,), models=("rpy",), device=DEVICE,
                                           numpy_peer=False, repeats=3, progress=None, layouts=("lanes",))
                    finally:
                        lanes.split_for = chosen
                    row = {**record["rows"][0], "chosen_split": chosen(n, e, wp.get_device(DEVICE).sm_count),
                           "device_name": record["device_name"], "date": record["date"],
                           "warp_version": record["warp_version"]}
                    with open(f"{out}/split_rows.jsonl", "a") as fh:
                        fh.write(json.dumps(row) + "\n")
                    print(format_row(row), flush=True)


README_TABLE = (
    ("3", "1,100,1000,10000,100000,1000000", "float64", "auto"),
    ("3", "1000,10000,100000,1000000", "float32", "auto"),
    ("8", "1,100,1000,10000,100000,1000000", "float64", "auto,registers"),
    ("8", "1000,10000,100000,1000000", "float32", "auto,registers"),
    ("16,32,64", "1000,10000,100000", "float64", "lanes"),
    ("16,32,64", "1000,100000", "float32", "lanes"),
)
"""The ``bench`` calls behind the first GPU table of docs/performance.md (rows to OUTDIR/bench_rows.jsonl)."""


def readme(out: str) -> None:
    """Every row of the first GPU table of docs/performance.md in one command (the same calls took about
    three minutes on an H200)."""
    for args in README_TABLE:
        bench(out, *args)


MEMORY_RUNS = ((3, 100_000, "rk4", "float64"), (3, 1_000_000, "rk4", "float32"), (8, 100_000, "rk45", "float64"),
               (32, 20_000, "rk45", "float64"))
"""(N, E, method, precision) of the device-memory check."""


def memory(out: str) -> None:
    """The device part of :func:`warp_vortex.engine.memory.memory_estimate` against the memory pool's high-water
    mark of the same run (``wp.get_mempool_used_mem_high``), and E = 1e9 refused before any allocation."""
    import warp as wp

    from warp_vortex.engine.memory import InsufficientMemoryError, memory_estimate, require_memory

    rows = []
    for n, e, method, precision in MEMORY_RUNS:
        scene = wv.Scene(n, 10.0 * n / 3, 10.0, precision=precision)
        x0 = wv.perturbed_clusters(scene, e, 0.01, seed=0)
        estimate = memory_estimate(scene, e, 2.0, None, method, 10, 0.0, DEVICE)
        wp.synchronize()
        base = wp.get_mempool_used_mem_current(DEVICE)
        wp.set_mempool_release_threshold(DEVICE, 1 << 40)
        before_high = wp.get_mempool_used_mem_high(DEVICE)
        wv.simulate(scene, x0, 2.0, integrator=method, record_every=10, device=DEVICE)
        wp.synchronize()
        high = wp.get_mempool_used_mem_high(DEVICE)
        rows.append({"n": n, "ensembles": e, "method": method, "precision": precision,
                     "estimate_device_bytes": estimate.device_bytes, "pool_high_bytes": int(high),
                     "pool_high_before": int(before_high), "pool_base": int(base),
                     "ratio": estimate.device_bytes / max(1, high - base)})
        print(json.dumps(rows[-1]), flush=True)
    start = time.perf_counter()
    try:
        require_memory(memory_estimate(wv.Scene(3, 10.0, 10.0), 10**9, 20.0, None, "rk4", 10, 0.0, DEVICE))
        refused = None
    except InsufficientMemoryError as err:
        refused = str(err)
    rows.append({"refusal_1e9": refused, "refusal_s": time.perf_counter() - start,
                 "free_bytes": int(wp.get_device(DEVICE).free_memory), "device": wp.get_device(DEVICE).name,
                 **record_header(DEVICE, 1)})
    print(json.dumps(rows[-1], default=str), flush=True)
    with open(os.path.join(out, "memory.json"), "w") as f:
        json.dump(rows, f, indent=1, default=str)


if __name__ == "__main__":
    out, part = sys.argv[1], sys.argv[2]
    parts = {"check": check, "accuracy": accuracy, "bench": bench, "ab": ab, "readme": readme, "split": split,
             "memory": memory}
    parts[part](out, *sys.argv[3:])
