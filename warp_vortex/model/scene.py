"""The physical setup of one ring: validated, immutable, owning the units.

Units (docs/design.md): sphere radius ``a = 1``, Stokes mobility ``mu_t = 1``,
driving force ``F_phi = 1``.  Lengths are in ``a``, forces in ``F_phi``,
velocities in ``mu_t F_phi`` and the reduced time is ``tau = Omega_1 t = t / R``
with ``Omega_1 = mu_t F_phi / R`` the angular velocity of a lone sphere.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from numbers import Integral, Real

import numpy as np

from ..checks import checked, positive_integer
from .mobility import MODELS

MOBILITY_MODELS = tuple(MODELS)
PRECISIONS = ("float32", "float64")

DEFAULT_CONTACT_GAP = 1.0e-4
"""Gap (in ``a``) at which the default repulsion balances a contact force ``F_phi``."""


class TwoBodyWarning(UserWarning):
    """Warn that the pairwise two-body mobility is used outside its range of validity (N >= 3).

    Examples
    --------
    >>> import warnings
    >>> import warp_vortex as wv
    >>> with warnings.catch_warnings(record=True) as caught:
    ...     warnings.simplefilter("always")
    ...     scene = wv.Scene(3, 10.0, 10.0, mobility="twobody")
    >>> [w.category.__name__ for w in caught]
    ['TwoBodyWarning']
    """


def default_repulsion_strength(exponent: int = 12, gap: float = DEFAULT_CONTACT_GAP) -> float:
    """Compute the repulsion prefactor ``W`` (units ``F_phi a``) used when none is given.

    ``W`` is chosen so that the repulsive force ``-dV/dr`` of
    ``V(r) = W [(r / 2a)^m - 1]^-1`` equals the drive ``F_phi = 1`` at the
    centre distance ``r = 2a + gap``: two spheres pressed together with the
    full drive force settle at ``gap`` (default ``1e-4 a``).  In a limit cycle
    the contact forces are a fraction of ``F_phi``, so the gaps reached are of
    the same order or somewhat larger.

    Parameters
    ----------
    exponent : int, default 12
        The exponent ``m`` of the soft repulsion, an integer ``>= 2``.
    gap : float, default 1e-4
        The gap (units ``a``, finite and ``> 0``) at which the repulsion balances ``F_phi``.

    Returns
    -------
    float
        ``W`` in units ``F_phi a``.

    Examples
    --------
    >>> import warp_vortex as wv
    >>> print(f"{wv.default_repulsion_strength():.3e}")
    6.000e-08
    >>> wv.Scene(3, 10.0, 10.0).repulsion_strength == wv.default_repulsion_strength()
    True
    """
    checked("exponent", exponent, Integral, lambda v: v >= 2, "the exponent m must be an integer >= 2")
    checked("gap", gap, Real, lambda v: 0.0 < v < math.inf, "the contact gap must be a finite number > 0 (units a)")
    x = 1.0 + 0.5 * gap
    return 2.0 * (x**exponent - 1.0) ** 2 / (exponent * x ** (exponent - 1))


def _fail(field: str, value, allowed: str) -> ValueError:
    return ValueError(f"Scene.{field} = {value!r} is invalid: {allowed}")


@dataclasses.dataclass(frozen=True)
class Scene:
    """N equal spheres on a ring trap of radius R, driven tangentially.

    Frozen and validated: a field that is out of range raises a ValueError naming it.  Each parameter is
    kept as the attribute of the same name (``repulsion_strength`` resolved to a number).

    Parameters
    ----------
    n : int
        Number of spheres, ``n >= 1``; a regular cluster of them must not overlap
        (``2 R sin(pi / n) > 2a``).
    radius : float
        Ring radius ``R / a``, finite and positive.
    stiffness : float
        Reduced radial trap stiffness ``K = K_r R / F_phi``, finite and ``>= 0``.
    mobility : str, default "rpy"
        Pair hydrodynamics: ``"none"`` (free draining), ``"oseen"``, ``"rpy"``
        (Rotne-Prager-Yamakawa), ``"twobody"`` (exact two-sphere mobility
        with lubrication, superposed pairwise) or ``"stokesian"`` (Stokesian
        dynamics); see :func:`mobility_models`.
    repulsion_strength : float or None, default None
        ``W`` in units ``F_phi a``; ``None`` picks
        :func:`default_repulsion_strength` (``~6.0e-8`` for ``m = 12``);
        ``0`` switches the repulsion off.
    repulsion_exponent : int, default 12
        The exponent ``m`` of the soft repulsion, an integer ``>= 2``.
    precision : {"float64", "float32"}, default "float64"
        The floating-point precision of the device kernels.

    Examples
    --------
    >>> import warp_vortex as wv
    >>> scene = wv.Scene(3, 10.0, 10.0)
    >>> scene.mobility, scene.precision
    ('rpy', 'float64')
    >>> round(scene.neighbour_distance, 4), scene.trap_constant
    (17.3205, 1.0)
    >>> scene.replace(mobility="oseen").mobility
    'oseen'
    """

    n: int
    radius: float
    stiffness: float
    mobility: str = "rpy"
    repulsion_strength: float | None = None
    repulsion_exponent: int = 12
    precision: str = "float64"

    def __post_init__(self):
        n = self.n
        if isinstance(n, bool) or not isinstance(n, Integral) or n < 1:
            raise _fail("n", n, "the number of spheres must be an integer >= 1")
        object.__setattr__(self, "n", int(n))
        for field in ("radius", "stiffness"):
            value = getattr(self, field)
            if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value):
                raise _fail(field, value, "must be a finite real number")
            object.__setattr__(self, field, float(value))
        if self.radius <= 0.0:
            raise _fail("radius", self.radius, "the ring radius R/a must be > 0")
        if self.stiffness < 0.0:
            raise _fail("stiffness", self.stiffness, "the trap stiffness K must be >= 0")
        if self.mobility not in MOBILITY_MODELS:
            raise _fail("mobility", self.mobility, f"allowed models are {', '.join(MOBILITY_MODELS)}")
        if self.precision not in PRECISIONS:
            raise _fail("precision", self.precision, f"allowed precisions are {', '.join(PRECISIONS)}")
        m = self.repulsion_exponent
        if isinstance(m, bool) or not isinstance(m, Integral) or m < 2:
            raise _fail("repulsion_exponent", m, "the exponent m must be an integer >= 2")
        object.__setattr__(self, "repulsion_exponent", int(m))
        w = self.repulsion_strength
        if w is None:
            w = default_repulsion_strength(int(m))
        if isinstance(w, bool) or not isinstance(w, Real) or not math.isfinite(w) or w < 0.0:
            raise _fail("repulsion_strength", w, "W must be a finite number >= 0 (or None for the default)")
        object.__setattr__(self, "repulsion_strength", float(w))
        if self.mobility == "twobody" and self.n >= 3:
            warnings.warn(
                f"Scene(mobility='twobody', n={self.n}): the pairwise superposition of exact two-sphere "
                "mobilities is not positive definite for close clusters; near contact a third sphere can "
                "drive a pressed pair into overlap (measured). It is exact for n = 2 and for well-separated "
                "spheres only.", TwoBodyWarning, stacklevel=3)
        if self.n > 1 and self.neighbour_distance <= 2.0:
            raise _fail(
                "n",
                self.n,
                f"a regular cluster of {self.n} spheres on R/a = {self.radius:g} would overlap "
                f"(neighbour distance {self.neighbour_distance:.6g} a <= 2a); "
                f"use n < {math.pi / math.asin(min(1.0, 1.0 / self.radius)):.4g} or a larger radius",
            )

    @property
    def neighbour_distance(self) -> float:
        """Centre distance (in ``a``) of neighbours in the regular cluster, ``2 R sin(pi/N)``."""
        return 2.0 * self.radius * math.sin(math.pi / self.n)

    @property
    def trap_constant(self) -> float:
        """Radial spring constant ``K_r = K F_phi / R`` in units ``F_phi / a``."""
        return self.stiffness / self.radius

    def replace(self, **changes) -> Scene:
        """Return a copy with some fields changed (validated again).

        Parameters
        ----------
        **changes
            New values of fields of :class:`Scene`.  A new ``repulsion_exponent`` without a
            ``repulsion_strength`` takes that exponent's default strength.

        Returns
        -------
        Scene
            The changed copy.
        """
        if "repulsion_exponent" in changes and "repulsion_strength" not in changes:
            changes["repulsion_strength"] = None
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict:
        """Return all fields, with the resolved repulsion strength.

        Returns
        -------
        dict
            Field name -> value (``radius`` in ``a``, ``repulsion_strength`` in ``F_phi a``).
        """
        return dataclasses.asdict(self)


def regular_cluster(scene: Scene) -> np.ndarray:
    """Place the spheres of ``scene`` in the regular cluster.

    Sphere ``i`` sits at ``r_i = R``, ``phi_i = 2 pi i / N``, ``z = 0``.

    Parameters
    ----------
    scene : Scene
        The ring (N spheres on the radius ``R / a``).

    Returns
    -------
    numpy.ndarray
        Positions, shape (N, 3), units ``a``.

    Examples
    --------
    >>> import warp_vortex as wv
    >>> wv.regular_cluster(wv.Scene(2, 10.0, 10.0)).round(12)
    array([[ 10.,   0.,   0.],
           [-10.,   0.,   0.]])
    """
    phi = 2.0 * np.pi * np.arange(scene.n) / scene.n
    return np.stack([scene.radius * np.cos(phi), scene.radius * np.sin(phi), np.zeros_like(phi)], axis=-1)


def min_pair_distance(positions, chunk: int = 4096) -> np.ndarray:
    """Smallest centre distance (units a) between two spheres of each configuration: positions (..., N, D)
    give (...,) (inf for N < 2); evaluated ``chunk`` configurations at a time to bound the memory."""
    p = np.asarray(positions, dtype=np.float64)
    flat = p.reshape(-1, *p.shape[-2:])
    n = flat.shape[1]
    out = np.full(flat.shape[0], np.inf)
    if n >= 2:
        i, j = np.triu_indices(n, 1)
        for lo in range(0, flat.shape[0], chunk):
            block = flat[lo:lo + chunk]
            out[lo:lo + chunk] = np.linalg.norm(block[:, i] - block[:, j], axis=-1).min(axis=-1)
    return out.reshape(p.shape[:-2])


CLUSTER_BLOCK = 1 << 14
"""Clusters that :func:`perturbed_clusters` and the checks of positions treat at a time: their temporaries
do not grow with E."""


def perturbed_clusters(scene: Scene, count: int, amplitude: float,
                       seed: int | np.random.SeedSequence | np.random.Generator | None = 0) -> np.ndarray:
    """Displace ``count`` regular clusters at random, radially and in angle.

    Sphere ``i`` of ensemble ``e`` sits at ``r = R (1 + amplitude * u)`` and
    ``phi = 2 pi i / N + amplitude * (2 pi / N) * v`` with ``u, v`` independent
    and uniform in ``[-1, 1]``: ``amplitude`` is relative to the ring radius
    radially and to the spacing ``2 pi / N`` in angle.  Clusters that start with
    overlapping spheres are kept, with a warning.

    Parameters
    ----------
    scene : Scene
        The ring (N spheres on the radius ``R / a``).
    count : int
        The number ``E >= 1`` of ensembles.
    amplitude : float
        Relative displacement, in ``[0, 1)`` (dimensionless).
    seed : int, numpy.random.SeedSequence, numpy.random.Generator or None, default 0
        Fed to ``numpy.random.default_rng``; None draws fresh entropy.

    Returns
    -------
    numpy.ndarray
        Positions, shape (E, N, 3), units ``a`` (``z = 0``).

    Examples
    --------
    >>> import numpy as np
    >>> import warp_vortex as wv
    >>> scene = wv.Scene(3, 10.0, 10.0)
    >>> x = wv.perturbed_clusters(scene, 2, 0.01, seed=0)
    >>> x.shape
    (2, 3, 3)
    >>> bool(abs(np.hypot(x[..., 0], x[..., 1]) / scene.radius - 1).max() <= 0.01)
    True
    """
    count = positive_integer("count", count, "the number of ensembles must be an integer >= 1")
    amplitude = float(checked("amplitude", amplitude, Real, lambda v: 0.0 <= v < 1.0,
                              "must be a finite number in [0, 1)"))
    if isinstance(seed, bool) or (isinstance(seed, Integral) and seed < 0):
        raise ValueError(f"seed = {seed!r} is invalid: must be an integer >= 0, a numpy SeedSequence or "
                         "Generator, or None for fresh entropy")
    rng = np.random.default_rng(seed)
    n = scene.n
    x = np.empty((count, n, 3))
    # u is drawn whole, then v, as rng.uniform(-1, 1, (count, n)) twice would (uniform is -1 + 2 * random,
    # exact): u waits in the last third of x, which the clusters reach only after its rows are used, so
    # that no temporary of (E, N) is made; the clusters are written CLUSTER_BLOCK at a time
    waiting = x.reshape(-1)[2 * count * n:]
    rng.random(out=waiting)
    overlapping = 0
    for lo in range(0, count, CLUSTER_BLOCK):
        hi = min(count, lo + CLUSTER_BLOCK)
        u = -1.0 + 2.0 * waiting[lo * n:hi * n].reshape(hi - lo, n)
        v = rng.uniform(-1.0, 1.0, size=(hi - lo, n))
        r = scene.radius * (1.0 + amplitude * u)
        phi = 2.0 * np.pi / n * (np.arange(n) + amplitude * v)
        block = x[lo:hi]
        block[..., 0] = r * np.cos(phi)
        block[..., 1] = r * np.sin(phi)
        block[..., 2] = 0.0
        overlapping += int(np.count_nonzero(min_pair_distance(block) < 2.0))
    if overlapping:
        warnings.warn(f"{overlapping} of {count} perturbed clusters start with overlapping spheres (centres < 2a "
                      f"apart; amplitude {amplitude:g} at neighbour distance {scene.neighbour_distance:.4g} a): "
                      "simulate reports them as OVERLAP at tau = 0", stacklevel=2)
    return x
