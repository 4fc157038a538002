"""Two stability maps of the same study, cell by cell: which steps agree, and how far the errors move.

Run: python docs/results/compare_maps.py docs/data/stability_map.h5 docs/data/stability_map_avx512_2026-12-19.h5
(both written by ``warp-vortex study sweeps/stability_map.toml``, on different hosts).
"""

import sys

import h5py
import numpy as np

STEPS = ("largest_stable_dt", "largest_accurate_dt", "failing_dt")
COUNTS = ("failing_survivors",)
ERRORS = ("phase_error", "accurate_phase_error", "reference_phase_error")


def label(f, index) -> str:
    """'model method gap' of a (model, method, gap) cell."""
    names = [f.attrs["models"][index[0]], f.attrs["methods"][index[1]], f"gap {f['contact_gap'][index[2]]:g}"]
    return " ".join(v.decode() if isinstance(v, bytes) else str(v) for v in names)


def same(x, y):
    return (x == y) | (np.isnan(x) & np.isnan(y))


def main(a_path: str, b_path: str) -> None:
    with h5py.File(a_path, "r") as a, h5py.File(b_path, "r") as b:
        if a.attrs["study_text"] != b.attrs["study_text"]:
            raise SystemExit(f"{a_path} and {b_path} are maps of different studies")
        for name, path, f in (("A", a_path, a), ("B", b_path, b)):
            print(f"{name}: {path}, created {f.attrs['created']}, git {f.attrs['git_revision'][:7]}, "
                  f"Warp {f.attrs['warp_version']}")
        for key in STEPS + COUNTS:
            x, y = a[key][()], b[key][()]
            differ = np.argwhere(~same(x, y))
            print(f"{key}: {len(differ)} of {x.size} cells differ")
            for i in map(tuple, differ):
                print(f"    {label(a, i)}: {x[i]:.3g} / {y[i]:.3g}")
        for key in ERRORS:
            x, y = a[key][()], b[key][()]
            rel = np.abs(x - y) / np.abs(x)
            print(f"{key}: largest relative difference {np.nanmax(rel):.2g}; cells beyond 1 %: "
                  f"{int(np.sum(rel > 0.01))}, beyond 10 %: {int(np.sum(rel > 0.1))}")
            for i in map(tuple, np.argwhere(rel > 0.1)):
                cell = label(a, i) if x.ndim == 3 else f"{a.attrs['models'][i[0]]} gap {a['contact_gap'][i[1]]:g}"
                print(f"    {cell}: {x[i]:.3g} / {y[i]:.3g} rad")


if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[1] in ("-h", "--help"):
        print(__doc__)
        raise SystemExit(0 if len(sys.argv) == 2 else 2)
    main(*sys.argv[1:])
