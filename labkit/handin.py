"""Hand an answer to the grader as data: what every check cell does first.

When a class is graded with ``python -m labkit grade``, each submission runs in a sandbox and the
verdict is computed afterwards by the grader's own process, which never runs student code.  Each
check cell therefore only *hands in* the answer, in a line the student sees (the cells have no
hidden part, so nothing of the instructor's is ever in the student's kernel): :func:`hand_in`
turns the named values into plain data (numbers, strings, lists, arrays, sympy expressions as ``srepr``
text, a parameter set as its numbers, a saved model file as its text) and shows it as one output
of the MIME type :data:`MIME`, which the grader collects from that cell and removes from the
notebook.  Nothing here judges anything, and nothing of the data is ever executed by the grader:
it is parsed with a bounded whitelist parser (:mod:`labkit.instructor.answers`).

Each hand-in also declares the parameter variant the kernel worked on (``"variant"``: the
student id and the variant's number, :mod:`labkit.variants`).  The grader judges on the variant
of the submission's own student id whatever is declared, and lists a declaration that differs
under integrity.

Outside the sandbox (the instructor's own notebooks, or ``nbgrader autograde`` run by hand, where
the instructor tools are installed) :func:`hand_in` also judges the answer right away with the
grader's verdict (:mod:`labkit.instructor.verdicts`), at the kernel's own variant, and raises
``AssertionError`` when it fails, as nbgrader expects of a failing grade cell.  That path runs in
the student's kernel and is only as trustworthy as that kernel: students' work is graded with
``python -m labkit grade COURSE``, never with ``nbgrader autograde``.  In a student release (no
``labkit.instructor``) and outside the sandbox it does nothing.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

__all__ = ["MIME", "SANDBOX_VARIABLE", "hand_in", "saved_model", "saved_equations", "encode",
           "declared_variant"]

#: the MIME type of a hand-in output
MIME = "application/vnd.labkit.hand-in+json"
#: set by the grader's sandbox: hand-ins are shown as outputs only then
SANDBOX_VARIABLE = "LABKIT_HAND_IN"

_MAX_ITEMS = 100_000          # elements of all containers and arrays of one answer together
_MAX_DEPTH = 32               # nesting of containers
_MAX_TEXT = 2_000_000         # characters of one string, expression or file
_MAX_FILE_BYTES = 4 * 1024 * 1024


class _File:
    """A hand-off file of the notebooks, handed in as its text (see :func:`saved_model`)."""

    def __init__(self, name: str) -> None:
        self.name = name


def saved_model() -> _File:
    """The model file notebook 02 saved, as the grader should read it (its text, not code)."""
    from .saved_work import MODEL_FILE

    return _File(MODEL_FILE)


def saved_equations() -> _File:
    """The equations file notebook 01 saved (its text)."""
    from .saved_work import EQUATIONS_FILE

    return _File(EQUATIONS_FILE)


def hand_in(grade_id: str, *, saved: str | None = None, **answers: Any) -> None:
    """Hand the answers of the check cell ``grade_id`` to the grader (see the module docstring).

    Every check cell makes this one call before its visible check: the grade id, the answers by
    name and, where the verdict needs it, ``saved`` naming the file an earlier notebook saved.

    Parameters
    ----------
    grade_id : str
        The check cell's nbgrader grade id.
    saved : {"equations", "model"}, optional
        Hand in, last and under this name, the file an earlier notebook saved: notebook 01's
        equations (:func:`saved_equations`) or notebook 02's model (:func:`saved_model`).
    **answers
        The answers by name, as the grader's verdict for ``grade_id`` reads them.

    Never raises for an answer it cannot encode: that answer is handed in as "not readable" with
    its type, and the grader judges it as such.

    Raises
    ------
    ValueError
        If ``saved`` is not one of the two files (a mistake in the notebook, not in an answer).
    """
    if saved is not None:
        files = {"equations": saved_equations, "model": saved_model}
        if saved not in files:
            raise ValueError(f"hand_in: saved must be 'equations' or 'model', got {saved!r}")
        answers[saved] = files[saved]()
    payload = {"grade_id": str(grade_id), "answers": {k: encode(v) for k, v in answers.items()},
               "variant": declared_variant()}
    if os.environ.get(SANDBOX_VARIABLE):
        from IPython.display import display

        display({MIME: payload}, raw=True)
        return
    if not _own_instructor_tools():  # a student release: nothing to judge with, nobody collects it
        return
    from .instructor.verdicts import judge_payload
    from .variants import current

    verdict = judge_payload(payload, current())
    if not verdict.passed:
        raise AssertionError(verdict.message)


def _own_instructor_tools() -> bool:
    """True when this labkit package has its own ``labkit/instructor`` folder.

    A student release has none; an editable install of the sources in the same environment can
    still make ``import labkit.instructor`` find the sources' folder for a release's labkit, and
    a release must never judge with another tree's instructor tools.
    """
    return (Path(__file__).resolve().parent / "instructor" / "__init__.py").is_file()


def declared_variant() -> dict:
    """The variant this kernel works on, as a hand-in declares it: student id and number."""
    try:
        from .variants import current

        chosen = current()
        return {"student": chosen.student, "number": chosen.number}
    except Exception as exc:  # noqa: BLE001 - a hand-in must go out whatever the set-up
        return {"student": None, "number": None, "why": f"{type(exc).__name__}: {str(exc)[:100]}"}


def encode(value: Any) -> dict:
    """``value`` as tagged JSON-able data (bounded); see :mod:`labkit.instructor.answers`."""
    budget = [_MAX_ITEMS]
    try:
        return _encode(value, budget, 0)
    except _TooLarge as exc:
        return {"unreadable": {"type": type(value).__name__, "why": str(exc)}}


class _TooLarge(Exception):
    pass


def _count(budget: list[int], n: int) -> None:
    budget[0] -= n
    if budget[0] < 0:
        raise _TooLarge(f"more than {_MAX_ITEMS} numbers or items")


def _number(x: float) -> float | str:
    return x if math.isfinite(x) else repr(x)  # nan, inf, -inf as text (JSON has none)


def _encode(value: Any, budget: list[int], depth: int) -> dict:
    if depth > _MAX_DEPTH:
        raise _TooLarge(f"nested more than {_MAX_DEPTH} levels deep")
    _count(budget, 1)
    if value is None:
        return {"none": None}
    if isinstance(value, bool):
        return {"bool": value}
    if isinstance(value, _File):
        return _encode_file(value)
    mod = type(value).__module__.split(".")[0]
    if mod == "numpy":
        import numpy as np

        if isinstance(value, np.ndarray):
            return _encode_array(value, budget)
        if isinstance(value, np.generic):
            value = value.item()
            if isinstance(value, bool):
                return {"bool": value}
    if isinstance(value, int):
        return {"int": str(value)} if abs(value) < 10 ** 60 else {"float": _number(float(value))}
    if isinstance(value, float):
        return {"float": _number(value)}
    if isinstance(value, complex):
        return {"complex": [_number(value.real), _number(value.imag)]}
    if isinstance(value, str):
        if len(value) > _MAX_TEXT:
            raise _TooLarge(f"a text of more than {_MAX_TEXT} characters")
        return {"str": value}
    if isinstance(value, (list, tuple)):
        kind = "list" if isinstance(value, list) else "tuple"
        return {kind: [_encode(v, budget, depth + 1) for v in value]}
    if isinstance(value, dict):
        return {"dict": [[_encode(k, budget, depth + 1), _encode(v, budget, depth + 1)]
                         for k, v in value.items()]}
    if mod == "sympy":
        import sympy as sp

        if isinstance(value, sp.Basic | sp.MatrixBase):
            text = sp.srepr(value)
            if len(text) > _MAX_TEXT:
                raise _TooLarge(f"an expression of more than {_MAX_TEXT} characters")
            return {"sympy": text}
    if mod == "labkit" and type(value).__name__ == "Params":
        return {"params": {k: _number(float(v)) for k, v in value.to_dict().items()}}
    return {"unreadable": {"type": f"{type(value).__module__}.{type(value).__qualname__}",
                           "why": "not a number, text, list, array, sympy expression or Params"}}


def _encode_array(value: Any, budget: list[int]) -> dict:
    kind = value.dtype.kind
    if kind not in "biufc" or value.size > _MAX_ITEMS:
        if kind not in "biufc":
            return {"unreadable": {"type": f"numpy array of dtype {value.dtype}",
                                   "why": "only arrays of numbers are handed in"}}
        raise _TooLarge(f"an array of more than {_MAX_ITEMS} numbers")
    _count(budget, int(value.size))
    flat = value.ravel().tolist()
    if kind == "c":
        data = [[_number(z.real), _number(z.imag)] for z in flat]
    elif kind == "f":
        data = [_number(x) for x in flat]
    else:
        data = [bool(x) if kind == "b" else int(x) for x in flat]
    return {"array": {"kind": kind, "shape": list(value.shape), "data": data}}


def _encode_file(value: _File) -> dict:
    path = Path.cwd() / value.name
    try:
        if not path.is_file():
            return {"file": {"name": value.name, "missing": "no such file"}}
        with path.open("rb") as fh:
            data = fh.read(_MAX_FILE_BYTES + 1)
    except OSError as exc:
        return {"file": {"name": value.name, "missing": f"cannot be read ({exc.strerror or exc})"}}
    if len(data) > _MAX_FILE_BYTES:
        return {"file": {"name": value.name, "missing": f"larger than {_MAX_FILE_BYTES} bytes"}}
    return {"file": {"name": value.name, "text": data.decode("utf-8", errors="replace")}}
