"""The JAX peer of the benchmark: the same RK4 step as :mod:`warp_vortex.model.reference`, ``jit`` + ``vmap``.

Imported only by ``warp-vortex bench --jax`` where JAX is installed (it is not
a dependency).  ``velocities`` is written for one ensemble, (N, 2), and
``vmap`` batches it; ``fori_loop`` runs the steps inside one compiled call, so
the timing excludes Python dispatch.

Two ways to batch the same function, :data:`BATCH_AXES`:

- ``leading``: states (E, N, 2), the layout of the NumPy peer;
- ``trailing``: states (N, 2, E), the ensemble index fastest in memory, so a
  GPU thread per ensemble reads neighbouring addresses.

``unroll`` steps are traced into each loop iteration (fewer loop round trips,
a larger body).  ``benchmarks/jax_peer_rates.py`` measures the choices.
"""

BATCH_AXES = {"leading": 0, "trailing": 2}
"""Peer layout name -> the ensemble axis of its device state."""


def make_rk4(n, model, precision, radius, trap_constant, strength, exponent, batch="leading", unroll=1,
             static_steps=False):
    """A jitted ``call(q, dt, steps) -> q`` advancing (E, N, 2) states by ``steps`` RK4 steps of ``dt``.

    ``call`` takes a NumPy array or a device state from ``call.put(q)`` and returns a device state
    in the same layout (``call.get`` brings it back as (E, N, 2)); a device state keeps the
    host-to-device copy out of a timing.  ``call.jitted`` is the jitted ``run(state, dt, steps)``.
    ``steps`` need not be a multiple of ``unroll``.  ``static_steps``: compile per step count, so that
    XLA knows the loop's trip count (a traced count makes a while loop whose condition the host may
    read back every iteration).
    """
    import functools

    import jax
    import jax.numpy as jnp
    import numpy as np

    from ..model.reference import repulsion_magnitude

    if batch not in BATCH_AXES:
        raise ValueError(f"batch = {batch!r}: allowed are {', '.join(BATCH_AXES)}")
    if unroll < 1:
        raise ValueError(f"unroll = {unroll}: must be at least 1 step per loop iteration")
    if precision == "float64":
        jax.config.update("jax_enable_x64", True)
    dtype = jnp.float64 if precision == "float64" else jnp.float32
    eye = jnp.eye(n, dtype=bool)
    axis = BATCH_AXES[batch]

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
            mag = jnp.where(eye, 0.0, repulsion_magnitude(dist, strength, exponent, jnp))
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

    batched = jax.vmap(velocities, in_axes=axis, out_axes=axis)

    def step(q, dt):
        k1 = batched(q)
        k2 = batched(q + 0.5 * dt * k1)
        k3 = batched(q + 0.5 * dt * k2)
        k4 = batched(q + dt * k3)
        return q + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)

    def steps_of(count):
        def body(_, q_dt):
            q, dt = q_dt
            for _ in range(count):
                q = step(q, dt)
            return q, dt
        return body

    @functools.partial(jax.jit, static_argnums=(2,) if static_steps else ())
    def run(q, dt, steps):
        q, _ = jax.lax.fori_loop(0, steps // unroll, steps_of(unroll), (q, dt))
        if unroll > 1:
            q, _ = jax.lax.fori_loop(0, steps % unroll, steps_of(1), (q, dt))
        return q

    def put(q):
        q = np.asarray(q)
        return jax.device_put(jnp.asarray(q if axis == 0 else np.moveaxis(q, 0, axis), dtype=dtype))

    def get(state):
        return np.moveaxis(np.asarray(state), axis, 0)

    def call(q, dt, steps):
        out = run(q if isinstance(q, jax.Array) else put(q), dtype(dt), steps)
        out.block_until_ready()
        return out

    call.put, call.get, call.jitted = put, get, run
    return call
