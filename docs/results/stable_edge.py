"""How sharp is the stable edge of the stability map?  Sixteen starts on the N = 3 limit cycle (gap 1e-3, RPY,
the test scene of tests/test_studies.py), 1e-9 a apart, probed for 40 tau with fixed-step RK4 at the map's
steps around the edge; each step's survivors are compared with RK4 at a 16 times smaller step.

Run: python docs/results/stable_edge.py   (CPU, about a minute)
"""

import warnings

import numpy as np

import warp_vortex as wv
from warp_vortex.analysis import angle
from warp_vortex.experiments.cycle_runs import RECORD_INTERVAL, limit_cycle_run
from warp_vortex.experiments.studies import probe_starts

scene = wv.Scene(3, 10.0, 10.0, repulsion_strength=wv.default_repulsion_strength(gap=1e-3))
prep = limit_cycle_run(scene, cycle_window=40.0, rtol=1e-7, atol=1e-9)
start = prep.traj.positions[np.searchsorted(prep.traj.t, prep.start), 0]
starts = probe_starts(start, 16, 1e-9)
print(f"{len(starts)} starts within {np.abs(starts - start).max():.1e} a of the limit-cycle state at tau = "
      f"{prep.start:g}; 40 tau of fixed-step RK4")
print("step (degrees)  survive  phase error of the survivors against dt / 16 (rad)")
for degrees in (0.5, 0.25, 0.125, 0.0625):
    dt = np.radians(degrees)
    run = lambda step: wv.simulate(scene, starts, 40.0, dt=step, record_every=round(RECORD_INTERVAL / step))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", wv.EnsembleFailureWarning)
        coarse, fine = run(dt), run(dt / 16)
    error = np.abs(angle(coarse)[-1] - angle(fine)[-1]).max(axis=-1)[coarse.ok & fine.ok]
    span = f"{error.min():.2g} .. {error.max():.2g}" if error.size else "-"
    print(f"{degrees:<15g} {coarse.ok.sum():>2d} / {len(starts)}  {span}")
