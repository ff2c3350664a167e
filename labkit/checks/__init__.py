"""Checks for the student's answers in the notebooks; each returns a :class:`CheckResult`.

=========================================  ==============================================
check                                      task
=========================================  ==============================================
:func:`check_car_equations`                Task 1: car lateral and yaw balances
:func:`check_trailer_equations`            Task 2: trailer lateral and yaw balances
:func:`check_trailer_yaw_rate`             Task 3a: Ω_zt
:func:`check_trailer_acceleration`         Task 3b: v̇_yt (Γ = 0)
:func:`check_slip_angles`                  Task 3c: the three slip angles
:func:`check_linear_system`                Task 4/5: the four equations 0 = f_i(ẋ, x, u)
:func:`check_state_matrices`               Task 5a: A = M⁻¹D and B = M⁻¹C numerically
:func:`check_test_point`                   Task 5b: ẋ = A x + B u at the course's test point
:func:`check_critical_speed_estimate`      Task 6a: the critical speed read off the plot
:func:`check_load_moved`                   Task 6b: CoM 0.5 m ahead of the axle: v_crit, kind
:func:`check_heavier_trailer`              Task 6c: mt and It doubled: v_crit, kind
:func:`check_lqr_gain`                     Task 7: an LQR gain that stabilises 1–50 m/s
=========================================  ==============================================

What a failed check may say follows one rule, :mod:`labkit.checks.findings`: a :class:`Finding`
names a place and a kind of slip, never the fix (new checks build their failures with
``findings.failed(task, [Finding(place, kind, ...)])``).

The answers are judged against ``labkit/data/fingerprints.json``: salted hashes of exact values
and exact A, B matrices at a few parameter points, written by ``python -m tests.make_fingerprints``
from the instructor's reference.  The file holds numbers only, never an expression.  In a notebook
a result shows as a green or red box; ``result.require()`` raises :class:`CheckFailed` for a
failed check, which is how the autograder tests use them; it also records the verdict, so that
cells further down a notebook show a task's answer only after its check has passed
(:func:`shown_after`, :func:`passed_in_notebook`).  The grader's verdicts judge at points
of their own (``labkit/instructor/fingerprints.json``, see :mod:`labkit.instructor.verdicts`), in
a process of their own.

Which fingerprint file the checks use and what they remember of earlier findings is one explicit
:class:`CheckContext`, changed only by the block :func:`checking`
(:mod:`labkit.checks.context`).
"""

from __future__ import annotations

from .context import CheckContext, checking
from .control import check_lqr_gain
from .derivation import (
    check_car_equations,
    check_slip_angles,
    check_trailer_acceleration,
    check_trailer_equations,
    check_trailer_yaw_rate,
)
from .findings import Finding
from .linear_system import check_linear_system, check_state_matrices, check_test_point
from .load import check_heavier_trailer, check_load_moved
from .result import CheckFailed, CheckResult, passed_in_notebook, shown_after
from .stability import check_critical_speed_estimate
from .testpoint import TestPoint, test_point, test_point_table

__all__ = [
    "CheckResult", "CheckFailed", "Finding", "TestPoint",
    "check_car_equations", "check_trailer_equations", "check_trailer_yaw_rate",
    "check_trailer_acceleration", "check_slip_angles", "check_linear_system",
    "check_state_matrices", "check_test_point", "test_point", "test_point_table",
    "check_critical_speed_estimate", "check_load_moved", "check_heavier_trailer",
    "check_lqr_gain", "passed_in_notebook", "shown_after", "CheckContext", "checking",
]
