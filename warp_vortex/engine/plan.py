"""The frame plan of a run: whole frames to ``t_end``, the frames kept from ``record_from`` and the frames one
launch records; shared by :func:`~warp_vortex.engine.simulate.simulate` and the memory estimate of
:mod:`warp_vortex.engine.memory`, which plans a run without running it."""

from __future__ import annotations

import math

import numpy as np

from ..checks import positive_integer, positive_real
from .stepper import DEFAULT_DT

MAX_FRAMES = float(2**53)
"""More frames than this cannot be counted exactly in float64 (the frame times)."""


def step_plan(t_end: float, dt: float | None, record_every: int) -> tuple[int, float]:
    """(frames after the first, reduced step): whole frames of ``record_every`` steps end at ``t_end``.

    A ``t_end`` that is a whole number of frames to rounding (1e-12) keeps ``dt`` exactly, so that a run
    continued for whole frames steps as one longer run would."""
    t_end = positive_real("t_end", t_end, "must be a finite reduced time > 0")
    dt = positive_real("dt", DEFAULT_DT if dt is None else dt, "must be a finite reduced step > 0")
    record_every = positive_integer("record_every", record_every)
    ratio = t_end / (dt * record_every)
    if not ratio < MAX_FRAMES:
        raise ValueError(f"t_end = {t_end:g} in frames of record_every = {record_every} steps of dt = {dt:.3g} is "
                         f"{ratio:.3g} frames, more than the {MAX_FRAMES:.3g} a run can count: raise dt or "
                         "record_every, or shorten t_end")
    if ratio >= 0.5 and abs(ratio - round(ratio)) <= 1e-12 * ratio:
        return round(ratio), dt
    frames = max(1, math.ceil(ratio - 1e-9))
    return frames, t_end / (frames * record_every)


def first_kept(record_from: float, frame: float, frames: int, t_end: float) -> int:
    """Index of the first frame kept from ``record_from`` on, of the frames ``k * frame`` (k = 0 ..
    ``frames``) of a run to ``t_end``: the last at or before it (to 1e-9 of a frame), so that the kept frames
    cover ``[record_from, t_end]``.  A ValueError unless ``0 <= record_from <= t_end``."""
    if isinstance(record_from, (bool, np.bool_)) or not isinstance(record_from, (int, float, np.integer, np.floating)) \
            or not 0.0 <= record_from <= t_end:
        raise ValueError(f"record_from = {record_from!r} is invalid: frames are kept from a reduced time in "
                         f"[0, t_end = {t_end:g}]")
    return min(frames, math.floor(record_from / frame + 1e-9))


def launch_frames(frames: int, n: int, record_every: int, ensembles: int, threads: int) -> int:
    """Frames one launch records: about 2e6 pair steps a host thread, at least one, at most ``frames`` and at
    most a hundredth of them (so that the progress line moves), for ``ensembles`` ensembles of ``n`` spheres
    split over ``threads`` host threads."""
    pair_steps = max(1, n * n) * record_every * max(1, ensembles // threads)
    return int(min(frames, max(1, 2.0e6 // pair_steps), max(1, math.ceil(frames / 100))))
