"""``--json``: one JSON object on stdout, holding every number of the text, checked against the written
file and the library."""

import json
import re

import numpy as np

import warp_vortex as wv
from warp_vortex.cli import main as cli


def run_json(capsys, args) -> dict:
    assert cli.main(args + ["--json"]) in (0, 1)
    captured = capsys.readouterr()
    assert captured.out.count("\n") == 1   # one object, nothing else on stdout
    if "-o" in args:
        assert captured.err.startswith("wrote ")   # the note goes to stderr
    return json.loads(captured.out)


def numbers_in(value) -> list[float]:
    if isinstance(value, dict):
        return [x for v in value.values() for x in numbers_in(v)]
    if isinstance(value, list):
        return [x for v in value for x in numbers_in(v)]
    return [float(value)] if isinstance(value, (int, float)) and not isinstance(value, bool) else []


def test_run_json_holds_the_runs_numbers(tmp_path, capsys):
    out = tmp_path / "run.h5"
    got = run_json(capsys, ["run", "--t-end", "8", "--ensembles", "3", "--quiet", "-o", str(out)])
    with wv.open_results(out) as res:
        traj = res.trajectory(0).load()
        scene = res.scene(0)
    assert got["command"] == "run" and got["scene"] == {k: v for k, v in scene.as_dict().items()}
    assert got["output"] == str(out) and got["t_end"] == traj.t[-1]
    np.testing.assert_array_equal([e["mean_frequency"] for e in got["per_ensemble"]],
                                  wv.mean_frequency(traj, start=4.0))
    np.testing.assert_array_equal([e["min_gap"] for e in got["per_ensemble"]], traj.min_distance - 2.0)
    assert [e["status"] for e in got["per_ensemble"]] == ["OK"] * 3
    assert got["omega_n"] == wv.regular_frequency(scene)
    assert got["steps_per_ensemble"] == traj.steps.tolist()


def test_stability_json_holds_every_number_of_the_text(capsys):
    args = ["stability", "--n", "4", "--stiffness", "10"]
    assert cli.main(args) == 0
    text = capsys.readouterr().out
    got = run_json(capsys, args)
    expected = wv.stability(wv.Scene(4, 10.0, 10.0))
    np.testing.assert_array_equal([e["real"] + 1j * e["imag"] for e in got["eigenvalues"]], expected.eigenvalues)
    assert [e["type"] for e in got["eigenvalues"]] == list(expected.types)
    values = numbers_in(got)
    for token in re.findall(r"[-+]?\d+\.\d+(?:e[-+]?\d+)?", text):   # every printed decimal is in the object
        x = float(token)
        assert any(abs(v - x) <= 0.51 * 10.0 ** (int(np.floor(np.log10(abs(x) or 1))) - 10) or
                   abs(v - x) <= abs(x) * 1e-9 for v in values), token


def test_stability_scan_json_is_the_mode_table(capsys):
    got = run_json(capsys, ["stability", "--scan", "--scan-n", "2", "4", "--scan-k", "10"])
    rows = {(r["n"], r["stiffness"]): r for r in got["mode_table"]}
    assert sorted(rows) == [(2, 10.0), (3, 10.0), (4, 10.0)]
    for (n, k), row in rows.items():
        assert row["counts"] == wv.stability(wv.Scene(n, 10.0, k)).counts


def test_cycle_json_holds_the_cycle_files_numbers(tmp_path, capsys):
    out = tmp_path / "cycle.h5"
    got = run_json(capsys, ["cycle", "--rtol", "1e-6", "--ensembles", "2", "--quiet", "-o", str(out)])
    with wv.open_results(out) as res:
        stored = res.point_summary(0)
    for key, field in (("mean_frequency", "cycle_frequency"), ("period", "period"), ("omega_star", "omega_star"),
                       ("transition_time", "transition_time")):
        np.testing.assert_array_equal([np.nan if e[key] is None else e[key] for e in got["per_ensemble"]],
                                      stored[field], err_msg=key)
    assert [e["cycle_type"] for e in got["per_ensemble"]] == list(stored["cycle_type"])
