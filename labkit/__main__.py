"""Command line: ``python -m labkit release DIR``, ``execute``, ``explore``, ``course DIR``,
``grade COURSE``, ``variants`` (instructor only)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

_EPILOG = """\
commands:
  release DIR [--force] [--variants SEED]
                          write the student release into DIR (with SEED: every student their
                          own parameter variant)
  execute [NOTEBOOK ...]  run the source notebooks in order from fresh kernels, storing outputs
  explore [--fresh] [-- JUPYTER-LAB-ARGS]
                          copy the notebooks into explore/ (git-ignored) and start JupyterLab there
  course DIR [--variants SEED]
                          set up an nbgrader course folder, graded with `python -m labkit grade`
                          (never `nbgrader autograde` on students' work: it runs their code with
                          your rights)
  grade COURSE [--submissions DIR|ZIP] [--jobs N | --scheduler ADDRESS] [--regrade]
        [--no-sandbox] [--max-notebook-mb MB] [--roster CSV] [--duedate ISO-TIME|none]
        [--pass-mark POINTS]
                          grade new or changed submissions, each in a sandbox; feedback,
                          grades.csv, class report with a summary of the totals (exit 1 when a
                          student could not be recorded: that student is graded by the next
                          run); with a roster (Canvas or Moodle class list) also
                          grades_canvas.csv and grades_moodle.csv; with a due date, late
                          submissions marked; nbgrader's warnings in COURSE/labkit_grading.log
                          with --scheduler, each submission runs on a Dask cluster's workers
                          (each checked for a working sandbox first); everything is still
                          written here
  variants (--seed SEED | --course COURSE) [ID ...] [--ids FILE] [-o CSV]
                          each student's variant with its expected answers, as CSV
"""


def _seconds(text: str) -> int:
    """argparse type of a per-cell time limit: a positive whole number of seconds."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number of seconds") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(
            f"must be positive, got {value} (0 or less would mean 'no limit' to the notebook "
            "runner, so an endless loop would hang)")
    return value


def _jobs(text: str) -> int:
    """argparse type of ``--jobs``: a whole number from 1 to 256."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if not 1 <= value <= 256:
        raise argparse.ArgumentTypeError(f"must be from 1 to 256, got {value}")
    return value


def _megabytes(text: str) -> float:
    """argparse type of ``--max-notebook-mb``: a number of MB above 0, at most 2048."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of MB") from None
    if not 0 < value <= 2048:
        raise argparse.ArgumentTypeError(f"must be above 0 and at most 2048 MB, got {text}")
    return value


def _judge_seconds(text: str) -> float:
    """argparse type of ``--judge-seconds``: a number of seconds from 1 to 86400."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of seconds") from None
    if not 1 <= value <= 86400:
        raise argparse.ArgumentTypeError(f"must be from 1 to 86400 seconds, got {text}")
    return value


def _points(text: str) -> float:
    """argparse type of ``--pass-mark``: a number of points, 0 or more."""
    import math

    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of points") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"must be a number of points, 0 or more, got {text}")
    return value


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit status."""
    # look next to this file, not on sys.path: another labkit installed elsewhere must not lend
    # its instructor tools to a student release
    if not (Path(__file__).resolve().parent / "instructor" / "__init__.py").is_file():
        print("labkit: the instructor commands (release, execute, course) are not part of the "
              "student release", file=sys.stderr)
        return 2
    parser = argparse.ArgumentParser(prog="python -m labkit", epilog=_EPILOG,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    gr = sub.add_parser("grade", help="grade the submissions of a course folder and write a class report")
    gr.add_argument("course")
    gr.add_argument("--submissions", metavar="DIR",
                    help="one folder per student (DIR/<student>/*.ipynb), or a zip of it; copied "
                         "into COURSE/submitted")
    gr.add_argument("--regrade", action="store_true", help="grade every student again")
    gr.add_argument("--jobs", type=_jobs, default=None,
                    help="submissions run at once (default: the number of cores)")
    gr.add_argument("--scheduler", metavar="ADDRESS",
                    help="run each submission's sandbox and judging on the workers of this Dask "
                         "scheduler (tcp://HOST:8786, or a scheduler file), e.g. a dask-jobqueue "
                         "SLURMCluster's scheduler_address; the gradebook, state and reports are "
                         "still written here, every worker's sandbox is checked first (needs the "
                         "instructor extra's dask and distributed); not with --jobs above 1")
    gr.add_argument("--no-sandbox", action="store_true",
                    help="run the submissions without the bubblewrap sandbox: for trusted code only "
                         "(the report says so)")
    gr.add_argument("--max-notebook-mb", type=_megabytes, default=None, metavar="MB",
                    help="the largest notebook graded, in MB (default 20; kept for later runs); a "
                         "larger one is not read and earns 0, listed in the report")
    gr.add_argument("--roster", metavar="CSV",
                    help="the class list as Canvas (gradebook export) or Moodle (grade export, "
                         "participants) write it: maps folders to LMS ids, names and emails, lists "
                         "who is missing or not on it, writes grades_canvas.csv and grades_moodle.csv "
                         "(kept for later runs); an optional Extension column gives extensions")
    gr.add_argument("--duedate", metavar="ISO-TIME",
                    help="the due date with its zone, e.g. 2026-12-01T23:59:00+01:00 ('none' removes "
                         "it; kept for later runs): nbgrader's due date, so its late penalty "
                         "(LateSubmissionPlugin) applies; the time of a submission is its timestamp.txt")
    gr.add_argument("--judge-seconds", type=_judge_seconds, default=None, metavar="S",
                    help="CPU seconds the grader's verdicts on one submission may take together "
                         "(default 120; kept for later runs); the check cells left when they are "
                         "spent score 0, each saying so")
    gr.add_argument("--pass-mark", type=_points, default=None, metavar="POINTS",
                    help="totals at or above this count as passed in the class summary (default: "
                         "half the points; kept for later runs)")
    rel = sub.add_parser("release", help="write the student release into DIR")
    rel.add_argument("dir")
    rel.add_argument("--force", action="store_true", help="replace a previous release in DIR")
    rel.add_argument("--variants", metavar="SEED",
                     help="give every student their own parameter variant, chosen from SEED and "
                          "their student id (use the same SEED for `course --variants`)")
    ex = sub.add_parser("execute", help="execute the source notebooks in order, in place")
    ex.add_argument("notebooks", nargs="*", help="notebooks to run (default: all, in order)")
    ex.add_argument("--timeout", type=_seconds, default=120, help="seconds per cell (default 120)")
    xp = sub.add_parser("explore", help="JupyterLab on copies of the notebooks in explore/ "
                                        "(the committed sources stay untouched)")
    xp.add_argument("--dir", help="folder of the copies (default: explore/ in the project)")
    xp.add_argument("--fresh", action="store_true",
                    help="start again from the sources; earlier copies move to explore/previous-*/")
    xp.add_argument("--no-lab", action="store_true", help="only make the copies")
    xp.add_argument("lab_args", nargs="*", metavar="JUPYTER-LAB-ARGS",
                    help="after --: passed on to jupyter lab (--allow-root is added as root)")
    co = sub.add_parser("course", help="set up an nbgrader course folder in DIR (graded with `grade`)")
    co.add_argument("dir")
    co.add_argument("--timeout", type=_seconds, default=60,
                    help="seconds a cell may run when autograding (default 60)")
    co.add_argument("--force", action="store_true",
                    help="replace the assignment's source copy and a different nbgrader_config.py "
                         "(kept as nbgrader_config.py.bak)")
    co.add_argument("--variants", metavar="SEED",
                    help="grade every student on their own parameter variant (the SEED the release "
                         "was made with); kept by later runs without this option")
    va = sub.add_parser("variants", help="each student's variant and its expected answers, as CSV")
    where = va.add_mutually_exclusive_group(required=True)
    where.add_argument("--seed", help="the course's variant seed")
    where.add_argument("--course", help="a course folder made with `course --variants SEED`")
    va.add_argument("ids", nargs="*", metavar="ID", help="student ids (default with --course: "
                                                         "every student in COURSE/submitted)")
    va.add_argument("--ids", dest="id_file", metavar="FILE", help="a file of student ids, one a line")
    va.add_argument("-o", "--output", metavar="CSV", help="write the table here (default: print it)")
    args = parser.parse_args(argv)

    from .instructor import InstructorError

    try:
        if args.command == "release":
            from .instructor.release import make_release

            out = make_release(args.dir, force=args.force, log=lambda m: print(m, file=sys.stderr),
                               variants=args.variants)
            print(f"student release written to {out}"
                  + (f" (every student their own variant, seed {args.variants!r})" if args.variants else ""))
        elif args.command == "execute":
            from .instructor.execute import execute_notebooks

            execute_notebooks(args.notebooks or None, timeout=args.timeout)
        elif args.command == "explore":
            from .instructor.explore import explore

            return explore(args.dir, fresh=args.fresh, lab=not args.no_lab, lab_args=args.lab_args)
        elif args.command == "variants":
            from .instructor.course_variants import variants_command

            print(variants_command(args.seed, args.course, args.ids, args.id_file, args.output), end="")
        elif args.command == "grade":
            from .instructor.grade import grade_course, summary

            run = grade_course(args.course, args.submissions, regrade=args.regrade,
                               jobs=args.jobs, sandbox=not args.no_sandbox,
                               max_notebook_mb=args.max_notebook_mb, roster=args.roster,
                               duedate=args.duedate, judge_seconds=args.judge_seconds,
                               pass_mark=args.pass_mark, scheduler=args.scheduler)
            print(summary(run))
            if run.failed:   # never a silent loss: these students stay to be graded
                for student, errors in sorted(run.failed.items()):
                    print(f"labkit grade: {student} was not recorded: {'; '.join(errors)}",
                          file=sys.stderr)
                print(f"labkit grade: {len(run.failed)} student(s) not recorded; run the same command "
                      "again once the cause is fixed, and it grades them", file=sys.stderr)
                return 1
        else:
            from .instructor.nbgrader_course import make_course

            root = make_course(args.dir, timeout=args.timeout, force=args.force, log=print,
                               variants=args.variants)
            print(f"nbgrader course folder: {root}\n"
                  f"grade a class there (each submission in its own sandbox; never run nbgrader "
                  f"autograde on students' work, it runs their code with your rights):\n"
                  f"  python -m labkit grade {root} --submissions DIR_OR_ZIP")
    except InstructorError as exc:
        print(f"labkit {args.command}: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:  # a folder that cannot be read or written: say which, no traceback
        where = f" ({exc.filename})" if exc.filename else ""
        import errno

        if exc.errno in (errno.ENOSPC, errno.EDQUOT):
            print(f"labkit {args.command}: the disk holding {exc.filename or 'the output'} is full "
                  f"({exc.strerror}): free space on it (or raise the quota) and run the same command "
                  "again", file=sys.stderr)
            return 1
        print(f"labkit {args.command}: {exc.strerror or exc}{where}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
