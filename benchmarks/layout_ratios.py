"""Which CPU kernel is fastest, from bench records that timed several layouts in the same run.

    python benchmarks/layout_ratios.py RUN_A.json[,RUN_A_MORE.json] RUN_B.json[,...] [--against packed]

Each argument is one run (comma-joined records of the same run are merged).  One Markdown line per
(model, precision), one column per N: the rate of ``--against`` divided by the fastest other layout
of the same run, as min-max over the runs (above 1: ``--against`` is ahead), with that layout's
name where it is the same in every run.
"""

import argparse
import json


def _rates(paths: str) -> dict:
    rates = {}
    for path in paths.split(","):
        with open(path) as fh:
            for row in json.load(fh)["rows"]:
                rates.setdefault((row["model"], row["precision"], row["n"]), {})[row["layout"]] = row["rk4_steps_per_s"]
    return rates


def table(runs: list, against: str = "packed") -> str:
    ratios = {}
    for run in map(_rates, runs):
        for key, by_layout in run.items():
            if against in by_layout and len(by_layout) > 1:
                other = max((lay for lay in by_layout if lay != against), key=by_layout.get)
                ratios.setdefault(key, []).append((by_layout[against] / by_layout[other], other))
    ns = sorted({n for _, _, n in ratios})
    lines = ["| model | precision | " + " | ".join(f"N = {n}" for n in ns) + " |",
             "|---|---|" + "---|" * len(ns)]
    for model, precision in sorted({(m, p) for m, p, _ in ratios}):
        cells = []
        for n in ns:
            got = ratios.get((model, precision, n), [])
            if not got:
                cells.append("-")
                continue
            lo, hi = min(r for r, _ in got), max(r for r, _ in got)
            names = {name for _, name in got}
            cells.append((f"{lo:.2f}" if len(got) == 1 else f"{lo:.2f}-{hi:.2f}")
                         + (f" ({names.pop()})" if len(names) == 1 else ""))
        lines.append(f"| {model} | {precision} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", help="one run each: a record, or comma-joined records of one run")
    parser.add_argument("--against", default="packed",
                        help="the layout compared with the fastest other (default packed)")
    args = parser.parse_args(argv)
    print(table(args.runs, args.against))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
