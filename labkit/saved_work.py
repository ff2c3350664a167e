"""The student's work saved between notebooks (equations, model), and the errors of a wrong order.

Notebook 01 ends by saving the student's four Task 4 equations (:func:`save_equations`);
notebook 02 starts from them (:func:`load_equations`) and ends by saving the student's linear
model (:func:`save_student_model`), which the later notebooks (03 onwards) load with
:func:`load_student_model`.  Both files sit in the notebook's working folder (``notebooks/`` in
the project and in a student release).  They are written with :meth:`labkit.LinearModel.save` and read with
:meth:`labkit.LinearModel.load`, so reading never runs code from the file, and a damaged or
crafted file gives a clear :class:`StudentModelFileError`.

Each file also carries, once its equations have passed the Task 4 check on saving, a note of that
verdict (key ``task4_check``: the checksum of the equations it is for and the labkit version that
judged them), so the notebooks that load the file do not judge the same equations again.  The note
only spares a warning's work: a file without it, with one for other equations or another labkit
version, or with a failed verdict, is judged again on loading; nothing graded ever reads it (the
grader judges the answers handed in, never this note).
"""

from __future__ import annotations

import json
import os
import warnings
from pathlib import Path
from typing import Any

import sympy as sp

from .linear_model import LinearModel, ModelError, ModelFileError

__all__ = [
    "EQUATIONS_FILE", "MODEL_FILE", "NotebookOrderError", "StudentModelFileError", "FailedCheckWarning",
    "equations_path", "model_path", "save_equations", "load_equations",
    "save_student_model", "load_student_model",
]

#: written by the last cell of notebook 01 (the student's Task 4 equations)
EQUATIONS_FILE = "car_trailer_equations.json"
#: written by the last cell of notebook 02 (the student's linear model)
MODEL_FILE = "car_trailer_model.json"

#: key of the Task 4 verdict note in a saved file (see the module docstring)
VERDICT_KEY = "task4_check"
_NOTEBOOK_01 = "01-derivation"
_NOTEBOOK_02 = "02-linear-check"


class _MessageOnly:
    """Mixin: IPython shows the message alone, not a traceback."""

    def _render_traceback_(self) -> list[str]:
        return [f"\x1b[0;31m{type(self).__name__}\x1b[0m: {self}"]


class NotebookOrderError(_MessageOnly, FileNotFoundError):
    """A notebook needs a file that an earlier notebook writes; the message says which to run."""


class StudentModelFileError(_MessageOnly, ModelFileError):
    """A saved equations or model file is damaged or is not a labkit model file."""


class FailedCheckWarning(UserWarning):
    """The equations being saved or loaded do not pass the Task 4 check: later results are of a
    wrong model."""


def equations_path(folder: str | Path | None = None) -> Path:
    """Where notebook 01 saves the Task 4 equations: ``folder`` (default: current folder)."""
    return _folder(folder) / EQUATIONS_FILE


def model_path(folder: str | Path | None = None) -> Path:
    """Where notebook 02 saves the student's model: ``folder`` (default: current folder)."""
    return _folder(folder) / MODEL_FILE


def _folder(folder: Any) -> Path:
    """``folder`` as a Path (None: the current folder); anything else than a name is refused."""
    if folder is None:
        return Path.cwd()
    if isinstance(folder, bytes) or not isinstance(folder, (str, Path)) \
            and not hasattr(folder, "__fspath__"):
        raise TypeError(f"folder must be a folder name (str or Path) or None for the current "
                        f"folder, got {type(folder).__name__} {folder!r:.40}")
    return Path(folder)


def save_equations(f: Any, folder: str | Path | None = None) -> Path:
    """Save the four Task 4 equations for notebook 02 and return the file's path.

    Raises
    ------
    labkit.checks.CheckFailed
        If ``f`` is missing or is not four linear equations (nothing is saved then).
    """
    from .checks._exact import AnswerError
    from .checks.linear_system import TASK4, equations_model  # checks import sympy work; load on use
    from .checks.result import CheckFailed, CheckResult

    try:
        model = equations_model(f)
    except (AnswerError, ModelError) as exc:
        raise CheckFailed(CheckResult(f"{TASK4}, saving for notebook 02", False,
                                      f"nothing saved: {exc}")) from None
    path = model.save(equations_path(folder))
    if _warn_if_wrong(model, f"saved to {path.name}, but these equations do",
                      "notebooks 02 and 03 will work with this wrong model, and every result there "
                      "(A, B, dx, the critical speed) is that of the wrong model; correct Task 4 "
                      "above and run this cell again"):
        _note_passed(path)
    return path


def load_equations(folder: str | Path | None = None, *, warn: bool = True) -> list[sp.Expr]:
    """The four equations saved by notebook 01.

    With ``warn`` (the default) a :class:`FailedCheckWarning` says when they do not pass the
    Task 4 check.  Code that runs inside a graded cell passes ``warn=False``: nbgrader scores a
    graded cell that writes to stderr as failed, and the warning is not the task's fault.

    Raises
    ------
    NotebookOrderError
        If notebook 01 has not been run to the end (no file).
    StudentModelFileError
        If the file is damaged or not a labkit file.
    """
    path = equations_path(folder)
    model = _load(path, _NOTEBOOK_01, "its last cell saves your four equations of Task 4")
    if warn and not _noted_pass(path):
        _warn_if_wrong(model, "the equations that notebook 01 saved do",
                       "everything computed from them here is of a wrong model; correct Task 4 in "
                       "notebook 01 and run it again")
    return list(model.equations)


def save_student_model(model: LinearModel, folder: str | Path | None = None) -> Path:
    """Save the student's model for the later notebooks (03 onwards); return the file's path."""
    if not isinstance(model, LinearModel):
        raise TypeError(f"expected a labkit.LinearModel, got {type(model).__name__}")
    path = model.save(model_path(folder))
    if _warn_if_wrong(model, f"saved to {path.name}, but this model does",
                      "the later notebooks will analyse this wrong model; correct Task 4 in "
                      "notebook 01 and run notebooks 01 and 02 again"):
        _note_passed(path)
    return path


def load_student_model(folder: str | Path | None = None, *, warn: bool = True) -> LinearModel:
    """The model saved by notebook 02 (what the later notebooks, 03 onwards, start from).

    ``warn`` as for :func:`load_equations`.

    Raises
    ------
    NotebookOrderError
        If notebook 02 has not been run to the end (no file).
    StudentModelFileError
        If the file is damaged, was edited, or is not a labkit model file.
    """
    path = model_path(folder)
    model = _load(path, _NOTEBOOK_02, "its last cell saves your model")
    if warn and not _noted_pass(path):
        _warn_if_wrong(model, "the model that notebook 02 saved does",
                       "every result in this notebook is of a wrong model; correct Task 4 in "
                       "notebook 01 and run notebooks 01 and 02 again")
    return model


def _load(path: Path, notebook: str, what: str) -> LinearModel:
    if not os.path.lexists(path):   # anything else there (a folder, a FIFO) is named by load()
        raise NotebookOrderError(
            f"there is no {path.name} in {path.parent}: run notebook {notebook} to the end "
            f"first ({what})"
        )
    try:
        return LinearModel.load(path)
    except ModelFileError as exc:
        raise StudentModelFileError(f"{exc} (run notebook {notebook} to the end again to "
                                    "write a fresh file)") from None


def _warn_if_wrong(model: LinearModel, subject: str, consequence: str) -> bool:
    """Warn (:class:`FailedCheckWarning`) when ``model`` does not pass the Task 4 check; return
    whether it passed."""
    from .checks.linear_system import check_linear_system

    verdict = check_linear_system(list(model.equations))
    if not verdict.passed:
        warnings.warn(f"{subject} not pass the Task 4 check ({verdict.message}): "
                      f"{consequence}", FailedCheckWarning, stacklevel=3)
    return verdict.passed


def _note_passed(path: Path) -> None:
    """Add to the file just saved the note that its equations passed the Task 4 check."""
    from . import __version__

    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        doc[VERDICT_KEY] = {"passed": True, "equations_sha256": doc["sha256"], "labkit": __version__}
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(doc, indent=1), encoding="utf-8")
        tmp.replace(path)
    except (OSError, ValueError, KeyError, TypeError):
        pass  # the note only spares work: without it the file is judged again on loading


def _noted_pass(path: Path) -> bool:
    """Does the file (just loaded, so its checksum holds) note a passed Task 4 check for exactly
    its equations, by this labkit version?"""
    from . import __version__

    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        note = doc.get(VERDICT_KEY)
        return (isinstance(note, dict) and note.get("passed") is True
                and note.get("labkit") == __version__
                and isinstance(doc.get("sha256"), str) and note.get("equations_sha256") == doc["sha256"])
    except (OSError, ValueError, AttributeError):
        return False
