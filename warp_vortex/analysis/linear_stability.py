"""Linear stability of regular clusters (host layer, fed by the Warp velocity kernel).

Coordinates: ``delta rho_i = r_i / R - 1`` and ``delta phi_i = phi_i - Phi_i(tau)``
with ``Phi_i = 2 pi i / N + (Omega_N / Omega_1) tau``.  The Jacobian ``J``
of ``d/dtau (delta rho_1..N, delta phi_1..N)`` at the regular cluster is
(2N, 2N) in units of ``Omega_1`` (rates per unit tau).  Eigenvalues are
classified as in Reichert & Stark's table: (i) ``lambda = 0`` (uniform angular
shift), (ii) real < 0, (iii) real > 0, (iv) complex with Re < 0, (v) complex
with Re > 0.

Classification tolerance: ``tol = 1e-9 * max|J_kl|``.  An eigenvalue with
``|lambda| <= tol`` is type (i); one with ``|Im lambda| <= tol`` is real, of
type (ii) or (iii) by the sign of its real part; the rest are complex, (iv)
or (v) by the sign of the real part.  The numeric Jacobian is accurate to
~1e-12 relative, three orders below ``tol``; the smallest physical rates met
in the tests (R/a = 1000, K = 100) are ~1e-7 of ``max|J|``, two orders above.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Iterable

import numpy as np
import warp as wp

from ..checks import checked
from ..device import runtime as _warp
from ..device.binding import model_table, scene_kernels
from ..device.evaluate import regular_frequency
from ..display import compact_repr
from ..model.scene import Scene

TYPES = ("i", "ii", "iii", "iv", "v")
STENCIL_STEP = 1.0e-3
"""Step of the numeric Jacobian, in delta rho (relative) and delta phi (radians)."""


def _configurations(scene: Scene, h: float) -> np.ndarray:
    """Positions (8N, N, 2) of the 4-point stencil: coordinate k displaced by -2h, -h, +h, +2h."""
    n = scene.n
    base = np.zeros((2 * n,))
    shifts = np.array([-2.0, -1.0, 1.0, 2.0]) * h
    coords = np.repeat(base[None, :], 8 * n, axis=0)
    for k in range(2 * n):
        coords[4 * k:4 * k + 4, k] += shifts
    rho = 1.0 + coords[:, :n]
    phi = 2.0 * np.pi * np.arange(n) / n + coords[:, n:]
    return np.stack([scene.radius * rho * np.cos(phi), scene.radius * rho * np.sin(phi)], axis=-1)


def _rates(xy: np.ndarray, v: np.ndarray, radius) -> np.ndarray:
    """(d delta rho / dtau, d phi / dtau), (..., 2N), for positions and velocities (..., N, 2).

    With tau = t / R: d rho / dtau = v_r and d phi / dtau = R v_phi / r.
    ``radius`` broadcasts against (..., 1).
    """
    r = np.hypot(xy[..., 0], xy[..., 1])
    v_r = (xy[..., 0] * v[..., 0] + xy[..., 1] * v[..., 1]) / r
    v_phi = (xy[..., 0] * v[..., 1] - xy[..., 1] * v[..., 0]) / r
    return np.concatenate([v_r, radius * v_phi / r], axis=-1)


def jacobians(scenes, h: float = STENCIL_STEP, device=None) -> list[np.ndarray]:
    """Numeric Jacobians (2N, 2N) of the full velocity field of each scene, in units of Omega_1.

    Rows and columns are ``(delta rho_1..N, delta phi_1..N)`` (relative radial and angular
    displacements, as :attr:`Stability.modes`); ``h`` is the stencil step in units of ``a``.

    Fourth-order central differences ``[8 (f(+h) - f(-h)) - (f(+2h) - f(-2h))] / 12h``
    of the Warp velocity kernel (the scene's own mobility model and
    repulsion), always evaluated in float64.  Scenes that share N, model,
    repulsion on/off and exponent are linearised together in one launch,
    with their parameters per ensemble.
    """
    checked("h", h, numbers.Real, lambda v: 0.0 < v <= 0.1,
            f"the stencil step must lie in (0, 0.1] (units a; default {STENCIL_STEP:g})")
    scenes = list(scenes)
    dev = _warp.device(device)
    out: list[np.ndarray | None] = [None] * len(scenes)
    groups: dict[tuple, list[int]] = {}
    for idx, scene in enumerate(scenes):
        key = (scene.n, scene.mobility, scene.repulsion_strength > 0, scene.repulsion_exponent)
        groups.setdefault(key, []).append(idx)
    for (n, _, _, exponent), members in groups.items():
        k = scene_kernels(scenes[members[0]].replace(precision="float64"))
        xy = np.concatenate([_configurations(scenes[i], h) for i in members])
        params = np.repeat([[scenes[i].radius, scenes[i].trap_constant, scenes[i].repulsion_strength]
                            for i in members], 8 * n, axis=0)
        e = xy.shape[0]
        q = wp.array(xy, dtype=k.vec2, device=dev)
        force = wp.empty((e, k.force_columns(n)), dtype=k.vec2, device=dev)
        vel = wp.empty((1, e, n), dtype=k.vec2, device=dev)
        pw = wp.array(params, dtype=k.vec3, device=dev)
        table = model_table(scenes[members[0]].mobility, "float64", str(dev))
        wp.launch(k.velocity_varying, dim=e, inputs=[q, force, vel, pw, exponent, table], device=dev)
        rates = _rates(xy, vel.numpy()[0], params[:, :1])  # (E, 2N)
        for slot, i in enumerate(members):
            f = rates[slot * 8 * n:(slot + 1) * 8 * n].reshape(2 * n, 4, 2 * n)
            jac = (8.0 * (f[:, 2] - f[:, 1]) - (f[:, 3] - f[:, 0])) / (12.0 * h)
            out[i] = jac.T  # row: rate, column: displaced coordinate
    return out


def oseen_jacobian(scene: Scene) -> np.ndarray:
    """The Jacobian (2N, 2N), units Omega_1, of the linearised Oseen equations, derived by hand (no repulsion).

    Each pair term of partner j on sphere i is ``3 / (4 X_ij)`` times a
    function of ``Phi = Phi_ij = 2 pi (j - i) / N`` (c = cos Phi, s = sin Phi,
    X_ij = 2 (R/a) sin(Phi / 2)):

    ===================  =====================================================
    d(rho_i)/d(rho_i)    -K + sum_j s (1 - 3c) / (4 (1 - c))         [sum = 0]
    d(rho_i)/d(rho_j)    (5 - 3c) s / (4 (1 - c)) + K (1 - 3c) / 2
    d(rho_i)/d(phi_i)    -sum_j 3 (1 - c) / 4
    d(rho_i)/d(phi_j)    3 (1 - c) / 4
    d(phi_i)/d(rho_i)    -1 - sum_j 3 (1 + 3c) / 4
    d(phi_i)/d(rho_j)    -[(1 + 3c) / 4 + K 3 s / 2]
    d(phi_i)/d(phi_i)    sum_j (7 - 3c) s / (4 (1 - c))               [sum = 0]
    d(phi_i)/d(phi_j)    -(7 - 3c) s / (4 (1 - c))
    ===================  =====================================================

    This agrees term by term with the paper's printed linearised equations
    (their eq. for d/dtau (delta rho_i, delta phi_i)); the two diagonal sums
    marked [sum = 0] vanish for a regular cluster and are absent there.
    ``docs/derivations/oseen_linearisation.py`` re-derives the terms with sympy.
    """
    n, radius, stiff = scene.n, scene.radius, scene.stiffness
    jac = np.zeros((2 * n, 2 * n))
    jac[:n, :n] = -stiff * np.eye(n)
    jac[n:, :n] = -np.eye(n)
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            phi = 2.0 * np.pi * (j - i) / n
            c, s = np.cos(phi), np.sin(phi)
            k = 0.75 / (2.0 * radius * np.sin(phi / 2.0)) * np.sign(np.sin(phi / 2.0))
            odd_r = s * (1 - 3 * c) / (4 * (1 - c))
            odd_p = (7 - 3 * c) * s / (4 * (1 - c))
            jac[i, i] += k * odd_r
            jac[i, j] += k * ((5 - 3 * c) * s / (4 * (1 - c)) + stiff * (1 - 3 * c) / 2)
            jac[i, n + i] -= k * 3 * (1 - c) / 4
            jac[i, n + j] += k * 3 * (1 - c) / 4
            jac[n + i, i] -= k * 3 * (1 + 3 * c) / 4
            jac[n + i, j] -= k * ((1 + 3 * c) / 4 + stiff * 1.5 * s)
            jac[n + i, n + i] += k * odd_p
            jac[n + i, n + j] -= k * odd_p
    return jac


def n3_first_order(stiffness: float, radius: float) -> np.ndarray:
    """Eigenvalues of the regular 3-sphere cluster (Oseen) to first order in eps = a/R, in Omega_1.

    Derived here (``docs/derivations/n3_eigenvalues.py``) from the
    linearised equations above; the printed forms of the paper differ::

        this package                                       paper (printed)
        l1   = 0                                           0
        l2   = -K (1 - 5 sqrt3/8 eps)                      -K (1 - sqrt3/10 eps)
        l3,4 = -K - [5 sqrt3 K/16 + 27 sqrt3/(32K)         -K - [sqrt3/20 + 27 sqrt3/(32K)
                     -/+ i 13 sqrt3/32] eps                      +/- i 13 sqrt3/32] eps
        l5,6 = [27 sqrt3/(32K) -/+ i 17 sqrt3/32] eps      [27 sqrt3/(2K) +/- i 17 sqrt3/32] eps

    The numeric Jacobian of the Warp velocity field decides for this
    package's forms (the error falls as eps^2; see tests/test_stability.py).
    Returned sorted as (l1, l2, l3, l4, l5, l6).
    """
    for name, value in (("stiffness", stiffness), ("radius", radius)):
        checked(name, value, numbers.Real, lambda v: 0.0 < v < math.inf, f"the expansion needs a finite {name} > 0")
    eps, K, r3 = 1.0 / radius, stiffness, np.sqrt(3.0)
    l2 = -K * (1 - 5 * r3 / 8 * eps)
    re34 = -K - (5 * r3 * K / 16 + 27 * r3 / (32 * K)) * eps
    re56 = 27 * r3 / (32 * K) * eps
    return np.array([0.0, l2, re34 + 13j * r3 / 32 * eps, re34 - 13j * r3 / 32 * eps,
                     re56 + 17j * r3 / 32 * eps, re56 - 17j * r3 / 32 * eps])


@dataclasses.dataclass(frozen=True)
class Stability:
    """Eigen-analysis of a regular cluster.

    What :func:`stability` returns; each parameter is kept as the attribute of the same name.
    Eigenvalues and modes are in the order: by type (i, ii, iii, iv, v), then by decreasing real part,
    then by decreasing imaginary part.

    Parameters
    ----------
    scene : Scene
        The ring whose regular cluster is analysed.
    method : str
        ``"numeric"`` or ``"oseen-analytic"`` (see :func:`stability`).
    jacobian : numpy.ndarray
        (2N, 2N) Jacobian of ``d/dtau (delta rho_1..N, delta phi_1..N)``, units ``Omega_1``.
    eigenvalues : numpy.ndarray
        (2N,) complex, units ``Omega_1``.
    modes : numpy.ndarray
        (2N, 2N) complex, unit-norm eigenvectors as columns in ``(delta rho_1..N, delta phi_1..N)``
        (relative radial displacement and radians), phase-fixed so that the largest component is real
        and positive.
    types : numpy.ndarray
        (2N,) strings ``"i"`` .. ``"v"`` (the module docstring's classification).
    tolerance : float
        The classification tolerance, ``1e-9 max|J_kl|`` (units ``Omega_1``).

    Examples
    --------
    >>> import warp_vortex as wv
    >>> st = wv.stability(wv.Scene(3, 10.0, 10.0))
    >>> st.eigenvalues.shape, st.modes.shape
    ((6,), (6, 6))
    >>> st.types.tolist()
    ['i', 'ii', 'iv', 'iv', 'v', 'v']
    >>> st.counts
    {'i': 1, 'ii': 1, 'iii': 0, 'iv': 2, 'v': 2}
    """

    __repr__ = compact_repr

    scene: Scene
    method: str
    jacobian: np.ndarray
    eigenvalues: np.ndarray
    modes: np.ndarray
    types: np.ndarray
    tolerance: float

    @property
    def counts(self) -> dict[str, int]:
        """Number of eigenvalues of each type, "i".."v"."""
        return {t: int(np.sum(self.types == t)) for t in TYPES}


def classify(eigenvalues: np.ndarray, tolerance: float) -> np.ndarray:
    """Types "i".."v", shape (M,), of eigenvalues (M,) in Omega_1 with the absolute ``tolerance`` (Omega_1,
    finite, >= 0; see module docstring)."""
    checked("tolerance", tolerance, numbers.Real, lambda v: 0.0 <= v < math.inf,
            "must be a finite number >= 0 (Omega_1)")
    lam = np.asarray(eigenvalues)
    real = np.abs(lam.imag) <= tolerance
    types = np.where(lam.real < 0, np.where(real, "ii", "iv"), np.where(real, "iii", "v"))
    return np.where(np.abs(lam) <= tolerance, "i", types).astype("<U3")


class FreeRadiusWarning(UserWarning):
    """K = 0: the ring radius is free, the zero eigenvalue is a Jordan block and rounding splits it."""


def analyse(scene: Scene, jacobian: np.ndarray, method: str) -> Stability:
    """Eigenvalues, sorted modes and classification of one Jacobian (2N, 2N), units Omega_1."""
    if scene.stiffness == 0.0:
        import warnings

        warnings.warn(f"{scene}: with K = 0 the ring radius is free; the zero eigenvalue is then a Jordan block "
                      "(the phase drifts with the radius), which rounding splits into a pair ~1e-7 apart: "
                      "its two modes are not classified reliably", FreeRadiusWarning, stacklevel=3)
    tol = 1e-9 * np.abs(jacobian).max()
    lam, vec = np.linalg.eig(jacobian)
    types = classify(lam, tol)
    order = np.lexsort((-lam.imag, -lam.real, [TYPES.index(t) for t in types]))
    lam, vec, types = lam[order], vec[:, order], types[order]
    big = np.argmax(np.abs(vec), axis=0)
    vec = vec * np.exp(-1j * np.angle(vec[big, np.arange(vec.shape[1])]))[None, :]
    vec /= np.linalg.norm(vec, axis=0)[None, :]
    return Stability(scene, method, jacobian, lam, vec, types, tol)


METHODS = ("numeric", "oseen-analytic")


def stability(scene: Scene, method: str = "numeric", device: str | None = None) -> Stability:
    """Analyse the linear stability of the regular cluster of ``scene``.

    Parameters
    ----------
    scene : Scene
        The ring.
    method : {"numeric", "oseen-analytic"}, default "numeric"
        ``"numeric"``: Jacobian of the scene's own velocity field
        (:func:`jacobians`, float64 whatever the scene's precision); ``"oseen-analytic"``:
        :func:`oseen_jacobian` (Oseen, no repulsion, whatever the scene's model).
    device : str or None, default None
        Warp device name of the numeric Jacobian (None: ``"cpu"``).

    Returns
    -------
    Stability
        Eigenvalues (2N,) in ``Omega_1``, modes (2N, 2N) over ``(delta rho, delta phi)`` and their types.

    Examples
    --------
    Three spheres in a stiff trap: two oscillatory modes grow (type v), so the regular cluster is
    unstable:

    >>> import warp_vortex as wv
    >>> st = wv.stability(wv.Scene(3, 10.0, 10.0))
    >>> st.counts["v"], bool(st.eigenvalues[st.types == "v"].real.max() > 0)
    (2, True)
    >>> wv.stability(wv.Scene(3, 10.0, 10.0, mobility="oseen"), method="oseen-analytic").counts
    {'i': 1, 'ii': 1, 'iii': 0, 'iv': 2, 'v': 2}
    """
    return stability_many([scene], method, device)[0]


def stability_many(scenes: Iterable[Scene], method: str = "numeric", device: str | None = None) -> list[Stability]:
    """Analyse the regular clusters of many scenes, the numeric Jacobians batched into few launches.

    Parameters
    ----------
    scenes : iterable of Scene
        The rings, of any N, models and parameters.
    method : {"numeric", "oseen-analytic"}, default "numeric"
        As in :func:`stability`.
    device : str or None, default None
        Warp device name of the numeric Jacobians (None: ``"cpu"``).

    Returns
    -------
    list of Stability
        One per scene, in order; the same as :func:`stability` of each.

    Examples
    --------
    >>> import warp_vortex as wv
    >>> scenes = [wv.Scene(3, 10.0, k) for k in (1.0, 10.0, 100.0)]
    >>> [st.counts["v"] for st in wv.stability_many(scenes)]
    [2, 2, 2]
    """
    if method not in METHODS:
        raise ValueError(f"method = {method!r} is unknown; allowed: {', '.join(METHODS)}")
    scenes = list(scenes)
    jacs = jacobians(scenes, device=device) if method == "numeric" else [oseen_jacobian(s) for s in scenes]
    return [analyse(s, j, method) for s, j in zip(scenes, jacs)]


def mode_perturbation(scene: Scene, mode_index: int, amplitude: float, phase: float = 0.0,
                      method: str = "numeric") -> np.ndarray:
    """Displace the regular cluster along one eigenmode.

    The displacement is ``Re(exp(i phase) v)`` for the mode ``v`` of
    ``stability(scene).modes[:, mode_index]``, scaled so that
    ``max_i(|delta rho_i|, |delta phi_i| / (2 pi / N)) = amplitude``.  A phase that leaves no real part
    (``pi / 2`` for a real mode) is refused.

    Parameters
    ----------
    scene : Scene
        The ring.
    mode_index : int
        The column of :attr:`Stability.modes`, in ``[0, 2N)``.
    amplitude : float
        Relative radial and angular displacement, in ``[0, 1)`` (dimensionless).
    phase : float, default 0.0
        Phase of the complex mode, radians.
    method : {"numeric", "oseen-analytic"}, default "numeric"
        As in :func:`stability`.

    Returns
    -------
    numpy.ndarray
        (N, 3) positions in units of ``a`` (``z = 0``).

    Examples
    --------
    >>> import numpy as np
    >>> import warp_vortex as wv
    >>> scene = wv.Scene(3, 10.0, 10.0)
    >>> x = wv.mode_perturbation(scene, 4, 0.01)
    >>> x.shape
    (3, 3)
    >>> x0 = np.stack([x, wv.mode_perturbation(scene, 4, 0.01, phase=np.pi / 2)])
    >>> wv.simulate(scene, x0, 10.0, dt=0.05, record_every=20).positions.shape
    (11, 2, 3, 3)
    """
    checked("mode_index", mode_index, numbers.Integral, lambda v: 0 <= v < 2 * scene.n,
            f"must be an integer in [0, {2 * scene.n})")
    checked("amplitude", amplitude, numbers.Real, lambda v: 0.0 <= v < 1.0,
            "the relative displacement must lie in [0, 1)")
    checked("phase", phase, numbers.Real, math.isfinite, "must be a finite angle in radians")
    st = stability(scene, method)
    v = st.modes[:, mode_index]
    d = np.real(np.exp(1j * phase) * v)
    if np.max(np.abs(d)) <= 1e-8 * np.max(np.abs(v)):
        raise ValueError(f"phase = {phase!r} leaves no real part of mode {mode_index} (eigenvalue "
                         f"{st.eigenvalues[mode_index]:.4g}): its displacement would be rounding noise; for a "
                         f"real mode use phase 0 or pi")
    n = scene.n
    scale = np.max(np.abs(np.concatenate([d[:n], d[n:] / (2 * np.pi / n)])))
    d = d * (amplitude / scale)
    rho = scene.radius * (1.0 + d[:n])
    phi = 2.0 * np.pi * np.arange(n) / n + d[n:]
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), np.zeros(n)], axis=-1)


def co_rotating_coordinates(scene: Scene, t: np.ndarray, positions: np.ndarray, omega_n: float | None = None):
    """(delta rho, delta phi) of positions (T, ..., N, 3) (units a) at reduced times t (T,), each (T, ..., N):
    ``r / R - 1`` (dimensionless) and the angle (radians, in (-pi, pi]) from the regular cluster rotating at
    ``omega_n`` (Omega_N / Omega_1; default :func:`regular_frequency`)."""
    t, positions = np.asarray(t, dtype=np.float64), np.asarray(positions, dtype=np.float64)
    if positions.ndim < 3 or positions.shape[-2:] != (scene.n, 3) or t.shape != positions.shape[:1]:
        raise ValueError(f"t has shape {t.shape} and positions {positions.shape}; expected (T,) and "
                         f"(T, ..., {scene.n}, 3) for the N = {scene.n} spheres of the scene")
    omega_n = regular_frequency(scene) if omega_n is None else omega_n
    r = np.hypot(positions[..., 0], positions[..., 1])
    phi = np.arctan2(positions[..., 1], positions[..., 0])
    ref = 2.0 * np.pi * np.arange(scene.n) / scene.n + omega_n * np.reshape(t, (-1,) + (1,) * (phi.ndim - 1))
    return r / scene.radius - 1.0, np.angle(np.exp(1j * (phi - ref)))
