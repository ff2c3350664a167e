"""The one rule for what a check may say: a finding names a *place* and a *kind*, never the fix.

Every check in labkit (Tasks 1–7) reports a failed answer through :class:`Finding` objects:

* ``place`` — which equation, quantity or matrix (``"equation 2 (yaw moment balance)"``,
  ``"α_t"``, ``"B"``);
* ``term`` — optionally, which term or part of it (``"the term in Γ"``, ``"the hitch force's
  moment"``);
* ``kind`` — what kind of slip, one of :data:`KINDS` (``"sign"``, ``"lever arm"``, ``"frame"``,
  ``"units"``, ``"factor"``, ``"missing"``, ``"extra"``, ``"shape"``, ...);
* ``why`` — optionally, where in the physics to look (the definition or effect to re-derive);
* ``hint`` — optionally, a more specific pointer shown only when the *identical* mistake comes
  back (the second level).

A failed result's headline (its message) says what kind of problem it is: a single finding is the
headline itself, several are summed up by their kinds (:func:`summary`).  When a finding has more
to say on the second level, the first-level result says so in a last line (:data:`AGAIN`), so a
student knows that checking the same answer again points closer.

The rule, enforced by how :meth:`Finding.text` is built and tested for every task in
``tests/test_checks_findings.py``:

1. No message contains the corrected term, value, sign or factor (no ``vx*dGamma``, no "should
   be positive", no "the factor 2").
2. A slip that one mechanical edit would repair — a wrong sign or a constant factor
   (:data:`MECHANICAL`) — is located at first only down to the equation or quantity; the term
   is named only when the same mistake is checked again (level 2).  "The term in Γ̇ has the
   wrong sign" would be the fix itself.
3. Other kinds (a lever arm, a frame term, units) may name the term at once: what the term
   should be still has to be derived.
4. No message names a term the student did not write: a missing term is described by where in
   the physics it comes from (``why``), never by the variable it holds, and an answer that holds
   none of the terms gets no list of them.

The second level is a convenience of the visible check only: :func:`level` remembers findings in
the memory of the current check context (:mod:`labkit.checks.context`; in a notebook, the running
kernel's), but whether a check *passes* never depends on it, and the grader's verdicts
(:mod:`labkit.instructor.verdicts`) start each judgement from an empty memory.

Using it in a check::

    from .findings import Finding, failed, passed

    if wrong_sign:
        return failed(TASK, [Finding("α_t", "sign", term="the term in Γ")])
    return passed(TASK, "all three slip angles are right")
"""

from __future__ import annotations

import contextlib
import dataclasses
import difflib
from collections.abc import Iterable, Iterator, Sequence

from .context import checking, current
from .result import CheckResult

__all__ = ["KINDS", "MECHANICAL", "AGAIN", "Finding", "failed", "passed", "level", "forget",
           "unseen", "summary", "unknown_name"]

#: the kinds of slip a check may name, and how a message spells each
KINDS: dict[str, str] = {
    "sign": "a sign slip",
    "factor": "off by a constant factor",
    "convention": "a slip in the sign convention",
    "lever arm": "a lever-arm slip",
    "frame": "a slip in the change of frame",
    "units": "a units slip",
    "missing": "a missing term",
    "missing factor": "a missing factor",
    "extra": "a term that does not belong here",
    "misfit": "terms that do not fit with the others",
    "order": "the factors in the wrong order",
    "inverse": "a matrix applied the wrong way round",
    "vanishing factor": "a factor that can be zero",
    "not own": "not computed from your own model",
    "copied": "typed in or copied, not computed from your own model",
    "entry order": "the entries in the wrong order",
    "setting": "another value than the task sets",
    "shape": "the wrong shape",
    "type": "the wrong kind of answer",
    "name": "a name that is not in the notation table",
    "value": "not what the plot shows",
    "unstable": "not stable over the whole speed range",
    "wrong": "not what its definition gives",
    "no answer": "no answer yet",
}
#: kinds that one mechanical edit of one term would repair (flip it, scale it, delete it): the
#: term is named only on a repeat
MECHANICAL = frozenset({"sign", "factor", "convention", "extra"})
#: the last line of a first-level result whose findings say more on the second level
AGAIN = "run this check again on the same answer and it points closer to the slip"


@dataclasses.dataclass(frozen=True)
class Finding:
    """One thing wrong with an answer: where, and what kind of slip (never the fix).

    Parameters
    ----------
    place : str
        The equation, quantity or matrix, as the notebook names it.
    kind : str
        A key of :data:`KINDS`.
    term : str, optional
        The term or part of ``place`` (for :data:`MECHANICAL` kinds shown only on a repeat).
    why : str, optional
        Where in the physics to look; must not locate a mechanical slip to its term.
    hint : str, optional
        Shown only when the identical finding is made again (second level).
    """

    place: str
    kind: str
    term: str = ""
    why: str = ""
    hint: str = ""

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"unknown kind of finding {self.kind!r}; one of {sorted(KINDS)}")

    def text(self, level: int = 1) -> str:
        """The finding as one line; ``level=2`` adds the term of a mechanical slip and the hint."""
        show_term = self.term and (level >= 2 or self.kind not in MECHANICAL)
        line = f"{self.place}: {KINDS[self.kind]}" + (f" \N{EM DASH} {self.term}" if show_term else "")
        extra = [self.why] if self.why else []
        if level >= 2 and self.hint:
            extra.append(self.hint)
        return line + (f" ({'; '.join(extra)})" if extra else "")

    @property
    def closer(self) -> bool:
        """True when the second level says more than the first (a hidden term or a hint)."""
        return bool(self.hint) or bool(self.term and self.kind in MECHANICAL)


def level(task: str, finding: Finding) -> int:
    """1 the first time ``finding`` is made for ``task`` in the current memory, 2 afterwards."""
    key = (task, finding)
    seen = current().memory
    seen[key] += 1
    return 1 if seen[key] == 1 else 2


def forget() -> None:
    """Forget every finding made so far in the current memory (messages start again at level 1)."""
    current().memory.clear()


@contextlib.contextmanager
def unseen() -> Iterator[None]:
    """Checks run inside this block leave the levels as they were (a verdict asked internally,
    such as the Task 4 verdict behind a wrong-model note, is not a student's second try)."""
    with checking(memory="copy"):
        yield


def failed(task: str, findings: Sequence[Finding], message: str | None = None,
           details: Iterable[str] = ()) -> CheckResult:
    """A failed :class:`CheckResult` built from findings.

    With one finding and no ``message``, the finding is the message; otherwise ``message`` (or
    "not right yet" and the :func:`summary` of the kinds) heads the findings, one per detail
    line.  A caller's ``message`` should name the kinds itself (with :func:`summary`).
    ``details`` are further plain lines (for instance the verdict of a check this one relies on).
    If a finding says more on a second try, the line :data:`AGAIN` follows the findings.
    """
    levels = [level(task, f) for f in findings]
    lines = [f.text(n) for f, n in zip(findings, levels, strict=True)]
    again = (AGAIN,) if any(n == 1 and f.closer for f, n in zip(findings, levels, strict=True)) else ()
    if message is None and len(lines) == 1:
        return CheckResult(task, False, lines[0], (*again, *details))
    head = message or f"not right yet: {summary(findings)}"
    return CheckResult(task, False, head, (*lines, *again, *details))


def summary(findings: Sequence[Finding]) -> str:
    """The kinds of slip among ``findings``, each once: ``"a sign slip and a missing term"``."""
    kinds = list(dict.fromkeys(KINDS[f.kind] for f in findings))
    return kinds[0] if len(kinds) == 1 else ", ".join(kinds[:-1]) + " and " + kinds[-1]


def passed(task: str, message: str, details: Iterable[str] = ()) -> CheckResult:
    """A passed :class:`CheckResult`."""
    return CheckResult(task, True, message, tuple(details))


def unknown_name(name: str, known: Iterable[str]) -> str:
    """The message for a name that is not in the notation table: ``unknown name `X`; ...``."""
    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.5)
    suggestion = f"; did you mean `{close[0]}`?" if close else " (see the notation table)"
    return f"unknown name `{name}`{suggestion}"
