"""No valid scene fails at its first steps: hypothesis over Scene fields and integrators, simulated from the
regular or a slightly perturbed cluster.

The static choices that key a compiled kernel (precision, model, method, repulsion on) come from a short
list of combinations, so that the test compiles few kernels; N, R/a, K, W and m are run-time arguments of
those kernels (rk4 runs the arrays layout, whose exponent is not compiled in) and vary freely over their
ranges: R/a up to 1e5 (float32 too), K up to 100 (the one-degree step stays within RK4's stability), W from
1e-12 to 1e-3 or the default, m from 2 to 1000.  Starts keep a gap of at least a/2 (what a start very
near contact does at a given step is the stability map's question, not this one).
"""

import math
import warnings

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import warp_vortex as wv
from warp_vortex.model.scene import min_pair_distance

STATIC = [("float32", "rpy", "ros2"), ("float64", "rpy", "ros2"), ("float32", "oseen", "rk45"),
          ("float64", "none", "rk4"), ("float32", "rpy", "rk4"), ("float64", "stokesian", "rk23")]
"""(precision, model, method) combinations: the float32 ros2 of the reported failure, each model once."""
EXPONENTS = [2, 3, 12, 44, 330, 1000]


@st.composite
def cases(draw):
    precision, model, method = draw(st.sampled_from(STATIC))
    n = draw(st.sampled_from([2, 3]))
    smallest = 1.25 / math.sin(math.pi / n)  # neighbour distance >= 2.5 a
    radius = draw(st.floats(smallest, 1e5).map(lambda v: float(np.float32(v))) if precision == "float32"
                  else st.floats(smallest, 1e5))
    radius = max(radius, smallest)
    stiffness = draw(st.floats(0.0, 100.0))
    strength = draw(st.one_of(st.none(), st.floats(1e-12, 1e-3)))
    exponent = draw(st.sampled_from(EXPONENTS))
    scene = wv.Scene(n, radius, stiffness, mobility=model, repulsion_strength=strength,
                     repulsion_exponent=exponent, precision=precision)
    amplitude = draw(st.sampled_from([0.0, 0.01]))
    start = wv.perturbed_clusters(scene, 2, amplitude, seed=draw(st.integers(0, 2**16)))
    return scene, method, start


@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(case=cases())
def test_no_valid_scene_fails_at_its_first_steps(case):
    scene, method, start = case
    if min_pair_distance(start).min() < 2.5:  # a perturbed start nearer contact than the scene's bound
        start = np.stack([wv.regular_cluster(scene)] * 2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", wv.TwoBodyWarning)
        traj = wv.simulate(scene, start, 3 * wv.DEFAULT_DT, integrator=method, record_every=1, progress=False,
                           kernel_layout="arrays")
    assert np.all(traj.status == 0), (scene, method, traj.status)
    assert np.all(np.isfinite(traj.positions))
