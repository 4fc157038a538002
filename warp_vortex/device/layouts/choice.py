"""The one place that picks a kernel layout (``kernel_layout="auto"``), from the recorded measurements.

:func:`choose` turns a requested layout (``"auto"``, ``"arrays"``, ``"registers"``, ``"packed"``,
``"lanes"``) into the :class:`~warp_vortex.device.layouts.KernelLayout` that runs a fixed-step method, and
refuses a layout that cannot run it.  The choices of ``auto`` follow the benchmarks named in
:func:`lanes_preferred` and :func:`cpu_packed_preferred`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ...model.mobility import MODELS
from . import KernelLayout, arrays, lanes, packed, registers

if TYPE_CHECKING:
    import warp as wp

    from ...model.scene import Scene

LAYOUTS = {"arrays": arrays.LAYOUT, "registers": registers.LAYOUT, "packed": packed.LAYOUT, "lanes": lanes.LAYOUT}
"""Every kernel layout by name."""
REQUESTS = ("auto", *LAYOUTS)
"""The values :func:`choose` takes."""


LANES_MIN_N = {"float64": 3, "float32": 8}
"""Smallest N from which :func:`lanes_preferred` takes the lanes for E <= 1e4 (measured faster there)."""


def lanes_preferred(n: int, ensembles: int, precision: str = "float64") -> bool:
    """Tell whether ``kernel_layout="auto"`` picks the lane layout for RK4 on a CUDA device.

    Measured on an H100 (2026-12-14, RPY, the lanes of one-warp blocks exchanging by warp shuffles,
    each pair once; ``benchmarks/records/bench_gpu_h100_auto_2026-12-14.jsonl``, lanes and registers in the
    same run), ensemble-steps/s at E = 1e3 / 1e4:

    * float64 N = 3: lanes 2.93e8 / 2.81e9, registers 2.49e8 / 2.52e9; N = 8: lanes 9.7e7 / 4.5e8,
      registers 2.8e7 / 2.8e8;
    * float32 N = 3: lanes 3.7e8 / 4.3e9, registers 5.5e8 / 4.9e9 (registers ahead); N = 8: lanes
      1.45e8 / 1.02e9, registers 4.6e7 / 4.6e8.

    From E = 1e5 the register kernel is ahead at N <= 8 (``ab_h100_exchange_2026-12-14.jsonl``,
    float64: N = 3 1.06e10 against 5.4e9, N = 8 8.6e8 against 6.6e8).  N = 4..7 follow the smallest
    N measured faster (:data:`LANES_MIN_N`).  Above N = 8 lanes win at every E (H100, 2026-12-13:
    1.2-7.8x the register kernel at N = 16, 4.5-130x the arrays kernel at N = 32, 64).

    Parameters
    ----------
    n : int
        Spheres per ensemble.
    ensembles : int
        Ensembles a launch takes.
    precision : {"float64", "float32"}, default "float64"
        The scene's precision.

    Returns
    -------
    bool
        True where the lanes were measured faster.
    """
    return n > 8 or (n >= LANES_MIN_N[precision] and ensembles <= 10_000)


def cpu_packed_preferred(mobility: str) -> bool:
    """Tell whether ``kernel_layout="auto"`` runs RK4 in the packed kernel on the CPU.

    The packed kernel (:mod:`warp_vortex.device.layouts.packed`, several ensembles a thread in SIMD
    lanes) runs its models (``packed.MODELS``) at every N; the register kernel the others up to N = 16,
    the tableau kernel above.  Measured on one core of an AMD EPYC (AVX2), E = 1024, N = 3..64, the
    kernels in the same run, two runs (``benchmarks/records/bench_cpu1_crossover_2026-12-18.json``,
    ``-18b``, and ``bench_cpu1_crossover_large_2026-12-18.json``, ``-18b``, above N = 16;
    ``benchmarks/cpu.md``).

    Parameters
    ----------
    mobility : str
        The scene's mobility model.

    Returns
    -------
    bool
        True for the models of the packed kernel.
    """
    return mobility in packed.MODELS


# method is a Tableau, not annotated: the engine that defines it is a layer above the device
def choose(scene: Scene, method, n: int, requested: str, dev: wp.context.Device, ensembles: int) -> KernelLayout:
    """Pick the layout that runs the fixed-step tableau ``method`` for ``n`` spheres of ``scene`` on ``dev``.

    Parameters
    ----------
    scene : Scene
        The ring (its mobility model and precision).
    method : Tableau
        A fixed-step use of an explicit tableau; only the layouts in ``method.fused_layouts`` have a fused
        kernel of it, every method runs in ``arrays``.
    n : int
        Spheres per ensemble.
    requested : str
        One of :data:`REQUESTS`.  ``auto`` takes the lanes on CUDA where :func:`lanes_preferred`, the packed
        kernel on the CPU where :func:`cpu_packed_preferred`, else the register kernel for N <= 16 and the
        arrays kernel above.  ``registers`` falls back to ``arrays`` where it has no kernel (N > 16, a
        many-body model, a method without a fused kernel).
    dev : warp.context.Device
        The Warp device.
    ensembles : int
        Ensembles a launch will take (the largest host slice).

    Returns
    -------
    KernelLayout
        The layout; a ValueError where the requested one cannot run the method.

    Examples
    --------
    >>> import warp as wp
    >>> import warp_vortex as wv
    >>> from warp_vortex.device.layouts.choice import choose
    >>> scene, cpu = wv.Scene(3, 10.0, 10.0), wp.get_device("cpu")
    >>> choose(scene, wv.TABLEAUS["rk4"], 3, "auto", cpu, 2).name
    'packed'
    >>> choose(scene, wv.TABLEAUS["euler"], 3, "auto", cpu, 2).name
    'arrays'
    """
    if requested not in REQUESTS:
        raise ValueError(f"kernel_layout = {requested!r} is invalid: allowed are "
                         + ", ".join(repr(k) for k in REQUESTS))
    pairwise = not MODELS[scene.mobility].manybody
    fused = method.fused_layouts
    if requested == "auto" and pairwise:
        if "lanes" in fused and dev.is_cuda and lanes_preferred(n, ensembles, scene.precision):
            requested = "lanes"
        elif "packed" in fused and dev.is_cpu and cpu_packed_preferred(scene.mobility):
            requested = "packed"
    if requested == "packed":
        if "packed" not in fused:
            raise ValueError(f"kernel_layout = 'packed' is invalid for integrator {method.name!r}, mobility "
                             f"{scene.mobility!r} on {dev}: it runs RK4 on the CPU with the mobility models "
                             f"{', '.join(packed.MODELS)}")
        return packed.LAYOUT
    if requested == "lanes":
        if "lanes" not in fused or not pairwise:
            raise ValueError(f"kernel_layout = 'lanes' is invalid for integrator {method.name!r} with mobility "
                             f"{scene.mobility!r}: it runs RK4 with a pairwise model only")
        return lanes.LAYOUT
    if "registers" in fused and n <= registers.MAX_N and requested != "arrays" and pairwise:
        return registers.LAYOUT
    return arrays.LAYOUT
