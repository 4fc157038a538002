"""The packed CPU kernel (warp_vortex.device.layouts.packed: several ensembles a thread, in SIMD lanes) against the
register kernel (warp_vortex.device.layouts.registers, one ensemble a thread; itself checked against the NumPy peer):
the same frames, states, statuses, failure times and closest distances, bit for bit, including
ensembles that fail at different steps while running, one that starts failed, and a batch that does
not fill the last thread's lanes."""

import numpy as np
import pytest

import warp_vortex as wv
from warp_vortex.device import runtime as _warp
from warp_vortex.device.binding import scene_arguments, scene_kernels
from warp_vortex.device.layouts import choice, packed
from warp_vortex.device.layouts.registers import register_rk4
from warp_vortex.engine.tableaus import tableau
from warp_vortex.engine.trajectory import Status

from .test_lanes import result, workspace


def integrate(scene, xy, layout, frames=6, steps_per_frame=40, dtau=0.02):
    """RK4 of xy (E, N, 2) with the register or the packed kernel, as simulate() launches them."""
    dev = _warp.device("cpu")
    k = scene_kernels(scene)
    ws = workspace(scene, xy, frames)
    repulsion = scene.repulsion_strength > 0.0
    if layout == "packed":
        kernel = packed.packed_rk4(scene.precision, scene.mobility, repulsion, scene.n, scene.repulsion_exponent)
    else:
        kernel = register_rk4(scene.precision, scene.mobility, repulsion, scene.n, scene.repulsion_exponent)
    args = scene_arguments(scene, k, dev, len(xy))
    choice.LAYOUTS[layout].launch(kernel, ws, None, None, float(dtau), steps_per_frame, 0.0, ws.frames, args, dev)
    return result(ws)


@pytest.mark.parametrize("n, precision, model, dtau", [(3, "float64", "rpy", 0.3), (3, "float32", "rpy", 0.3),
                                                       (4, "float64", "oseen", 0.3), (2, "float64", "none", 0.3),
                                                       (5, "float64", "rpy", 0.1), (5, "float32", "rpy", 0.1),
                                                       (8, "float64", "rpy", 0.1), (12, "float32", "oseen", 0.1)])
def test_packed_kernel_equals_the_register_kernel_bit_for_bit(n, precision, model, dtau):
    """13 ensembles (not a multiple of the 4 or 8 lanes of a thread) on a crowded ring (R = 0.55 N a,
    perturbed by 0.1), integrated at steps so long that they overlap at different times (at dtau = 0.1
    some run through); the last one starts overlapping.  N = 8 (float64) and 12 (float32) run the
    sphere and pair loops at run time (:func:`warp_vortex.device.layouts.packed.loop_unroll_limit`)."""
    scene = wv.Scene(n, 0.55 * n if n > 2 else 1.3, 10.0, mobility=model, precision=precision,
                     repulsion_strength=1e-4)
    xy = wv.perturbed_clusters(scene, 13, 0.1, seed=1)[..., :2]
    xy[-1, 1] = xy[-1, 0] + 0.5  # closer than 2 a: failed before the first step
    got, want = integrate(scene, xy, "packed", dtau=dtau), integrate(scene, xy, "registers", dtau=dtau)
    failed_running = want["status"][:-1] != Status.OK
    assert want["status"][-1] == Status.OVERLAP
    assert len(set(want["fail_time"][:-1][failed_running])) > 1  # failures at different steps while running
    for name in want:
        np.testing.assert_array_equal(got[name], want[name], err_msg=name)


def test_packed_kernel_is_refused_where_it_does_not_apply():
    """Only RK4 on the CPU with a closed-form pair mobility: twobody and the GPU are refused by name."""
    cpu = _warp.device("cpu")
    with pytest.warns(wv.TwoBodyWarning), pytest.raises(ValueError, match="'twobody'"):
        scene = wv.Scene(3, 10.0, 10.0, mobility="twobody")
        choice.choose(scene, tableau("rk4"), 3, "packed", cpu, 1).build(scene, tableau("rk4"), 3, cpu, 1)
    with pytest.raises(ValueError, match="'rk45'"):
        choice.choose(wv.Scene(3, 10.0, 10.0), tableau("rk45"), 3, "packed", cpu, 1)


@pytest.mark.parametrize("n, precision, model, tolerance",
                         [(20, "float64", "rpy", 1e-10), (17, "float32", "oseen", 1e-3)])
def test_packed_kernel_beyond_the_register_kernel_matches_the_numpy_peer(n, precision, model, tolerance):
    """Above N = 16 the packed kernel has no register twin: 5 RK4 steps of 8 ensembles agree with the
    NumPy peer (the bench's tolerances: rounding in float64, ~1e-5 in float32), and auto runs it."""
    from warp_vortex.bench.harness import check_against_numpy

    scene = wv.Scene(n, float(n), 10.0, mobility=model, precision=precision)
    assert check_against_numpy(scene, layout="packed") <= tolerance
    traj = wv.simulate(scene, wv.perturbed_clusters(scene, 2, 0.01, seed=0), 0.05, dt=0.01, device="cpu")
    assert traj.provenance["kernel_layout"] == "packed"
