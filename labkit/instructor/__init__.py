"""Instructor tools (not part of the student release).

The commands of ``python -m labkit`` (:mod:`labkit.__main__`):

* :func:`labkit.instructor.release.make_release` — ``python -m labkit release DIR``: the student
  release (solutions stubbed by nbgrader, outputs cleared; check cells released whole, as
  the check cells have no hidden part).
* :func:`labkit.instructor.execute.execute_notebooks` — ``python -m labkit execute``: run the
  source notebooks in order, each in a fresh kernel, and store their outputs.
* :func:`labkit.instructor.explore.explore` — ``python -m labkit explore``: JupyterLab on copies
  of the notebooks in ``explore/``, so exploring never changes the committed sources.
* :func:`labkit.instructor.nbgrader_course.make_course` — ``python -m labkit course DIR``: an
  nbgrader course folder with the notebooks as an assignment, graded with ``python -m labkit
  grade COURSE`` (never ``nbgrader autograde`` on students' work: it runs their code with the
  instructor's rights).
* :func:`labkit.instructor.grade.grade_course` — ``python -m labkit grade COURSE``: the course
  folder checked before anything runs (:mod:`~labkit.instructor.course_checks`), the
  submissions brought in (:mod:`~labkit.instructor.submissions`), each run in a sandbox
  (:mod:`~labkit.instructor.sandbox`) by a worker process (:mod:`~labkit.instructor.worker`)
  that drives its kernel from outside (:mod:`~labkit.instructor.driver`), its handed-in answers
  judged outside it (:mod:`~labkit.instructor.answers`, :mod:`~labkit.instructor.verdicts`),
  the scores recorded in nbgrader's gradebook (:mod:`~labkit.instructor.gradebook`), and a class
  report (:mod:`~labkit.instructor.grade_report`, its pages :mod:`~labkit.instructor.report_page`);
  in a course with per-student parameter variants, each submission judged at its own student's
  variant (:mod:`~labkit.instructor.course_variants`).
* :func:`labkit.instructor.course_variants.variants_command` — ``python -m labkit variants``:
  each student's parameter variant with its expected answers, as CSV.

These need the ``instructor`` extra (nbgrader): ``pip install -e ".[instructor]"``.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["project_root", "source_notebooks", "InstructorError", "check_timeout", "outside_project"]

#: the nbgrader assignment of the course (its folders are ``source/ASSIGNMENT``, ``release/...``);
#: here so that the modules that name it need not import one another (nbgrader_course re-exports it)
ASSIGNMENT = "car_trailer"


class InstructorError(RuntimeError):
    """An instructor command cannot do what was asked; the message says why."""


def check_timeout(timeout, what: str = "timeout") -> int:
    """A per-cell time limit [s]: a positive whole number (nbclient reads 0 or less as no limit)."""
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or timeout != timeout:
        raise InstructorError(f"{what} must be a positive number of seconds, got {timeout!r}")
    if timeout <= 0:
        raise InstructorError(f"{what} must be positive (seconds per cell), got {timeout}: nbclient "
                              "would read 0 or less as 'no limit', and an endless loop would hang")
    if timeout != int(timeout) or timeout > 24 * 3600:
        raise InstructorError(f"{what} must be a whole number of seconds up to a day, got {timeout}")
    return int(timeout)


def outside_project(folder: Path, what: str) -> None:
    """Refuse a target folder that is, contains or lies inside the project checkout."""
    try:
        root = project_root()
    except InstructorError:
        return
    if folder == root or root.is_relative_to(folder):
        raise InstructorError(f"{folder} contains the project itself; choose a separate folder for "
                              f"the {what}")
    if folder.is_relative_to(root):
        raise InstructorError(f"{folder} is inside the project ({root}); choose a folder outside it "
                              f"for the {what}")


def project_root() -> Path:
    """The source checkout that holds ``labkit/``, ``notebooks/`` and ``params.yaml``."""
    root = Path(__file__).resolve().parent.parent.parent
    missing = [n for n in ("notebooks", "params.yaml", "labkit") if not (root / n).exists()]
    if missing:
        raise InstructorError(f"{root} is not a labkit source checkout (missing {', '.join(missing)}); "
                              "instructor commands run from the project's repository")
    return root


def source_notebooks(root: Path | None = None) -> list[Path]:
    """The numbered notebooks ``notebooks/NN-*.ipynb`` in order."""
    folder = (root or project_root()) / "notebooks"
    found = sorted(folder.glob("[0-9][0-9]-*.ipynb"))
    if not found:
        raise InstructorError(f"no notebooks NN-*.ipynb in {folder}")
    return found
