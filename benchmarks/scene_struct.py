"""The scene's kernel arguments as one ``wp.struct`` against the four scalars the kernels take now.

Every velocity-evaluating kernel took ``(ring_radius, trap_constant, strength, exponent, table)``; bundling
the four scalars into a struct shortens the signatures, and was to be adopted only if it costs nothing
(it was, after the records of 2026-12-21: the kernels now take ``(scene, table)``,
:func:`warp_vortex.device.binding.scene_arguments`).  Two kernels that differ only there,
each evaluating the velocities ``steps`` times per launch through the shared ``velocity_into`` of
:func:`warp_vortex.device.kernels.kernels`, are timed interleaved (median of ``--rounds``):

* ``steps = 1``, E = 1: the launch cost, where packing a struct could show;
* ``steps = 50``, large E: the cost inside the kernel, where the fields are read in the pair loop.

Usage: ``python benchmarks/scene_struct.py OUT.json [--device cpu] [--n 3,8,32] [--rounds 7]``
"""

import argparse
import json
import statistics
import sys
import time

import numpy as np
import warp as wp

import warp_vortex as wv
from warp_vortex.bench.harness import record_header
from warp_vortex.device import runtime
from warp_vortex.device.binding import scene_arguments
from warp_vortex.device.kernels import kernels


def variants(precision: str, model: str):
    """(scalars kernel, struct kernel, struct type) evaluating the velocities ``steps`` times a launch."""
    k = kernels(precision, model, True)
    scalar, vec2, velocity_into = k.scalar, k.vec2, k.velocity_into

    @wp.struct
    class SceneArguments:
        ring_radius: scalar
        trap_constant: scalar
        strength: scalar
        exponent: int

    @wp.kernel(enable_backward=False, module="unique")
    def with_scalars(q: wp.array2d(dtype=vec2), force: wp.array2d(dtype=vec2), out: wp.array3d(dtype=vec2),
                     steps: int, ring_radius: scalar, trap_constant: scalar, strength: scalar, exponent: int,
                     table: wp.array(dtype=scalar)):
        e = wp.tid()
        for _ in range(steps):
            velocity_into(q, force, out, 0, e, ring_radius, trap_constant, strength, exponent, table)

    @wp.kernel(enable_backward=False, module="unique")
    def with_struct(q: wp.array2d(dtype=vec2), force: wp.array2d(dtype=vec2), out: wp.array3d(dtype=vec2),
                    steps: int, scene: SceneArguments, table: wp.array(dtype=scalar)):
        e = wp.tid()
        for _ in range(steps):
            velocity_into(q, force, out, 0, e, scene.ring_radius, scene.trap_constant, scene.strength,
                          scene.exponent, table)

    return with_scalars, with_struct, SceneArguments


def measure(n: int, ensembles: int, steps: int, dev, rounds: int, precision: str = "float64",
            model: str = "rpy") -> dict:
    scene = wv.Scene(n, max(10.0, float(n)), 10.0, mobility=model, precision=precision)
    with_scalars, with_struct, struct_type = variants(precision, model)
    k = kernels(precision, model, True)
    xy = wv.perturbed_clusters(scene, ensembles, 0.01, seed=0)[..., :2].astype(runtime.numpy_dtype(precision))
    q = wp.array(xy, dtype=k.vec2, device=dev)
    force = wp.empty((ensembles, k.force_columns(n)), dtype=k.vec2, device=dev)
    out_a = wp.empty((1, ensembles, n), dtype=k.vec2, device=dev)
    out_b = wp.empty((1, ensembles, n), dtype=k.vec2, device=dev)
    table = scene_arguments(scene, k, dev)[-1]
    scalars = [k.scalar(scene.radius), k.scalar(scene.trap_constant), k.scalar(scene.repulsion_strength),
               int(scene.repulsion_exponent)]
    bundle = struct_type()
    bundle.ring_radius, bundle.trap_constant, bundle.strength, bundle.exponent = scalars
    launches = {
        "scalars": lambda: wp.launch(with_scalars, dim=ensembles, device=dev,
                                     inputs=[q, force, out_a, steps, *scalars, table]),
        "struct": lambda: wp.launch(with_struct, dim=ensembles, device=dev,
                                    inputs=[q, force, out_b, steps, bundle, table]),
    }
    for launch in launches.values():
        launch()
    wp.synchronize_device(dev)
    same = bool(np.array_equal(out_a.numpy(), out_b.numpy()))
    repeat = max(1, int(2e6 // max(1, ensembles * steps * n * n)))
    times = {name: [] for name in launches}
    for _ in range(rounds):
        for name, launch in launches.items():
            start = time.perf_counter()
            for _ in range(repeat):
                launch()
            wp.synchronize_device(dev)
            times[name].append((time.perf_counter() - start) / repeat)
    med = {name: statistics.median(t) for name, t in times.items()}
    return {"n": n, "ensembles": ensembles, "steps": steps, "precision": precision, "model": model,
            "launches_per_sample": repeat, "s_per_launch_scalars": med["scalars"],
            "s_per_launch_struct": med["struct"], "struct_over_scalars": med["struct"] / med["scalars"],
            "same_velocities": same}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("output", help="JSON record to write")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--n", default="3,8,32", help="sphere counts, comma-separated")
    parser.add_argument("--large", type=int, default=None, help="E of the in-kernel case (default: 1024 on "
                        "the CPU, 100000 on CUDA)")
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args(argv)
    dev = runtime.device(args.device)
    large = args.large or (1024 if dev.is_cpu else 100_000)
    rows = []
    for n in (int(v) for v in args.n.split(",")):
        for ensembles, steps in ((1, 1), (large, 50)):
            row = measure(n, ensembles, steps, dev, args.rounds)
            rows.append(row)
            print(f"N={n:3d} E={ensembles:7d} steps={steps:3d}: scalars {row['s_per_launch_scalars']:.3e} s, "
                  f"struct {row['s_per_launch_struct']:.3e} s, ratio {row['struct_over_scalars']:.3f}, "
                  f"same velocities {row['same_velocities']}", flush=True)
    with open(args.output, "w") as fh:
        json.dump({**record_header(dev, args.rounds), "command": " ".join(sys.argv), "rows": rows}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
