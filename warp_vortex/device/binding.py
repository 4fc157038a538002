"""How a Scene binds to the device: validated positions in the plane, the model's coefficient table on a
device, the scene's kernel arguments and its kernel family."""

from __future__ import annotations

import functools

import numpy as np
import warp as wp

from ..model.batch import SceneBatch
from ..model.mobility import MODELS
from ..model.scene import CLUSTER_BLOCK, Scene, min_pair_distance
from . import runtime as _warp
from .kernels import kernels
from .physics import TABLE_LOADERS


def distinct_centres(p: np.ndarray) -> None:
    """ValueError naming the first pair of spheres that share a centre in positions (..., N, D) (units a):
    every model divides by the centre distance."""
    shared = min_pair_distance(p) == 0.0
    if np.any(shared):
        where = tuple(int(i) for i in np.argwhere(shared)[0]) if shared.ndim else ()
        q = p[where]
        d = np.linalg.norm(q[:, None] - q[None, :], axis=-1) + np.diag(np.full(len(q), np.inf))
        i, j = np.argwhere(d == 0.0)[0]
        raise ValueError(f"spheres {i} and {j} share a centre" + (f" in configuration {where}" if where else "")
                         + ": their pair mobility and repulsion are undefined")


def refuse_overlap(p: np.ndarray, allowed: str, touching: bool = False, ensembles: bool = False) -> None:
    """ValueError naming the first configuration, pair and centre distance in positions (..., N, D) (units a)
    where two spheres overlap (centres closer than 2a; also exactly 2a with ``touching``), ending with
    ``allowed``; ``ensembles``: the leading axis of a (E, N, D) array names an ensemble."""
    closest = min_pair_distance(p)
    bad = (closest <= 2.0) if touching else (closest < 2.0)
    if not np.any(bad):
        return
    where = tuple(int(i) for i in np.argwhere(bad)[0]) if bad.ndim else ()
    q = p[where]
    d = np.linalg.norm(q[:, None] - q[None, :], axis=-1) + np.diag(np.full(len(q), np.inf))
    i, j = (int(k) for k in np.unravel_index(np.argmin(d), d.shape))
    i, j = min(i, j), max(i, j)
    if ensembles and len(where) == 1:
        place = f" of ensemble {where[0]}"
    else:
        place = f" in configuration {where}" if where else ""
    raise ValueError(f"spheres {i} and {j}{place} overlap: centre distance {d[i, j]:.17g} a "
                     f"{'<=' if touching else '<'} 2a; {allowed}")


def planar(positions, n: int | None = None) -> np.ndarray:
    """Validate positions (..., N, 3) (units a) in the plane z = 0 and return their (x, y) part (..., N, 2)."""
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim < 2 or p.shape[-1] != 3 or (n is not None and p.shape[-2] != n):
        want = f"(E, {n}, 3)" if n is not None else "(..., N, 3)"
        raise ValueError(f"positions have shape {p.shape}; expected {want}")
    rows = p.reshape(-1, *p.shape[-2:]) if p.ndim > 3 else p[None] if p.ndim == 2 else p
    for lo in range(0, len(rows), CLUSTER_BLOCK):  # in blocks: no temporary as large as the positions
        block = rows[lo:lo + CLUSTER_BLOCK]
        if not np.all(np.isfinite(block)):
            finite_positions(p)
        if np.any(block[..., 2] != 0.0):
            raise ValueError("positions must lie in the ring plane z = 0 (found z != 0)")
    return p[..., :2]


def finite_positions(p: np.ndarray) -> None:
    """ValueError naming the first non-finite coordinate (NaN or inf) of positions (..., N, D)."""
    bad = ~np.isfinite(p)
    if np.any(bad):
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"positions contain non-finite values: positions[{', '.join(map(str, index))}] = "
                         f"{float(p[index])!r}; every coordinate must be a finite number (units a)")


@functools.cache
def model_table(model: str, precision: str, device_name: str):
    """The model's coefficient table on the device (a one-element dummy for models without one)."""
    if model not in MODELS:
        raise ValueError(f"model = {model!r} is unknown; allowed: {', '.join(MODELS)}")
    loader = TABLE_LOADERS[model]
    data = loader() if loader is not None else np.zeros(1)
    return wp.array(data.astype(_warp.numpy_dtype(precision)), dtype=_warp.scalar_type(precision),
                    device=device_name)


def scene_arguments(scene: Scene | SceneBatch, k, dev, ensembles: int | None = None,
                    part: slice = slice(None)) -> list:
    """Kernel arguments ``[scene, table]``: a ``k.SceneArguments`` of per-ensemble arrays on ``dev`` (R, K_r
    and W in the kernel's scalar type, R as the float64 time scale; the exponent m) and the model's
    coefficient table.  ``scene``: a Scene (its values repeated for ``ensembles`` ensembles, default 1) or a
    SceneBatch (its ensembles ``part``)."""
    if isinstance(scene, SceneBatch):
        radius, trap, strength = (scene.per_ensemble(f)[part] for f in ("radius", "trap_constant",
                                                                          "repulsion_strength"))
        template = scene.template
    else:
        e = 1 if ensembles is None else int(ensembles)
        radius, trap, strength = (np.full(e, float(v)) for v in (scene.radius, scene.trap_constant,
                                                                  scene.repulsion_strength))
        template = scene
    dtype = _warp.numpy_dtype(template.precision)
    args = k.SceneArguments()
    args.ring_radius = wp.array(radius.astype(dtype), dtype=k.scalar, device=dev)
    args.trap_constant = wp.array(trap.astype(dtype), dtype=k.scalar, device=dev)
    args.strength = wp.array(strength.astype(dtype), dtype=k.scalar, device=dev)
    args.time_scale = wp.array(radius, dtype=wp.float64, device=dev)
    args.exponent = int(template.repulsion_exponent)
    return [args, model_table(template.mobility, template.precision, str(dev))]


def scene_kernels(scene: Scene | SceneBatch):
    """The cached kernel family of ``scene``'s precision, mobility model and repulsion (on or off)."""
    scene = scene.template if isinstance(scene, SceneBatch) else scene
    return kernels(scene.precision, scene.mobility, scene.repulsion_strength > 0.0)
