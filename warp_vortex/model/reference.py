"""What a user would otherwise write: the same model and RK4 step, vectorised in NumPy.

Used by ``warp-vortex bench`` as the CPU peer, and checked there against the
Warp kernels before any timing.  State is (E, N, 2) in-plane positions.
Every function takes the array module ``xp``: ``numpy`` (default) or ``cupy``
for the CuPy peer on a GPU, the same math on device arrays.
"""

import numpy as np

PEER_MODELS = ("none", "oseen", "rpy")
"""The models the NumPy (and JAX) peers implement."""


def _pair_coefficients(r, model, xp=np):
    """(A, B) of the oseen or rpy pair block at distances r."""
    c = 0.75 / r
    if model == "oseen":
        return c, c
    far = r >= 2.0
    a = xp.where(far, c * (1 + 2.0 / (3.0 * r * r)), 1 - 9.0 * r / 32.0)
    b = xp.where(far, c * (1 - 2.0 / (r * r)), 3.0 * r / 32.0)
    return a, b


def repulsion_magnitude(dist, strength, exponent, xp=np):
    """``-dV/dr`` of ``V = W [(r/2)^m - 1]^-1`` at centre distances ``dist`` (units a), in ``F_phi``.

    As the device (:func:`warp_vortex.device.physics.repulsion_from_power`): with x = r/2 and X = x^m, the
    near form ``W m x^(m-1) / (2 (X - 1)^2)`` up to X = ``FAR_POWER`` of the array's precision (2^40 in
    float32, 2^120 in float64), beyond it ``W m / (2 x X)``, which cannot overflow (an overflowing power
    gives 0).
    """
    x = 0.5 * dist
    with np.errstate(over="ignore"):  # x^(m-1), x^m or 2 x X may overflow to inf where the force is ~0
        xm1 = x ** (exponent - 1)
        xm = xm1 * x
        far = xm > (2.0**40 if np.finfo(x.dtype).eps > 2.0**-30 else 2.0**120)
        den = xm - 1.0
        a, b = xp.where(far, x, den), xp.where(far, xm, den)
        return strength * exponent * xp.where(far, 1.0, xm1) / (2.0 * a * b)


def velocities(q, radius, trap_constant, strength, exponent, model, xp=np):
    """dr/dt for positions q (E, N, 2), in units mu_t F_phi."""
    if model not in PEER_MODELS:
        raise ValueError(f"model = {model!r} has no NumPy peer: allowed are {', '.join(PEER_MODELS)}")
    r = xp.linalg.norm(q, axis=-1, keepdims=True)
    e_r = q / r
    e_phi = xp.stack([-e_r[..., 1], e_r[..., 0]], axis=-1)
    f = e_phi - trap_constant * (r - radius) * e_r
    n = q.shape[1]
    if n == 1:
        return f
    d = q[:, :, None, :] - q[:, None, :, :]                   # (E, N, N, 2)
    dist = xp.linalg.norm(d, axis=-1)
    self_pair = xp.eye(n, dtype=bool)
    dist[:, self_pair] = 4.0  # any finite distance: self terms are masked out below
    if strength > 0:
        mag = xp.where(self_pair, 0.0, repulsion_magnitude(dist, strength, exponent, xp))
        f = f + xp.sum((mag / dist)[..., None] * d, axis=2)
    if model == "none":
        return f
    a, b = _pair_coefficients(dist, model, xp)
    a, b = xp.where(self_pair, 0.0, a), xp.where(self_pair, 0.0, b)
    u = d / dist[..., None]
    fj = f[:, None, :, :]
    return f + xp.sum(a[..., None] * fj + (b * xp.sum(u * fj, axis=-1))[..., None] * u, axis=2)


def rk4(q, dt, steps, radius, trap_constant, strength, exponent, model, xp=np):
    """``steps`` classical RK4 steps of physical size dt from q (E, N, 2)."""
    v = lambda x: velocities(x, radius, trap_constant, strength, exponent, model, xp)  # noqa: E731
    for _ in range(steps):
        k1 = v(q)
        k2 = v(q + 0.5 * dt * k1)
        k3 = v(q + 0.5 * dt * k2)
        k4 = v(q + dt * k3)
        q = q + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return q
