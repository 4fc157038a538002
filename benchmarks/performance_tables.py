"""The generated tables of docs/performance.md, as Markdown, from the benchmark records they name.

    python benchmarks/performance_tables.py benchmarks/records/bench_gpu_h100_exchange_2026-12-14.jsonl
    python benchmarks/performance_tables.py --grid benchmarks/records/bench_gpu_h100_grid_2026-12-14.jsonl
    python benchmarks/performance_tables.py --scaling benchmarks/records/bench_gpu_h100_grid_2026-12-14.jsonl
    python benchmarks/performance_tables.py --split benchmarks/records/split_h100_2026-12-14.jsonl
    python benchmarks/performance_tables.py --cpu ONE_THREAD.json TWO_THREADS.json CPU_SCALING.json
    python benchmarks/performance_tables.py --rewrite docs/performance.md   # every marked table, in place
    python benchmarks/performance_tables.py --check docs/performance.md     # exit 1 where one differs

Marked tables: in a Markdown file, a table between the comments

    <!-- table: KIND RECORD [RECORD ...] -->
    | ... |
    <!-- end table -->

is the output of KIND (:data:`KINDS`: ``layouts`` (the default above), ``grid``, ``scaling``, ``split``,
``cpu``) on the RECORDs, paths from the repository root.  ``--rewrite`` replaces each such table by what
the records give now; ``--check`` names the ones that differ (``tests/test_performance_doc.py`` checks
every marked table of docs/performance.md the same way).

The GPU rows are those of ``gpu_session.py OUT readme`` (or ``bench``).  ``--grid``: one line per (N, E),
one column per (precision, model): the auto layout's rate and, in brackets, its ratio to JAX (OOM: the
peer ran out of device memory).  ``layouts`` (no option):

One line per (N, E): the float64 rate of each layout measured (bold: the one
``kernel_layout="auto"`` runs, i.e. the first layout of the row's ``bench``
call), its fraction of the FP64 peak and the CuPy peer; then the float32 rate
of the auto layout.  A row whose ensembles froze while timed is shown in
parentheses with a dagger.

A JAX rate counts only from rows that name the peer's layout (``jax_layout``):
the rows before it timed a JAX compile into the calibration and hence one step
a sample, mostly call overhead, so their JAX rates are shown as "-".
"""

import argparse
import json
import math
import pathlib
import re
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
"""The repository root: marked tables name their records from here."""


def _g(x: float, digits: int = 3) -> str:
    """``x`` to ``digits`` significant digits, exponents as in the tables (2.62e8)."""
    return f"{x:.{digits}g}".replace("e+0", "e").replace("e+", "e")


def _ensembles(e: int) -> str:
    """E as in the tables: 1, 100, 1e3, 1e4, ..."""
    return f"{e:.0e}".replace("e+0", "e") if e > 100 else str(e)


def _rate(row: dict) -> str:
    text = _g(row["rk4_steps_per_s"])
    return text if row.get("running_fraction", 1.0) == 1.0 else f"({text})†"


def has_valid_jax_rate(row: dict) -> bool:
    """Whether the row's JAX rate counts: only rows that name the peer's layout (see the module doc)."""
    return "jax_layout" in row


def jax_ratio(row: dict) -> str | None:
    """The row's ratio to the JAX peer as ``12.3x``, ``OOM``, or None where it has no valid one."""
    if has_valid_jax_rate(row):
        return f"{row['speedup_vs_jax']:.3g}x"
    if "jax_error" in row and "jax_layout_rates" in row:
        return "OOM"
    return None


def table(rows: list[dict]) -> str:
    by_key = {}
    for row in rows:
        by_key.setdefault((row["n"], row["ensembles"], row["precision"]), []).append(row)
    lines = ["| N | E | float64 registers | float64 lanes | % FP64 peak | CuPy float64 | float32 (layout) |",
             "|" + "---|" * 7]
    for n, e in sorted({(n, e) for n, e, _ in by_key}):
        cells = [str(n), _ensembles(e)]
        f64 = by_key.get((n, e, "float64"), [])
        auto = f64[0] if f64 else None
        for layout in ("registers", "lanes"):
            row = next((r for r in f64 if r["layout"] == layout), None)
            cells.append("-" if row is None else (f"**{_rate(row)}**" if row is auto else _rate(row)))
        if auto is None:
            cells += ["-"] * 2
        else:
            cells.append(f"{100 * auto['peak_fraction']:.1f}" if "peak_fraction" in auto else "-")
            cells.append(_g(auto["cupy_rk4_steps_per_s"], 2) if "cupy_rk4_steps_per_s" in auto
                         else ("out of memory" if "cupy_error" in auto else "-"))
        f32 = by_key.get((n, e, "float32"), [])
        cells.append(f"{_rate(f32[0])} ({f32[0]['layout']})" if f32 else "-")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def grid(rows: list[dict]) -> str:
    columns = sorted({(r["precision"], r["model"]) for r in rows}, key=lambda c: (c[0] != "float64", c[1]))
    cell = {(r["n"], r["ensembles"], r["precision"], r["model"]): r for r in rows}
    lines = ["| N | E | " + " | ".join(f"{p} {m}" for p, m in columns) + " |", "|" + "---|" * (2 + len(columns))]
    for n, e in sorted({(r["n"], r["ensembles"]) for r in rows}):
        cells = [str(n), _ensembles(e)]
        for p, m in columns:
            row = cell.get((n, e, p, m))
            if row is None:
                cells.append("-")
                continue
            peer = jax_ratio(row)
            cells.append(_rate(row) if peer is None else f"{_rate(row)} ({peer})")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def scaling(rows: list[dict], precision: str = "float64", model: str = "rpy") -> str:
    """One line per N: the time of one RK4 step (us) at each E, then at the largest E the pair-steps/s
    (ensemble-steps/s times the N (N - 1) / 2 pairs) and the local exponent p of cost ~ N^p against the
    previous N (p = 2 for a fixed rate a pair at large N; from N = 3 to 8 the pair count alone gives 2.28)."""
    rate = {(r["n"], r["ensembles"]): r["rk4_steps_per_s"] for r in rows
            if r["model"] == model and r["precision"] == precision}
    es = sorted({e for _, e in rate})
    ns = sorted({n for n, _ in rate})
    big = es[-1]
    head = ["N", "pairs"] + [f"us a step, E = {_ensembles(e)}" for e in es]
    head += [f"pair-steps/s, E = {_ensembles(big)}", "exponent of N"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for k, n in enumerate(ns):
        pairs = n * (n - 1) // 2
        cells = [str(n), str(pairs)]
        cells += [_g(1e6 * e / rate[n, e]) if (n, e) in rate else "-" for e in es]
        cells.append(_g(rate[n, big] * pairs) if (n, big) in rate else "-")
        prev = ns[k - 1] if k else None
        if prev is None or (n, big) not in rate or (prev, big) not in rate:
            cells.append("-")
        else:
            cells.append(f"{math.log(rate[prev, big] / rate[n, big]) / math.log(n / prev):.2f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def split(rows: list[dict], precision: str = "float64") -> str:
    """One line per (N, E) where a lane split K > 1 was timed and its best K ran at least as fast as K = 1
    (the rows of ``gpu_session.py OUT split``; E first, then N): the K = 1 rate, the best split's rate and K,
    and their ratio.  Where every split lost, K = 1 is kept and the row is not shown."""
    rate = {}
    for r in rows:
        if r["precision"] == precision:
            rate.setdefault((r["n"], r["ensembles"]), {})[r["lanes_per_sphere"]] = r["rk4_steps_per_s"]
    lines = ["| N | E | K = 1 | split (K) | gain |", "|" + "---|" * 5]
    for n, e in sorted(rate, key=lambda key: (key[1], key[0])):
        by_k = rate[n, e]
        splits = {k: v for k, v in by_k.items() if k > 1}
        if 1 not in by_k or not splits:
            continue
        best = max(splits, key=splits.get)
        if splits[best] < by_k[1]:
            continue
        lines.append(f"| {n} | {_ensembles(e)} | {_g(by_k[1])} | {_g(splits[best])} ({best}) | "
                     f"{splits[best] / by_k[1]:.1f}x |")
    return "\n".join(lines)


def _e2(x: float) -> str:
    """``x`` to three significant digits, trailing zeros kept (1.50e7)."""
    return f"{x:.2e}".replace("e+0", "e").replace("e+", "e")


def cpu(one: dict, two: dict, scaling_record: dict) -> str:
    """One line per (precision, N) of the one-thread ``bench -o`` record ``one`` (with its NumPy peer): the
    rate, its ratio to NumPy on the same core and its fraction of the measured reference; then the rate of
    the two-thread record ``two`` and its ratio to the JAX peer of that run; then the median [min, max] of
    the 2 / 1 thread ratios of the ``cpu_scaling.py`` record (float64 only).  "-" where a record has no such
    row."""
    two_rows = {(r["n"], r["precision"]): r for r in two["rows"]}
    ratios = {(r["n"], r["precision"]): r for r in scaling_record["rows"]}
    lines = ["| N | precision | ensemble-steps/s, 1 thread | / NumPy, one core | % of the reference, 1 thread "
             "| 2 threads | / JAX | 2 / 1 threads |", "|" + "---|" * 8]
    for r in sorted(one["rows"], key=lambda r: (r["precision"] != "float64", r["n"])):
        key = (r["n"], r["precision"])
        cells = [str(r["n"]), r["precision"], _e2(r["rk4_steps_per_s"]), f"{r['speedup_vs_numpy']:.0f}",
                 f"{100 * r['peak_fraction']:.1f}"]
        t = two_rows.get(key)
        cells += ["-", "-"] if t is None else [_e2(t["rk4_steps_per_s"]), f"{t['speedup_vs_jax']:.1f}"]
        q = ratios.get(key)
        cells.append("-" if q is None else f"{q['ratio_median']:.2f} [{q['ratio_min']:.2f}, {q['ratio_max']:.2f}]")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def load_rows(*paths) -> list[dict]:
    """The rows of the records, in order: JSON-lines files of rows that each carry ``device_name``
    (``gpu_session.py``'s ``bench_rows.jsonl``) or ``warp-vortex bench -o`` JSON records (their device
    name and date are copied into each row)."""
    rows = []
    for path in map(str, paths):
        with open(path) as fh:
            if path.endswith(".jsonl"):
                rows += [json.loads(line) for line in fh if line.strip()]
            else:
                record = json.load(fh)
                rows += [{**row, "device_name": record["device_name"], "date": record["date"]}
                         for row in record["rows"]]
    return rows


def _json(path) -> dict:
    with open(path) as fh:
        return json.load(fh)


KINDS = {
    "layouts": lambda paths: table(load_rows(*paths)),
    "grid": lambda paths: grid(load_rows(*paths)),
    "scaling": lambda paths: scaling(load_rows(*paths)),
    "split": lambda paths: split(load_rows(*paths)),
    "cpu": lambda paths: cpu(*map(_json, paths)),
}
"""Kind of a marked table -> the function of its records' paths that gives it."""

MARKED = re.compile(r"<!-- table: (?P<kind>[\w-]+) (?P<records>[^>]+?) -->\n(?P<body>.*?)\n?<!-- end table -->",
                    re.DOTALL)
"""A marked table: its kind, its records (paths from :data:`ROOT`, separated by spaces) and the table."""


def marked_tables(text: str) -> list[dict]:
    """The marked tables of a Markdown text, in order: ``kind``, ``records`` (paths as written), ``body``
    (the table as it stands) and ``span`` (its place in the text, markers included)."""
    return [{"kind": m["kind"], "records": m["records"].split(), "body": m["body"].strip("\n"), "span": m.span()}
            for m in MARKED.finditer(text)]


def generate(kind: str, records: list[str], root=ROOT) -> str:
    """The table of ``kind`` from the records at ``records`` (paths from ``root``)."""
    if kind not in KINDS:
        raise ValueError(f"table kind {kind!r} is unknown; known: {', '.join(KINDS)}")
    return KINDS[kind]([pathlib.Path(root) / path for path in records])


def rewrite(text: str, root=ROOT) -> str:
    """``text`` with every marked table replaced by what its records give."""
    out, last = [], 0
    for t in marked_tables(text):
        start, end = t["span"]
        out += [text[last:start], f"<!-- table: {t['kind']} {' '.join(t['records'])} -->\n",
                generate(t["kind"], t["records"], root), "\n<!-- end table -->"]
        last = end
    return "".join(out) + text[last:]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("records", nargs="+", help="records (JSON-lines rows of gpu_session.py or bench -o JSON), "
                   "or with --rewrite / --check the Markdown files")
    kind = p.add_mutually_exclusive_group()
    kind.add_argument("--grid", action="store_true", help="the (N, E) x (precision, model) grid table")
    kind.add_argument("--scaling", action="store_true", help="time a step against N and E, float64 RPY (scaling)")
    kind.add_argument("--split", action="store_true", help="lane splits that beat K = 1 (gpu_session.py split)")
    kind.add_argument("--cpu", action="store_true", help="CPU table: one-thread bench, two-thread bench with "
                      "JAX, cpu_scaling.py record")
    kind.add_argument("--rewrite", action="store_true", help="rewrite the marked tables of the Markdown files")
    kind.add_argument("--check", action="store_true", help="exit 1 if a marked table differs from its records")
    a = p.parse_args(argv)
    if a.rewrite or a.check:
        stale = []
        for path in map(pathlib.Path, a.records):
            text = path.read_text()
            new = rewrite(text)
            if new != text:
                stale += [f"{path}: {t['kind']} {' '.join(t['records'])}" for t, u in
                          zip(marked_tables(text), marked_tables(new)) if t["body"] != u["body"]]
                if a.rewrite:
                    path.write_text(new)
        for line in stale:
            print(("rewrote " if a.rewrite else "differs from its records: ") + line)
        return 1 if stale and a.check else 0
    if a.cpu and len(a.records) != 3:
        p.error("--cpu takes three records: one-thread bench, two-thread bench, cpu_scaling.py")
    name = "grid" if a.grid else "scaling" if a.scaling else "split" if a.split else "cpu" if a.cpu else "layouts"
    print(KINDS[name](a.records))
    return 0


if __name__ == "__main__":
    sys.exit(main())
