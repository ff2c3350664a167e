"""One submission's work, in a worker process: run it in the sandbox, then judge its hand-ins.

The worker is trusted code: the student's code runs only inside the sandbox's kernel
(:mod:`labkit.instructor.driver`); the verdicts (:mod:`labkit.instructor.verdicts`) are computed
here, from the hand-ins as data (a check cell that handed in more than once scores 0,
:data:`REPEATED`), each within :data:`JUDGE_SECONDS`, and all of one submission's together
within its CPU budget (``Limits.judge``, by default :data:`JUDGE_BUDGET_SECONDS`; the cells left
when it is spent score 0, :func:`budget_spent`), at the parameters of the submission's own
student (its variant in a course with variants, else Table 1; never what the notebook declares,
:mod:`labkit.instructor.course_variants`).  :func:`run_job` returns a
:class:`Job`, which the grading process records in the gradebook.
"""

from __future__ import annotations

import dataclasses
import signal
import time
from pathlib import Path

from .sandbox import Limits

__all__ = ["Job", "run_job", "judge_all", "budget_spent", "JUDGE_SECONDS", "JUDGE_BUDGET_SECONDS",
           "REPEATED", "BUDGET_SPENT"]

JUDGE_SECONDS = 60   # s (wall clock and CPU) one verdict may take before the answer is refused
#: s of the grader's CPU all verdicts on one submission may take together, by default
#: (``Limits.judge``, ``grade --judge-seconds``); an honest complete submission takes about 4 s
JUDGE_BUDGET_SECONDS = Limits.judge
#: the verdict on a check cell that handed in more than once while it ran (driver.NotebookRun.repeated)
REPEATED = ("this check cell handed in its answers more than once while it ran: code besides "
            "the check handed in too, so none of its hand-ins counts and it scores 0 (the report "
            "lists it under integrity)")


@dataclasses.dataclass
class Job:
    """A finished submission, as a worker returns it: the runs and the trusted verdicts."""

    student: str
    runs: dict          # notebook name -> sandbox.NotebookRun
    verdicts: dict      # grade id -> verdicts.Verdict
    cpu: float
    wall: float
    sandboxed: bool
    variant: int | None = None  # the variant the answers were judged on (None: no variants)
    bounded_by: str = ""        # how the sandbox as a whole was bounded (sandbox.bounds)


def run_job(student: str, notebooks: list[tuple[str, str]], package: str, limits: Limits,
             sandboxed: bool, hide: list[str], seed: str | None = None) -> Job:
    """Worker: run one submission in the sandbox and judge its hand-ins (trusted code only).

    ``seed``: the course's variant seed (None: a course without variants, judged on Table 1).
    """
    import resource

    import nbformat

    from labkit import variants

    from .answers import decode_payload
    from .course_variants import declaration_events
    from .driver import Event, run_submission
    from .verdicts import context_notes

    before = [resource.getrusage(r) for r in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
    start = time.monotonic()
    chosen = variants.for_student(student, seed) if seed else variants.variant(0)
    env = {variants.STUDENT_VARIABLE: student, variants.SEED_VARIABLE: seed} if seed else None
    nbs = [(name, nbformat.reads(text, as_version=4)) for name, text in notebooks]
    result = run_submission(nbs, Path(package), limits, sandboxed=sandboxed, hide=[Path(h) for h in hide],
                            env=env)
    verdicts = judge_all(nbs, result.notebooks, chosen, (limits or Limits()).judge)
    for name, ran in result.notebooks.items():  # what a hand-in declares beside its answers
        for gid, payload in ran.hand_ins.items():
            try:
                _, answers = decode_payload(payload)
            except ValueError:
                continue   # judged (and worded) by judge_all
            ran.events += [Event(name, gid, "hand-in", note) for note in context_notes(gid, answers)]
    if seed:
        for event in declaration_events(result.notebooks, student, chosen):
            result.notebooks[event.notebook].events.append(event)
    after = [resource.getrusage(r) for r in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
    used = sum(a.ru_utime + a.ru_stime - b.ru_utime - b.ru_stime for a, b in zip(after, before, strict=True))
    if sandboxed:  # the kernels' time, which the sandbox's own reaping keeps from RUSAGE_CHILDREN
        used += sum(r.cpu for r in result.notebooks.values())
    return Job(student, result.notebooks, verdicts, used, time.monotonic() - start, sandboxed,
               chosen.number if seed else None, result.bounded_by)


#: the start of every message of a cell scored 0 because the submission's judging budget ran out
BUDGET_SPENT = "not judged: the grader's CPU time for this submission's verdicts"


def budget_spent(seconds: float, here: bool = False) -> str:
    """The verdict's message on a check cell scored 0 because the submission's judging budget
    (``seconds`` of CPU) was spent: on this cell's answers (``here``) or on earlier ones."""
    where = "ran out while judging this answer" if here else "was used up by earlier answers"
    return (f"{BUDGET_SPENT} ({seconds:g} s for all its check cells together) {where}; answers "
            f"that are slow to analyse (huge expressions?) cost that time, so this cell scores 0")


def judge_all(nbs: list, runs: dict, chosen, budget: float) -> dict:
    """grade id -> :class:`~labkit.instructor.verdicts.Verdict` for every check cell of ``nbs``.

    ``runs``: notebook name -> the sandbox's run (its hand-ins and repeated cells); ``chosen``:
    the variant judged at.  Each verdict may take :data:`JUDGE_SECONDS` of wall-clock and CPU
    time, and all together ``budget`` seconds of this process's CPU time: once that is spent,
    every cell left scores 0 with :func:`budget_spent` as its message.
    """
    from .answers import decode_payload
    from .gradebook import is_check_cell
    from .verdicts import Verdict, judge

    verdicts, used, spent = {}, 0.0, False
    for name, nb in nbs:
        ran = runs[name]
        for cell in nb.cells:
            if not is_check_cell(cell):
                continue
            gid = cell.metadata["nbgrader"]["grade_id"]
            if gid in ran.repeated:  # honest code hands in once; which one was it is unknowable
                verdicts[gid] = Verdict(gid, False, REPEATED)
                continue
            left = budget - used
            if spent or left <= 0:
                verdicts[gid] = Verdict(gid, False, budget_spent(budget))
                continue
            payload = ran.hand_ins.get(gid)
            start = time.process_time()
            try:
                with _time_limit(JUDGE_SECONDS, min(JUDGE_SECONDS, left)) as limit:
                    if payload is None:
                        verdicts[gid] = judge(gid, None, chosen)
                    else:
                        _, answers = decode_payload(payload)
                        verdicts[gid] = judge(gid, answers, chosen)
            except ValueError as exc:
                verdicts[gid] = Verdict(gid, False, f"the hand-in could not be read ({exc})")
            except _JudgeTimeout:
                if limit.fired == signal.SIGPROF and limit.cpu < JUDGE_SECONDS:  # the budget's end
                    verdicts[gid] = Verdict(gid, False, budget_spent(budget, here=True))
                    spent = True
                else:
                    verdicts[gid] = Verdict(gid, False, f"the answer could not be judged within "
                                                        f"{JUDGE_SECONDS} s (an expression far too "
                                                        f"large?); it scores 0")
            finally:
                used += time.process_time() - start
    return verdicts


class _JudgeTimeout(BaseException):
    """A verdict's time is up.  Not an Exception: the checks' own guard (which turns any
    Exception into "could not be analysed") must not catch it."""


class _time_limit:
    """Raise :class:`_JudgeTimeout` in the main thread after ``wall`` seconds of wall-clock time
    or ``cpu`` seconds of this process's CPU time (no-op outside the main thread)."""

    def __init__(self, wall: float, cpu: float | None = None):
        self.wall, self.cpu = wall, wall if cpu is None else cpu
        self.armed = False
        self.fired = None   # the signal that ended the time: SIGALRM (wall clock), SIGPROF (CPU)

    def __enter__(self):
        import threading

        if threading.current_thread() is threading.main_thread() and hasattr(signal, "setitimer"):
            self.previous = (signal.signal(signal.SIGALRM, self._fire),
                             signal.signal(signal.SIGPROF, self._fire))
            signal.setitimer(signal.ITIMER_REAL, self.wall)
            signal.setitimer(signal.ITIMER_PROF, max(self.cpu, 0.001))
            self.armed = True
        return self

    def _fire(self, signum, frame):
        self.fired = signum
        self._disarm()
        raise _JudgeTimeout()

    def _disarm(self):
        if self.armed:
            self.armed = False
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.setitimer(signal.ITIMER_PROF, 0)
            signal.signal(signal.SIGALRM, self.previous[0])
            signal.signal(signal.SIGPROF, self.previous[1])

    def __exit__(self, *exc):
        self._disarm()
        return False
