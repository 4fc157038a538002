"""The JAX peer of the benchmark: the same RK4 step as :mod:`warp_vortex.peers`, ``jit`` + ``vmap``.

Imported only by ``warp-vortex bench --jax`` where JAX is installed (it is not
a dependency).  State is (E, N, 2); ``fori_loop`` runs the steps inside one
compiled call, so the timing excludes Python dispatch.
"""


def make_rk4(n, model, precision, radius, trap_constant, strength, exponent):
    """A jitted ``run(q, steps) -> q`` advancing (E, N, 2) states by ``steps`` RK4 steps of ``dt``."""
    import jax
    import jax.numpy as jnp

    if precision == "float64":
        jax.config.update("jax_enable_x64", True)
    dtype = jnp.float64 if precision == "float64" else jnp.float32
    eye = jnp.eye(n, dtype=bool)

    def velocities(q):
        r = jnp.linalg.norm(q, axis=-1, keepdims=True)
        e_r = q / r
        e_phi = jnp.stack([-e_r[:, 1], e_r[:, 0]], axis=-1)
        f = e_phi - trap_constant * (r - radius) * e_r
        if n == 1:
            return f
        d = q[:, None, :] - q[None, :, :]
        dist = jnp.where(eye, 4.0, jnp.sqrt(jnp.sum(d * d, axis=-1)))
        if strength > 0:
            x = 0.5 * dist
            xm1 = x ** (exponent - 1)
            mag = jnp.where(eye, 0.0, strength * exponent * xm1 / (2.0 * (xm1 * x - 1.0) ** 2))
            f = f + jnp.sum((mag / dist)[..., None] * d, axis=1)
        if model == "none":
            return f
        c = 0.75 / dist
        if model == "oseen":
            a = b = c
        else:
            far = dist >= 2.0
            a = jnp.where(far, c * (1 + 2.0 / (3.0 * dist * dist)), 1 - 9.0 * dist / 32.0)
            b = jnp.where(far, c * (1 - 2.0 / (dist * dist)), 3.0 * dist / 32.0)
        a, b = jnp.where(eye, 0.0, a), jnp.where(eye, 0.0, b)
        u = d / dist[..., None]
        fj = f[None, :, :]
        return f + jnp.sum(a[..., None] * fj + (b * jnp.sum(u * fj, axis=-1))[..., None] * u, axis=1)

    batched = jax.vmap(velocities)

    def step(q, dt):
        k1 = batched(q)
        k2 = batched(q + 0.5 * dt * k1)
        k3 = batched(q + 0.5 * dt * k2)
        k4 = batched(q + dt * k3)
        return q + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    @jax.jit
    def run(q, dt, steps):
        return jax.lax.fori_loop(0, steps, lambda _, x: step(x, dt), q)

    def call(q, dt, steps):
        out = run(jnp.asarray(q, dtype=dtype), dtype(dt), steps)
        out.block_until_ready()
        return out

    return call

