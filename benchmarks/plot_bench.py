"""Throughput figure from benchmark records: ensemble-steps/s against E and against N, with the peers.

Usage: python benchmarks/plot_bench.py OUT.png RECORD [RECORD ...]

A record is a ``warp-vortex bench -o`` JSON file (its rows carry the device
name at the top level) or a JSON-lines file of rows each with ``device_name``
(``benchmarks/gpu_session.py``).  Left: RK4 ensemble-steps/s against E for
N = 3 and 8; right: against N at the largest E measured per device and N.
Warp layouts are solid lines, the JAX, CuPy and NumPy peers dashed, dash-dotted and dotted; JAX rates
only from rows that name the peer's layout (``jax_layout``), the earlier ones were timed wrongly.
A row of a later record replaces one of an earlier record with the same device, precision, N, E,
layout and threads (e.g. a newer kernel measured at a few points over a whole table).
"""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from readme_table import has_valid_jax_rate, load_rows  # noqa: E402  (this script's folder)


def series(rows: list[dict]) -> dict:
    """{(label, style): [(x_key_value, rate), ...]} for the Warp layouts and the peers."""
    out = {}
    for r in rows:
        base = f"{r['device_name'].replace('NVIDIA ', '')} {r['precision']}"
        if r["threads"] > 1:
            base += f" {r['threads']} threads"
        out.setdefault((f"{base} Warp {r['layout']}", "-"), []).append(r)
        if has_valid_jax_rate(r):
            out.setdefault((f"{base} JAX", "--"), []).append({**r, "rk4_steps_per_s": r["jax_rk4_steps_per_s"]})
        if "cupy_rk4_steps_per_s" in r:
            out.setdefault((f"{base} CuPy", "-."), []).append({**r, "rk4_steps_per_s": r["cupy_rk4_steps_per_s"]})
        if "numpy_rk4_steps_per_s" in r:
            out.setdefault((f"{base} NumPy", ":"), []).append({**r, "rk4_steps_per_s": r["numpy_rk4_steps_per_s"]})
    return out


def latest(rows: list[dict]) -> list[dict]:
    """``rows`` with each (device, precision, N, E, layout, threads) kept from its last occurrence only."""
    keep = {}
    for r in rows:
        keep[(r["device_name"], r["precision"], r["n"], r["ensembles"], r.get("layout"), r["threads"])] = r
    return list(keep.values())


def main(png: str, paths: list[str]) -> None:
    rows = latest([row for row in load_rows(*paths) if row.get("model", "rpy") == "rpy"])
    plt.rcParams["axes.prop_cycle"] = plt.cycler(color=plt.cm.tab20.colors + plt.cm.tab20b.colors)  # up to 40 series
    fig, (ax_e, ax_n) = plt.subplots(1, 2, figsize=(14, 8))
    for (label, style), sub in series(rows).items():
        for n, marker in ((3, "o"), (8, "s")):
            pts = sorted((r["ensembles"], r["rk4_steps_per_s"]) for r in sub if r["n"] == n)
            if len(pts) > 1:
                ax_e.loglog(*zip(*pts), style, marker=marker, ms=4, label=f"{label} N={n}")
        largest = {}
        for r in sub:
            if r["ensembles"] >= largest.get(r["n"], {"ensembles": 0})["ensembles"]:
                largest[r["n"]] = r
        pts = sorted((n, r["rk4_steps_per_s"]) for n, r in largest.items())
        if pts:  # a lone point (a layout at one N only, e.g. the CPU arrays kernel at N = 32) shows as its marker
            ax_n.loglog(*zip(*pts), style, marker="o", ms=4, label=label)
    ax_e.set_xlabel("ensembles E")
    ax_e.set_title("RK4, RPY: throughput against batch size (N = 3 circles, N = 8 squares)", fontsize=9)
    ax_n.set_xlabel("spheres per ensemble N")
    ax_n.set_title("RK4, RPY: throughput against N at the largest E measured", fontsize=9)
    for ax in (ax_e, ax_n):
        ax.set_ylabel("ensemble-steps per second")
        ax.grid(True, which="both", lw=0.3)
        ax.legend(fontsize=6, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.1))  # below: off the data
    fig.tight_layout()
    fig.savefig(png, dpi=130)


if __name__ == "__main__":
    if len(sys.argv) < 3 or sys.argv[1] in ("-h", "--help"):
        print(__doc__)
        sys.exit(0 if len(sys.argv) > 1 and sys.argv[1] in ("-h", "--help") else 2)
    main(sys.argv[1], sys.argv[2:])
