"""A bad file or value on the command line is one line naming the file (or value) and the cause, never a
traceback; each case below once ended in one."""

import h5py
import pytest

from warp_vortex.cli import main as cli
from warp_vortex.cli import sweep_commands


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.startswith("warp-vortex: error:")]
    assert "Traceback" not in err and len(lines) == 1, err
    return lines[0]


def test_a_foreign_file_with_a_creator_but_no_scene(tmp_path, capsys):
    path = tmp_path / "foreign.h5"
    with h5py.File(path, "w") as f:
        f.attrs.update({"creator": "warp_vortex.results", "sweep_text": "x", "points_total": 1})
        f.create_group("points/000000").attrs.update({"complete": True, "n": 3})
    assert sweep_commands.main(["show", str(path)]) == 2
    line = one_error_line(capsys)
    assert f"{path}:/points/000000 holds no valid scene" in line and "radius" in line


@pytest.mark.parametrize("command", ["sweep", "study", "bench"])
def test_a_file_that_is_not_utf8(tmp_path, capsys, command):
    path = tmp_path / "latin1.toml"
    path.write_bytes(b"[scene]\nn = 3\n# R\xe9sum\xe9\n")
    args = {"sweep": ["sweep", str(path), "-o", str(tmp_path / "out.h5")],
            "study": ["study", str(path), "-o", str(tmp_path / "out.h5")],
            "bench": ["bench", "--config", str(path)]}[command]
    main = sweep_commands.main if command == "sweep" else cli.main
    assert main(args) == 2
    line = one_error_line(capsys)
    assert f"{path} is not a UTF-8 text file (byte 17" in line
    assert not (tmp_path / "out.h5").exists()


def test_a_step_too_small_to_count_its_frames(capsys):
    assert cli.main(["run", "--dt", "1e-300", "--t-end", "1", "--quiet"]) == 2
    line = one_error_line(capsys)
    assert "1e+299 frames, more than the 9.01e+15 a run can count" in line and len(line) < 200


def test_no_cuda_driver_note_unless_a_cuda_device_is_asked_for():
    """On a machine without a GPU driver, Warp's native note about it is held back; asking for a CUDA device
    gives it in the one-line error."""
    import subprocess
    import sys

    import warp as wp

    from warp_vortex.device import runtime

    runtime.init()
    if wp.get_cuda_device_count() > 0:
        pytest.skip("this machine has a CUDA driver")
    plain = subprocess.run([sys.executable, "-m", "warp_vortex", "run", "--t-end", "1", "--quiet"],
                           capture_output=True, text=True)
    assert plain.returncode == 0 and runtime.NO_DRIVER not in plain.stderr + plain.stdout
    cuda = subprocess.run([sys.executable, "-m", "warp_vortex", "run", "--t-end", "1", "--device", "cuda:0"],
                          capture_output=True, text=True)
    lines = cuda.stderr.strip().splitlines()
    assert cuda.returncode == 2 and len(lines) == 1
    assert lines[0].startswith("warp-vortex: error: device = 'cuda:0' is not available here") and \
        runtime.NO_DRIVER in lines[0]


def test_the_default_steps_failure_on_the_paper_limit_cycle_names_a_remedy_that_works():
    """``simulate`` with its default fixed RK4 step on the drafting cycle at R/a = 5 loses every ensemble to
    OVERLAP; the warning names rk45, and rk45 runs all of them to the end."""
    import warp_vortex as wv

    scene = wv.Scene(3, 5.0, 10.0)
    x0 = wv.perturbed_clusters(scene, 4, 0.01, seed=1)
    with pytest.warns(wv.EnsembleFailureWarning, match="4 OVERLAP; a fixed step of 0.01745 tau .*integrator='rk45'"):
        wv.simulate(scene, x0, 400.0, record_every=40)
    assert wv.simulate(scene, x0, 400.0, integrator="rk45", record_every=40).ok.all()
