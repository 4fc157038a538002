"""Nothing finished is lost when a write fails or two writers meet (docs/results.md, "What a failure costs").

The failing disk is :class:`tests.faults.FullDisk`: every HDF5 file the package writes goes through it, and the
write that exceeds its free bytes fails inside the HDF5 library with ENOSPC or EIO.  Each trial is held
against an uninterrupted run: what the failed run kept must be that run's numbers bit for bit, and a resume
on a healthy disk must end in its file.
"""

import contextlib
import errno
import io
import multiprocessing
import os
import pathlib

import h5py
import numpy as np
import pytest

import warp_vortex as wv
from warp_vortex.cli.sweep_commands import main as sweep_main
from warp_vortex.engine.continuation import simulate_in_segments
from warp_vortex.experiments.sweeps import run_sweep
from warp_vortex.io import checkpoints, durable
from warp_vortex.io.resumable import Cases
from warp_vortex.io.sweep_store import work_directory

from .faults import FullDisk, in_child
from .test_sweep import assert_same_contents

SWEEP = """\
[scene]
n = 3
radius = [10.0, 12.0, 14.0, 16.0]
stiffness = 10.0
[ensembles]
count = 2
amplitude = 0.05
seed = 5
[run]
t_end = 8.0
record_every = 5
[analysis]
compute = ["mean_frequency", "spectrum"]
start = 2.0
"""

CODES = (errno.ENOSPC, errno.EIO)
TRIALS = 7
"""Failing disks per error code, their free bytes spread (seeded) over what an uninterrupted sweep writes."""


def point_contents(group) -> dict:
    """Every dataset and non-volatile attribute of a point group (through an index's link, too)."""
    from warp_vortex.io.results import VOLATILE_ATTRIBUTES

    skip = VOLATILE_ATTRIBUTES | {"DIMENSION_LIST", "REFERENCE_LIST"}
    out = {"": {k: v for k, v in group.attrs.items() if k not in skip}}
    group.visititems(lambda name, item: out.__setitem__(name, (
        item[()] if isinstance(item, h5py.Dataset) else None, {k: v for k, v in item.attrs.items() if k not in skip})))
    return out


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The sweep on a healthy disk, and the bytes it writes (all files, all attempts)."""
    where = tmp_path_factory.mktemp("healthy")
    with pytest.MonkeyPatch.context() as patch:
        disk = FullDisk(1 << 40).install(patch)
        run_sweep(SWEEP, where / "reference.h5", progress=False)
    return where / "reference.h5", (1 << 40) - disk.free


def trials():
    rng = np.random.default_rng(20261221)
    return [(code, float(f)) for code in CODES for f in rng.uniform(0.0, 1.05, TRIALS)]


def _fill_disk_then(free, code, work, *args):
    """``work(*args)`` (in a child: :func:`tests.faults.in_child`) with ``free`` bytes of disk left."""
    durable.create_h5 = FullDisk(free, code).create
    work(*args)


@pytest.mark.parametrize("code, fraction", trials())
def test_a_sweep_on_a_failing_disk_keeps_its_finished_points_and_resumes_to_the_healthy_file(
        tmp_path, reference, code, fraction):
    ref, written = reference
    out = tmp_path / "out.h5"
    raised = in_child(_fill_disk_then, int(fraction * written), code, run_sweep, SWEEP, out)
    if raised is not None:
        kind, message = raised
        assert kind == "SweepError" and os.strerror(code) in message and "run the same command again" in message
    if out.exists():
        with wv.open_results(out) as kept, wv.open_results(ref) as healthy:
            points = kept.points()
            assert points == list(range(len(points)))   # in order, none skipped
            for i in points:
                got, want = point_contents(kept.group(i)), point_contents(healthy.group(i))
                assert sorted(got) == sorted(want)
                for key in want:
                    np.testing.assert_equal(got[key], want[key], err_msg=f"point {i} {key}")
    report = run_sweep(SWEEP, out, progress=False)
    assert raised is None or report.computed or "packing" in raised[1]   # what failed is done again
    assert report.skipped + len(report.computed) == 4
    assert_same_contents(out, ref)
    assert not work_directory(out).exists() and not list(tmp_path.glob("*.writing*"))


def test_a_packed_sweep_keeps_its_dimension_scales(reference):
    """Packing copies every point out of its own file: the frame times stay the scale of the positions'
    first axis (HDF5's copy alone would leave references into the point file)."""
    with h5py.File(reference[0], "r") as f:
        positions, spectrum = f["points/000002/positions"], f["points/000002/spectrum/a"]
        assert positions.dims[0][0].name == "/points/000002/t"
        assert spectrum.dims[0][0].name == "/points/000002/spectrum/omega"
        np.testing.assert_array_equal(positions.dims[0][0][()], f["points/000002/t"][()])


SCENE = wv.Scene(3, 10.0, 10.0, precision="float64")


def segmented(path=None, resume=None):
    x0 = wv.perturbed_clusters(SCENE, 2, 0.05, seed=2)
    keep = checkpoints.keeper(path, "the run") if path else None
    return simulate_in_segments(SCENE, x0, 6.0, 1.0, checkpoint=keep, resume=resume, integrator="rk45",
                                rtol=1e-8, record_every=4)


@pytest.mark.parametrize("code", CODES)
@pytest.mark.parametrize("free", [0, 3000, 9000, 20000, 40000, 80000])
def test_a_checkpointed_run_on_a_failing_disk_keeps_its_last_checkpoint_and_resumes_bit_for_bit(
        tmp_path, code, free):
    whole = segmented()
    path = str(tmp_path / "cycle.h5.unfinished")
    raised = in_child(_fill_disk_then, free, code, segmented, path)
    failed = raised is not None
    if failed:
        assert raised[0] == "ValueError" and path in raised[1] and os.strerror(code) in raised[1]
    kept = checkpoints.load_checkpoint(path, "the run", SCENE)
    if kept is not None:   # the frames of the last checkpoint that was written whole
        k = len(kept.t)
        np.testing.assert_array_equal(kept.t, whole.t[:k])
        np.testing.assert_array_equal(kept.positions, whole.positions[:k])
        assert failed or k == len(whole.t)
    resumed = segmented(path, kept)
    np.testing.assert_array_equal(resumed.t, whole.t)
    np.testing.assert_array_equal(resumed.positions, whole.positions)
    np.testing.assert_array_equal(resumed.next_step, whole.next_step)


@pytest.mark.parametrize("code", CODES)
@pytest.mark.parametrize("free", [0, 1500, 4000, 9000, 16000])
def test_a_study_on_a_failing_disk_keeps_every_case_it_finished(tmp_path, code, free):
    output = str(tmp_path / "study.h5")
    values = {f"case {k}": {"gap": 10.0 ** -k, "steps": [k, k + 1]} for k in range(6)}
    kept = tmp_path / "finished.txt"

    def compute_cases():
        cases = Cases(output, "[study]", "stability_map")
        with contextlib.suppress(OSError):
            for key, value in values.items():
                cases.case(key, lambda: value)
                with open(kept, "a") as f:
                    f.write(key + "\n")

    assert in_child(_fill_disk_then, free, code, compute_cases) is None
    finished = kept.read_text().splitlines() if kept.exists() else []
    again = Cases(output, "[study]", "stability_map", progress=None)
    assert list(again.done) == finished
    computed = []
    for key, value in values.items():
        assert again.case(key, lambda: computed.append(key) or value) == value
    assert computed == list(values)[len(finished):]


# --------------------------------------------------------------------------- two writers

TWO_WRITERS = SWEEP.replace("t_end = 8.0", "t_end = 8.0\ncheckpoint_every = 2.0")


def _command(main, args, stderr_path):
    """``main(args)`` (a CLI entry) in a forked process; its stderr goes to ``stderr_path``, its exit code is
    the child's."""
    with open(stderr_path, "w") as err, contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(args)
        except BaseException:
            import traceback

            traceback.print_exc(file=err)
            code = 99
    os._exit(code)


def test_two_writers_on_one_output_never_crash_and_leave_the_file_of_one(tmp_path, reference):
    """20 trials of two sweep commands started together on one output, with checkpoints: each either
    writes the whole sweep or is refused at once with a message naming the other's lock; a reader
    meanwhile opens the file without error; the file is the healthy run's."""
    spec = tmp_path / "s.toml"
    spec.write_text(TWO_WRITERS)
    context = multiprocessing.get_context("fork")
    healthy = tmp_path / "healthy.h5"
    run_sweep(TWO_WRITERS, healthy, progress=False)
    refused = 0
    for trial in range(20):
        out = tmp_path / f"out{trial}.h5"
        errs = [tmp_path / f"err{trial}-{k}.txt" for k in range(2)]
        procs = [context.Process(target=_command, args=(sweep_main, ["sweep", str(spec), "-o", str(out), "--quiet"],
                                                         errs[k])) for k in range(2)]
        for p in procs:
            p.start()
        while any(p.is_alive() for p in procs):
            if out.exists():
                with contextlib.suppress(FileNotFoundError), wv.open_results(out) as res:
                    res.points()
        for p in procs:
            p.join()
        texts = [e.read_text() for e in errs]
        assert not any("Traceback" in t for t in texts), texts
        codes = sorted(p.exitcode for p in procs)
        assert codes in ([0, 0], [0, 2]), (codes, texts)
        for p, text in zip(procs, texts):
            if p.exitcode == 2:
                assert f"{out} is being written by process" in text and f"{out}.lock" in text
                assert text.count("\n") == 1
                refused += 1
        assert_same_contents(out, healthy)
        assert sorted(q.name for q in tmp_path.glob(f"out{trial}*")) == [out.name]
    assert refused > 0   # the writers did meet


def test_two_cycle_runs_on_one_output_never_crash(tmp_path):
    """Three trials of two ``cycle -o`` commands started together: one writes the file, the other is refused
    at once (or finds the file written) with a one-line message, and no partial or lock file is left."""
    from warp_vortex.cli import main as cli

    context = multiprocessing.get_context("fork")
    args = ["cycle", "--rtol", "1e-6", "--ensembles", "2", "--t-end", "650", "--quiet"]
    for trial in range(3):
        out = tmp_path / f"cycle{trial}.h5"
        errs = [tmp_path / f"err{trial}-{k}.txt" for k in range(2)]
        procs = [context.Process(target=_command, args=(cli.main, [*args, "-o", str(out)], errs[k]))
                 for k in range(2)]
        for p in procs:
            p.start()
        for p in procs:
            p.join()
        texts = [e.read_text() for e in errs]
        assert not any("Traceback" in t for t in texts), texts
        assert sorted(p.exitcode for p in procs) == [0, 2], texts
        refusal = texts[[p.exitcode for p in procs].index(2)]
        assert ("is being written by process" in refusal or "exists: cycle writes a new file" in refusal)
        assert refusal.count("\n") == 1
        with wv.open_results(out) as res:
            assert res.points() == [0] and res.trajectory(0).shape[1] == 2
        assert sorted(q.name for q in tmp_path.glob(f"cycle{trial}*")) == [out.name]


def test_a_writer_is_refused_at_once_while_another_holds_the_lock(tmp_path):
    out = tmp_path / "out.h5"
    context = multiprocessing.get_context("fork")
    ready, release = context.Event(), context.Event()

    def hold():
        with durable.exclusive(out, "the other sweep"):
            ready.set()
            release.wait(60)
        os._exit(0)

    holder = context.Process(target=hold)
    holder.start()
    try:
        assert ready.wait(60)
        with pytest.raises(durable.OutputBusyError, match=rf"being written by process {holder.pid} .*"
                                                          rf"\(the other sweep\).*{out.name}\.lock"):
            run_sweep(SWEEP, out, progress=False)
        assert not out.exists() and not work_directory(out).exists()
    finally:
        release.set()
        holder.join()
    assert not pathlib.Path(durable.lock_path(out)).exists()
    assert run_sweep(SWEEP, out, progress=False).computed == [0, 1, 2, 3]
