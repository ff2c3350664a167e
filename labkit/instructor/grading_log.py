"""nbgrader's own messages during ``python -m labkit grade``: into the course's log file.

nbgrader 0.9.6 with SQLAlchemy 2 emits ``SAWarning`` warnings (with the source line they come
from) on every autograde, and logs warnings of its own (checksums, the exchange folder); none
of it is about the students' work, and on the terminal it buries the progress lines.  Inside
:func:`nbgrader_to_log`, Python warnings and the ``traitlets``
logger nbgrader's API logs to go to ``COURSE/labkit_grading.log`` (appended, each run headed by
its start time), which the command's summary names.  Each nbgrader step of a run is wrapped on
its own, so an error anywhere leaves Python's warnings and logging as they were.
"""

from __future__ import annotations

import contextlib
import logging
import time
import warnings
from pathlib import Path

__all__ = ["LOG_FILE", "nbgrader_to_log"]

LOG_FILE = "labkit_grading.log"
_HEADED: set[Path] = set()   # logs this process has written its heading to


class _Log(contextlib.AbstractContextManager):
    def __init__(self, root: Path):
        self.path = Path(root) / LOG_FILE
        self.handler = None
        self.catcher = None

    def __enter__(self):
        self.handler = logging.FileHandler(self.path, encoding="utf-8", delay=True)
        self.handler.setFormatter(logging.Formatter("%(asctime)s %(name)s %(levelname)s: %(message)s"))
        self.handler.setLevel(logging.INFO)
        logging.getLogger("traitlets").addHandler(self.handler)
        if self.path not in _HEADED:
            try:
                with open(self.path, "a", encoding="utf-8") as fh:
                    fh.write(f"-- {time.strftime('%Y-%m-%d %H:%M:%S')} python -m labkit grade: "
                             "nbgrader's own messages (about nbgrader and its database, not the "
                             "students' work) --\n")
                _HEADED.add(self.path)
            except OSError:
                pass
        self.catcher = warnings.catch_warnings()
        self.catcher.__enter__()
        warnings.showwarning = self._warning
        return self

    def _warning(self, message, category, filename, lineno, file=None, line=None):
        text = warnings.formatwarning(message, category, filename, lineno, line).rstrip()
        try:
            with open(self.path, "a", encoding="utf-8") as fh:
                fh.write(f"{time.strftime('%Y-%m-%d %H:%M:%S')} warning: {text}\n")
        except OSError:
            pass   # a log that cannot be written never stops grading

    def __exit__(self, *exc):
        if self.catcher is not None:
            self.catcher.__exit__(*exc)
            self.catcher = None
        if self.handler is not None:
            logging.getLogger("traitlets").removeHandler(self.handler)
            self.handler.close()
            self.handler = None
        return False


def nbgrader_to_log(root: Path) -> _Log:
    """A context in which nbgrader's warnings and log lines go to ``root / LOG_FILE``."""
    return _Log(root)
