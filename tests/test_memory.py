"""The memory estimate (warp_vortex.engine.memory) against measured peaks, and the refusal of runs that would
not fit: before anything large is allocated, as one line on the command line."""

import json
import os
import subprocess
import sys
import tracemalloc

import numpy as np
import pytest

import warp_vortex as wv
from warp_vortex.cli import main as cli
from warp_vortex.engine import memory, stepper
from warp_vortex.engine.memory import InsufficientMemoryError, memory_estimate, require_memory
from warp_vortex.experiments.cycle_runs import limit_cycle_run
from warp_vortex.experiments.sweeps import run_sweep

BILLION = 10**9
SMALL = 16 * 2**20
"""Traced host bytes a refused run may take (the estimate's own lists and the imports it triggers)."""

PEAK = r"""
import json, sys, warnings
import numpy as np
import warp_vortex as wv
from warp_vortex.engine.memory import memory_estimate
from warp_vortex.experiments.cycle_runs import CYCLE_ANALYSES, limit_cycle_run

def kib(key):
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) for line in f if line.startswith(key))

warnings.simplefilter("ignore")
case = json.loads(sys.argv[1])
scene, e, kind = wv.Scene(3, 10.0, 10.0), case.pop("E"), case.pop("kind")
t_end = case.pop("t_end")
if kind == "simulate":
    run = lambda count: wv.simulate(scene, wv.perturbed_clusters(scene, count, 0.01), t_end, **case)
    keys = {k: case[k] for k in ("integrator", "record_every", "dt", "record_from") if k in case}
    est = memory_estimate(scene, e, t_end, **keys)
else:
    run = lambda count: limit_cycle_run(scene, initial=np.repeat(wv.regular_cluster(scene)[None], count, 0),
                                        t_end=t_end, integrator="rk4", progress=False)
    est = memory_estimate(scene, e, t_end, integrator="rk4", record_every=6, analyses=CYCLE_ANALYSES)
run(4)  # compiles
with open("/proc/self/clear_refs", "w") as f:
    f.write("5")  # the peak RSS starts again from the current
base = kib("VmRSS:")
run(e)
print(json.dumps({"estimate": est.host_bytes, "peak": (kib("VmHWM:") - base) * 1024}))
"""

CASES = [
    {"kind": "simulate", "E": 40_000, "t_end": 20.0, "record_every": 10},
    {"kind": "simulate", "E": 8_000, "t_end": 50.0, "record_every": 5, "integrator": "rk45", "dt": 0.05},
    {"kind": "simulate", "E": 40_000, "t_end": 30.0, "record_every": 5, "record_from": 20.0},
    {"kind": "cycle", "E": 100, "t_end": 700.0},
]


@pytest.mark.skipif(not os.path.exists("/proc/self/clear_refs"), reason="needs Linux's /proc peak RSS reset")
@pytest.mark.parametrize("case", CASES, ids=lambda c: f"{c['kind']}-E{c['E']}-{c.get('integrator', 'rk4')}")
def test_estimate_is_within_30_percent_of_the_measured_peak(case):
    out = subprocess.run([sys.executable, "-c", PEAK, json.dumps(case)], capture_output=True, text=True,
                         env={**os.environ, "OPENBLAS_NUM_THREADS": "1"}, check=True)
    measured = json.loads(out.stdout.strip().splitlines()[-1])
    assert measured["peak"] > 50 * 2**20  # the run, not the interpreter, makes the peak
    assert 0.7 <= measured["estimate"] / measured["peak"] <= 1.3, measured


def test_parts_add_up_and_print():
    scene = wv.Scene(3, 10.0, 10.0)
    est = memory_estimate(scene, 1000, 20.0, record_every=10, analyses=("mean_frequency",))
    assert est.frames == 116 and est.device_bytes == 0
    assert est.parts["trajectory"] == 116 * 1000 * 3 * 3 * 8
    assert est.host_bytes >= sum(est.parts[k] for k in ("initial positions", "trajectory", "workspace"))
    assert str(est).startswith(f"{est.host_bytes / 2**30:.3g} GiB host for 1000 ensembles and 116 kept frames")
    kept = memory_estimate(scene, 1000, 20.0, record_every=10, record_from=10.0)
    assert kept.frames < est.frames and kept.host_bytes < est.host_bytes
    assert memory_estimate(scene, 2000, 20.0, record_every=10).host_bytes > est.host_bytes - est.parts["analyses"]


def test_refusal_names_the_estimate_and_the_ways_out(monkeypatch):
    monkeypatch.setattr(memory, "available_host_memory", lambda: 2**30)
    est = memory_estimate(wv.Scene(3, 10.0, 10.0), 10**6, 20.0, record_every=10)
    with pytest.raises(InsufficientMemoryError, match=r"^point 3 would need about 8\.\d+ GiB of host memory where "
                       r"1 GiB is free .*fewer ensembles \(about 12\d\d\d\d fit\).*record_from.*--window-only.*"
                       r"chunks") as err:
        require_memory(est, "point 3")
    assert "\n" not in str(err.value) and isinstance(err.value, MemoryError)
    require_memory(memory_estimate(wv.Scene(3, 10.0, 10.0), 10**4, 20.0, record_every=10), "a small run")


def _no_workspace(*args, **kwargs):
    raise AssertionError("a device workspace was allocated")


@pytest.fixture
def traced(monkeypatch):
    """Fail on any device workspace; yield a callable giving the traced peak of host allocations so far."""
    monkeypatch.setattr(stepper.EnsembleState, "__init__", _no_workspace)
    tracemalloc.start()
    yield lambda: tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()


def test_a_billion_ensembles_are_refused_on_the_command_line_before_any_allocation(traced, tmp_path, capsys):
    out = tmp_path / "run.h5"
    assert cli.main(["run", "--ensembles", str(BILLION), "--t-end", "20", "--quiet"]) == 2
    assert cli.main(["run", "--ensembles", str(BILLION), "--t-end", "20", "--quiet", "-o", str(out)]) == 2
    assert cli.main(["cycle", "--ensembles", str(BILLION), "--t-end", "700", "--quiet"]) == 2
    assert traced() < SMALL and not out.exists()
    errors = capsys.readouterr().err.strip().splitlines()
    assert len(errors) == 3 and all(line.startswith("warp-vortex: error: ") for line in errors), errors
    assert "the run would need about" in errors[0] and "1000000000 ensembles, 116 kept frames" in errors[0]
    assert errors[1].startswith("warp-vortex: error: point 0 would need about")
    assert "the cycle run would need about" in errors[2] and "--window-only" in errors[2]


def test_a_sweep_of_a_billion_is_refused_at_planning_naming_its_point(traced, tmp_path):
    text = ('[scene]\nn = 3\nradius = [10.0, 20.0]\nstiffness = 10.0\n[ensembles]\ncount = 1000000000\n'
            '[run]\nt_end = 20.0\n[analysis]\ncompute = ["mean_frequency"]\n')
    out = tmp_path / "sweep.h5"
    with pytest.raises(InsufficientMemoryError, match=r"^point 0 \(radius=10\.0\) would need about"):
        run_sweep(text, out, progress=False)
    assert traced() < SMALL and not out.exists()


def test_simulate_and_the_cycle_refuse_before_allocating(traced, monkeypatch):
    scene = wv.Scene(3, 10.0, 10.0)
    with pytest.raises(InsufficientMemoryError, match="the cycle run would need about"):
        limit_cycle_run(scene, count=BILLION, t_end=700.0)
    monkeypatch.setattr(memory, "available_host_memory", lambda: 2**20)
    x0 = wv.perturbed_clusters(scene, 100, 0.01)
    with pytest.raises(InsufficientMemoryError, match="^simulate would need about"):
        wv.simulate(scene, x0, 20.0)


def test_initial_states_and_their_checks_take_no_temporaries_of_their_size():
    from warp_vortex.device.binding import planar

    scene = wv.Scene(3, 10.0, 10.0)
    tracemalloc.start()
    x = wv.perturbed_clusters(scene, 200_000, 0.01)
    made = tracemalloc.get_traced_memory()[1]
    tracemalloc.reset_peak()
    start = tracemalloc.get_traced_memory()[0]
    planar(x, 3)
    checked = tracemalloc.get_traced_memory()[1] - start
    tracemalloc.stop()
    assert made < x.nbytes + 8 * 2**20 and checked < 4 * 2**20
    rng = np.random.default_rng(5)  # the same numbers as drawn whole
    u, v = rng.uniform(-1.0, 1.0, (7, 3)), rng.uniform(-1.0, 1.0, (7, 3))
    r, phi = 10.0 * (1.0 + 0.01 * u), 2.0 * np.pi / 3 * (np.arange(3) + 0.01 * v)
    expected = np.stack([r * np.cos(phi), r * np.sin(phi), np.zeros_like(r)], axis=-1)
    assert np.array_equal(wv.perturbed_clusters(scene, 7, 0.01, seed=5), expected)
