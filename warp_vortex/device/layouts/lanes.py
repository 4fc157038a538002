"""Lane-parallel RK4: one thread per sphere, the threads of an ensemble exchanging by warp shuffles or shared memory.

The register kernel of :mod:`warp_vortex.device.layouts.registers` gives each ensemble one
thread; a batch of E = 1e3 ensembles is then only 1e3 threads, far too few to
fill a GPU, and its unrolled O(N^2) pair loops stop at N = 16.  This module
compiles, per (precision, model, repulsion, N), a fused RK4 kernel in which
the N threads ("lanes") of one ensemble integrate it together: lane i owns
sphere i, keeps its position and its running RK4 stage sum in registers,
and reads the other spheres' positions and forces from shared memory.  Same
physics, same status semantics, same result to rounding as
:func:`warp_vortex.device.layouts.registers.register_rk4` and the general tableau kernel (1e-12
in the float64 tests: lane i sums over the other spheres in the cyclic order
i+1, ..., N-1, 0, ..., i-1, which needs no divergent ``j != i`` test).

Layout
------
Launched with ``wp.launch_tiled(kernel, dim=[blocks], block_dim=BLOCK)``
(:func:`launch_lanes`).  One block of ``BLOCK`` threads holds
``G = BLOCK // N`` whole ensembles; lane ``l`` of block ``b`` is sphere
``i = l % N`` of ensemble ``e = b G + l // N``.  ``BLOCK`` is the smallest of
32, 64, ..., 1024 that wastes at most 1/8 of its lanes on the remainder
``BLOCK - G N`` (else the least wasteful), e.g. N = 3 -> 32 (G = 10),
N = 8 -> 32 (G = 4), N = 17 -> 128 (G = 7), N = 64 -> 64 (G = 1).  Lanes past
``G N`` and the lanes of the ensembles past E in the last block are *masked*:
they load and store nothing and compute nothing, but they run the same block-
uniform loops as every other lane and take part in every barrier.  Global
memory is coalesced: consecutive lanes touch consecutive ``vec2`` of the
(E, N) state and of each recorded frame.

Threads per ensemble: N (one per sphere), or N K for a split (below).  Two exchange schemes:

* One-warp blocks (``BLOCK`` = 32: N <= 8, N = 10, 16, 32; :data:`WARP`):
  each pair is evaluated once.  Lane i takes the pairs (i, i + o) for the
  offsets o = 1..N/2 (of even N's offset N/2 only the lower half, so no pair
  twice), reads its partner's stage position (and, in the mobility pass,
  force) by a warp shuffle and hands the partner its share of the pair (the
  opposite repulsion, the partner's mobility velocity) by another
  (:func:`exchange`: CUDA ``__shfl_sync``; on the CPU a buffer between two
  fiber barriers).  A stage has no shared memory and no barrier, so the
  compiler interleaves the offsets freely.  Measured on an H100 against the
  shared-memory scheme below (2026-12-14, same run, E = 1e5): float64 N = 3
  3.9e9 -> 5.4e9, N = 8 4.7e8 -> 6.6e8, N = 16 1.20e8 -> 1.37e8, N = 32
  1.83e7 -> 2.60e7; float32 N = 32 3.6e7 -> 6.5e7 ensemble-steps/s.
* Larger blocks (ensembles that may straddle warps, N = 9 and N > 10 except
  16 and 32): per-lane work per velocity evaluation is O(N), the N - 1 pair
  repulsions and N - 1 mobility blocks of its own sphere, read from shared
  memory.  Each pair is then evaluated twice, once by each of its lanes:
  twice the pair flops, in exchange for no atomics and no cross-lane
  reductions.  (Evaluating each pair once there as well, with the partner's
  share passed through shared memory, needs a block barrier per offset; it
  was 1.6-1.8x slower at N = 16, branch ``paired-lanes``.)

Small batches: a sphere split over K lanes.  With E N lanes far below what
the card holds (E = 1 .. 1e3), each lane's O(N) partner loop is the latency
of a stage.  ``lanes_rk4(..., split=K)`` (K a power of two up to a warp)
gives every sphere K adjacent lanes of one warp: lane k of sphere i takes the
partners at offsets 1 + k, 1 + k + K, ... (each pair evaluated by both of its
spheres, from the shared tiles) and the K partial forces, velocities and
nearest distances are combined by a warp-shuffle butterfly
(:func:`exchange`), so every lane of the sphere holds the full sum; the tiles
then hold one slot a sphere.  :func:`split_for` picks K from E, N and the
SM count.  Measured on an H100 (2026-12-14, float64 RPY,
``benchmarks/records/split_h100_2026-12-14.jsonl``), ensemble-steps/s at E = 1, K = 1
-> chosen K: N = 8 9.5e4 -> 2.3e5 (K = 8), N = 16 5.0e4 -> 1.9e5 (16), N =
32 2.8e4 -> 9.3e4 (8), N = 64 9.3e3 -> 3.0e4 (4); at E = 1e3 N = 8 1.0e8 ->
1.8e8 (8), N = 16 unchanged (4), while N = 32 (K = 2: 2.5e7 -> 1.6e7) and N
= 64 (K = 4: 6.8e6 -> 3.8e6) lose, and N = 3 loses at K = 2 (2.9e5 -> 2.5e5
at E = 1), so those keep K = 1, as do the unmeasured N = 4..7.

Code size is kept down (it matters for the instruction cache and the compile
time): the four RK4 stages run in one rolled loop, and in the shared-memory
scheme for ``twobody`` (:data:`ROLLED_MODELS`) the loop over the other
spheres is rolled too; otherwise the pair loops are unrolled (static N, up to
Warp's ``max_unroll``).

Shared memory per block: three ``BLOCK``-long tiles, ``P`` (``vec2``: the
stage positions), ``PF`` (``vec4``: positions and forces of the stage) and
``C`` (``vec2``: each lane's nearest-neighbour distance and non-finite flag
for the step check): 8 scalars per lane, i.e. ``64 BLOCK`` bytes in float64
(16 KiB at BLOCK = 256) and ``32 BLOCK`` in float32; the exchange scheme
keeps only ``P`` and ``C`` (``PF`` shrinks to one element), 1 KiB at BLOCK = 32
in float64, and a split holds one slot a sphere (G N + 1, the last for the
masked lanes) instead of one a lane (:attr:`LaneKernel.shared_bytes`), as Warp's dynamic shared memory; the
sm_90 cubin (built ahead of time with NVRTC) also has 1152 bytes of static
shared scratch (tile reductions and extracts).  Far below the 228 KiB of an
H100 SM: occupancy is bound by registers and threads, not shared memory.
In the shared-memory scheme one RK4 step takes ten block barriers: per stage,
lane i publishes its stage position in ``P`` (barrier), computes its force
from ``P``, publishes position and force in ``PF`` (barrier) and computes its
velocity from ``PF``; in both schemes the step check publishes the trial positions in ``P`` and the lane
results in ``C``.  Each shared tile is written only after a barrier that
every reader of its previous contents has passed, so no extra barriers are
needed; that is why positions are published twice per stage (``P`` for the
forces, ``PF`` for the velocities) rather than one tile being reused.

Per-ensemble device memory: the state ``q_io`` (N ``vec2``), the recorded
frames (frames x N ``vec2``) and ``status``, ``fail_time``, ``min_distance``;
no scratch arrays (the tableau kernel needs 6 N ``vec2`` of stage scratch).

The check after each step is exact: lane i takes ``min_j |q_i - q_j|`` and
its own finiteness, and every lane of the ensemble reduces the N published
values, so all lanes reach the same decision (non-finite first, then a centre
distance below 2 a).  A failing step is not taken, ``fail_time[e] =
start_time + (step index) dt`` and the ensemble freezes; its lanes go on
through the barriers without computing.  A block whose ensembles are all
frozen when a frame starts skips that frame's steps (one block reduction per
frame).

CPU: Warp runs tiles on the CPU with a block width of 1 unless
``wp.config.enable_cpu_blocks`` is set, in which case the lanes of a block
run as cooperative fibers.  :func:`launch_lanes` and :func:`preload_lanes`
switch it on around their own calls (ref-counted, thread-safe) so the CPU
runs the same cooperative code as the GPU; it is slow there (a fiber switch
per lane per barrier, two barriers per exchange: 26x below the register
kernel at N = 3 and 8, E = 1024, float64, 2026-12-14, ``warp-vortex bench
--n 3,8 --threads 1 --layout registers,lanes --no-numpy``) and meant for
tests, not production.  CPU launches from several host threads are
serialised by a lock: Warp keeps the CPU tile arena behind a process-wide
static pointer (concurrent launches abort with "tile shared-memory allocation
exceeds the 256 KiB arena"), so splitting ensembles over host threads gains
nothing here.
"""

import contextlib
import dataclasses
import functools
import threading

import warp as wp

from ...model.mobility import MODELS
from .. import physics
from ..kernels import STATUS_NONFINITE, STATUS_OK, STATUS_OVERLAP, kernels
from . import KernelLayout, rk4_stages

WARP = 32
"""Threads of a CUDA warp: one-warp blocks (N <= 10, N = 16, 32) exchange by warp shuffles, each pair once."""
MAX_BLOCK = 1024
"""Most threads a CUDA block can have (the CPU exchange buffer holds one value a lane of the largest block)."""
_EXCHANGE = """{T} out;
#if defined(__CUDA_ARCH__)
for (int k = 0; k < {L}; ++k)
    out.c[k] = __shfl_sync(0xffffffffu, v.c[k], src);
#else
static {S} exchange_buffer[{W} * {L}];  // CPU: the lanes of a block are fibers of one thread, one block at a time
::wp_cpu_tile_sync();
for (int k = 0; k < {L}; ++k)
    exchange_buffer[lane * {L} + k] = v.c[k];
::wp_cpu_tile_sync();
for (int k = 0; k < {L}; ++k)
    out.c[k] = exchange_buffer[src * {L} + k];
#endif
return out;
"""


@wp.func_native(_EXCHANGE.format(T="wp::vec_t<2, wp::float64>", S="wp::float64", L=2, W=MAX_BLOCK))
def exchange(v: wp.vec2d, src: int, lane: int) -> wp.vec2d:
    """``v`` of lane ``src`` of the caller's warp, for block lane ``lane``; every lane of the block must call
    it (CUDA ``__shfl_sync`` per component, ``src`` taken modulo 32; on the CPU a buffer between two fiber
    barriers, ``src`` a block lane)."""
    ...


@wp.func_native(_EXCHANGE.format(T="wp::vec_t<4, wp::float64>", S="wp::float64", L=4, W=MAX_BLOCK))
def exchange(v: wp.vec4d, src: int, lane: int) -> wp.vec4d:  # noqa: F811 (overloads)
    ...


@wp.func_native(_EXCHANGE.format(T="wp::vec_t<2, wp::float32>", S="wp::float32", L=2, W=MAX_BLOCK))
def exchange(v: wp.vec2f, src: int, lane: int) -> wp.vec2f:  # noqa: F811
    ...


@wp.func_native(_EXCHANGE.format(T="wp::vec_t<4, wp::float32>", S="wp::float32", L=4, W=MAX_BLOCK))
def exchange(v: wp.vec4f, src: int, lane: int) -> wp.vec4f:  # noqa: F811
    ...


BLOCK_SIZES = (32, 64, 128, 256, 512, MAX_BLOCK)
"""Candidate threads per block (whole warps)."""
MAX_WASTE = 0.125
"""Largest fraction of masked lanes (``BLOCK - G N``) accepted before trying a larger block."""
MAX_N = BLOCK_SIZES[-1]
"""Largest N: one ensemble must fit one block."""
ROLLED_MODELS = ("twobody",)
"""Models whose pair function is long (~250 flops and a table walk): their mobility loop over the other
spheres is kept rolled, so the kernel holds one copy of it instead of N (oseen and rpy are unrolled)."""


def block_geometry(n: int) -> tuple[int, int]:
    """(BLOCK, G): threads per block and whole ensembles per block for N = ``n`` spheres."""
    if not 1 <= n <= MAX_N:
        raise ValueError(f"n = {n!r} is invalid for the lane kernel: must be 1 <= n <= {MAX_N}")
    fits = [b for b in BLOCK_SIZES if b >= n]
    for b in fits:
        if (b - (b // n) * n) / b <= MAX_WASTE:
            return b, b // n
    b = min(fits, key=lambda b: ((b - (b // n) * n) / b, b))
    return b, b // n


@dataclasses.dataclass(frozen=True)
class LaneKernel:
    """A compiled lane-parallel RK4 kernel and its launch geometry."""

    kernel: object
    """The ``wp.Kernel``; launch with :func:`launch_lanes` (or ``wp.launch_tiled(..., block_dim=block_dim)``)."""
    precision: str
    model: str
    repulsion: bool
    n: int
    split: int
    """Lanes per sphere."""
    block_dim: int
    """Threads per block (BLOCK)."""
    ensembles_per_block: int
    """Whole ensembles per block, G = BLOCK // N."""
    shared_bytes: int
    """Dynamic shared memory of the three exchange tiles per block, bytes (Warp adds ~1 KiB static scratch)."""

    @property
    def threads_per_ensemble(self) -> int:
        return self.n * self.split

    def blocks(self, ensembles: int) -> int:
        """Blocks to launch for ``ensembles`` ensembles (the last one may be partly masked)."""
        return -(-ensembles // self.ensembles_per_block)


_cpu_blocks_lock = threading.Lock()
_cpu_launch_lock = threading.Lock()
_cpu_blocks_users = 0
_cpu_blocks_saved = False


@contextlib.contextmanager
def cpu_blocks(dev):
    """Enable ``wp.config.enable_cpu_blocks`` while inside (CPU devices only; nested and threaded use is safe)."""
    global _cpu_blocks_users, _cpu_blocks_saved
    if not dev.is_cpu:
        yield
        return
    with _cpu_blocks_lock:
        if _cpu_blocks_users == 0:
            _cpu_blocks_saved = wp.config.enable_cpu_blocks
            wp.config.enable_cpu_blocks = True
        _cpu_blocks_users += 1
    try:
        yield
    finally:
        with _cpu_blocks_lock:
            _cpu_blocks_users -= 1
            if _cpu_blocks_users == 0:
                wp.config.enable_cpu_blocks = _cpu_blocks_saved


MAX_SPLIT = WARP
"""Most lanes per sphere: the lanes of one sphere sum their shares by warp shuffles, so they share a warp."""
FREE_REGISTER_BLOCK = 256
"""Largest block that runs whatever registers a kernel takes (65536 a sm_90 SM, at most 255 a thread); larger
blocks are compiled with ``__launch_bounds__`` so that they can launch at all (spilling if they must), and
:func:`split_for` does not go past it."""


def check_split(n: int, split: int) -> None:
    """Refuse a lane split that is not a power of two in 1..MAX_SPLIT or gives an ensemble over MAX_N lanes."""
    if not (isinstance(split, int) and 1 <= split <= MAX_SPLIT and split & (split - 1) == 0):
        raise ValueError(f"split = {split!r} is invalid: lanes per sphere must be a power of two in 1..{MAX_SPLIT}")
    if n * split > MAX_N:
        raise ValueError(f"split = {split} is invalid for n = {n}: an ensemble takes n * split = {n * split} lanes, "
                         f"at most {MAX_N}")


SPLIT_LANES_PER_SM = 512
"""Lanes per SM up to which :func:`split_for` splits a batch's spheres (16 warps; H100, 2026-12-14)."""
MIN_SPLIT = 4
"""Smallest split taken: K = 2 did not pay for the pairs it evaluates twice (H100, 2026-12-14)."""
SPLIT_MIN_N = 8
"""Smallest N that is split: the smallest measured to gain (N = 3 lost; N = 4..7 are not measured)."""


def split_cap(n: int) -> int:
    """Most lanes a sphere of N = ``n`` can use: a power of two, at most :data:`MAX_SPLIT`, with
    N K <= :data:`FREE_REGISTER_BLOCK` and no more than the N - 1 partners need."""
    partners = n - 1
    cap = min(MAX_SPLIT, max(1, FREE_REGISTER_BLOCK // n), 1 if partners <= 1 else 1 << (partners - 1).bit_length())
    return 1 << (cap.bit_length() - 1)


def split_for(n: int, ensembles: int, sm_count: int) -> int:
    """Lanes per sphere for ``ensembles`` ensembles of N = ``n`` on a card of ``sm_count`` SMs.

    The largest power of two K up to :func:`split_cap` with E N K <= ``sm_count`` x :data:`SPLIT_LANES_PER_SM`,
    or 1 if that K is below :data:`MIN_SPLIT` or N below :data:`SPLIT_MIN_N`: a batch too small to fill the
    card spreads each sphere's partners over K lanes instead of leaving the SMs idle; a fuller card keeps
    K = 1 (one-warp blocks then evaluate each pair once).  Tested against the measured record (module
    docstring).
    """
    if n < SPLIT_MIN_N:
        return 1
    cap = split_cap(n)
    k = 1
    while 2 * k <= cap and ensembles * n * 2 * k <= sm_count * SPLIT_LANES_PER_SM:
        k *= 2
    return k if k >= MIN_SPLIT else 1


@functools.cache
def lanes_rk4(precision: str, model: str, repulsion: bool, n: int, split: int = 1) -> LaneKernel:
    """The lane-parallel fused RK4 kernel for static N = ``n``, ``split`` lanes per sphere.

    Kernel arguments: ``(q_io, dtau, steps_per_frame, start_tau, frames,
    status, fail_time, min_distance, scene, table)``, as
    :func:`warp_vortex.device.layouts.registers.register_rk4`.  ``split`` > 1 (a power of two):
    each sphere's ``split`` lanes take every ``split``-th of its partners
    and sum their shares by warp shuffles (:func:`split_for`).
    """
    check_split(n, split)
    block, per_block = block_geometry(n * split)
    base_ns = kernels(precision, model, repulsion)
    scalar, vec2, SceneArguments = base_ns.scalar, base_ns.vec2, base_ns.SceneArguments
    physical_time = base_ns.physical_time
    vec4 = wp.types.vector(length=4, dtype=scalar)
    pair_repulsion, pair_mobility, hydro = base_ns.pair_repulsion, base_ns.pair_mobility, base_ns.hydro
    self_terms = MODELS[model].has_self
    N = n
    G = per_block
    roll_pairs = model in ROLLED_MODELS
    BLOCK = block
    H = n // 2  # offsets 1..H: each pair of spheres once
    K = split
    SPAN = (n - 2) // K + 1 if n > 1 else 0  # partners per lane: offsets 1 + k, 1 + k + K, ... below N
    exchanged = block == WARP and n > 1 and K == 1
    SLOTS = BLOCK if K == 1 else G * N + 1  # one tile slot a sphere (split: masked lanes share the last)
    PF_SIZE = 1 if exchanged else SLOTS  # the exchange scheme reads no forces from shared memory
    pair_velocities = base_ns.pair_velocities

    @wp.func
    def other(first: int, i: int, offset: int):
        """Lane of sphere (i + offset) mod N of the ensemble starting at lane ``first``, 0 < offset < N:
        the other spheres in a fixed cyclic order, with no test for j == i (no divergent branch)."""
        j = i + offset
        if j >= wp.static(N):
            j = j - wp.static(N)
        return first + j

    @wp.func
    def sphere_sum(v: vec2, lane: int):
        """Sum of ``v`` over the K lanes of this lane's sphere (xor butterfly); every lane must call it."""
        for b in range(wp.static(K.bit_length() - 1)):
            v = v + exchange(v, lane ^ (1 << b), lane)
        return v

    @wp.func
    def sphere_nearest(nearest2: scalar, lane: int):
        """Least of ``nearest2`` over the K lanes of this lane's sphere; every lane must call it."""
        for b in range(wp.static(K.bit_length() - 1)):
            nearest2 = wp.min(nearest2, exchange(vec2(nearest2, scalar(0.0)), lane ^ (1 << b), lane)[0])
        return nearest2

    @wp.func
    def pair_velocity(x: vec2, f: vec2, other: vec4, table: wp.array(dtype=scalar)):
        """Velocity of sphere i (at x, force f) from sphere j (position and force packed in ``other``)."""
        d = x - vec2(other[0], other[1])
        fj = vec2(other[2], other[3])
        r, inv_r = physics.separation(d)
        u = inv_r * d
        A, B, As, Bs = pair_mobility(r, inv_r, table)
        vi = A * fj + (B * wp.dot(u, fj)) * u
        if wp.static(self_terms):
            vi = vi + As * f + (Bs * wp.dot(u, f)) * u
        return vi

    @wp.func
    def stage_velocity(
        x: vec2,
        lane: int,
        slot: int,
        first: int,
        i: int,
        k: int,
        active: bool,
        P: wp.tile[vec2, SLOTS],
        PF: wp.tile[vec4, SLOTS],
        ring_radius: scalar,
        trap_constant: scalar,
        strength: scalar,
        exponent: int,
        table: wp.array(dtype=scalar),
    ):
        """Velocity of sphere i at stage positions x (of every lane); every lane of the block must call it.
        Lane k of the sphere's K takes the partners at offsets 1 + k, 1 + k + K, ..."""
        P[slot] = x  # publish the stage position; barrier (the K lanes of a sphere write the same value)
        f = vec2(scalar(0.0), scalar(0.0))
        if wp.static(K == 1):
            if active:
                f = physics.trap_force(x, ring_radius, trap_constant)
                if wp.static(repulsion):
                    for o in range(1, wp.static(N)):
                        f = f + pair_repulsion(x - P[other(first, i, o)], strength, exponent)
        else:
            if wp.static(repulsion):
                if active:
                    for t in range(wp.static(SPAN)):
                        o = 1 + k + t * wp.static(K)
                        if o < wp.static(N):
                            f = f + pair_repulsion(x - P[other(first, i, o)], strength, exponent)
                f = sphere_sum(f, lane)
            if active:
                f = f + physics.trap_force(x, ring_radius, trap_constant)
        PF[slot] = vec4(x[0], x[1], f[0], f[1])  # publish position and force; barrier
        pairs_rolled = int(N)  # a run-time bound: Warp keeps the loop rolled
        v = f
        if wp.static(hydro):
            if wp.static(K == 1):
                if active:
                    if wp.static(roll_pairs):
                        for o in range(1, pairs_rolled):
                            v = v + pair_velocity(x, f, PF[other(first, i, o)], table)
                    else:
                        for o in range(1, wp.static(N)):
                            v = v + pair_velocity(x, f, PF[other(first, i, o)], table)
            else:
                share = vec2(scalar(0.0), scalar(0.0))
                if active:
                    for t in range(wp.static(SPAN)):
                        o = 1 + k + t * wp.static(K)
                        if o < wp.static(N):
                            share = share + pair_velocity(x, f, PF[other(first, i, o)], table)
                v = v + sphere_sum(share, lane)
        return v

    @wp.func
    def owns(i: int, offset: int):
        """Whether lane i evaluates its pair at ``offset`` in :func:`stage_velocity_exchanged`: all of them,
        except the N/2 offset of even N (shared with lane i + N/2), which the lower half takes."""
        if wp.static(N % 2 == 0):
            if offset == wp.static(H):
                return i < wp.static(H)
        return True

    @wp.func
    def partner_lanes(lane: int, first: int, i: int, offset: int, grouped: bool):
        """(lane of the partner at ``offset``, lane whose partner this lane is at ``offset``); lanes outside
        the block's ensembles exchange with themselves."""
        if grouped:
            return other(first, i, offset), other(first, i, wp.static(N) - offset)
        return lane, lane

    @wp.func
    def stage_velocity_exchanged(
        x: vec2,
        lane: int,
        first: int,
        i: int,
        active: bool,
        grouped: bool,
        ring_radius: scalar,
        trap_constant: scalar,
        strength: scalar,
        exponent: int,
        table: wp.array(dtype=scalar),
    ):
        """:func:`stage_velocity` for one-warp blocks, each pair evaluated once: lane i takes the pairs
        (i, i + o) for o = 1..N/2, reads the partner's position (and force) by a warp shuffle and hands
        the partner its share by another, so there is no shared memory and no barrier.  Every lane of
        the warp must call it; ``grouped``: the lane belongs to one of the block's G ensembles."""
        f = vec2(scalar(0.0), scalar(0.0))
        if active:
            f = physics.trap_force(x, ring_radius, trap_constant)
        if wp.static(repulsion):
            for o in range(1, wp.static(H) + 1):
                src, back = partner_lanes(lane, first, i, o, grouped)
                xj = exchange(x, src, lane)
                fr = vec2(scalar(0.0), scalar(0.0))
                if active and owns(i, o):
                    fr = pair_repulsion(x - xj, strength, exponent)
                share = exchange(-fr, back, lane)
                f = f + fr + share
        v = f
        if wp.static(hydro):
            for o in range(1, wp.static(H) + 1):
                src, back = partner_lanes(lane, first, i, o, grouped)
                pj = exchange(vec4(x[0], x[1], f[0], f[1]), src, lane)
                vi = vec2(scalar(0.0), scalar(0.0))
                vj = vec2(scalar(0.0), scalar(0.0))
                if active and owns(i, o):
                    d = x - vec2(pj[0], pj[1])
                    r, inv_r = physics.separation(d)
                    vi, vj = pair_velocities(d, r, inv_r, f, vec2(pj[2], pj[3]), table)
                share = exchange(vj, back, lane)
                v = v + vi + share
        return v

    @wp.kernel(enable_backward=False, module="unique", module_options={"block_dim": BLOCK},
               launch_bounds=BLOCK if BLOCK > FREE_REGISTER_BLOCK else None)
    def rk4(
        q_io: wp.array2d(dtype=vec2),
        dtau: wp.float64,
        steps_per_frame: int,
        start_tau: wp.float64,
        frames: wp.array3d(dtype=vec2),
        status: wp.array(dtype=wp.int32),
        fail_time: wp.array(dtype=scalar),
        min_distance: wp.array(dtype=scalar),
        scene: SceneArguments,
        table: wp.array(dtype=scalar),
    ):
        blk, lane = wp.tid()
        exponent = scene.exponent
        g = lane // wp.static(N * K)
        i = (lane - g * wp.static(N * K)) // wp.static(K)
        k = lane - g * wp.static(N * K) - i * wp.static(K)
        first = g * wp.static(N)  # tile slot of the ensemble's sphere 0
        e = blk * wp.static(G) + g
        grouped = g < wp.static(G)
        valid = grouped and e < q_io.shape[0]
        own = wp.min(e, q_io.shape[0] - 1)  # masked lanes read the last ensemble's parameters, store nothing
        ring_radius = scene.ring_radius[own]
        trap_constant = scene.trap_constant[own]
        strength = scene.strength[own]
        dt = physical_time(dtau, scene, own)
        start_time = physical_time(start_tau, scene, own)
        slot = lane
        writer = valid
        if wp.static(K > 1):
            slot = wp.where(grouped, first + i, wp.static(G * N))
            writer = valid and k == 0

        P = wp.tile_zeros(shape=SLOTS, dtype=vec2, storage="shared")
        PF = wp.tile_zeros(shape=PF_SIZE, dtype=vec4, storage="shared")
        C = wp.tile_zeros(shape=SLOTS, dtype=vec2, storage="shared")

        q = vec2(scalar(0.0), scalar(0.0))
        code = int(-1)  # masked lanes: never active, never stored
        closest = scalar(0.0)
        if valid:
            q = q_io[e, i]
            code = int(status[e])
            closest = min_distance[e]
        half = dt * scalar(0.5)
        sixth = dt / scalar(6.0)
        stages = int(4)  # a run-time bound, so that Warp keeps the stage loop rolled
        for frame in range(frames.shape[0]):
            running = int(0)
            if code == STATUS_OK:
                running = 1
            alive = wp.tile_max(wp.tile(running))
            if alive[0] > 0:  # block-uniform: every lane takes the same branch
                for s in range(steps_per_frame):
                    active = code == STATUS_OK
                    # the four stages in one loop that is not unrolled: one copy of the pair loops in the code
                    total = vec2(scalar(0.0), scalar(0.0))  # k1 + 2 k2 + 2 k3, summed as the stages come
                    kv = vec2(scalar(0.0), scalar(0.0))
                    for st in range(stages):
                        x = rk4_stages.rk4_stage_input(q, kv, st, half, dt)
                        if wp.static(exchanged):
                            kv = stage_velocity_exchanged(x, lane, first, i, active, grouped, ring_radius,
                                                          trap_constant, strength, exponent, table)
                        else:
                            kv = stage_velocity(x, lane, slot, first, i, k, active, P, PF, ring_radius,
                                                trap_constant, strength, exponent, table)
                        total = rk4_stages.rk4_stage_sum(total, kv, st)
                    trial = q + sixth * (total + kv)
                    P[slot] = trial  # barrier
                    nearest = scalar(1.0e30)
                    bad = scalar(0.0)
                    if active:
                        if not (wp.isfinite(trial[0]) and wp.isfinite(trial[1])):
                            bad = scalar(1.0)
                    if wp.static(K == 1):
                        if active:
                            nearest2 = scalar(1.0e30)
                            for o in range(1, wp.static(N)):
                                d = trial - P[other(first, i, o)]
                                nearest2 = wp.min(nearest2, wp.dot(d, d))
                            nearest = wp.sqrt(nearest2)
                    else:
                        nearest2 = scalar(1.0e30)
                        if active:
                            for t in range(wp.static(SPAN)):
                                o = 1 + k + t * wp.static(K)
                                if o < wp.static(N):
                                    d = trial - P[other(first, i, o)]
                                    nearest2 = wp.min(nearest2, wp.dot(d, d))
                        nearest2 = sphere_nearest(nearest2, lane)
                        if active:
                            nearest = wp.sqrt(nearest2)
                    C[slot] = vec2(nearest, bad)  # barrier
                    if active:
                        r_min = scalar(1.0e30)
                        nonfinite = bool(False)
                        for j in range(wp.static(N)):
                            cj = C[first + j]
                            r_min = wp.min(r_min, cj[0])
                            if cj[1] != scalar(0.0):
                                nonfinite = True
                        c = int(STATUS_OK)
                        if nonfinite:
                            c = STATUS_NONFINITE
                        elif r_min < scalar(2.0):
                            c = STATUS_OVERLAP
                        if c != STATUS_OK:
                            code = c
                            if i == 0:
                                fail_time[e] = start_time + scalar(frame * steps_per_frame + s) * dt
                        else:
                            closest = wp.min(closest, r_min)
                            q = trial
            if writer:
                frames[frame, e, i] = q
        if writer:
            q_io[e, i] = q
            if i == 0:
                status[e] = code
                min_distance[e] = closest

    scalar_bytes = 8 if precision == "float64" else 4
    return LaneKernel(kernel=rk4, precision=precision, model=model, repulsion=repulsion, n=n, split=split,
                      block_dim=block, ensembles_per_block=per_block,
                      shared_bytes=scalar_bytes * (4 * SLOTS + 4 * PF_SIZE))


def preload_lanes(info: LaneKernel, device) -> None:
    """Compile or load the kernel's module for its block size on ``device`` (before threads launch it)."""
    dev = wp.get_device(device)
    with cpu_blocks(dev):
        wp.load_module(info.kernel.module, device=dev, block_dim=info.block_dim)


def launch_lanes(info: LaneKernel, q, dtau, steps_per_frame: int, start_tau, frames, status, fail_time,
                 min_distance, args: list, device) -> None:
    """Advance the ensembles of ``q`` (E, N) by ``frames.shape[0] * steps_per_frame`` RK4 steps.

    Same arrays and semantics as :func:`warp_vortex.device.layouts.registers.register_rk4` (``dtau`` and
    ``start_tau`` reduced times, float64); ``args`` is ``[scene, table]`` of
    :func:`warp_vortex.device.binding.scene_arguments`.  Any E works: the last
    block is partly masked.
    """
    e, n = q.shape
    if n != info.n:
        raise ValueError(f"state has N = {n} spheres, the kernel was compiled for N = {info.n}")
    if e == 0:
        return
    dev = wp.get_device(device)
    inputs = [q, dtau, steps_per_frame, start_tau, frames, status, fail_time, min_distance, *args]
    if dev.is_cpu:
        # CPU tile kernels keep their shared-memory arena behind a process-wide static pointer (Warp's
        # tile.h: no thread-local storage under its LLVM JIT), so two host threads must not run one at a
        # time; CPU launches are synchronous, and the lock serialises them.
        with _cpu_launch_lock, cpu_blocks(dev):
            wp.launch_tiled(info.kernel, dim=[info.blocks(e)], inputs=inputs, block_dim=info.block_dim, device=dev)
    else:
        wp.launch_tiled(info.kernel, dim=[info.blocks(e)], inputs=inputs, block_dim=info.block_dim, device=dev)


def build(scene, method, n: int, dev, ensembles: int) -> LaneKernel:
    """:func:`lanes_rk4` for ``scene``, with :func:`split_for` lanes a sphere on CUDA (one on the CPU)."""
    split = split_for(n, ensembles, dev.sm_count if dev.is_cuda else 0)
    return lanes_rk4(scene.precision, scene.mobility, scene.repulsion_strength > 0.0, n, split)


def launch(kernel, state, a, b, dtau, steps_per_frame: int, start_tau, frames, args: list, dev) -> None:
    """:func:`launch_lanes` on the arrays of ``state`` (``a``, ``b`` unused: RK4 is compiled in)."""
    launch_lanes(kernel, state.q, dtau, steps_per_frame, start_tau, frames, state.status, state.fail_time,
                 state.min_distance, args, dev)


def preload(kernel, dev, ensembles: int) -> None:
    """:func:`preload_lanes`."""
    preload_lanes(kernel, dev)


LAYOUT = KernelLayout("lanes", scratch=False, build=build, launch=launch, preload=preload)
