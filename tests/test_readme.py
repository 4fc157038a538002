"""The README's Python examples run as written (ensemble counts reduced) and say what they claim."""

import pathlib

import numpy as np

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"


def _block(heading):
    text = README.read_text()
    return text.split(f"## {heading}\n\n```python\n", 1)[1].split("```", 1)[0]


def test_use_example_runs_into_the_limit_cycle():
    scope = {}
    exec(compile(_block("Use").replace("count=1000", "count=4"), "README:Use", "exec"), scope)
    assert np.all(scope["traj"].status == 0)
    assert np.all(scope["cycle"].mean_frequency > 1.4)
    cycle = scope["wv"].limit_cycle(scope["traj"], start=600.0)  # the example's window: past every transition
    assert cycle.periodic.all() and np.all(cycle.transition_time < 600.0)
    assert np.allclose(cycle.mean_frequency, scope["cycle"].mean_frequency, rtol=1e-6)


def test_stability_example_gives_the_even_n_table():
    import warp_vortex as wv

    scope = {"wv": wv, "scene": wv.Scene(4, 10.0, 10.0)}
    exec(compile(_block("Linear stability of regular clusters"), "README:stability", "exec"), scope)
    assert scope["res"].counts == {"i": 1, "ii": 2, "iii": 1, "iv": 2, "v": 2}
