"""What ``python -m labkit grade`` shows while it works: a progress bar and a line per student.

On a terminal, a `tqdm <https://tqdm.github.io>`_ bar over the submissions to grade (finished,
total, elapsed and the time left at the average pace so far, and which students are running)
stays on the last line; above it, one line per finished student.  Anywhere else (a log file, CI,
a pipe) there is no bar, but the same line per finished student, with the count and the time
left, so a long ``--jobs N`` run is never silent.

The time left is the average wall time per finished submission of this run times the
submissions still to grade: with ``--jobs N`` the students finish N at a time, which the
average already holds.
"""

from __future__ import annotations

import time
from typing import TextIO

__all__ = ["Progress", "duration_text"]


def duration_text(seconds: float) -> str:
    """``45 s``, ``12 min``, ``1 h 05 min``: a rough time for people."""
    seconds = max(0.0, float(seconds))
    if seconds < 90:
        return f"{seconds:.0f} s"
    minutes = round(seconds / 60)
    if minutes < 60:
        return f"{minutes} min"
    return f"{minutes // 60} h {minutes % 60:02d} min"


class Progress:
    """Progress over the submissions of one grading run.

    Parameters
    ----------
    stream : text stream or None
        Where it goes (None: nothing is shown).
    total : int
        Submissions in the course.
    unchanged : int
        Of them, those not graded again (counted done from the start).
    jobs : int
        Submissions graded at once (shown in the first line).
    clock : callable
        Seconds now (for tests).
    """

    def __init__(self, stream: TextIO | None, total: int, unchanged: int = 0, jobs: int = 1,
                 clock=time.monotonic):
        self.stream, self.total, self.jobs, self.clock = stream, total, jobs, clock
        self.todo = total - unchanged
        self.finished = 0          # of ``todo``, in this run
        self.running: list[str] = []
        self.start = clock()
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())
        self.bar = None
        if stream is not None and unchanged:
            self._line(f"{unchanged} of {total} submission(s) unchanged since the last run "
                       "(not graded again)")
        if stream is not None and self.todo:
            self._line(f"grading {self.todo} submission(s), {min(jobs, self.todo)} at once")
        if self.tty and self.todo:
            from tqdm import tqdm

            # smoothing=0: the time left from the average pace of the run (submissions differ a lot)
            self.bar = tqdm(total=self.todo, file=stream, unit="submission", desc="grading",
                            smoothing=0, dynamic_ncols=True, leave=True, mininterval=0.5,
                            bar_format="{desc} {bar} {n_fmt}/{total_fmt} [{elapsed} elapsed, "
                                       "{remaining} left]{postfix}")

    def started(self, student: str) -> None:
        """``student`` is being run (shown on the bar; no line of its own)."""
        self.running.append(student)
        self._postfix()

    def done(self, student: str, what: str) -> str:
        """``student`` is finished (graded, or not recorded: ``what`` says); its line is returned."""
        if student in self.running:
            self.running.remove(student)
        self.finished += 1
        elapsed = self.clock() - self.start
        left = self.todo - self.finished
        eta = (f", about {duration_text(elapsed / self.finished * left)} left" if left else
               f", all done in {duration_text(elapsed)}")
        line = f"[{self.finished}/{self.todo}] {student}: {what}{eta}"
        if self.bar is not None:
            self.bar.update(1)
            self._postfix()
        self._line(line)
        return line

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def _postfix(self) -> None:
        if self.bar is None:
            return
        shown = ", ".join(self.running[:3]) + (f" +{len(self.running) - 3}" if len(self.running) > 3 else "")
        self.bar.set_postfix_str(f"running: {shown}" if shown else "", refresh=True)

    def _line(self, text: str) -> None:
        if self.stream is None:
            return
        if self.bar is not None:
            self.bar.write(text, file=self.stream)
        else:
            self.stream.write(text + "\n")
            self.stream.flush()
