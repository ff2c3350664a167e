"""An nbgrader course folder with the source notebooks as one assignment.

The notebooks in ``notebooks/`` are nbgrader source notebooks as they are (solution and hidden
test markers, cell metadata), so the course folder only needs a configuration and a copy of
them under ``source/<assignment>/``.  Then the usual commands work in that folder::

    nbgrader generate_assignment car_trailer
    nbgrader autograde car_trailer
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from ..course import EQUATIONS_FILE, MODEL_FILE
from . import InstructorError, source_notebooks

__all__ = ["ASSIGNMENT", "COURSE_ID", "make_course", "run_nbgrader"]

ASSIGNMENT = "car_trailer"
COURSE_ID = "labkit"

_CONFIG = '''\
# nbgrader configuration for the labkit car-trailer course (written by python -m labkit course)
c = get_config()  # noqa: F821 - provided by nbgrader
c.CourseDirectory.course_id = {course_id!r}
# autograding: seconds a single cell may run before it is interrupted (an endless loop is then
# graded as a failed cell instead of hanging the grader), and for the kernel to start
c.Execute.timeout = {timeout}
c.Execute.startup_timeout = 120
c.Execute.interrupt_on_timeout = True
# a large output (an animation of a few MB) can take longer than nbclient's default 4 s to
# arrive on a busy machine; waiting for it is not a failure of the student's cell
c.Execute.iopub_timeout = 60
# the files the notebooks hand on to each other are written by the student's own notebooks while
# autograding; a copy submitted alongside (maybe from someone else) is never used
c.CourseDirectory.ignore = [".ipynb_checkpoints", "*.pyc", "__pycache__", "feedback", {handoff}]
'''


def make_course(root: str | Path, *, timeout: int = 60, force: bool = False) -> Path:
    """Write ``nbgrader_config.py`` and ``source/<ASSIGNMENT>/`` (the notebooks) into ``root``.

    Parameters
    ----------
    root : path
        The course folder (created if missing).
    timeout : int
        Per-cell time limit for autograding [s].
    force : bool
        Replace an existing ``source/<ASSIGNMENT>`` folder.

    Returns
    -------
    Path
        The course folder.
    """
    root = Path(root).resolve()
    source = root / "source" / ASSIGNMENT
    if source.exists() and any(source.iterdir()) and not force:
        raise InstructorError(f"{source} already exists; pass force=True (--force) to replace it")
    if source.exists():
        shutil.rmtree(source)
    source.mkdir(parents=True)
    for nb in source_notebooks():
        shutil.copy2(nb, source / nb.name)
    (root / "nbgrader_config.py").write_text(
        _CONFIG.format(course_id=COURSE_ID, timeout=int(timeout),
                       handoff=", ".join(repr(f) for f in (EQUATIONS_FILE, MODEL_FILE))),
        encoding="utf-8")
    return root


def run_nbgrader(root: str | Path, *args: str, timeout: float | None = None) -> subprocess.CompletedProcess:
    """Run ``nbgrader ARGS`` in the course folder with this Python; raise with its log on failure."""
    cmd = [sys.executable, "-m", "nbgrader", *args]
    # nbgrader calls helper programs (alembic) by name: find them next to this Python, as in an
    # activated virtual environment
    env = {**os.environ, "PATH": os.pathsep.join([str(Path(sys.executable).parent),
                                                  os.environ.get("PATH", "")])}
    proc = subprocess.run(cmd, cwd=root, capture_output=True, text=True, timeout=timeout, env=env)
    if proc.returncode != 0:
        raise InstructorError(f"nbgrader {' '.join(args)} failed (exit {proc.returncode}):\n"
                              f"{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    return proc
