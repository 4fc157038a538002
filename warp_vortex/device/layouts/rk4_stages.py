"""The stages of classical RK4 as the fused layouts run them, one stage after the other with a run-time
stage index (so that Warp keeps the stage loop rolled)."""

from typing import Any

import warp as wp


@wp.func
def rk4_stage_input(q: Any, k: Any, stage: int, half: Any, dt: Any):
    """Where classical RK4 evaluates stage ``stage`` (0..3) from the previous stage's velocity ``k``."""
    if stage == 3:
        return q + dt * k
    if stage > 0:
        return q + half * k
    return q


@wp.func
def rk4_stage_sum(total: Any, k: Any, stage: int):
    """``k1 + 2 k2 + 2 k3`` accumulated as the stages come (the fourth stage is added by the caller)."""
    if stage == 0:
        return k
    if stage < 3:
        return total + (k + k)
    return total
