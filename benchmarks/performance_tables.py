"""The README's GPU tables, as Markdown, from the rows of ``gpu_session.py OUT readme`` (or ``bench``).

    python benchmarks/performance_tables.py benchmarks/records/bench_gpu_h100_2026-12-14.jsonl
    python benchmarks/performance_tables.py --grid benchmarks/records/bench_gpu_h100_grid_2026-12-14.jsonl
    python benchmarks/performance_tables.py --scaling benchmarks/records/bench_gpu_h100_grid_2026-12-14.jsonl

``--grid``: one line per (N, E), one column per (precision, model): the
auto layout's rate and, in brackets, its ratio to JAX (OOM: the peer ran out
of device memory).  Otherwise:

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
import sys


def _g(x: float, digits: int = 3) -> str:
    """``x`` to ``digits`` significant digits, exponents as in the README (2.62e8)."""
    return f"{x:.{digits}g}".replace("e+0", "e").replace("e+", "e")


def _ensembles(e: int) -> str:
    """E as in the README's tables: 1, 100, 1e3, 1e4, ..."""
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


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("records", nargs="+", help="records: JSON-lines rows of gpu_session.py or bench -o JSON")
    p.add_argument("--grid", action="store_true", help="the (N, E) x (precision, model) grid table")
    p.add_argument("--scaling", action="store_true", help="time a step against N and E, float64 RPY (scaling)")
    a = p.parse_args(argv)
    rows = load_rows(*a.records)
    print(scaling(rows) if a.scaling else grid(rows) if a.grid else table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
