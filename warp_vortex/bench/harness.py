"""Throughput benchmark: ensemble-steps per second of the RK4 step and of one velocity evaluation.

Every configuration is warmed up (compiled and run once), timed with device
synchronisation over ``repeats`` launches, and reported as the median with
the min-max spread.  The NumPy peer (:mod:`warp_vortex.model.reference`) runs the
same RK4 step on the same machine, after a check that both agree to
:data:`CHECK_TOLERANCE` (1e-10 in float64).
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..device import runtime as _warp
from ..engine.simulate import KERNEL_LAYOUTS
from ..engine.stepper import DEFAULT_DT, host_threads
from ..engine.timing import TimedEnsembles, calibrated_times
from ..io.durable import written_beside
from ..model import reference as peers
from ..model.scene import Scene
from ..provenance import provenance
from . import cpu_reference


def bench_scene(n: int, model: str, precision: str) -> Scene:
    """The benchmark scene: R/a = max(10, N), K = 10.

    The ring leaves ~6 a between neighbours, so that no ensemble of the slightly
    perturbed ring fails (two spheres closer than 2 a) within the :data:`MAX_SAMPLE_STEPS`
    of one timed sample (each starts from the initial states).  The earlier R/a = max(10, 0.4 N)
    lost its N = 32 ensembles within 150 steps and its N = 64 ones within 50 (default
    repulsion, RPY); here the first failures come after ~2000 (N = 32) and ~1300
    (N = 64) steps.  The cost of a step does not depend on R.
    """
    return Scene(n, max(10.0, float(n)), 10.0, mobility=model, precision=precision)


MAX_SAMPLE_STEPS = 500
"""Most RK4 steps in one timed sample: the benchmark rings (:func:`bench_scene`) run that long from
their initial states without a failure (tested), so no timed ensemble is frozen."""

PAIR_MOBILITY_FLOPS = {"none": 0, "oseen": 38, "rpy": 43, "twobody": 290}
"""Floating-point operations of one pair's velocity contributions (both spheres), counting
+, -, *, /, sqrt, 1/sqrt and compare as one each: distance and unit vector (9: two differences,
dot product, reciprocal square root, r = r^2 / r, u = d / r), the pair block (oseen 4, rpy 9,
twobody ~256 for the Chebyshev tables and a log), two block-vector products with accumulation (25+)."""
TRAP_FLOPS = 13
"""Drive plus radial trap of one sphere: |p| and 1/|p| (5), e_r, e_phi, K_r (r - R) e_r."""


def power_multiplications(k: int) -> int:
    """Multiplications of :func:`warp_vortex.device.physics.integer_power` for ``x^k`` (repeated squaring)."""
    return bin(k).count("1") + max(k.bit_length() - 1, 0)


def repulsion_flops(exponent: int) -> int:
    """One pair's soft repulsion: distance (7), x = r/2 and x^(m-1) by repeated squaring, x^m - 1 (2),
    magnitude over r (5 and one division), direction and accumulation onto both spheres (6)."""
    return 7 + 1 + power_multiplications(exponent - 1) + 2 + 6 + 6


def stokesian_flops(n: int) -> int:
    """Estimated operations of one ``stokesian`` mobility solve (:mod:`warp_vortex.device.stokesian`):
    (6N)^3/3 + 2 (3N)^3 multiply-adds (Cholesky of the grand mobility, in-place inverse of the
    far-field factor, Cholesky of the resistance), two flops each, plus ~1300 a pair for the
    lubrication tables."""
    return int(2 * ((6 * n) ** 3 / 3 + 2 * (3 * n) ** 3)) + 1300 * (n * (n - 1) // 2)


def rk4_flops(scene: Scene) -> int:
    """Documented operation count of one fused RK4 step of one ensemble (4 velocity evaluations,
    the stage combinations and the overlap check); float32 and float64 alike."""
    n, pairs = scene.n, scene.n * (scene.n - 1) // 2
    mobility = stokesian_flops(n) if scene.mobility == "stokesian" else pairs * PAIR_MOBILITY_FLOPS[scene.mobility]
    per_eval = n * TRAP_FLOPS + mobility + pairs * (repulsion_flops(scene.repulsion_exponent)
                                                    if scene.repulsion_strength > 0 else 0)
    combine = 3 * 4 * n + 6 * 2 * n
    check = pairs * 6 + 2 * n + 1
    return 4 * per_eval + combine + check


BOOST_CLOCKS_GHZ = (("H100 PCIe", 1.755), ("H100 NVL", 1.785), ("H100", 1.98), ("H200", 1.98), ("A100", 1.41))
"""Datasheet boost clocks, matched in this order as substrings of the CUDA device name
("NVIDIA H100 80GB HBM3" is the SXM card)."""
FMA_PER_SM_CLOCK = {80: {"float64": 32, "float32": 64}, 90: {"float64": 64, "float32": 128}}
"""Vector (CUDA-core, not tensor-core) fused multiply-adds per SM per clock, by compute capability."""


PEAK_SOURCE = "datasheet: SMs x vector FMA per SM and clock x 2 x boost clock"
CPU_PEAK_SOURCE = ("measured: the fastest multiply-add chains of a Warp CPU kernel on the row's threads "
                   "(warp_vortex.bench.cpu_reference)")


def peak_gflops(dev, precision: str) -> float | None:
    """Vector FP64/FP32 peak of a CUDA card in GFLOP/s: 2 x FMA per SM per clock x SMs x boost clock.

    H100 SXM: 33.5 TFLOP/s float64, 66.9 float32 (datasheet: 34 and 67).  The
    kernels use no tensor cores, so the tensor-core FP64 rate (67 TFLOP/s) is
    not the reference.  None for the CPU and for cards not in the tables.
    """
    if not dev.is_cuda or dev.arch not in FMA_PER_SM_CLOCK:
        return None
    clock = next((ghz for key, ghz in BOOST_CLOCKS_GHZ if key in dev.name), None)
    if clock is None:
        return None
    return 2.0 * FMA_PER_SM_CLOCK[dev.arch][precision] * dev.sm_count * clock


def _median_spread(times):
    t = np.asarray(times)
    return float(np.median(t)), float(t.min()), float(t.max())


CHECK_TOLERANCE = {"float64": 1e-10, "float32": 1e-3}
"""Largest |peer - NumPy float64| (units a) after 5 RK4 steps of 8 ensembles before a row is timed: float64
agrees to rounding; float32 rounding leaves ~1e-5 on the bench ring (R >= 10 a), so 1e-3 catches a wrong
formula or layout, not rounding."""


def _peer_error(scene: Scene, q, advance, steps: int = 5) -> float:
    """Largest |advance(q, dt, steps) - NumPy peer| from positions q (E, N, 2) (units a); ``advance``
    returns the advanced positions as an array the host can read."""
    dt = DEFAULT_DT * scene.radius
    want = peers.rk4(q, dt, steps, scene.radius, scene.trap_constant, scene.repulsion_strength,
                     scene.repulsion_exponent, scene.mobility)
    return float(np.abs(np.asarray(advance(q, dt, steps), dtype=np.float64) - want).max())


def _require_agreement(scene: Scene, err: float, name: str) -> None:
    """Refuse to time a peer farther than :data:`CHECK_TOLERANCE` from the NumPy peer (NaN fails too)."""
    if not err <= CHECK_TOLERANCE[scene.precision]:
        raise RuntimeError(f"{name} and NumPy RK4 disagree by {err:.3g} for {scene}")


def check_against_numpy(scene: Scene, steps: int = 5, device=None, layout: str = "auto") -> float:
    """Largest |Warp - NumPy| after ``steps`` RK4 steps of 8 ensembles (positions, units a)."""
    run = TimedEnsembles(scene, 8, _warp.device(device), 1, layout)

    def advance(q, dt, count):
        run.rk4(count)
        return run.positions()

    return _peer_error(scene, run.xy, advance, steps)


BENCH_LAYOUTS = (*KERNEL_LAYOUTS, "registers", "packed")
"""Kernel layouts a bench times: those of ``simulate`` and the register kernel (N <= 16; the tableau
kernel above) and the packed one (CPU only), which ``simulate`` runs only through ``auto``."""


def run_bench(ns: Sequence[int] = (3, 8, 32), es: Sequence[int] = (1024,),
              precisions: Sequence[str] = ("float64",), models: Sequence[str] = ("rpy",),
              device: str | None = None, threads: int | None = None, repeats: int = 5, numpy_peer: bool = True,
              progress: Callable[[str], Any] | None = print, layouts: Sequence[str] = ("auto",),
              jax_peer: bool = False, cupy_peer: bool = False,
              on_row: Callable[[dict], Any] | None = None) -> dict:
    """Measure every (N, E, precision, model) and return a JSON-ready record.

    Rows carry ``rk4_steps_per_s`` and ``velocity_evals_per_s`` (ensemble-steps
    per second, median over ``repeats``) with their min/max, the NumPy
    peer's RK4 rate where measured, the fraction of the device's peak
    (``peak_fraction``; ``peak_source`` says where the peak comes from: the card's datasheet, or on the CPU
    :func:`warp_vortex.bench.cpu_reference.reference_gflops` on the row's threads) and
    ``running_fraction``: the ensembles still integrating after the timed steps (below 1: failed
    ensembles froze, and the rate is overstated unless the layout is ``"packed"``, whose frozen lanes
    compute on; the row text says which).

    Parameters
    ----------
    ns : sequence of int, default (3, 8, 32)
        Spheres per ensemble N.
    es : sequence of int, default (1024,)
        Ensembles E per launch.
    precisions : sequence of str, default ("float64",)
        ``"float64"`` and/or ``"float32"``.
    models : sequence of str, default ("rpy",)
        Mobility models.
    device : str or None, default None
        Warp device name (None: ``"cpu"``).
    threads : int or None, default None
        CPU host threads splitting the ensembles (None: all cores).
    repeats : int, default 5
        Timed repetitions per row, ``>= 1``.
    numpy_peer : bool, default True
        Also time the NumPy peer (and check the kernels against it) where it has the model.
    progress : callable or None, default print
        Gets each row's text.
    layouts : sequence of str, default ("auto",)
        Kernel layouts of :data:`BENCH_LAYOUTS` to time.
    jax_peer : bool, default False
        Also time the JAX peer.
    cupy_peer : bool, default False
        Also time the CuPy peer (CUDA).
    on_row : callable or None, default None
        Gets the row itself as soon as it is measured (to save it before a long run ends).

    Returns
    -------
    dict
        The record: a header (device, versions, provenance) and its ``rows``.
    """
    unknown = [lay for lay in layouts if lay not in BENCH_LAYOUTS]
    if unknown or not layouts:
        raise ValueError(f"layouts = {list(layouts)!r} is invalid: one or more of {', '.join(BENCH_LAYOUTS)}")
    if not (isinstance(repeats, int) and repeats >= 1):
        raise ValueError(f"repeats = {repeats!r} is invalid: timed repetitions must be an integer >= 1")
    dev = _warp.device(device)
    threads = host_threads(threads, max(es, default=1), dev)
    rows = []
    cpu_peaks = {}  # (precision, threads) -> measured reference GFLOP/s
    for precision in precisions:
        for model in models:
            for n in ns:
                scene = bench_scene(n, model, precision)
                for layout, e in [(lay, e) for lay in layouts for e in es]:
                    peer = numpy_peer and model in peers.PEER_MODELS
                    if peer and e == es[0]:
                        _require_agreement(scene, check_against_numpy(scene, device=device, layout=layout), "Warp")
                    run = TimedEnsembles(scene, e, dev, min(threads, e), layout)
                    run.rk4(1)
                    m, t_rk = calibrated_times(run.rk4, repeats, reset=run.reset, max_count=MAX_SAMPLE_STEPS)
                    v, t_v = calibrated_times(lambda count: [run.velocity() for _ in range(count)], repeats)
                    med, lo, hi = _median_spread(t_rk)
                    vmed, vlo, vhi = _median_spread(t_v)
                    row = {
                        "n": n, "ensembles": e, "precision": precision, "model": model,
                        "threads": run.threads, "layout": run.layout,
                        "lanes_per_sphere": run.kernel.split if run.layout == "lanes" else 1,
                        "flops_per_step": rk4_flops(scene),
                        "rk4_steps_per_s": e * m / med, "rk4_min": e * m / hi, "rk4_max": e * m / lo,
                        "velocity_evals_per_s": e * v / vmed, "velocity_min": e * v / vhi,
                        "velocity_max": e * v / vlo,
                    }
                    row["running_fraction"] = run.running_fraction()
                    row["rk4_gflops"] = row["rk4_steps_per_s"] * row["flops_per_step"] * 1e-9
                    peak = peak_gflops(dev, precision)
                    if peak is not None:
                        row.update(peak_gflops=peak, peak_fraction=row["rk4_gflops"] / peak, peak_source=PEAK_SOURCE)
                    elif dev.is_cpu:
                        key = (precision, run.threads)
                        if key not in cpu_peaks:
                            cpu_peaks[key] = cpu_reference.reference_gflops(precision, run.threads)
                        row.update(peak_gflops=cpu_peaks[key], peak_fraction=row["rk4_gflops"] / cpu_peaks[key],
                                   peak_source=CPU_PEAK_SOURCE)
                    if jax_peer and layout == layouts[0] and model in peers.PEER_MODELS:
                        row.update(_jax_rate(scene, run, e, repeats))
                        if "jax_rk4_steps_per_s" in row:
                            row["speedup_vs_jax"] = row["rk4_steps_per_s"] / row["jax_rk4_steps_per_s"]
                    if cupy_peer and layout == layouts[0] and model in peers.PEER_MODELS:
                        row.update(_cupy_rate(scene, run, e, repeats))
                        if "cupy_rk4_steps_per_s" in row:
                            row["speedup_vs_cupy"] = row["rk4_steps_per_s"] / row["cupy_rk4_steps_per_s"]
                    if peer:
                        q = run.xy.astype(np.float64)
                        args = (DEFAULT_DT * scene.radius, scene.radius, scene.trap_constant,
                                scene.repulsion_strength, scene.repulsion_exponent, model)
                        pm, t_np = calibrated_times(lambda count: peers.rk4(q, args[0], count, *args[1:]), repeats)
                        row["numpy_rk4_steps_per_s"] = e * pm / _median_spread(t_np)[0]
                        row["speedup_vs_numpy"] = row["rk4_steps_per_s"] / row["numpy_rk4_steps_per_s"]
                    rows.append(row)
                    if progress:
                        progress(format_row(row))
                    if on_row:
                        on_row(row)
    return {**record_header(dev, repeats), **peer_versions(jax_peer, cupy_peer), "rows": rows}


def record_header(device, repeats: int) -> dict:
    """Where and when a record is measured: device, host, source provenance, date (UTC), repeats."""
    return provenance(_warp.device(device), stamp="date", platform=platform.platform(),
                      processor=platform.processor() or platform.machine(), cpu_count=os.cpu_count(), **host_cpu(),
                      repeats=repeats)


def peer_versions(jax_peer: bool, cupy_peer: bool) -> dict:
    """``jax_version`` / ``cupy_version`` of the array peers asked for that this process has imported (the
    ones a bench timed; a peer whose models were not benched is not imported and not named)."""
    wanted = (("jax", jax_peer), ("cupy", cupy_peer))
    return {f"{name}_version": sys.modules[name].__version__ for name, used in wanted if used and name in sys.modules}


CPU_FEATURES = ("sse4_2", "avx", "avx2", "fma", "avx512f", "neon", "asimd")
"""The vector-ISA flags a record keeps: CPU rates of the register kernel depend on the register file."""


def host_cpu(cpuinfo: str | None = None) -> dict:
    """The host CPU's ``cpu_model`` and ``cpu_features`` (those of :data:`CPU_FEATURES` it has), from
    ``cpuinfo`` (the text of ``/proc/cpuinfo``; read when None, empty where there is none)."""
    if cpuinfo is None:
        try:
            with open("/proc/cpuinfo") as fh:
                cpuinfo = fh.read()
        except OSError:
            cpuinfo = ""
    fields = {}
    for line in cpuinfo.splitlines():
        key, sep, value = line.partition(":")
        if sep:
            fields.setdefault(key.strip().lower(), value.strip())
    model = fields.get("model name") or fields.get("cpu model") or platform.processor() or platform.machine()
    flags = set((fields.get("flags") or fields.get("features") or "").split())
    return {"cpu_model": model, "cpu_features": [f for f in CPU_FEATURES if f in flags]}


def out_of_device_memory(err: BaseException) -> bool:
    """Whether a peer's exception says the device ran out of memory: XLA's ``RESOURCE_EXHAUSTED``, CUDA's
    ``cudaErrorMemoryAllocation`` / ``CUDA_ERROR_OUT_OF_MEMORY`` or CuPy's ``OutOfMemoryError``."""
    text = f"{type(err).__name__}: {err}"
    return any(key in text for key in ("RESOURCE_EXHAUSTED", "cudaErrorMemoryAllocation", "CUDA_ERROR_OUT_OF_MEMORY",
                                       "OutOfMemoryError"))


JAX_LAYOUTS = ("leading",)
"""The JAX peer's batch layouts (:data:`warp_vortex.bench.peers_jax.BATCH_AXES`) a bench times; a row's JAX rate is
the fastest of them.  ``trailing`` was slower or within 10 % on an H100 (float64, N = 3 and 16, E = 1..1e5,
``benchmarks/records/jax_peer_h100_2026-12-14.jsonl``), so it is not timed by default."""
JAX_UNROLL = 4
"""RK4 steps per loop iteration of the timed JAX peer: with the count compiled in, the fastest variant of that
record or within 10 % of it."""


def _jax_rate(scene: Scene, run: TimedEnsembles, e: int, repeats: int, layouts=JAX_LAYOUTS) -> dict:
    """The JAX peer's RK4 rate on the same states, per batch layout after checking each against the NumPy
    peer, timed from a device-resident state; ``jax_rk4_steps_per_s`` is the fastest layout's.

    The step count is calibrated on a peer with a traced count (one compile), then the timed peer has
    that count compiled in (XLA knows the trip count: 1.1-1.2x faster at N = 3, E <= 1e4 on an H100) and
    is warmed up."""
    from .peers_jax import make_rk4

    dt = DEFAULT_DT * scene.radius
    q = run.xy.astype(np.float64)
    args = (scene.n, scene.mobility, scene.precision, scene.radius, scene.trap_constant,
            scene.repulsion_strength, scene.repulsion_exponent)
    rates = {}
    for layout in layouts:
        traced = make_rk4(*args, batch=layout, unroll=JAX_UNROLL)
        err = _peer_error(scene, q[:8], lambda q8, dt8, count: traced.get(traced(q8, dt8, count)))
        _require_agreement(scene, err, f"JAX ({layout})")
        try:
            state = traced.put(q)
            m, _ = calibrated_times(lambda count: traced(state, dt, count), 1, target=0.2)
            compiled = make_rk4(*args, batch=layout, unroll=JAX_UNROLL, static_steps=True)
            compiled(state, dt, m)
            times = []
            for _ in range(repeats):
                start = time.perf_counter()
                compiled(state, dt, m)
                times.append(time.perf_counter() - start)
        except Exception as err:  # XLA reports an exhausted device as a runtime error of its own type
            if not out_of_device_memory(err):
                raise
            rates[layout] = f"out of device memory ({str(err).splitlines()[0]})"
            continue
        finally:
            state = None  # the next layout's arrays need the memory
        rates[layout] = e * m / _median_spread(times)[0]
    measured = {k: v for k, v in rates.items() if not isinstance(v, str)}
    if not measured:
        return {"jax_error": rates[layouts[0]], "jax_layout_rates": rates}
    best = max(measured, key=measured.get)
    return {"jax_rk4_steps_per_s": measured[best], "jax_layout": best, "jax_layout_rates": rates}


def _cupy_rate(scene: Scene, run: TimedEnsembles, e: int, repeats: int) -> dict:
    """The CuPy peer's RK4 rate: :func:`warp_vortex.model.reference.rk4` on CuPy arrays of the same states."""
    try:
        import cupy
    except ImportError as err:
        raise ValueError(f"the CuPy peer needs CuPy and a CUDA device ({err}); drop --cupy") from err

    try:
        return _array_peer_rate(scene, run, e, repeats, cupy, cupy.asarray, cupy.asnumpy,
                                cupy.cuda.Device().synchronize, "cupy")
    except Exception as err:  # the pool's OutOfMemoryError, or a CUDA runtime error where a library allocates
        if not out_of_device_memory(err):
            raise
        cupy.get_default_memory_pool().free_all_blocks()
        return {"cupy_error": f"out of device memory ({str(err).splitlines()[0]})"}


def _array_peer_rate(scene: Scene, run: TimedEnsembles, e: int, repeats: int, xp, to_device, to_host, synchronize,
                     name: str) -> dict:
    """RK4 rate of :func:`warp_vortex.model.reference.rk4` with array module ``xp``, in the scene's precision, after
    a check against the NumPy peer in float64."""
    dt = DEFAULT_DT * scene.radius
    args = (scene.radius, scene.trap_constant, scene.repulsion_strength, scene.repulsion_exponent, scene.mobility)
    q = run.xy.astype(np.float64)
    dtype = _warp.numpy_dtype(scene.precision)
    err = _peer_error(scene, q[:8], lambda q8, dt8, count: to_host(peers.rk4(to_device(q8.astype(dtype)), dt8, count,
                                                                             *args, xp=xp)))
    _require_agreement(scene, err, name)
    state = to_device(q.astype(dtype))

    def steps(count):
        peers.rk4(state, dt, count, *args, xp=xp)
        synchronize()

    m, times = calibrated_times(steps, repeats)
    return {f"{name}_rk4_steps_per_s": e * m / _median_spread(times)[0]}


def format_row(row: dict) -> str:
    text = (f"N={row['n']:3d} E={row['ensembles']:8d} {row['precision']} {row['model']:5s} "
            f"{row.get('layout', 'arrays'):9s} threads={row['threads']}"
            + (f" x{row['lanes_per_sphere']} lanes/sphere" if row.get("lanes_per_sphere", 1) > 1 else "")
            + f": RK4 {row['rk4_steps_per_s']:.3g} ens-steps/s "
            f"[{row['rk4_min']:.3g}, {row['rk4_max']:.3g}] ({row.get('rk4_gflops', float('nan')):.3g} GFLOP/s"
            + (f", {100 * row['peak_fraction']:.1f} % of "
               + ("the measured reference" if row.get("peak_source") == CPU_PEAK_SOURCE else "peak")
               if "peak_fraction" in row else "")
            + f"), velocity {row['velocity_evals_per_s']:.3g}/s")
    if "jax_rk4_steps_per_s" in row:
        text += f", JAX RK4 {row['jax_rk4_steps_per_s']:.3g}/s {row['jax_layout']} (x{row['speedup_vs_jax']:.1f})"
    if "cupy_rk4_steps_per_s" in row:
        text += f", CuPy RK4 {row['cupy_rk4_steps_per_s']:.3g}/s (x{row['speedup_vs_cupy']:.1f})"
    if "jax_error" in row:
        text += ", JAX peer: out of device memory"
    if "cupy_error" in row:
        text += ", CuPy peer: out of device memory"
    if "numpy_rk4_steps_per_s" in row:
        text += f", NumPy RK4 {row['numpy_rk4_steps_per_s']:.3g}/s (x{row['speedup_vs_numpy']:.1f})"
    if row.get("running_fraction", 1.0) < 1.0:
        text += f"  WARNING: {1 - row['running_fraction']:.1%} of the ensembles failed while timed; "
        text += ("the packed kernel computes frozen lanes as running ones, so the rate stands"
                 if row.get("layout") == "packed" else "frozen ensembles cost nothing, so this rate is overstated")
    return text


HDF5_SUFFIXES = (".h5", ".hdf5", ".nc")
"""A bench record goes to HDF5 (netCDF-4 compatible, :func:`write_record_h5`) where ``-o`` ends so; else JSON."""


def _row_units(key: str) -> str:
    """UDUNITS units of a bench row column by its name: rates per second, seconds, else dimensionless."""
    if key.endswith("_per_s") or key.endswith(("rk4_min", "rk4_max", "velocity_min", "velocity_max")):
        return "s-1"
    if key.endswith("_gflops"):
        return "1e9 s-1"
    if key.endswith(("_s", "_time", "_seconds")):
        return "s"
    return "1"


def write_record_h5(record: dict, f) -> None:
    """Fill the new HDF5 file ``f`` with a bench record: scalar entries as root attributes (others as JSON),
    each row column as a dataset over the dimension ``row`` (a dimension scale, so that xarray opens it as a
    Dataset); numbers carry UDUNITS ``units`` (``s-1``, ``s``, ``1``), strings none; a value a row lacks is
    NaN, -1 or ``""``."""
    import h5py

    from ..io.attributes import annotate

    rows = list(record.get("rows", []))
    for key, value in record.items():
        if key == "rows":
            continue
        if isinstance(value, (bool, int, float, str, np.generic)):
            f.attrs[key] = value
        else:
            f.attrs[key] = json.dumps(value)
    f.attrs["record_format"] = "warp_vortex bench record: the JSON record's rows as columns over dimension row"
    row = annotate(f.create_dataset("row", data=np.arange(len(rows), dtype=np.int64)), "1",
                   "index of the measured row (one configuration: N, E, precision, model, layout, threads)")
    row.make_scale("row")
    keys: list[str] = []
    for r in rows:
        keys += [k for k in r if k not in keys]
    for key in keys:
        values = [r.get(key) for r in rows]
        present = [v for v in values if v is not None]
        if all(isinstance(v, bool) for v in present):
            data = np.array([bool(v) for v in values])
        elif all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in present):
            data = np.array([-1 if v is None else int(v) for v in values], dtype=np.int64)
        elif all(isinstance(v, (int, float, np.number)) and not isinstance(v, bool) for v in present):
            data = np.array([np.nan if v is None else float(v) for v in values], dtype=np.float64)
        else:
            data = np.array(["" if v is None else (v if isinstance(v, str) else json.dumps(v)) for v in values],
                            dtype=h5py.string_dtype())
        units = "none" if data.dtype.kind == "O" else _row_units(key)
        ds = annotate(f.create_dataset(key, data=data), units, f"bench row column {key} (see format_row)")
        ds.dims[0].attach_scale(row)
        ds.dims[0].label = "row"


def write_record(record: dict, path: str) -> None:
    """Write ``record`` to ``path`` (beside it first, then renamed: a reader never sees half a file): HDF5
    (:func:`write_record_h5`) where ``path`` ends in one of :data:`HDF5_SUFFIXES`, else JSON."""
    if str(path).lower().endswith(HDF5_SUFFIXES):
        from ..io.durable import written_h5

        with written_h5(path, track_order=True) as f:
            write_record_h5(record, f)
        return
    with written_beside(path) as partial, open(partial, "w") as fh:
        json.dump(record, fh, indent=1)
