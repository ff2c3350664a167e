"""Checks for the stability tasks (Task 6): reading the critical speed off the damping plot."""

from __future__ import annotations

import math
from typing import Any

from ..linear_model import LinearModel
from ..params import Params
from .result import CheckResult, never_raises

__all__ = ["check_critical_speed_estimate", "ESTIMATE_TOLERANCE"]

TASK6A = "Task 6a (critical speed read off the plot)"
#: the course's sweep has 100 speeds over 1–50 m/s (0.49 m/s apart); reading a zero crossing by
#: eye, or taking the first grid speed past it, lands within three grid steps
ESTIMATE_TOLERANCE = 1.5  # [m/s]


@never_raises(TASK6A)
def check_critical_speed_estimate(v_estimate: Any, model: LinearModel, params: Params,
                                  tolerance: float = ESTIMATE_TOLERANCE) -> CheckResult:
    """Task 6a: is an estimate of the critical speed close to the exact one of the same model?

    Parameters
    ----------
    v_estimate : float
        The student's estimate [m/s].
    model : LinearModel
        The model whose damping ratios were plotted (the student's own).
    params : Params
    tolerance : float
        Accepted distance from the exact critical speed [m/s].
    """
    if v_estimate is None:
        return CheckResult(TASK6A, False, "no answer yet: set v_estimate to a speed in m/s")
    try:
        v = float(v_estimate)
    except (TypeError, ValueError):
        return CheckResult(TASK6A, False, f"v_estimate must be a number in m/s, got {v_estimate!r}")
    if not math.isfinite(v) or v <= 0:
        return CheckResult(TASK6A, False, f"v_estimate must be a positive speed in m/s, got {v}")
    from ..stability import critical_speed

    crit = critical_speed(model, params, v_max=max(100.0, 2 * v))
    if crit is None:
        return CheckResult(TASK6A, False, "this model stays stable up to 100 m/s; look again at "
                                          "your equations in notebook 02")
    if crit.vx == 0.0:
        return CheckResult(TASK6A, False, "this model is unstable at every speed (a damping ratio "
                                          "is negative already at the lowest speeds), so it has no "
                                          "critical speed to read off; revisit your model in "
                                          "notebook 02 and the checks there")
    if abs(v - crit.vx) <= tolerance:
        return CheckResult(TASK6A, True, f"within {tolerance:g} m/s of the exact critical speed")
    if 3.0 < v / crit.vx < 4.0:
        return CheckResult(TASK6A, False, "that looks like a speed in km/h; the plot's lower axis "
                                          "and v_estimate are in m/s")
    side = ("too low: at that speed every damping ratio is still positive" if v < crit.vx else
            "too high: below that speed a damping ratio is already negative")
    return CheckResult(TASK6A, False, f"{v:g} m/s is {side}")
