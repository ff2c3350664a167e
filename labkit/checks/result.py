"""The outcome of a check: :class:`CheckResult` and the :class:`CheckFailed` exception.

A result shows as a green or red box in a notebook (``_repr_html_``) and as deterministic plain
text everywhere else (``__repr__``), so executed notebooks compare equal under nbval.
``result.require()`` turns a failed result into an exception for autograding; IPython shows that
exception as its message only, never as a traceback.
"""

from __future__ import annotations

import dataclasses
import functools
import html
import inspect
from collections.abc import Callable
from typing import Any

from .._validate import describe
from ..errors import LabSetupError

__all__ = ["CheckResult", "CheckFailed", "never_raises", "setup_problem", "passed_in_notebook",
           "shown_after", "forget_checks"]

#: task title -> whether its check passed the last time a notebook's check cell ran it
#: (``require()``) in this kernel; read by :func:`passed_in_notebook` and :func:`shown_after`
_notebook_checks: dict[str, bool] = {}


@dataclasses.dataclass(frozen=True)
class CheckResult:
    """What a check found.

    Attributes
    ----------
    task : str
        What was checked, e.g. ``"Task 1 (car equations of motion)"``.
    passed : bool
        True when the answer is right.
    message : str
        One or two sentences: the verdict, or the main problem.
    details : tuple of str
        Further findings, one per line (for instance one per equation).
    """

    task: str
    passed: bool
    message: str
    details: tuple[str, ...] = ()

    def require(self) -> CheckResult:
        """Return ``self`` if the check passed, else raise :class:`CheckFailed`.

        An autograder test is ``display(checks.check_...(answer).require())``.
        """
        _notebook_checks[self.task] = self.passed
        if not self.passed:
            raise CheckFailed(self)
        return self

    def __bool__(self) -> bool:
        return self.passed

    def __str__(self) -> str:
        mark = "\N{CHECK MARK}" if self.passed else "\N{BALLOT X}"
        lines = [f"{mark} {self.task}: {self.message}"]
        lines += [f"  - {d}" for d in self.details]
        return "\n".join(lines)

    __repr__ = __str__

    def _repr_html_(self) -> str:
        colour, background = ("#1a7f37", "#e8f5e9") if self.passed else ("#b3261e", "#fdecea")
        mark = "&#10003;" if self.passed else "&#10007;"
        items = "".join(f"<li>{_html(d)}</li>" for d in self.details)
        listing = f"<ul style='margin:0.3em 0 0 0'>{items}</ul>" if items else ""
        return (
            f"<div class='labkit-check' style='border-left:4px solid {colour};"
            f"background:{background};padding:0.4em 0.8em;margin:0.2em 0'>"
            f"<b style='color:{colour}'>{mark} {html.escape(self.task)}</b>: "
            f"{_html(self.message)}{listing}</div>"
        )


class CheckFailed(AssertionError):
    """Raised by :meth:`CheckResult.require` for a failed check; holds the result.

    It is an ``AssertionError``, so nbgrader and pytest count it as a failed test.  In IPython
    only the message is shown (``_render_traceback_``), not a traceback.
    """

    def __init__(self, result: CheckResult):
        super().__init__(str(result))
        self.result = result

    def _render_traceback_(self) -> list[str]:
        red, reset = "\x1b[0;31m", "\x1b[0m"
        first, *rest = str(self.result).split("\n")
        return [f"{red}CheckFailed{reset}: {first}", *rest]


def never_raises(task: str) -> Callable[[Callable[..., CheckResult]], Callable[..., CheckResult]]:
    """Decorator: an unexpected error inside a check becomes a failed result, not a traceback.

    A call with the wrong arguments (too few, too many, a misspelt keyword) is a failed result
    too, saying how to call the check.
    """
    def wrap(check: Callable[..., CheckResult]) -> Callable[..., CheckResult]:
        signature = inspect.signature(check)
        usage = f"{check.__name__}(" + ", ".join(
            p.name if p.default is p.empty else f"{p.name}={p.default!r}"
            for p in signature.parameters.values()) + ")"

        @functools.wraps(check)
        def guarded(*args, **kwargs) -> CheckResult:
            try:
                signature.bind(*args, **kwargs)
            except TypeError as exc:
                return CheckResult(task, False, f"could not be analysed: the check was called with "
                                                f"the wrong arguments ({exc}); call it as {usage}")
            try:
                return check(*args, **kwargs)
            except LabSetupError:
                raise  # the course's set-up is broken: not a verdict on the answer
            except Exception as exc:  # a student must never see a traceback from inside sympy
                return CheckResult(task, False, "the answer could not be analysed "
                                                f"({type(exc).__name__}: {exc})")
        return guarded
    return wrap


def setup_problem(task: str, **arguments: Any) -> CheckResult | None:
    """A failed result naming the first of ``model``, ``params`` (the set-up a check is given
    beside the answer) that is not what it must be; None when all are right.

    It says "could not be analysed" and does not blame the answer: the notebook passes these.
    """
    from ..linear_model import LinearModel
    from ..params import Params

    wanted = {"model": (LinearModel, "your labkit.LinearModel (labkit.saved_work.load_student_model() "
                                      "reads the one notebook 02 saved)"),
              "params": (Params, "the lab's labkit.Params (params = labkit.load_params())")}
    for name, value in arguments.items():
        cls, what = wanted[name]
        if not isinstance(value, cls):
            return CheckResult(task, False, f"could not be analysed: {name} must be {what}, got "
                                            f"{type(value).__name__} {describe(value, 40)}")
    return None


#: short names of tasks whose check titles do not start with them
_SHORT_TITLES = {"Task 7a": "Task 7 (LQR gain for trailer steering δt)",
                 "Task 7b": "Task 7 (LQR gain for torque vectoring ΔM)"}


def _titles_of(task: str) -> list[str]:
    full = _SHORT_TITLES.get(task)
    return [t for t in _notebook_checks
            if t == full or t == task or t.startswith(task + " (")]


def passed_in_notebook(task: str) -> bool:
    """Whether the check cell of ``task`` (``"Task 6b"``, ``"Task 7a"``) passed the last time it
    ran in this kernel.

    A notebook's check cells end in ``.require()``, which records the verdict; a cell further
    down that would print or draw a task's answer asks this first, so the answer appears only
    once the student's own answer has passed (see :func:`shown_after`).  It is a courtesy of the
    page, not a grade: the grader judges the handed-in answers on its own.

    Raises
    ------
    ValueError
        If ``task`` is not written like ``"Task 6b"``.
    """
    if not isinstance(task, str) or not task.startswith("Task ") or len(task.split()) != 2:
        raise ValueError(f"passed_in_notebook: task must be written like 'Task 6b' (the task's "
                         f"number as the notebook gives it), got {describe(task, 40)}")
    titles = _titles_of(task)
    return bool(titles) and all(_notebook_checks[t] for t in titles)


def shown_after(task: str | None, text: str) -> str:
    """``text`` once the check of ``task`` has passed in this kernel, else a line saying so.

    For outputs that contain a task's answer (a critical speed, weights on its scale): the
    student sees it to compare with their own answer, after their check has passed, never
    before.  ``task`` None: ``text`` is no task's answer and is returned as it is.
    """
    if task is None or passed_in_notebook(task):
        return text
    return (f"(shown once your answer to {task} has passed its check: run your answer cell "
            f"and the check cell of {task} first)")


def forget_checks() -> None:
    """Forget which check cells have passed in this kernel (for tests)."""
    _notebook_checks.clear()


def _html(text: str) -> str:
    return html.escape(text).replace("\n", "<br>")
