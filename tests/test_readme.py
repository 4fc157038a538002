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


def _readme_table():
    import importlib.util

    spec = importlib.util.spec_from_file_location("performance_tables",
                                                  README.parent / "benchmarks" / "performance_tables.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_scaling_table_recovers_a_known_cost_law():
    """Rates of a made-up card where a step costs 2 us + N^2 E / 1e10 s: the table's times and exponents
    must be those of the law, worked out here by hand."""
    rows = [{"n": n, "ensembles": e, "precision": "float64", "model": "rpy",
             "rk4_steps_per_s": e / (2e-6 + n * n * e / 1e10)} for n in (4, 8) for e in (1, 10**6)]
    lines = _readme_table().scaling(rows).splitlines()
    assert lines[0] == "| N | pairs | us a step, E = 1 | us a step, E = 1e6 | pair-steps/s, E = 1e6 | exponent of N |"
    assert lines[2] == "| 4 | 6 | 2 | 1.6e3 | 3.75e9 | - |"  # 2 us + 1.6e-3 s; 6 pairs x 1e6 / 1.602e-3 s
    assert lines[3] == "| 8 | 28 | 2.01 | 6.4e3 | 4.37e9 | 2.00 |"


def test_gpu_table_is_the_one_its_record_gives():
    """The README's GPU performance tables must be the rows of the records they name, not hand-copied numbers."""
    import re

    root = README.parent
    text = README.read_text()
    section = text.split("## Performance\n", 1)[1].split("\n## ", 1)[0]
    record = re.search(r"rows in\s+`(benchmarks/records/bench_gpu_[^`]+\.jsonl)`", section).group(1)
    module = _readme_table()
    rows = module.load_rows(root / record)
    assert module.table(rows) in section
    grids = re.findall(r"grid rows in\s+`(benchmarks/records/bench_gpu_[^`]+\.jsonl)`", section)
    assert len(grids) == 2
    for grid in grids:
        rows = module.load_rows(root / grid)
        assert module.grid(rows) in section
    scaled = re.search(r"scaling rows in\s+`(benchmarks/records/bench_gpu_[^`]+\.jsonl)`", section).group(1)
    rows = module.load_rows(root / scaled)
    assert module.scaling(rows) in section
