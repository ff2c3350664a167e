"""Checks for the stability tasks (Task 6): reading the critical speed off the damping plot."""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validate import SPEED_RANGE
from .._validate import speeds as speeds_of
from ..linear_model import LinearModel
from ..params import Params
from ..stability import critical_speed, stability_sweep
from .findings import Finding, failed, passed
from .result import CheckResult, never_raises, setup_problem
from .speed_answer import speed_answer
from .wrong_model import wrong_model_note

__all__ = ["check_critical_speed_estimate", "COURSE_SPEEDS", "READING_MARGIN", "NEAR_MISS"]

TASK6A = "Task 6a (critical speed read off the plot)"
#: the course's sweep: 100 speeds over 1–50 m/s (0.49 m/s apart), the dots of the damping plot
COURSE_SPEEDS = np.linspace(1.0, 50.0, 100)
#: how far outside the plot's bracket (last speed with every ζ ≥ 0, first with a ζ < 0) an
#: estimate may lie: the axis spans 50 m/s with ticks every 10 m/s, and reading a position on it by
#: eye is good to about 1 m/s (two grid steps)
READING_MARGIN = 1.0  # [m/s]
#: beyond this distance from the bracket an estimate is "far off", not a near miss: half the 10 m/s
#: between the axis ticks, so a near miss is a misreading of the right place on the axis and a far
#: one is a different feature of the plot (or no reading at all)
NEAR_MISS = 5.0  # [m/s]
_EQUATIONS = "the equations of notebook 01 (Task 4)"


@never_raises(TASK6A)
def check_critical_speed_estimate(v_estimate: Any, model: LinearModel, params: Params,
                                  speeds: Any = None) -> CheckResult:
    """Task 6a: does an estimate of the critical speed agree with what the damping plot shows?

    The plot shows the damping ratios at a grid of speeds; the first speed with a negative one
    and the speed before it bracket the crossing.  An estimate passes if it lies in that bracket,
    widened by :data:`READING_MARGIN` for reading by eye.  A failed estimate is not told whether
    it is too high or too low (that would allow homing in without the plot).

    Parameters
    ----------
    v_estimate : int or float
        The student's estimate [m/s]; a number, not text or an array.
    model : LinearModel
        The model whose damping ratios were plotted (the student's own).
    params : Params
    speeds : array_like, optional
        The speeds of the plot [m/s], in any order, at least two; default
        :data:`COURSE_SPEEDS`.  A plot whose speeds do not reach the model's first crossing is
        said to be too short (or to start too high), not blamed on the model.

    Returns
    -------
    CheckResult
        When the model does not pass the Task 4 check, the result says so (whether or not the
        reading is right): its critical speed is that of a wrong model.
    """
    problem = setup_problem(TASK6A, model=model, params=params)
    if problem is not None:
        return problem
    v = speed_answer(v_estimate, "v_estimate")
    if isinstance(v, Finding):
        return failed(TASK6A, [v])

    try:   # the same plot whichever way round its speeds were listed
        grid = COURSE_SPEEDS if speeds is None else \
            speeds_of(speeds, "speeds", order="sort", unique=True, min_size=2)
    except ValueError as exc:
        return CheckResult(TASK6A, False, f"could not be analysed: {exc} (pass the speeds of "
                                          "your damping plot, or leave speeds out)")
    sweep = stability_sweep(model, params, grid)
    negative = np.flatnonzero(sweep.min_damping < 0)
    warning = wrong_model_note(model, "this critical speed is")
    if negative.size == 0 or negative[0] == 0:
        crit = critical_speed(model, params, v_max=SPEED_RANGE[1])
        if crit is not None and crit.vx > grid.max():
            return CheckResult(TASK6A, False, f"the plot's speeds stop at {grid.max():g} m/s, "
                               "below the first negative damping ratio of this model, so the "
                               "crossing is not on the plot: plot up to higher speeds (the "
                               "course's plot goes to 50 m/s)", warning)
        if crit is not None and 0 < crit.vx < grid.min():
            return CheckResult(TASK6A, False, f"the plot's speeds start at {grid.min():g} m/s, "
                               "where this model is already unstable, so the crossing is not on "
                               "the plot: start the speeds lower (the course's plot starts at 1 "
                               "m/s)", warning)
    if negative.size == 0:
        return CheckResult(TASK6A, False, f"on the plot no damping ratio drops below zero up to "
                           f"{grid.max():g} m/s, so this model has no critical speed to read off "
                           f"there; look again at {_EQUATIONS}", warning)
    first = negative[0]
    if first == 0:
        return CheckResult(TASK6A, False, "this model is unstable at every speed (a damping ratio is "
                           "negative already at the lowest speed on the plot), so it has no "
                           f"critical speed to read off; the error is in {_EQUATIONS}: "
                           "revisit them and their check", warning)
    low, high = grid[first - 1], grid[first]
    margin = f"{READING_MARGIN:g} m/s"
    if low - READING_MARGIN <= v <= high + READING_MARGIN:
        return passed(TASK6A, f"that is where the plot shows the first negative damping ratio "
                              f"(a reading within {margin} of it passes)", warning)
    if low <= v / 3.6 <= high or 3.0 < v / high < 4.0:
        return failed(TASK6A, [Finding("v_estimate", "units",
                                       why="the bottom axis of the plot and v_estimate are in m/s")],
                      details=warning)
    read = ("follow the lowest dots from left to right and read the speed on the bottom axis where "
            "the first one lies below the line ζ = 0")
    distance = low - v if v < low else v - high
    if distance <= NEAR_MISS:
        finding = Finding("v_estimate", "value", term=(
            f"close, but more than {margin} from the first damping ratio below zero"), why=(
            f"the right place on the plot, misread; a reading within {margin} passes; {read}, "
            "more carefully"))
    else:
        finding = Finding("v_estimate", "value", term=(
            "far from the first damping ratio below zero, another place on the plot"), why=(
            f"a reading within {margin} of it passes; {read}"))
    return failed(TASK6A, [finding], details=warning)
