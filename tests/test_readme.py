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


def test_stability_example_gives_the_even_n_table():
    import warp_vortex as wv

    scope = {"wv": wv, "scene": wv.Scene(4, 10.0, 10.0)}
    exec(compile(_block("Linear stability of regular clusters"), "README:stability", "exec"), scope)
    assert scope["res"].counts == {"i": 1, "ii": 2, "iii": 1, "iv": 2, "v": 2}


def test_gpu_table_is_the_one_its_record_gives():
    """The README's GPU performance tables must be the rows of the records they name, not hand-copied numbers."""
    import importlib.util
    import json
    import re

    root = README.parent
    text = README.read_text()
    section = text.split("## Performance\n", 1)[1].split("\n## ", 1)[0]
    record = re.search(r"rows in\s+`(benchmarks/bench_gpu_[^`]+\.jsonl)`", section).group(1)
    spec = importlib.util.spec_from_file_location("readme_table", root / "benchmarks" / "readme_table.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    rows = [json.loads(line) for line in (root / record).read_text().splitlines() if line.strip()]
    assert module.table(rows) in section
    grids = re.findall(r"grid rows in\s+`(benchmarks/bench_gpu_[^`]+\.jsonl)`", section)
    assert len(grids) == 2
    for grid in grids:
        rows = [json.loads(line) for line in (root / grid).read_text().splitlines() if line.strip()]
        assert module.grid(rows) in section
