"""The CPU's reference floating-point rate for the bench's hardware-limit column.

A CUDA card's peak comes from its datasheet (:func:`warp_vortex.bench.harness.peak_gflops`).  A CPU core's
depends on how the code is compiled: Warp's CPU kernels run one ensemble per thread in scalar code,
and a multiply followed by an add stays two instructions (Warp emits them as separate statements,
which the compiler does not contract into fused multiply-adds).  So the reference here is measured:
the fastest rate of a Warp CPU kernel that does nothing but independent multiply-add chains in each
thread (:data:`CHAINS`), built with the flags of the register-resident RK4 kernels
(:func:`warp_vortex.device.runtime.cpu_flags_without_slp_cap`), whose vectoriser packs chains into SIMD
registers: the most that a Warp kernel of that build reached on the core, counted as the bench counts
(a multiply and an add: two operations).  It is not a datasheet peak: it lies below the core's
fused multiply-add peak, which no Warp CPU kernel reaches.
"""

from __future__ import annotations

import concurrent.futures
import functools
import time

import numpy as np
import warp as wp

from ..device import runtime as _warp

CHAINS = (32, 48, 64, 80)
"""Independent multiply-add chains per thread tried; the fastest counts.  How many the compiler packs into
vector registers, and how well, varies with the count and not monotonically (AMD EPYC, AVX2, Warp 1.20.1,
float64, one core: 5.7, 20-28, 26-41 and 13 GFLOP/s for 16, 32, 48 and 64 chains; AMD EPYC Zen 4,
AVX-512, 2026-12-19, one core, 32 / 48 / 56 / 64 / 80 chains: float64 32 / 39-40 / 23 / 20 / 21,
float32 34 / 49-50 / 33 / 37 / 67-75), so one count alone does not find the limit, and the rate is a
lower bound of what such a kernel can reach."""
THREADS_PER_LAUNCH = 4096
OPERATIONS_PER_THREAD = 32768
"""Multiplies and adds of one thread: a launch does 134 Mflop, some 3-30 ms on one core."""


@functools.cache
def multiply_add_kernel(precision: str, chains: int):
    """Kernel ``(out (T,), a, b, iterations)``: thread i runs x_c <- a x_c + b ``iterations`` times on
    ``chains`` values x_c = 1 + i / 4096 + c / 64 and writes their sum to ``out[i]``."""
    scalar = _warp.scalar_type(precision)
    state = wp.types.vector(length=chains, dtype=scalar)

    @wp.kernel(enable_backward=False, module="unique",
               module_options={"cpu_compiler_flags": _warp.cpu_flags_without_slp_cap()})
    def multiply_add_chains(out: wp.array(dtype=scalar), a: scalar, b: scalar, iterations: int):
        i = wp.tid()
        x = state()
        for c in range(wp.static(chains)):
            x[c] = scalar(1.0) + scalar(i) / scalar(4096.0) + scalar(c) / scalar(64.0)
        for _ in range(iterations):
            for c in range(wp.static(chains)):
                x[c] = x[c] * a + b
        total = scalar(0.0)
        for c in range(wp.static(chains)):
            total += x[c]
        out[i] = total

    return multiply_add_chains


def reference_gflops(precision: str, host_threads: int = 1, repeats: int = 3) -> float:
    """GFLOP/s of the fastest of :data:`CHAINS` (median of ``repeats``) for :func:`multiply_add_kernel`
    on ``host_threads`` CPU threads at once, each launching :data:`THREADS_PER_LAUNCH` kernel threads;
    a multiply-add counts 2."""
    dev = _warp.device("cpu")
    scalar = _warp.scalar_type(precision)
    outs = [wp.zeros(THREADS_PER_LAUNCH, dtype=scalar, device=dev) for _ in range(host_threads)]
    a, b = 0.999, 0.001  # the chains converge to b / (1 - a) = 1: no overflow, no subnormals
    best = 0.0
    with concurrent.futures.ThreadPoolExecutor(max_workers=host_threads) as pool:
        for chains in CHAINS:
            kernel = multiply_add_kernel(precision, chains)
            _warp.preload(kernel, dev)
            iterations = OPERATIONS_PER_THREAD // (2 * chains)

            def launch(out, kernel=kernel, iterations=iterations):
                wp.launch(kernel, dim=THREADS_PER_LAUNCH, inputs=[out, a, b, iterations], device=dev)

            list(pool.map(launch, outs))  # warm up
            times = []
            for _ in range(repeats):
                start = time.perf_counter()
                list(pool.map(launch, outs))
                times.append(time.perf_counter() - start)
            flops = 2 * chains * iterations * THREADS_PER_LAUNCH * host_threads
            best = max(best, flops / float(np.median(times)) * 1e-9)
    return best
