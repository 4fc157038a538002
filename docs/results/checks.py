"""Numbers quoted in docs/paper.md and docs/methods.md (once in the README) and the closing notes that the
tests bound but do not print.

Run: python docs/results/checks.py
"""

import sys

import numpy as np

import warp_vortex as wv
from warp_vortex.analysis import stability as linear

sys.path.insert(0, ".")
from tests import reference as ref  # noqa: E402

worst = 0.0
for n in range(2, 9):
    scenes = [wv.Scene(n, r, k, mobility="oseen", repulsion_strength=0.0)
              for r in (5.0, 10.0, 37.0) for k in (0.5, 10.0, 100.0) if 2 * r * np.sin(np.pi / n) > 2]
    for scene, jac in zip(scenes, linear.jacobians(scenes)):
        a = linear.oseen_jacobian(scene)
        worst = max(worst, np.abs(jac - a).max() / np.abs(a).max())
print(f"analytic vs numeric Oseen Jacobian, N = 2..8: max relative difference {worst:.1e}")

for radius in (10.0, 100.0, 1000.0):
    scene = wv.Scene(3, radius, 10.0, mobility="oseen", repulsion_strength=0.0)
    err = np.abs(wv.stability(scene).eigenvalues - linear.n3_first_order(10.0, radius)).max()
    print(f"N = 3, K = 10, R/a = {radius:g}: |numeric - first order| = {err:.2e}")

rng = np.random.default_rng(0)
bad = 0
for _ in range(200):
    pos = ref.random_spheres(rng, int(rng.integers(2, 13)), 10 ** rng.uniform(-5, 0))
    bad += np.linalg.eigvalsh(wv.mobility_matrix(pos, "twobody")).min() <= 0
print(f"twobody pairwise superposition: {bad} of 200 random clusters (N = 2..12, gaps 1e-5..1) not positive definite")
