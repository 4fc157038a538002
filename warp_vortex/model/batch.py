"""Several scenes in one launch: the ensembles of each scene contiguous, their parameters per ensemble.

The kernels compile in N, the mobility model, the precision, whether the repulsion is on and (in the fused
RK4 kernels) the repulsion exponent m; everything else of a scene (R, K, W) is a per-ensemble array on the
device.  A :class:`SceneBatch` is the list of scenes that share the compiled choices, each with its count of
ensembles; a single scene runs as the batch of one scene (the arrays hold one value repeated).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from ..checks import positive_integer
from .scene import Scene

SHARED_FIELDS = ("n", "mobility", "precision", "repulsion_exponent")
"""Scene fields every scene of a batch must share (compiled into the kernels, or the state's shape)."""


def shared_key(scene: Scene) -> tuple:
    """What a scene must share with the others of a batch: :data:`SHARED_FIELDS` and whether the repulsion is
    on (``W > 0``, compiled in)."""
    return (*(getattr(scene, f) for f in SHARED_FIELDS), scene.repulsion_strength > 0.0)


@dataclasses.dataclass(frozen=True)
class SceneBatch:
    """Scenes that run together in one launch, ``counts[i]`` ensembles of ``scenes[i]`` each, contiguous.

    Every scene must share N, the mobility model, the precision and the repulsion exponent m, and have the
    repulsion either on (W > 0) in all or off in all: those are compiled into the kernels.  R, K and W may
    differ; they are per-ensemble arrays on the device.  Each parameter is kept as the attribute of the same
    name (as tuples).

    Parameters
    ----------
    scenes : sequence of Scene
        The scenes, at least one.
    counts : sequence of int or int
        Ensembles of each scene (an int: the same for all), each ``>= 1``.

    Examples
    --------
    Two ring radii in one launch, two ensembles each, split back into one trajectory a scene:

    >>> import numpy as np
    >>> import warp_vortex as wv
    >>> scenes = [wv.Scene(3, 10.0, 10.0), wv.Scene(3, 20.0, 30.0)]
    >>> batch = wv.SceneBatch(scenes, 2)
    >>> batch.ensembles, batch.slices
    (4, (slice(0, 2, None), slice(2, 4, None)))
    >>> x0 = np.concatenate([wv.perturbed_clusters(s, 2, 0.01, seed=0) for s in scenes])
    >>> parts = wv.simulate(batch, x0, 2.0, record_every=20, progress=False).split()
    >>> [p.scene.radius for p in parts], parts[1].positions.shape
    ([10.0, 20.0], (7, 2, 3, 3))
    """

    scenes: tuple[Scene, ...]
    counts: tuple[int, ...]

    def __init__(self, scenes: Sequence[Scene], counts: Sequence[int] | int):
        scenes = tuple(scenes)
        if not scenes or not all(isinstance(s, Scene) for s in scenes):
            raise ValueError("scenes must be a non-empty sequence of Scene")
        if isinstance(counts, (int, np.integer)) and not isinstance(counts, bool):
            counts = (counts,) * len(scenes)
        counts = tuple(positive_integer("counts", c) for c in counts)
        if len(counts) != len(scenes):
            raise ValueError(f"counts has {len(counts)} entries for {len(scenes)} scenes: one count a scene")
        first = scenes[0]
        for i, s in enumerate(scenes[1:], start=1):
            for field in SHARED_FIELDS:
                if getattr(s, field) != getattr(first, field):
                    raise ValueError(f"scene {i} has {field} = {getattr(s, field)!r}, scene 0 has "
                                     f"{getattr(first, field)!r}: the scenes of a batch share "
                                     f"{', '.join(SHARED_FIELDS)}")
            if (s.repulsion_strength > 0.0) != (first.repulsion_strength > 0.0):
                raise ValueError(f"scene {i} has repulsion_strength = {s.repulsion_strength!r}, scene 0 has "
                                 f"{first.repulsion_strength!r}: the repulsion is on (W > 0) in every scene of a "
                                 "batch or off in all")
        object.__setattr__(self, "scenes", scenes)
        object.__setattr__(self, "counts", counts)

    @property
    def template(self) -> Scene:
        """The first scene: its shared fields are every scene's."""
        return self.scenes[0]

    @property
    def ensembles(self) -> int:
        """E, the ensembles of every scene together."""
        return sum(self.counts)

    @property
    def slices(self) -> tuple[slice, ...]:
        """Where each scene's ensembles lie along the ensemble axis."""
        bounds = np.concatenate([[0], np.cumsum(self.counts)]).tolist()
        return tuple(slice(a, b) for a, b in zip(bounds[:-1], bounds[1:]))

    def per_ensemble(self, field: str) -> np.ndarray:
        """Repeat a number of each scene for its ensembles.

        Parameters
        ----------
        field : str
            A scene's number: ``"radius"``, ``"stiffness"``, ``"trap_constant"``, ``"repulsion_strength"``.

        Returns
        -------
        numpy.ndarray
            (E,) float64, ensemble e's value (its scene's), in the batch's order.
        """
        return np.repeat(np.array([float(getattr(s, field)) for s in self.scenes]), self.counts)

    def __repr__(self) -> str:
        return f"SceneBatch({len(self.scenes)} scenes, {self.ensembles} ensembles, template={self.template!r})"


def as_batch(scene: Scene | SceneBatch, ensembles: int) -> SceneBatch:
    """Take a scene or a batch as the batch of a run of ``ensembles`` ensembles.

    Parameters
    ----------
    scene : Scene or SceneBatch
        A Scene (the batch of one, all ``ensembles`` ensembles its) or a batch of that many ensembles.
    ensembles : int
        E, the ensembles of the initial state.

    Returns
    -------
    SceneBatch
        The batch; a ValueError where a batch has another number of ensembles or ``scene`` is neither.
    """
    if isinstance(scene, SceneBatch):
        if scene.ensembles != ensembles:
            raise ValueError(f"the initial state has {ensembles} ensembles; the batch has {scene.ensembles} "
                             f"(counts {list(scene.counts)})")
        return scene
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be a Scene or a SceneBatch, not {type(scene).__name__}")
    return SceneBatch([scene], ensembles)
