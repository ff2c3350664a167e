"""The one piece of state the checks keep: which fingerprints they judge with and what they remember.

Every check reads two things besides the answer it is given:

* the fingerprint file it judges against (the one shipped in ``labkit/data``, or the instructor's
  set at other parameter points that the grader's verdicts use), and
* the memory of findings made so far, which lets a repeated mistake be pointed at more closely
  the second time (:func:`labkit.checks.findings.level`).

Both live in one :class:`CheckContext`, held in a :class:`contextvars.ContextVar`.  It is changed
only by :func:`checking`, which restores the previous context when its block ends, so a
verdict judged inside an instructor's kernel leaves the notebook's visible checks as they were,
and two judgements running at once in one process (two threads, two asyncio tasks) each see
their own fingerprints and memory.

In a student's kernel nobody enters a context: every check sees :data:`KERNEL`, the shipped
fingerprints and the kernel's own memory.
"""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Literal

__all__ = ["CheckContext", "KERNEL", "checking", "current"]


@dataclasses.dataclass(frozen=True, eq=False)
class CheckContext:
    """What the checks judge with and remember.

    Attributes
    ----------
    fingerprints : Path or None
        The fingerprint file answers are judged against; None is the one shipped in
        ``labkit/data``.
    memory : collections.Counter
        ``(task, finding) -> times made``: the findings memory behind the second level.
    """

    fingerprints: Path | None
    memory: Counter


#: the context of a kernel that entered none: the shipped fingerprints, the kernel's own memory
KERNEL = CheckContext(None, Counter())

_CURRENT: contextvars.ContextVar[CheckContext] = contextvars.ContextVar("labkit_check_context",
                                                                        default=KERNEL)
_KEEP = object()


def current() -> CheckContext:
    """The context the checks run in now."""
    return _CURRENT.get()


@contextlib.contextmanager
def checking(fingerprints: str | Path | None | object = _KEEP,
                  memory: Literal["keep", "fresh", "copy"] = "keep") -> Iterator[CheckContext]:
    """Run the checks inside the block with other fingerprints and/or another findings memory.

    Parameters
    ----------
    fingerprints : path or None, optional
        The fingerprint file to judge against inside the block (None: the shipped one); left out,
        the current one.
    memory : {"keep", "fresh", "copy"}
        ``"keep"`` shares the current memory (findings made inside count afterwards);
        ``"fresh"`` starts from an empty one and ``"copy"`` from a copy of the current one, and
        in both the findings made inside are forgotten when the block ends.

    The previous context is back when the block ends, however it ends.
    """
    now = _CURRENT.get()
    if fingerprints is _KEEP:
        path = now.fingerprints
    elif fingerprints is None or isinstance(fingerprints, str | Path):
        path = None if fingerprints is None else Path(fingerprints)
    else:
        raise TypeError(f"checking(fingerprints=...): expected a path or None, got "
                        f"{type(fingerprints).__name__}")
    if memory == "keep":
        seen = now.memory
    elif memory == "fresh":
        seen = Counter()
    elif memory == "copy":
        seen = Counter(now.memory)
    else:
        raise ValueError(f"checking(memory={memory!r}): expected 'keep', 'fresh' or 'copy'")
    token = _CURRENT.set(CheckContext(path, seen))
    try:
        yield _CURRENT.get()
    finally:
        _CURRENT.reset(token)
