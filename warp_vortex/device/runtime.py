"""Warp initialisation, device choice and precision mapping (one place for all)."""

from __future__ import annotations

import os
import re
import sys
import tempfile

import numpy as np
import warp as wp

_SCALARS = {"float32": wp.float32, "float64": wp.float64}
_NUMPY = {"float32": np.float32, "float64": np.float64}
_initialised = False

if not os.environ.get("WARP_VORTEX_VERBOSE"):
    wp.config.quiet = True
    wp.config.log_level = 40  # errors only: no banner, no module-load lines
if os.environ.get("WARP_VORTEX_KERNEL_CACHE"):
    wp.config.kernel_cache_dir = os.environ["WARP_VORTEX_KERNEL_CACHE"]


NO_DRIVER = "Could not find or load the NVIDIA CUDA driver"
"""What Warp's native library prints on a machine without a GPU driver."""
_driver_note = ""


def _init_without_driver_note() -> str:
    """``wp.init()`` with what its native library writes to stderr caught: the note that there is no CUDA
    driver is returned (for an error when a CUDA device is asked for), anything else written on."""
    sys.stderr.flush()
    try:
        saved = os.dup(2)
    except OSError:
        wp.init()
        return ""
    with tempfile.TemporaryFile() as caught:
        os.dup2(caught.fileno(), 2)
        try:
            wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        caught.seek(0)
        lines = caught.read().decode(errors="replace").splitlines()
    others = [line for line in lines if NO_DRIVER not in line]
    if others:
        sys.stderr.write("\n".join(others) + "\n")
    return next((line.strip() for line in lines if NO_DRIVER in line), "")


def init() -> None:
    """Initialise Warp once, quietly unless ``WARP_VORTEX_VERBOSE`` is set.

    On a machine without a CUDA driver, Warp's note about it is held back until a CUDA device is asked for.
    ``WARP_VORTEX_KERNEL_CACHE`` selects the kernel cache directory.
    """
    global _initialised, _driver_note
    if _initialised:
        return
    if os.environ.get("WARP_VORTEX_VERBOSE"):
        wp.init()
    else:
        _driver_note = _init_without_driver_note()
    _initialised = True


def device(name: str | None = None):
    """The Warp device named ``name`` (``None``: ``"cpu"``), with a clear error if absent."""
    init()
    name = "cpu" if name is None else str(name)
    try:
        return wp.get_device(name)
    except (RuntimeError, ValueError) as err:
        available = ", ".join(str(d) for d in wp.get_devices())
        why = f" ({_driver_note})" if name.startswith("cuda") and _driver_note else ""
        raise ValueError(f"device = {name!r} is not available here{why}; available devices: {available}") from err


def preload(kernel, dev, ensembles: int | None = None) -> None:
    """Compile or load ``kernel``'s module on ``dev`` now, before threads launch it: for launches of one
    thread an ensemble over ``ensembles`` (the block size of :func:`ensemble_block_dim`), or with Warp's
    default block size (None)."""
    block = {} if ensembles is None else {"block_dim": ensemble_block_dim(ensembles, dev)}
    wp.load_module(kernel.module, device=dev, **block)


SLP_DEPTH_CAP = re.compile(r"\s*-mllvm[= ]-slp-recursion-max-depth=\d+")
"""Warp's cap on the recursion depth of LLVM's SLP vectoriser in its default CPU flags (4; LLVM's own is 12)."""


def cpu_flags_without_slp_cap() -> str | None:
    """Warp's CPU compiler flags (``wp.config.cpu_compiler_flags``, as set now) less :data:`SLP_DEPTH_CAP`.

    The register-resident RK4 kernels (:mod:`warp_vortex.device.layouts.registers`) compile with these as their module's
    ``cpu_compiler_flags``: with the cap they ran 1.14-1.18x (N = 3) to 1.9-2.4x (N = 7..10) slower on one core
    (float64 RPY, E = 1024, AMD EPYC with AVX2, Warp 1.20.1; ``benchmarks/cpu_compiler_flags.py``).
    CUDA builds ignore them.  None (Warp's LLVM defaults, no cap) stays None: the module inherits it.
    """
    flags = wp.config.cpu_compiler_flags
    return None if flags is None else SLP_DEPTH_CAP.sub("", flags)


def _known(precision: str) -> str:
    if precision not in _SCALARS:
        raise ValueError(f"precision = {precision!r} is unknown; allowed: {', '.join(_SCALARS)}")
    return precision


def scalar_type(precision: str):
    """The Warp scalar type of ``precision`` ("float32" or "float64")."""
    return _SCALARS[_known(precision)]


def numpy_dtype(precision: str):
    """The NumPy dtype of ``precision`` ("float32" or "float64")."""
    return _NUMPY[_known(precision)]


THREAD_BLOCKS = (32, 64, 128, 256)
"""Threads per block of the one-thread-per-ensemble kernels on CUDA (a compiled variant each)."""


def ensemble_block_dim(ensembles: int, dev) -> int:
    """Threads per block for a one-thread-per-ensemble launch of ``ensembles`` threads on ``dev``.

    A small batch in blocks of 256 would sit on a few SMs (E = 1e3: 4 of the
    H100's 132); the largest of :data:`THREAD_BLOCKS` that still gives every
    SM a block spreads it over the whole card.  256 (Warp's default) on the CPU.
    """
    if not dev.is_cuda:
        return THREAD_BLOCKS[-1]
    fits = [b for b in THREAD_BLOCKS if ensembles >= b * dev.sm_count]
    return fits[-1] if fits else THREAD_BLOCKS[0]
