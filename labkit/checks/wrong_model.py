"""The note every check that judges with the student's own model adds when that model is wrong.

Tasks 5b (given the equations), 6a, 6b, 6c and 7 judge an answer with the student's model: a
right reading of a wrong model's plot, or the right LQR gain of a wrong model, passes, and a
failure may come from the model rather than the answer.  Either way the result then carries
:func:`wrong_model_note`, so nobody mistakes results of a wrong model for the car–trailer's.

Both functions are the Task 4 verdict on a model, so they live beside the Task 4 check in
:mod:`labkit.checks.linear_system` (which uses the note itself, for Task 5b); this module is
where the other checks import them from.
"""

from __future__ import annotations

from .linear_system import passes_task4, wrong_model_note

__all__ = ["wrong_model_note", "passes_task4"]
