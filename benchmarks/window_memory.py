"""Host memory of a limit-cycle run that keeps all frames against one that keeps only the analysed
window (``limit_cycle_run(..., keep_transient=False)``, ``warp-vortex cycle --window-only``).

    python benchmarks/window_memory.py [E] [K]      (defaults 64 ensembles, K = 100: tau ~ 4440, 600 of them
                                                     analysed)

Each variant runs in its own process; prints the frames kept, the trajectory's bytes, the peak resident
memory of the process (ru_maxrss) and the CPU time, and the largest relative difference of each number
of the two runs.
"""

import json
import subprocess
import sys

import numpy as np

NUMBERS = ("mean_frequency", "period", "omega_star", "harmonic_ratios", "velocity_range")

CHILD = f"""
import json, resource, sys, time
import numpy as np
import warp_vortex as wv
from warp_vortex.experiments.cycle_runs import limit_cycle_run
count, stiffness, keep = int(sys.argv[1]), float(sys.argv[2]), sys.argv[3] == "all"
cpu = time.process_time()
r = limit_cycle_run(wv.Scene(3, 10.0, stiffness), count=count, keep_transient=keep, progress=False)
print(json.dumps({{"frames": len(r.traj.t), "tau": [float(r.traj.t[0]), float(r.traj.t[-1])],
                  "trajectory_MB": r.traj.positions.nbytes / 1e6, "peak_rss_MB": resource.getrusage(
                  resource.RUSAGE_SELF).ru_maxrss / 1e3, "cpu_s": time.process_time() - cpu,
                  **{{name: np.asarray(getattr(r, name)).tolist() for name in {NUMBERS!r}}}}}))
"""


def main(argv: list[str]) -> None:
    count, stiffness = (argv + ["64", "100"][len(argv):])[:2]
    rows = {}
    for keep in ("all", "window"):
        out = subprocess.run([sys.executable, "-c", CHILD, count, stiffness, keep], capture_output=True, text=True,
                             check=True).stdout
        rows[keep] = json.loads(out.strip().splitlines()[-1])
        r = rows[keep]
        print(f"keep {keep:6s}: {r['frames']} frames (tau {r['tau'][0]:.1f}..{r['tau'][1]:.1f}), trajectory "
              f"{r['trajectory_MB']:.1f} MB, peak RSS {r['peak_rss_MB']:.0f} MB, {r['cpu_s']:.1f} CPU s")
    for name in NUMBERS:
        full, window = np.asarray(rows["all"][name]), np.asarray(rows["window"][name])
        worst = np.nanmax(np.abs(window - full) / np.abs(full))
        print(f"E = {count}, K = {stiffness}: {name} differs by at most {worst:.2e} "
              "relative")


if __name__ == "__main__":
    main(sys.argv[1:])
