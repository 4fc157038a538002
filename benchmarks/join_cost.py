"""Cost of joining a run's segments (continuation.join, as simulate_in_segments and the limit-cycle
extensions do): S segments of F frames of E ensembles of N spheres, joined one after another.

    python benchmarks/join_cost.py [S] [F] [E] [N]      (defaults 9 5730 200 3: a 5400-tau run,
                                                          600-tau segments of RECORD_INTERVAL frames)

Prints the wall time of the chain of joins and the bytes it copied per byte of the final trajectory.
"""

import sys
import time

import numpy as np

from warp_vortex.engine.continuation import join
from warp_vortex.engine.simulate import Trajectory
from warp_vortex.model.scene import Scene


def segment(frames: int, ensembles: int, n: int, scene: Scene) -> Trajectory:
    return Trajectory(scene=scene, t=np.arange(frames + 1, dtype=np.float64),
                      positions=np.ones((frames + 1, ensembles, n, 3)), status=np.zeros(ensembles, np.int32),
                      fail_time=np.full(ensembles, np.nan), min_distance=np.full(ensembles, 3.0), dt=0.1,
                      integrator="rk4", provenance={}, steps=np.zeros(ensembles, np.int64),
                      rejected=np.zeros(ensembles, np.int64))


def main(argv: list[str]) -> None:
    count, frames, ensembles, n = (int(v) for v in (argv + ["9", "5730", "200", "3"][len(argv):]))
    scene = Scene(n, 10.0, 10.0)
    traj = segment(frames, ensembles, n, scene)
    more = segment(frames, ensembles, n, scene)
    clock = time.perf_counter()
    for _ in range(count - 1):
        traj = join(traj, more)
    wall = time.perf_counter() - clock
    print(f"{count} segments of {frames} frames, E = {ensembles}, N = {n}: {traj.positions.nbytes / 1e9:.3f} GB, "
          f"joined in {wall:.3f} s")


if __name__ == "__main__":
    main(sys.argv[1:])
