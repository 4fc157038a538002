"""Result objects print in a line or two: their arrays by shape and type, small ones in full."""

import numpy as np

import warp_vortex as wv


def test_results_print_their_arrays_by_shape():
    scene = wv.Scene(3, 10.0, 10.0)
    stab = wv.stability(scene)
    traj = wv.simulate(scene, wv.perturbed_clusters(scene, 8, 0.01), 20.0, record_every=10)
    cycle = wv.limit_cycle(traj)
    fit = wv.fit_harmonics(traj, omega=0.2)
    for obj, shown in ((stab, "jacobian=<float64 (6, 6)>"), (cycle, "periodic=<bool (8,)>"),
                       (fit, "<float64 (8,")):
        text = repr(obj)
        assert shown in text and len(text) < 800 and "\n" not in text, text
    assert "modes=<complex128 (6, 6)>" in repr(stab) and "tolerance=9.99" in repr(stab)
    small = wv.limit_cycle(wv.simulate(scene, wv.perturbed_clusters(scene, 2, 0.01), 20.0, record_every=10))
    assert "periodic=[False, False]" in repr(small)   # small arrays in full
    assert np.array_equal(small.periodic, [False, False])
