"""Independent NumPy transcriptions of the model (docs/design.md), written from the formulas.

Nothing here imports warp_vortex: these are the yardsticks the tests hold
the device kernels against.  Units: a = mu_t = F_phi = 1.
"""

import numpy as np


def oseen_block(d):
    r = np.linalg.norm(d)
    u = d / r
    return 3.0 / (4.0 * r) * (np.eye(3) + np.outer(u, u))


def rpy_block(d):
    r = np.linalg.norm(d)
    u = d / r
    if r >= 2.0:
        return 3.0 / (4.0 * r) * ((1 + 2 / (3 * r**2)) * np.eye(3) + (1 - 2 / r**2) * np.outer(u, u))
    return (1 - 9 * r / 32) * np.eye(3) + 3 * r / 32 * np.outer(u, u)


BLOCKS = {"oseen": oseen_block, "rpy": rpy_block, "none": lambda d: np.zeros((3, 3))}


def mobility_matrix(pos, model):
    n = len(pos)
    m = np.zeros((3 * n, 3 * n))
    for i in range(n):
        for j in range(n):
            m[3 * i:3 * i + 3, 3 * j:3 * j + 3] = np.eye(3) if i == j else BLOCKS[model](pos[i] - pos[j])
    return m


def forces(pos, radius, stiffness, w, m=12):
    """Drive + trap + soft repulsion on each sphere, (N, 3)."""
    f = np.zeros_like(pos)
    for i, p in enumerate(pos):
        r = np.hypot(p[0], p[1])
        e_r = np.array([p[0] / r, p[1] / r, 0.0])
        e_phi = np.array([-p[1] / r, p[0] / r, 0.0])
        f[i] = e_phi - stiffness / radius * (r - radius) * e_r
        for j, q in enumerate(pos):
            if j != i:
                d = p - q
                rij = np.linalg.norm(d)
                x = rij / 2
                # -dV/dr of V = w / (x^m - 1), dx/dr = 1/2
                f[i] += w * m * x ** (m - 1) / (2 * (x**m - 1) ** 2) * d / rij
    return f


def velocities(pos, radius, stiffness, w, model, m=12):
    return (mobility_matrix(pos, model) @ forces(pos, radius, stiffness, w, m).ravel()).reshape(-1, 3)


def rk4(pos, radius, stiffness, w, model, dtau, steps):
    """Classical RK4 in reduced time tau = t / R for one ensemble (N, 3)."""
    f = lambda p: radius * velocities(p, radius, stiffness, w, model)  # noqa: E731
    p = np.array(pos, dtype=float)
    for _ in range(steps):
        k1 = f(p)
        k2 = f(p + dtau / 2 * k1)
        k3 = f(p + dtau / 2 * k2)
        k4 = f(p + dtau * k3)
        p = p + dtau / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return p


def omega_n_oseen(n, radius):
    """The paper's closed form for Omega_N / Omega_1 with the Oseen tensor."""
    if n == 1:
        return 1.0
    phi = 2 * np.pi * np.arange(1, n) / n
    x = np.sqrt(2) * radius * np.sqrt(1 - np.cos(phi))
    return 1 + 0.75 * np.sum((1 + 3 * np.cos(phi)) / (2 * x))


def random_spheres(rng, n, min_gap, box=None, planar=False):
    """n non-overlapping sphere centres with all gaps >= min_gap, one pair at exactly min_gap."""
    box = box or 3.0 * n ** (1 / 3) + 3
    pos = [np.zeros(3)]
    while len(pos) < n:
        anchor = pos[rng.integers(len(pos))]
        v = rng.normal(size=3)
        if planar:
            v[2] = 0
        v /= np.linalg.norm(v)
        cand = anchor + (2 + min_gap + rng.exponential(1.0)) * v
        if len(pos) == 1:
            cand = anchor + (2 + min_gap) * v
        if all(np.linalg.norm(cand - p) >= 2 + min_gap for p in pos):
            pos.append(cand)
    return np.array(pos)
