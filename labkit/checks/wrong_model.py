"""The note every check that judges with the student's own model adds when that model is wrong.

Tasks 5b (given the equations), 6a, 6b, 6c and 7 judge an answer with the student's model: a
right reading of a wrong model's plot, or the right LQR gain of a wrong model, passes, and a
failure may come from the model rather than the answer.  Either way the result then carries
:func:`wrong_model_note`, so nobody mistakes results of a wrong model for the car–trailer's.
"""

from __future__ import annotations

import functools
from typing import Any

__all__ = ["wrong_model_note", "passes_task4"]


def wrong_model_note(model: Any, what: str = "these results are") -> tuple[str, ...]:
    """``()`` when ``model`` passes the Task 4 check, else a one-line note for a result's details.

    Parameters
    ----------
    model : LinearModel or sequence of four expressions
        The student's model (or the equations it was built from).
    what : str
        What the note is about, with its verb: ``"this critical speed is"``.
    """
    equations = getattr(model, "equations", model)
    if passes_task4(tuple(equations)):
        return ()
    return (f"note: this model does not pass the Task 4 check of notebook 01, so {what} of a "
            "wrong model; correct the equations there and run notebooks 01 and 02 again",)


@functools.lru_cache(maxsize=8)
def passes_task4(equations: tuple) -> bool:
    """The Task 4 verdict on a model's equations, computed once per model."""
    from .findings import unseen
    from .linear_system import check_linear_system

    with unseen():
        return check_linear_system(list(equations)).passed
