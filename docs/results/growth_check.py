"""Linear theory vs simulation for N = 4, R/a = 10, K = 10 (the paper's Fig. 3), printed.

Run: python docs/results/growth_check.py
Seeds the unstable oscillating mode (type v) at 1e-6 of 2 pi/N, simulates 3 / Re(lambda) in tau with
RK4 at one degree next to the unperturbed cluster (whose own discretisation drift is subtracted),
and fits delta phi_0(tau) = A exp(g tau) cos(w tau + p) and, independently, the mode amplitude
projected on the left eigenvector.
"""

import numpy as np
from scipy.optimize import curve_fit

import warp_vortex as wv
from warp_vortex.analysis import stability as linear

scene = wv.Scene(4, 10.0, 10.0)
res = wv.stability(scene)
idx = int(np.flatnonzero(res.types == "v")[0])
lam = res.eigenvalues[idx]
x0 = np.stack([wv.regular_cluster(scene), wv.mode_perturbation(scene, idx, 1e-6)])
traj = wv.simulate(scene, x0, t_end=3.0 / lam.real, record_every=20)
rho, phi = linear.co_rotating_coordinates(scene, traj.t, traj.positions)
d = np.concatenate([rho[:, 1] - rho[:, 0], phi[:, 1] - phi[:, 0]], axis=-1)
c = d @ np.linalg.inv(res.modes)[idx]
late = slice(len(traj.t) // 10, None)
g_proj = np.polyfit(traj.t[late], np.log(np.abs(c[late])), 1)[0]
w_proj = np.polyfit(traj.t[late], np.unwrap(np.angle(c[late])), 1)[0]
(a, g_fit, w_fit, p), _ = curve_fit(lambda t, a, g, w, p: a * np.exp(g * t) * np.cos(w * t + p), traj.t, d[:, 4],
                                   p0=[np.abs(d[:50, 4]).max(), 0.5 * lam.real, 0.9 * abs(lam.imag), 0.0],
                                   maxfev=20000)
print(f"eigenvalue          {lam.real:.7f} + {abs(lam.imag):.6f} i")
print(f"fit of delta phi_0  {g_fit:.7f} + {abs(w_fit):.6f} i   relative errors "
      f"{abs(g_fit / lam.real - 1):.1e}, {abs(abs(w_fit) / abs(lam.imag) - 1):.1e}")
print(f"mode projection     {g_proj:.7f} + {abs(w_proj):.6f} i   relative errors "
      f"{abs(g_proj / lam.real - 1):.1e}, {abs(abs(w_proj) / abs(lam.imag) - 1):.1e}")
