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
