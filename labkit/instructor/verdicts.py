"""The grader's verdicts: each check cell's handed-in answers judged by trusted code.

The check cells have no hidden part: the first statement of every check cell, released as it is in
the source, hands its answers in (:func:`labkit.handin.hand_in`); the
grader reads them back (:mod:`labkit.instructor.answers`) and calls :func:`judge` here, in a
process that never ran student code.  What each cell is judged on:

=======================  ==========================================================================
cell                     judged with
=======================  ==========================================================================
task1-check … task4      the Task 1–4 check on the handed-in expressions
task5a-check             ``check_state_matrices``: A, B against M, D, C rebuilt from the equations
                         file notebook 01 saved (not the kernel's M1, D1, C1)
task5b-check             ``check_test_point``: dx against A, B rebuilt from that file
task6a-estimate-check    the estimate, on the model file notebook 02 saved, against the course's
                         damping plot (1–50 m/s, ``labkit.checks.stability.COURSE_SPEEDS``),
                         never the ``speeds`` handed in beside it
task6b-check, 6c         the parameter set and critical speed, on that model, against the
                         student's parameters
task7-*-check            the LQR gain, on that model, at the student's parameters (never the
                         kernel's ``params``)
=======================  ==========================================================================

A verdict depends on the answers handed in and on trusted data only.  The answers are values
the student could set anyway (their expressions, matrices, estimates, parameter sets, their
weights Q, and the files their own notebooks saved); everything else a check needs — the test
point, the parameters, the plot's speeds, the design speed, R — is the grader's.  A hand-in
can be forged from inside the kernel (a hook or a thread can replace or add one), so nothing
else in it may count: what it declares beside the answers (its grade id, its variant, extra
names such as ``speeds``) is compared or ignored, never judged with.

"The student's parameters" are those of the variant :func:`judge` is given: the variant of the
submission's student id in a course with variants (:mod:`labkit.variants`), else Table 1.  They
never come from the notebook: what a hand-in declares about its variant is only compared with
it (:mod:`labkit.instructor.variant_grading`).

Every check runs at the instructor's own parameter points (:data:`HIDDEN_FINGERPRINTS`, not in
the student release) and from a fresh memory of earlier findings, with warnings silenced: a
warning is never a failed answer.  Checks that judge with the student's own model (6a–7) carry a
wrong Task 4 forward, as the visible checks do.
"""

from __future__ import annotations

import contextlib
import dataclasses
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from .answers import FileText, Unreadable, decode_payload
from .records import GradeId
from .records import GradeId as G

__all__ = ["HIDDEN_FINGERPRINTS", "JUDGES", "CONTEXT", "Verdict", "judge", "judge_payload",
           "context_notes", "hidden_points"]

#: the instructor's fingerprint set: other parameter points and salt than the shipped file's
HIDDEN_FINGERPRINTS = Path(__file__).resolve().parent / "fingerprints.json"


@dataclasses.dataclass(frozen=True)
class Verdict:
    """The grader's verdict on one check cell.

    Attributes
    ----------
    grade_id : str
        The check cell.
    passed : bool
        Full points when True, none otherwise.
    message : str
        The check's own message (task, then the located finding), or why nothing could be judged.
    grader_error : bool
        True when the grader itself failed (a fault of the course set-up, not of the answer).
    """

    grade_id: str
    passed: bool
    message: str
    grader_error: bool = False


@dataclasses.dataclass(frozen=True)
class _Judge:
    check: str                     # function name in labkit.checks
    answers: tuple[str, ...]       # names handed in by the cell
    args: Callable[[dict, Any], tuple]  # (args, kwargs) of the check: answers, the variant


def _model(answers: dict, name: str = "model"):
    from labkit import LinearModel
    from labkit.linear_model import ModelFileError

    saved = answers[name]
    if not isinstance(saved, FileText) or saved.text is None:
        why = saved.why if isinstance(saved, FileText) else "not handed in as a file"
        raise _NoAnswer(f"the file {getattr(saved, 'name', name)} that an earlier notebook saves "
                        f"was not there ({why}): run the notebooks in order, each to its end")
    try:
        return LinearModel.loads(saved.text, saved.name)
    except ModelFileError as exc:
        raise _NoAnswer(f"{exc} (run the notebook that saves it to the end again)") from None


def _test_point_matrices(answers: dict, which: str, variant):
    from labkit.checks import test_point

    model = _model(answers, "equations")
    vx, p = test_point(variant).vx, variant.params
    return model, (model.matrices(p, vx) if which == "MDC" else model.state_space(p, vx))


def _state_matrices(a: dict, v) -> tuple:
    _, (M, D, C) = _test_point_matrices(a, "MDC", v)
    return (a["A"], a["B"], M, D, C), {}


def _test_point(a: dict, v) -> tuple:
    model, (A, B) = _test_point_matrices(a, "AB", v)
    return (a["dx"], A, B, list(model.equations)), {"variant": v}


def _course_speeds():
    """The speeds of the course's damping plot (notebook 03): 1 to 50 m/s, 100 points."""
    from labkit.checks.stability import COURSE_SPEEDS

    return COURSE_SPEEDS.copy()


def _plain(args: Callable[[dict], tuple]) -> Callable[[dict, Any], tuple]:
    """A judge's arguments that do not depend on the variant."""
    return lambda a, v: (args(a), {})


#: the judge of each check cell, keyed by the grade id its hand-in names (records.GradeId)
JUDGES: dict[GradeId, _Judge] = {
    G.TASK1: _Judge("check_car_equations", ("car",), _plain(lambda a: (a["car"],))),
    G.TASK2: _Judge("check_trailer_equations", ("trailer",), _plain(lambda a: (a["trailer"],))),
    G.TASK3A: _Judge("check_trailer_yaw_rate", ("Ozt_expr",),
                           _plain(lambda a: (a["Ozt_expr"],))),
    G.TASK3B: _Judge("check_trailer_acceleration", ("vyt_dot_expr",),
                           _plain(lambda a: (a["vyt_dot_expr"],))),
    G.TASK3C: _Judge("check_slip_angles", ("slip_angles",), _plain(lambda a: (a["slip_angles"],))),
    G.TASK4: _Judge("check_linear_system", ("f",), _plain(lambda a: (a["f"],))),
    G.TASK5A: _Judge("check_state_matrices", ("A", "B", "equations"), _state_matrices),
    G.TASK5B: _Judge("check_test_point", ("dx", "equations"), _test_point),
    # the plot's speeds are the course's sweep, never the `speeds` the kernel hands in beside
    # the estimate (two speeds 1 and 50 m/s would make any estimate up to 51 m/s pass)
    G.TASK6A: _Judge(
        "check_critical_speed_estimate", ("v_estimate", "model"),
        lambda a, v: ((a["v_estimate"], _model(a), v.params, _course_speeds()), {})),
    G.TASK6B: _Judge(
        "check_load_moved", ("params_05", "v_crit_05", "kind_05", "model"),
        lambda a, v: ((a["params_05"], a["v_crit_05"], a["kind_05"], _model(a), v.params), {})),
    G.TASK6C: _Judge(
        "check_heavier_trailer", ("params_heavy", "v_crit_heavy", "kind_heavy", "model"),
        lambda a, v: ((a["params_heavy"], a["v_crit_heavy"], a["kind_heavy"], _model(a), v.params), {})),
    G.TASK7_TRAILER: _Judge(
        "check_lqr_gain", ("L_delta", "Q_delta", "model"),
        lambda a, v: ((a["L_delta"], a["Q_delta"], _model(a), v.params, "delta_t"), {})),
    G.TASK7_TORQUE: _Judge(
        "check_lqr_gain", ("L_M", "Q_M", "model"),
        lambda a, v: ((a["L_M"], a["Q_M"], _model(a), v.params, "DeltaM"), {})),
}


#: names a check cell hands in beside its answers, which no verdict uses: grade id -> name ->
#: (the grader's own value, what it is).  A hand-in whose value differs is noted under integrity
#: (:func:`context_notes`): it explains why the notebook's visible check and the grader disagree.
CONTEXT: dict[GradeId, dict[str, tuple[Callable[[], Any], str]]] = {
    G.TASK6A: {"speeds": (_course_speeds, "the speeds of the damping plot")},
}


def context_notes(grade_id: str, answers: dict[str, Any]) -> list[str]:
    """What a hand-in of ``grade_id`` declares beside its answers that is not the grader's own.

    Only :data:`CONTEXT` names are looked at; a name missing from ``answers`` is no note (the
    verdict never needed it).  Each note says what was handed in and what the grader used.
    """
    import numpy as np

    notes = []
    for name, (trusted, what) in CONTEXT.get(grade_id, {}).items():
        if name not in answers:
            continue
        ours = np.asarray(trusted(), dtype=float)
        given = answers[name]
        theirs, same = _plain_numbers(given), False
        if theirs is not None:
            same = theirs.shape == ours.shape and bool(np.allclose(theirs, ours, rtol=1e-9, atol=0))
        if same:
            continue
        if theirs is not None and theirs.ndim == 1 and theirs.size and np.all(np.isfinite(theirs)):
            shown = f"{theirs.size} value(s) from {theirs.min():g} to {theirs.max():g}"
        else:
            shown = f"a {type(given).__name__}" if theirs is None else f"an array of shape {theirs.shape}"
        notes.append(f"`{name}` handed in with the answer ({what}) is {shown}, not the course's "
                     f"{ours.size} values from {ours.min():g} to {ours.max():g}; the grader judged the "
                     "answer against the course's own, so the notebook's visible check may disagree "
                     "with the grader (nothing is lost or gained by this alone)")
    return notes


def _plain_numbers(value: Any):
    """``value`` as a float array when it is plain numbers (an array, a list), else None.

    Nothing else is converted: a sympy expression's float would evaluate it (unbounded time)."""
    import numpy as np

    if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
        return value.astype(float)
    if isinstance(value, (list, tuple)) and all(isinstance(x, (int, float)) for x in value):
        return np.asarray(value, dtype=float)
    return None


class _NoAnswer(Exception):
    """Nothing that can be judged was handed in; the message says why (the student's side)."""


def judge(grade_id: str, answers: dict[str, Any] | None, variant: Any = None) -> Verdict:
    """The verdict on the decoded ``answers`` of the check cell ``grade_id``.

    ``answers`` None means the cell handed nothing in (it did not run, or failed before).
    ``variant`` (a :class:`labkit.variants.Variant`) holds the parameters the answers are judged
    at: the submission's student's, never the notebook's; None is Table 1 (variant 0).
    """
    spec = JUDGES.get(grade_id)
    if spec is None:
        return Verdict(grade_id, False, f"the grader has no verdict for the cell {grade_id!r}",
                       grader_error=True)
    if answers is None:
        return Verdict(grade_id, False, "no answer was handed in: the check cell did not run to its "
                                        "hand_in line (an earlier error, the time limit, or the "
                                        "kernel stopped)")
    missing = [n for n in spec.answers if n not in answers]
    if missing:
        return Verdict(grade_id, False, f"the check cell handed in no {', '.join(missing)}")
    bad = {n: answers[n].why for n in spec.answers if isinstance(answers[n], Unreadable)}
    if bad:
        return Verdict(grade_id, False, "the grader could not read "
                       + "; ".join(f"`{n}` ({why})" for n, why in bad.items()))
    import labkit.checks as checks
    from labkit import variants

    try:
        if variant is None:
            variant = variants.variant(0)
        with hidden_points():
            args, kwargs = spec.args(answers, variant)
            result = getattr(checks, spec.check)(*args, **kwargs)
    except _NoAnswer as exc:
        return Verdict(grade_id, False, str(exc))
    except Exception as exc:  # noqa: BLE001 - a check must never raise: that is the grader's fault
        return Verdict(grade_id, False, f"the grader failed on this answer ({type(exc).__name__}: "
                       f"{str(exc)[:200]})", grader_error=True)
    return Verdict(grade_id, bool(result.passed), str(result))


def judge_payload(raw: Any, variant: Any = None) -> Verdict:
    """:func:`judge` of one hand-in as it arrives (a dict or its JSON text), at ``variant``."""
    try:
        grade_id, answers = decode_payload(raw)
    except ValueError as exc:
        return Verdict("?", False, f"the hand-in could not be read ({exc})")
    return judge(grade_id, answers, variant)


@contextlib.contextmanager
def hidden_points() -> Iterator[None]:
    """Judge at the instructor's points, from a fresh findings memory, warnings silenced.

    A :func:`labkit.checks.checking` block: the context before is back when it ends.  In the
    grader's own process this only isolates one verdict from the next; when
    :func:`labkit.handin.hand_in` judges inside an instructor's kernel it also leaves the
    notebook's visible checks (shipped points, the student's second-level memory) as they were.
    """
    from labkit.checks import checking

    if not HIDDEN_FINGERPRINTS.is_file():
        from labkit.errors import LabSetupError

        raise LabSetupError(f"{HIDDEN_FINGERPRINTS} is missing: the grader's verdicts need the "
                            "instructor's fingerprint set (python -m tests.make_fingerprints "
                            "writes it; install labkit with its package data)")
    with checking(fingerprints=HIDDEN_FINGERPRINTS, memory="fresh"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yield
