"""The hydrodynamic models a Scene can choose: what each is, what it costs and where it holds.

This is the model as a choice, with no device code: the pair functions and coefficient tables that
evaluate each model on a device are bound to these names in :mod:`warp_vortex.device.physics`.
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class MobilityModel:
    """One hydrodynamic model and what a user should know of it.

    The models are in ``MODELS`` by name; each parameter is kept as the attribute of the same name.

    Parameters
    ----------
    name : str
        The value of ``Scene(mobility=...)``.
    description : str
        One line: what the model is.
    cost : str
        One line: its cost per ensemble.
    validity : str
        One line: where it is accurate.
    has_self : bool, default False
        Whether the model corrects the self blocks ``mu_ii`` by pair terms (exact two-sphere mobility).
    manybody : bool, default False
        Whether the velocities need a solve over all spheres (no pair superposition).
    """

    name: str
    description: str
    cost: str
    validity: str
    has_self: bool = False
    manybody: bool = False


MODELS = {
    "none": MobilityModel(
        "none", "free draining: no hydrodynamic coupling, mu_ij = 0", "O(N) per ensemble",
        "spheres far apart compared to a, or as a baseline"),
    "oseen": MobilityModel(
        "oseen", "Oseen tensor (point forces), first order in a/r", "O(N^2) per ensemble",
        "r_ij >> a; not positive definite at r < 1.5a"),
    "rpy": MobilityModel(
        "rpy", "Rotne-Prager-Yamakawa, to (a/r)^3, regularised overlap form", "O(N^2) per ensemble",
        "r_ij > ~4a for 1 % accuracy; positive definite everywhere; misses lubrication"),
    "twobody": MobilityModel(
        "twobody", "exact two-sphere mobility (Jeffrey & Onishi; lubrication), superposed pairwise",
        "O(N^2) per ensemble, ~250 flops per pair", "exact for N = 2 at every gap; misses many-body "
        "screening in close triplets and chains", has_self=True),
    "stokesian": MobilityModel(
        "stokesian", "Stokesian dynamics: far-field FTS grand mobility inverted, plus exact two-sphere "
        "lubrication, inverted again (torque-free)", "O(N^3) per evaluation (~150 N^3 flops in-plane) "
        "plus (6N)^2 scalars of scratch per ensemble", "within 0.3 % for close triplets and chains, exact for "
        "pairs, SPD down to gaps of 1e-5 a", manybody=True),
}
"""Every model by name, in the order the documentation lists them."""


def mobility_models() -> list[dict]:
    """Every mobility model with a one-line description, its cost and range of validity.

    Returns
    -------
    list of dict
        One dict per model with the keys ``name``, ``description``, ``cost`` and ``validity`` (str).

    Examples
    --------
    >>> import warp_vortex as wv
    >>> [m["name"] for m in wv.mobility_models()]
    ['none', 'oseen', 'rpy', 'twobody', 'stokesian']
    """
    return [
        {"name": m.name, "description": m.description, "cost": m.cost, "validity": m.validity}
        for m in MODELS.values()
    ]
