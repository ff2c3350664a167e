"""The grader's records as named constants: how a notebook's run ended, what an event is, which cell.

This module imports nothing of labkit's and nothing outside the standard library, so every part
of the grader (the driver in the grading process, the worker, the report, the verdicts) and the
tests can share its names without an import cycle.

The constants are :class:`enum.StrEnum` members: each *is* its string, so a record written to
JSON, a report, or compared with a literal (``status == "timeout"``) reads the same as before
the names existed.  Reading a string into one (``RunStatus("timeout")``) refuses one it does not
know, naming it.
"""

from __future__ import annotations

import dataclasses
import enum

__all__ = ["RunStatus", "STOPPED", "EventKind", "GUARD_KINDS", "ReportKind", "GradeId", "Event",
           "run_status", "event_kind"]


class RunStatus(enum.StrEnum):
    """How one notebook's run in the sandbox ended (``driver.NotebookRun.status``)."""

    #: every cell ran (some may have been stopped by the cell limit, and the notebook went on)
    COMPLETED = "completed"
    #: a cell ran past the cell limit and the kernel did not stop when interrupted
    TIMEOUT = "timeout"
    #: the kernel ended by itself
    KERNEL_DIED = "kernel died"
    #: the notebook's time limit was used up
    NOTEBOOK_LIMIT = "notebook limit"
    #: the submission's time limit was used up (before or while this notebook ran)
    SUBMISSION_LIMIT = "submission limit"
    #: the driver stopped the sandbox: the notebook wrote more than the disk limit
    DISK_LIMIT = "disk limit"
    #: the watcher stopped the sandbox: its processes held more memory than the limit
    MEMORY_LIMIT = "memory limit"
    #: the watcher stopped the sandbox: it held more processes than the limit
    PROCESS_LIMIT = "process limit"
    #: the sandboxed kernel could not be started
    KERNEL_DID_NOT_START = "kernel did not start"


#: a notebook's status when the driver stopped its sandbox (the student's own doing)
STOPPED = (RunStatus.DISK_LIMIT, RunStatus.MEMORY_LIMIT, RunStatus.PROCESS_LIMIT)


class EventKind(enum.StrEnum):
    """What one integrity event of a run is (``driver.Event.kind``)."""

    # reported by the guard inside the sandboxed kernel
    READ_OUTSIDE = "read outside"
    WRITE_OUTSIDE = "write outside"
    NETWORK = "network"
    PROCESS = "process"
    # noticed by the driver, the watcher and the worker, outside the kernel
    MONITOR = "monitor"            # the guard's channel said something unreadable or too long
    LEFT_BEHIND = "left behind"    # a process still there when the kernel was ended
    OUTPUT = "output"              # a cell's output was cut at the cap
    HAND_IN = "hand-in"            # a hand-in from another cell, a repeated one, or a note on one
    VARIANT = "variant"            # a hand-in declared another variant than the student's
    MEMORY_LIMIT = "memory limit"  # the watcher stopped the sandbox
    PROCESS_LIMIT = "process limit"


#: the event kinds the guard inside the kernel may report (anything else it sends is MONITOR)
GUARD_KINDS = frozenset({EventKind.READ_OUTSIDE, EventKind.WRITE_OUTSIDE, EventKind.NETWORK,
                         EventKind.PROCESS})


class ReportKind(enum.StrEnum):
    """Integrity kinds the class report adds itself (``grade_report.Integrity.kind`` is one of
    these, an :class:`EventKind`, or the kind of a folder the import refused)."""

    LOCKED_CELL = "locked cell"
    METADATA = "metadata"
    COPIED_CELL = "copied cell"
    POSSIBLE_COPY = "possible copy"


class GradeId(enum.StrEnum):
    """The check cells' grade ids: the names the notebooks hand in under, ``hand_in("task1-check",
    ...)``, and the keys of ``verdicts.JUDGES``."""

    TASK1 = "task1-check"
    TASK2 = "task2-check"
    TASK3A = "task3a-check"
    TASK3B = "task3b-check"
    TASK3C = "task3c-check"
    TASK4 = "task4-check"
    TASK5A = "task5a-check"
    TASK5B = "task5b-check"
    TASK6A = "task6a-estimate-check"
    TASK6B = "task6b-check"
    TASK6C = "task6c-check"
    TASK7_TRAILER = "task7-trailer-check"
    TASK7_TORQUE = "task7-torque-check"


def _named(enum_type: type[enum.StrEnum], value: object, what: str) -> enum.StrEnum:
    try:
        return enum_type(value)
    except ValueError:
        known = ", ".join(repr(str(m)) for m in enum_type)
        raise ValueError(f"{what} {value!r} is not one the grader knows (one of {known}); "
                         f"add it to labkit/instructor/records.py {enum_type.__name__} "
                         "if it is new") from None


def run_status(value: object) -> RunStatus:
    """``value`` as a :class:`RunStatus`; ValueError naming it if it is none."""
    return _named(RunStatus, value, "the notebook run status")


def event_kind(value: object) -> EventKind:
    """``value`` as an :class:`EventKind`; ValueError naming it if it is none."""
    return _named(EventKind, value, "the integrity event kind")


@dataclasses.dataclass(frozen=True)
class Event:
    """Something the sandbox refused or the driver noticed: ``kind`` and where it happened.

    ``kind`` is an :class:`EventKind` (a string given is turned into
    one; ValueError names one the grader does not know).
    """

    notebook: str
    cell: str
    kind: EventKind
    detail: str

    def __post_init__(self):
        object.__setattr__(self, "kind", event_kind(self.kind))
