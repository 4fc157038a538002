"""docs/performance.md: every generated table is what ``benchmarks/performance_tables.py`` makes of the records
it names, not hand-copied numbers; the tables outside the markers are the few written by hand."""

import importlib.util
import json
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "performance.md"
HAND_WRITTEN = ("| target | measured | status |",)
"""Header lines of the tables of docs/performance.md that are written by hand (from the generated ones)."""


def _tables_module():
    spec = importlib.util.spec_from_file_location("performance_tables", ROOT / "benchmarks" / "performance_tables.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _headers(text: str) -> list[str]:
    """The header line of every Markdown table in ``text``."""
    lines = text.splitlines()
    return [line for k, line in enumerate(lines)
            if line.startswith("|") and (k == 0 or not lines[k - 1].startswith("|"))]


def test_every_marked_table_is_the_one_its_records_give():
    module = _tables_module()
    tables = module.marked_tables(DOC.read_text())
    assert {t["kind"] for t in tables} == set(module.KINDS)  # every kind of table is in use, and checked
    assert len(tables) == 7
    for t in tables:
        for record in t["records"]:
            assert (ROOT / record).is_file(), record
        assert t["body"] == module.generate(t["kind"], t["records"]), (t["kind"], t["records"])


def test_every_other_table_is_written_by_hand_on_purpose():
    module = _tables_module()
    assert _headers(module.MARKED.sub("", DOC.read_text())) == list(HAND_WRITTEN)


def test_rewrite_puts_back_what_the_record_gives_and_check_names_it(tmp_path, capsys):
    module = _tables_module()
    text = DOC.read_text()
    assert module.rewrite(text) == text
    edited = text.replace("| 3 | 1e6 | **1.31e10** |", "| 3 | 1e6 | **1.32e10** |", 1)
    assert edited != text and module.rewrite(edited) == text
    copy = tmp_path / "performance.md"
    copy.write_text(edited)
    assert module.main(["--check", str(copy)]) == 1
    assert "layouts benchmarks/records/bench_gpu_h100_exchange_2026-12-14.jsonl" in capsys.readouterr().out
    assert module.main(["--rewrite", str(copy)]) == 0 and copy.read_text() == text
    assert module.main(["--check", str(copy)]) == 0


def test_scaling_table_recovers_a_known_cost_law():
    """Rates of a made-up card where a step costs 2 us + N^2 E / 1e10 s: the table's times and exponents
    must be those of the law, worked out here by hand."""
    rows = [{"n": n, "ensembles": e, "precision": "float64", "model": "rpy",
             "rk4_steps_per_s": e / (2e-6 + n * n * e / 1e10)} for n in (4, 8) for e in (1, 10**6)]
    lines = _tables_module().scaling(rows).splitlines()
    assert lines[0] == "| N | pairs | us a step, E = 1 | us a step, E = 1e6 | pair-steps/s, E = 1e6 | exponent of N |"
    assert lines[2] == "| 4 | 6 | 2 | 1.6e3 | 3.75e9 | - |"  # 2 us + 1.6e-3 s; 6 pairs x 1e6 / 1.602e-3 s
    assert lines[3] == "| 8 | 28 | 2.01 | 6.4e3 | 4.37e9 | 2.00 |"


def test_split_table_shows_the_best_split_where_it_did_not_lose():
    rows = [{"n": n, "ensembles": e, "precision": "float64", "lanes_per_sphere": k, "rk4_steps_per_s": rate}
            for n, e, k, rate in [(8, 1, 1, 1e5), (8, 1, 4, 2e5), (8, 1, 8, 3e5),   # K = 8 wins: 3.0x
                                  (32, 1, 1, 4e4), (32, 1, 2, 3e4),                  # the split lost: no row
                                  (64, 100, 1, 5e6)]]                                # no split timed: no row
    assert _tables_module().split(rows).splitlines()[2:] == ["| 8 | 1 | 1e5 | 3e5 (8) | 3.0x |"]


def test_cpu_table_takes_each_column_from_its_record(tmp_path):
    one = {"rows": [{"n": 3, "precision": "float64", "rk4_steps_per_s": 1.234e7, "speedup_vs_numpy": 87.6,
                     "peak_fraction": 0.2971},
                    {"n": 3, "precision": "float32", "rk4_steps_per_s": 2e7, "speedup_vs_numpy": 150.2,
                     "peak_fraction": 0.45}]}
    two = {"rows": [{"n": 3, "precision": "float64", "rk4_steps_per_s": 1.5e7, "speedup_vs_jax": 47.39}]}
    scaling = {"rows": [{"n": 3, "precision": "float64", "ratio_median": 1.874, "ratio_min": 1.586,
                         "ratio_max": 2.134}]}
    paths = []
    for name, record in (("one", one), ("two", two), ("scaling", scaling)):
        paths.append(tmp_path / f"{name}.json")
        paths[-1].write_text(json.dumps(record))
    lines = _tables_module().generate("cpu", [str(p) for p in paths], root=tmp_path).splitlines()
    assert lines[2:] == ["| 3 | float64 | 1.23e7 | 88 | 29.7 | 1.50e7 | 47.4 | 1.87 [1.59, 2.13] |",
                         "| 3 | float32 | 2.00e7 | 150 | 45.0 | - | - | - |"]
