"""One-shot evaluations through the device kernels: velocities, mobility matrices, Omega_N."""

from __future__ import annotations

import numpy as np
import warp as wp
from numpy.typing import ArrayLike

from ..model.mobility import MODELS
from ..model.scene import Scene, regular_cluster
from . import runtime as _warp
from . import stokesian as stokesian_device
from .binding import (
    distinct_centres,
    finite_positions,
    model_table,
    planar,
    refuse_overlap,
    scene_arguments,
    scene_kernels,
)
from .kernels import kernels


def velocities(scene: Scene, positions: ArrayLike, device: str | None = None) -> np.ndarray:
    """Evaluate the velocities ``dr_i/dt`` of the spheres of E ensembles once.

    Units: ``mu_t F_phi`` (a lone sphere on the ring moves at speed 1);
    divide the tangential part by ``R`` for angular velocity in ``Omega_1``.

    Parameters
    ----------
    scene : Scene
        The ring (forces and mobility model).
    positions : array_like
        (E, N, 3) positions in units of ``a`` in the plane z = 0, or a single configuration (N, 3):
        finite, with the centres more than ``2a`` apart (exactly ``2a`` only with the repulsion off);
        an overlapping pair raises a ValueError naming its ensemble, spheres and distance.
    device : str or None, default None
        Warp device name (None: ``"cpu"``).

    Returns
    -------
    numpy.ndarray
        (E, N, 3) velocities in units ``mu_t F_phi`` (z = 0), or (N, 3) for a single configuration.

    Examples
    --------
    >>> import warp_vortex as wv
    >>> wv.velocities(wv.Scene(1, 10.0, 10.0), [[10.0, 0.0, 0.0]])
    array([[0., 1., 0.]])
    >>> scene = wv.Scene(3, 10.0, 10.0)
    >>> wv.velocities(scene, wv.perturbed_clusters(scene, 2, 0.01)).shape
    (2, 3, 3)
    """
    p = np.asarray(positions, dtype=np.float64)
    single = p.ndim == 2
    if p.ndim not in (2, 3):
        raise ValueError(f"positions have shape {p.shape}; expected (E, {scene.n}, 3) or ({scene.n}, 3)")
    xy = planar(p, scene.n)
    xy = xy[None] if single else xy
    distinct_centres(xy)
    repulsion = scene.repulsion_strength > 0.0
    refuse_overlap(xy[0] if single else xy, touching=repulsion, ensembles=not single, allowed=(
        "velocities takes configurations whose centres are all more than 2a apart"
        + (" (the repulsion W [(r/2)^m - 1]^-1 is infinite at contact and attractive inside it)" if repulsion
           else " (2a with the repulsion off)")
        + "; simulate stops such an ensemble with status OVERLAP"))
    dev = _warp.device(device)
    k = scene_kernels(scene)
    e, n = xy.shape[:2]
    q = wp.array(xy.astype(_warp.numpy_dtype(scene.precision)), dtype=k.vec2, device=dev)
    force = wp.empty((e, k.force_columns(n)), dtype=k.vec2, device=dev)
    out = wp.empty((1, e, n), dtype=k.vec2, device=dev)
    wp.launch(k.velocity, dim=e, inputs=[q, force, out, *scene_arguments(scene, k, dev, e)], device=dev)
    v = np.zeros((e, n, 3))
    v[..., :2] = out.numpy()[0]
    return v[0] if single else v


def mobility_matrix(positions: ArrayLike, model: str, precision: str = "float64",
                    device: str | None = None) -> np.ndarray:
    """Compute the translational mobility matrix of N spheres on the device.

    Any 3D configuration is accepted; ``"stokesian"`` runs the 3D layout of
    :mod:`warp_vortex.device.stokesian` (one thread, ``(11N)^2`` scalars of scratch).

    Parameters
    ----------
    positions : array_like
        (N, 3) sphere centres in units of ``a``, finite and distinct.  Overlapping spheres (centres
        closer than ``2a``) take each model's overlap form: none: no coupling; oseen: the point-force
        tensor, defined at any distance; rpy: its regularised form ``A = 1 - 9r/32, B = 3r/32``;
        twobody: the contact limit; stokesian has none and raises a ValueError naming the pair.
    model : str
        A model of :func:`warp_vortex.mobility_models` (``"none"``, ``"oseen"``, ``"rpy"``,
        ``"twobody"``, ``"stokesian"``).
    precision : {"float64", "float32"}, default "float64"
        The precision of the device evaluation.
    device : str or None, default None
        Warp device name (None: ``"cpu"``).

    Returns
    -------
    numpy.ndarray
        (3N, 3N) float64 matrix whose block ``(i, j)`` is ``mu_ij`` in units of ``mu_t``.

    Examples
    --------
    The Rotne-Prager-Yamakawa pair block at a centre distance of ``4a`` along x:

    >>> import warp_vortex as wv
    >>> m = wv.mobility_matrix([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0]], "rpy")
    >>> m.shape
    (6, 6)
    >>> m[:3, 3:].diagonal().tolist()
    [0.359375, 0.1953125, 0.1953125]
    """
    if model not in MODELS:
        raise ValueError(f"model = {model!r} is unknown; allowed: {', '.join(MODELS)}")
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"positions must be a finite (N, 3) array, got shape {p.shape}")
    finite_positions(p)
    distinct_centres(p)
    if model == "stokesian":
        refuse_overlap(p, "Stokesian dynamics has no overlap form (its resistance matrix is not positive "
                       "definite there): allowed are centre distances >= 2a, or a model with one "
                       "(none, oseen, rpy, twobody)")
    n = p.shape[0]
    dev = _warp.device(device)
    table = model_table(model, precision, str(dev))
    if MODELS[model].manybody:
        fn = stokesian_device.functions(precision, "3d")
        pw = wp.array(p[None].astype(_warp.numpy_dtype(precision)), dtype=fn.vec3, device=dev)
        work = wp.empty((1, stokesian_device.scratch_columns(n, "3d")), dtype=fn.vec2, device=dev)
        out = wp.empty((3 * n, 3 * n), dtype=fn.scalar, device=dev)
        wp.launch(fn.mobility, dim=1, inputs=[pw, work, table, out], device=dev)
        return out.numpy().astype(np.float64)
    k = kernels(precision, model, False)
    pw = wp.array(p.astype(_warp.numpy_dtype(precision)), dtype=k.vec3, device=dev)
    out = wp.empty((n, n), dtype=k.mat33, device=dev)
    wp.launch(k.mobility_blocks, dim=(n, n), inputs=[pw, out, table], device=dev)
    return out.numpy().transpose(0, 2, 1, 3).reshape(3 * n, 3 * n).astype(np.float64)


def regular_frequency(scene: Scene, device: str | None = None) -> float:
    """Compute ``Omega_N / Omega_1`` of the regular cluster from one velocity evaluation.

    The tangential speed of sphere 0 of the regular cluster, in units of the
    lone-sphere speed ``mu_t F_phi``, is exactly ``Omega_N / Omega_1``.

    Parameters
    ----------
    scene : Scene
        The ring.
    device : str or None, default None
        Warp device name (None: ``"cpu"``).

    Returns
    -------
    float
        The angular velocity of the regular cluster in units of ``Omega_1``.

    Examples
    --------
    >>> import warp_vortex as wv
    >>> round(wv.regular_frequency(wv.Scene(3, 10.0, 10.0)), 6)
    0.978109
    """
    v = velocities(scene, regular_cluster(scene), device=device)
    return float(v[0, 1])  # sphere 0 sits at phi = 0, where e_phi = +y
