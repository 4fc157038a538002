"""Throughput figure from benchmark records: ensemble-steps/s against E and against N, with the peers.

Usage: python benchmarks/plot_bench.py OUT.png RECORD [RECORD ...]

A record is a ``warp-vortex bench -o`` JSON file (its rows carry the device
name at the top level), a JSON-lines file of rows each with ``device_name``
(``benchmarks/gpu_session.py``), or a JSON-lines file of the JAX peer alone
(``benchmarks/jax_peer_rates.py``: rows with ``batch``; only the variant that
``warp-vortex bench`` times, ``bench.JAX_LAYOUTS`` with unroll ``bench.JAX_UNROLL``
and the step count compiled in, is drawn, labelled as a separate run).

Top row float64, bottom row float32; left: RK4 ensemble-steps/s against E for
N = 3 (circles) and 8 (squares), for the devices measured at several E; right:
against N at the largest E measured per device, implementation and N.  Colour: the implementation
(Warp's fastest layout measured at the point, and the NumPy, JAX and CuPy peers); line style: the device (and
the CPU threads); on the right the Warp marker names the layout.  JAX rates
come only from rows that name the peer's layout (``jax_layout``) or from
peer-alone records: the earlier ones were timed wrongly.  A row of a later
record replaces one of an earlier record with the same device, precision, N,
E, layout and threads (e.g. a newer kernel measured at a few points over a
whole table); a peer shows its fastest rate over all records.
"""

import pathlib
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.ticker import FixedLocator, NullLocator, ScalarFormatter  # noqa: E402
from performance_tables import has_valid_jax_rate, load_rows  # noqa: E402  (this script's folder)

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from warp_vortex.bench.harness import JAX_LAYOUTS, JAX_UNROLL  # noqa: E402

COLOURS = {"Warp": "tab:blue", "JAX": "tab:green", "JAX (peer alone, separate run)": "tab:olive",
           "CuPy": "tab:red", "NumPy": "tab:gray"}
LAYOUT_MARKERS = {"registers": "o", "lanes": "s", "arrays": "^", "packed": "P"}
PEER_MARKER = "D"
N_MARKERS = {3: "o", 8: "s"}
DEVICE_STYLES = ("-", "--", ":", "-.")


def device_label(row: dict) -> str:
    """The device as the legend names it: the card, or the CPU with its threads."""
    name = row["device_name"].replace("NVIDIA ", "")
    threads = row.get("threads", 1)
    return f"{name}, {threads} thread{'s' if threads > 1 else ''}" if name == "CPU" else name


def points(rows: list[dict]) -> dict:
    """{(precision, device, implementation): {(n, e): (rate, warp layout or None)}}: Warp's fastest layout
    measured at each point among the latest rows (:func:`latest`), each peer's fastest among all rows."""
    out = {}

    def put(row, implementation, rate, layout=None):
        key = (row["precision"], device_label(row), implementation)
        old = out.setdefault(key, {}).get((row["n"], row["ensembles"]))
        if old is None or rate > old[0]:
            out[key][row["n"], row["ensembles"]] = (rate, layout)

    newest = {id(r) for r in latest(rows)}
    for r in rows:
        if "batch" in r:  # the JAX peer alone
            if r["batch"] in JAX_LAYOUTS and r.get("unroll") == JAX_UNROLL and r.get("static_steps"):
                put(r, "JAX (peer alone, separate run)", r["ensemble_steps_per_s"])
            continue
        if r.get("model", "rpy") != "rpy":
            continue
        if id(r) in newest:
            put(r, "Warp", r["rk4_steps_per_s"], r.get("layout"))
        if has_valid_jax_rate(r):
            put(r, "JAX", r["jax_rk4_steps_per_s"])
        for peer in ("CuPy", "NumPy"):
            if f"{peer.lower()}_rk4_steps_per_s" in r:
                put(r, peer, r[f"{peer.lower()}_rk4_steps_per_s"])
    return out


def latest(rows: list[dict]) -> list[dict]:
    """``rows`` with each (device, precision, N, E, layout, threads) kept from its last occurrence only."""
    keep = {}
    for r in rows:
        kind = ("peer alone", r["batch"], r.get("unroll"), r.get("static_steps")) if "batch" in r else r.get("layout")
        keep[(r["device_name"], r["precision"], r["n"], r["ensembles"], kind, r.get("threads", 1))] = r
    return list(keep.values())


def main(png: str, paths: list[str]) -> None:
    series = points(load_rows(*paths))
    devices = list(dict.fromkeys(device for _, device, _ in series))
    styles = {device: DEVICE_STYLES[k % len(DEVICE_STYLES)] for k, device in enumerate(devices)}
    precisions = [p for p in ("float64", "float32") if any(key[0] == p for key in series)]
    fig, axes = plt.subplots(len(precisions), 2, figsize=(13, 5.2 * len(precisions)), squeeze=False)
    for (ax_e, ax_n), precision in zip(axes, precisions):
        for (prec, device, implementation), at in series.items():
            if prec != precision:
                continue
            line = {"color": COLOURS[implementation], "ls": styles[device], "lw": 1.3, "ms": 5}
            for n, marker in N_MARKERS.items():
                xy = sorted((e, rate) for (m, e), (rate, _) in at.items() if m == n)
                if len(xy) > 1:  # a device measured at one E (the CPU records) shows on the right only
                    ax_e.loglog(*zip(*xy), marker=marker, **line)
            largest = {}
            for (n, e), value in at.items():
                if e >= largest.get(n, (0,))[0]:
                    largest[n] = (e, *value)
            xy = sorted((n, rate, layout) for n, (_, rate, layout) in largest.items())
            ax_n.loglog([x for x, _, _ in xy], [y for _, y, _ in xy], **line)
            for n, rate, layout in xy:
                ax_n.loglog([n], [rate], marker=LAYOUT_MARKERS.get(layout, PEER_MARKER), color=line["color"],
                            ms=5, ls="none")
        ax_e.set_xlabel("ensembles E")
        ax_e.set_title(f"{precision}: RK4, RPY, against the batch size (N = 3 circles, N = 8 squares)", fontsize=9)
        ax_n.set_xlabel("spheres per ensemble N")
        ax_n.set_title(f"{precision}: against N, each at the largest E it was measured at", fontsize=9)
        ns = sorted({n for at in series.values() for n, _ in at})
        ax_n.xaxis.set_major_locator(FixedLocator(ns))
        ax_n.xaxis.set_minor_locator(NullLocator())
        ax_n.xaxis.set_major_formatter(ScalarFormatter())
        for ax in (ax_e, ax_n):
            ax.set_ylabel("ensemble-steps per second")
            ax.grid(True, which="both", lw=0.3)
    implementations = [i for i in COLOURS if any(key[2] == i for key in series)]
    handles = [Line2D([], [], color=COLOURS[i], lw=2, label=i) for i in implementations]
    handles += [Line2D([], [], color="k", ls=styles[d], lw=1.3, label=d) for d in devices]
    handles += [Line2D([], [], color=COLOURS["Warp"], marker=m, ls="none", label=f"Warp {layout} (right)")
                for layout, m in LAYOUT_MARKERS.items()]
    handles.append(Line2D([], [], color="k", marker=PEER_MARKER, ls="none", label="a peer (right)"))
    fig.legend(handles=handles, loc="lower center", ncol=5, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    fig.savefig(png, dpi=130)


if __name__ == "__main__":
    if len(sys.argv) < 3 or sys.argv[1] in ("-h", "--help"):
        print(__doc__)
        sys.exit(0 if len(sys.argv) > 1 and sys.argv[1] in ("-h", "--help") else 2)
    main(sys.argv[1], sys.argv[2:])
