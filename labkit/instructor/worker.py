"""One submission's work, in a worker process: run it in the sandbox, then judge its hand-ins.

The worker is trusted code: the student's code runs only inside the sandbox's kernel
(:mod:`labkit.instructor.driver`); the verdicts (:mod:`labkit.instructor.verdicts`) are computed
here, from the hand-ins as data (a check cell that handed in more than once scores 0,
:data:`REPEATED`), each within :data:`JUDGE_SECONDS`, at the parameters of the
submission's own student (its variant in a course with variants, else Table 1; never what the
notebook declares, :mod:`labkit.instructor.course_variants`).  :func:`run_job` returns a
:class:`Job`, which the grading process records in the gradebook.
"""

from __future__ import annotations

import dataclasses
import signal
import time
from pathlib import Path

from .sandbox import Limits

__all__ = ["Job", "run_job", "JUDGE_SECONDS", "REPEATED"]

JUDGE_SECONDS = 60   # s one verdict may take before the answer is refused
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
    from .gradebook import is_check_cell
    from .verdicts import Verdict, context_notes, judge

    before = [resource.getrusage(r) for r in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
    start = time.monotonic()
    chosen = variants.for_student(student, seed) if seed else variants.variant(0)
    env = {variants.STUDENT_VARIABLE: student, variants.SEED_VARIABLE: seed} if seed else None
    nbs = [(name, nbformat.reads(text, as_version=4)) for name, text in notebooks]
    result = run_submission(nbs, Path(package), limits, sandboxed=sandboxed, hide=[Path(h) for h in hide],
                            env=env)
    verdicts = {}
    for name, nb in nbs:
        ran = result.notebooks[name]
        for cell in nb.cells:
            if not is_check_cell(cell):
                continue
            gid = cell.metadata["nbgrader"]["grade_id"]
            if gid in ran.repeated:  # honest code hands in once; which one was it is unknowable
                verdicts[gid] = Verdict(gid, False, REPEATED)
                continue
            payload = ran.hand_ins.get(gid)
            try:
                with _time_limit(JUDGE_SECONDS):
                    if payload is None:
                        verdicts[gid] = judge(gid, None, chosen)
                    else:
                        _, answers = decode_payload(payload)
                        verdicts[gid] = judge(gid, answers, chosen)
            except ValueError as exc:
                verdicts[gid] = Verdict(gid, False, f"the hand-in could not be read ({exc})")
            except _JudgeTimeout:
                verdicts[gid] = Verdict(gid, False, f"the answer could not be judged within "
                                                    f"{JUDGE_SECONDS} s (an expression far too large?)")
    for name, ran in result.notebooks.items():  # what a hand-in declares beside its answers
        for gid, payload in ran.hand_ins.items():
            try:
                _, answers = decode_payload(payload)
            except ValueError:
                continue   # judged (and worded) above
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


class _JudgeTimeout(Exception):
    pass


class _time_limit:
    """Raise :class:`_JudgeTimeout` in the main thread after ``seconds`` (no-op elsewhere)."""

    def __init__(self, seconds: float):
        self.seconds = seconds
        self.armed = False

    def __enter__(self):
        import threading

        if threading.current_thread() is threading.main_thread() and hasattr(signal, "setitimer"):
            self.previous = signal.signal(signal.SIGALRM, self._fire)
            signal.setitimer(signal.ITIMER_REAL, self.seconds)
            self.armed = True
        return self

    def _fire(self, signum, frame):
        raise _JudgeTimeout()

    def __exit__(self, *exc):
        if self.armed:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, self.previous)
        return False
