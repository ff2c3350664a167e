"""Errors that are the course's fault, not the student's: :class:`LabSetupError`.

When a notebook stops because labkit itself is not set up right (no ``params.yaml`` to be found,
a data file the package needs is missing, a dependency labkit imports is not installed), the
student's answer is not to blame, and a grade computed from that run means nothing.  labkit then
raises :class:`LabSetupError` (or a subclass), whose message always starts with
:data:`MARKER`, so that a grading tool can find such runs in autograded notebooks: by
``isinstance`` in Python, or by the marker text in an error output's ``evalue``.
"""

from __future__ import annotations

from importlib import resources

__all__ = ["LabSetupError", "MARKER", "require_data_file"]

#: every LabSetupError message starts with this text
MARKER = "labkit setup problem (not the student's answer): "


class LabSetupError(RuntimeError):
    """labkit cannot work because of how it is installed or set up (not because of an answer).

    The message starts with :data:`MARKER`, followed by what is missing and how to fix it.
    """

    def __init__(self, message: str) -> None:
        text = str(message)
        super().__init__(text if text.startswith(MARKER) else MARKER + text)

    def _render_traceback_(self) -> list[str]:  # IPython: the message, not a traceback
        return [f"\x1b[0;31m{type(self).__name__}\x1b[0m: {self}"]


def require_data_file(name: str):
    """The file ``labkit/data/<name>`` shipped with the package (a ``Traversable``).

    Raises
    ------
    LabSetupError
        If the installed package does not carry it (a broken or incomplete installation).
    """
    path = resources.files("labkit") / "data" / name
    if not path.is_file():
        raise LabSetupError(
            f"the data file labkit/data/{name} is missing from the installed labkit package "
            f"({resources.files('labkit')}); reinstall labkit from the course's files")
    return path
