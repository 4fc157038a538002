"""The numbers the package produces, gathered for fingerprinting: trajectories of every model, integrator,
kernel layout and precision, the analyses of a limit cycle, the linear stability, and the datasets of the
results files that ``run -o``, ``cycle -o`` and ``sweep -o`` write.

Only the top-level API and the command line are used, so the same cases run on any layout of the package:
``python tests/fingerprint_cases.py OUT.npz`` records them (run at the commit before a refactor), and
``tests/test_fingerprints.py`` checks the package against the stored record.
"""

from __future__ import annotations

import hashlib
import os
import pathlib
import platform
import subprocess
import sys
import tempfile
import warnings

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
RECORD = HERE / "data" / "fingerprints.npz"

SKIPPED_ATTRIBUTES = ("created", "wall", "version", "revision", "sha256", "device", "host", "threads", "python",
                      "platform", "cpu", "command", "provenance", "sessions", "numpy", "scipy", "h5py")
"""Attribute names (substrings) that say where and when a file was written, not what it holds."""


def _trajectory_cases(wv) -> dict[str, np.ndarray]:
    out = {}
    scene = wv.Scene(3, 10.0, 10.0, "rpy")
    start = wv.perturbed_clusters(scene, 3, amplitude=0.01, seed=1)

    def record(name, traj):
        out[f"traj/{name}/positions"] = traj.positions
        out[f"traj/{name}/status"] = traj.status.astype(np.int64)
        out[f"traj/{name}/min_distance"] = traj.min_distance
        if traj.steps is not None:
            out[f"traj/{name}/steps"] = traj.steps

    for model in ("none", "oseen", "rpy", "stokesian"):
        s = scene.replace(mobility=model)
        record(f"{model}-rk4-auto", wv.simulate(s, start, 2.0, record_every=20, progress=False))
    two = wv.Scene(2, 10.0, 10.0, "twobody")
    record("twobody-rk4-auto", wv.simulate(two, wv.perturbed_clusters(two, 2, amplitude=0.01, seed=2), 2.0,
                                           record_every=20, progress=False))
    for layout in ("arrays", "lanes"):
        record(f"rpy-rk4-{layout}", wv.simulate(scene, start, 2.0, record_every=20, kernel_layout=layout,
                                                progress=False))
    for method in ("euler", "rk23", "rk45", "ros2"):
        record(f"rpy-{method}", wv.simulate(scene, start, 2.0, integrator=method, record_every=20, progress=False))
    record("rpy-rk45-fixed", wv.simulate(scene, start, 2.0, integrator="rk45", adaptive=False, record_every=20,
                                         progress=False))
    single = scene.replace(precision="float32")
    record("rpy-rk4-float32", wv.simulate(single, start, 2.0, record_every=20, progress=False))
    eight = wv.Scene(8, 20.0, 10.0, "oseen")
    record("oseen-n8-rk4", wv.simulate(eight, wv.perturbed_clusters(eight, 2, amplitude=0.01, seed=3), 1.0,
                                       record_every=20, progress=False))
    return out


def _analysis_cases(wv) -> dict[str, np.ndarray]:
    out = {}
    scene = wv.Scene(3, 10.0, 10.0, "rpy")
    start = wv.perturbed_clusters(scene, 2, amplitude=0.01, seed=0)
    traj = wv.simulate(scene, start, 900.0, integrator="rk45", record_every=10, progress=False)
    window = dict(start=500.0, stop=900.0)
    out["analysis/angle"] = wv.angle(traj)[::50]
    out["analysis/angular_velocity"] = wv.angular_velocity(traj)[::50]
    out["analysis/mean_frequency"] = wv.mean_frequency(traj, **window)
    freq, power, _ = wv.spectrum(traj, **window)
    out["analysis/spectrum/frequency"] = freq
    out["analysis/spectrum/power"] = power
    out["analysis/characteristic_frequency"] = wv.characteristic_frequency(traj, **window)
    out["analysis/harmonic_ratios"] = wv.harmonic_ratios(traj, **window)
    cycle = wv.limit_cycle(traj, **window)
    for field, value in vars(cycle).items():
        value = np.asarray(value)
        if value.dtype.kind in "fiub":
            out[f"analysis/limit_cycle/{field}"] = value.astype(np.float64)
    out["analysis/passings"] = np.asarray(wv.passings(traj, **window), dtype=np.float64)
    out["analysis/cycle_type"] = np.array([hashlib.sha256(str(c).encode()).digest()[0]
                                           for c in wv.cycle_type(traj, **window)], dtype=np.int64)
    for n, model in ((3, "rpy"), (4, "oseen"), (3, "stokesian")):
        st = wv.stability(wv.Scene(n, 10.0, 10.0, model))
        out[f"stability/{model}-n{n}/eigenvalues"] = np.asarray(st.eigenvalues)
    out["regular_frequency"] = np.array([wv.regular_frequency(wv.Scene(n, 10.0, 10.0, m))
                                         for n in (2, 3, 5) for m in ("oseen", "rpy", "stokesian")])
    positions = wv.perturbed_clusters(scene, 2, amplitude=0.05, seed=4)
    for model in ("oseen", "rpy", "twobody", "stokesian"):
        s = wv.Scene(3, 10.0, 10.0, model) if model != "twobody" else wv.Scene(2, 10.0, 10.0, model)
        p = positions if model != "twobody" else positions[:, :2]
        out[f"velocities/{model}"] = wv.velocities(s, p)
        out[f"mobility_matrix/{model}"] = wv.mobility_matrix(p[0], model)
    return out


def _keep(name: str) -> bool:
    return not any(word in name.lower() for word in SKIPPED_ATTRIBUTES)


def _file_cases(folder: pathlib.Path) -> dict[str, np.ndarray]:
    """The datasets (and their non-provenance attributes) of the results files the commands write."""
    import h5py

    commands = {
        "run": ["run", "--t-end", "60", "--ensembles", "2", "--quiet"],
        "cycle": ["cycle", "--t-end", "700", "--quiet"],
        "sweep": ["sweep", str(HERE.parent / "sweeps" / "example_small.toml")],
    }
    out = {}
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    for name, args in commands.items():
        path = folder / f"{name}.h5"
        subprocess.run([sys.executable, "-m", "warp_vortex", *args, "-o", str(path)], check=True, env=env,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        with h5py.File(path, "r") as f:
            def visit(key, obj, name=name):
                if not _keep(key):
                    return
                if isinstance(obj, h5py.Dataset) and obj.dtype.kind in "fiub":
                    out[f"file/{name}/{key}"] = np.asarray(obj[()])
                attrs = {k: v for k, v in obj.attrs.items() if _keep(k)}
                numeric = {k: v for k, v in attrs.items() if np.asarray(v).dtype.kind in "fiub"}
                for k, v in sorted(numeric.items()):
                    out[f"file/{name}/{key}@{k}"] = np.atleast_1d(np.asarray(v))
            f.visititems(visit)
    return out


def cases(files: bool = True) -> dict[str, np.ndarray]:
    """Every fingerprinted array by name (float arrays as float64, integers as int64)."""
    import warp_vortex as wv

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = {**_trajectory_cases(wv), **_analysis_cases(wv)}
        if files:
            with tempfile.TemporaryDirectory() as tmp:
                out.update(_file_cases(pathlib.Path(tmp)))
    return {k: np.asarray(v) for k, v in out.items()}


def host() -> str:
    """What decides the last bits of a CPU computation here: the machine, its SIMD flags, NumPy and Warp."""
    import warp

    flags = ""
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("flags"):
                flags = " ".join(sorted(f for f in line.split(":", 1)[1].split()
                                        if f.startswith(("avx", "fma", "sse", "f16c", "bmi"))))
                break
    except OSError:
        pass
    return f"{platform.machine()}|{flags}|numpy {np.__version__}|warp {warp.__version__}"


if __name__ == "__main__":
    target = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else RECORD
    target.parent.mkdir(parents=True, exist_ok=True)
    values = cases()
    np.savez_compressed(target, __host__=np.array(host()), **values)
    print(f"{len(values)} arrays, {sum(v.size for v in values.values())} numbers -> {target}")
