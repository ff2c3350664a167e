"""How the class report reads: the students' table and the Markdown and HTML pages.

:func:`labkit.instructor.grade_report.write_report` writes what these functions return next to
``grades.csv`` (``grading_report.md``, ``grading_report.html``, ``grading_students.csv``).
"""

from __future__ import annotations

import html
from collections import Counter
from typing import TYPE_CHECKING

from .copies import MIN_TOKENS
from .nbgrader_course import ASSIGNMENT
from .report_record import NOT_ATTEMPTED as _NOT_ATTEMPTED
from .report_record import number_text

if TYPE_CHECKING:
    from .report_record import ClassReport

__all__ = ["student_status", "student_rows", "markdown_page", "html_page", "number_text", "summary_lines"]



def summary_lines(report: ClassReport) -> list[str]:
    """The class summary in words: graded, mean, median, pass mark and share, who handed in nothing."""
    s = report.summary
    if s is None:
        return []
    if not s.graded:
        out = ["No student has a total in the gradebook yet."]
    else:
        out = [f"{s.graded} student(s) graded; totals out of {s.max_score:g} points: mean {s.mean:.2f}, "
               f"median {s.median:g}; {len(s.passed)} of {s.graded} ({s.share_passed:.0%}) at or above "
               f"the pass mark of {s.pass_mark:g} points."]
    out.append(f"Handed in nothing (every notebook missing or not attempted): {', '.join(s.nothing)}."
               if s.nothing else "Every student handed in some work.")
    if s.ungraded:
        out.append(f"No total in the gradebook: {', '.join(s.ungraded)}.")
    return out


def student_status(report: ClassReport, student: str) -> str:
    """``graded``, ``graded (notes: …)`` or ``NOT GRADED: …`` (a set-up problem)."""
    setup = [f"{p.notebook}: {p.kind}" for p in report.problems if p.student == student and not p.valid]
    own = [f"{p.notebook}: {p.kind}" for p in report.problems if p.student == student and p.valid]
    if setup:
        return "NOT GRADED: " + "; ".join(setup)
    return "graded" + (f" (notes: {'; '.join(own)})" if own else "")


def student_rows(report: ClassReport) -> list[dict]:
    """One row per student: folder, score, maximum, status and integrity events by kind."""
    out = []
    for s in report.students:
        score, top = report.totals[s]
        kinds = Counter(i.kind for i in report.integrity if i.student == s)
        out.append({"student": s, "folder": report.folder(s),
                    "score": "" if score is None else number_text(score),
                    "max_score": "" if top is None else number_text(top), "status": student_status(report, s),
                    "integrity": ", ".join(f"{k}: {n}" for k, n in sorted(kinds.items()))})
    return out


_COLUMNS = [("task", "task"), ("points", "points"), ("graded", "graded"), ("full", "full"),
            ("partial", "partial"), ("zero", "0 pt"), ("not_graded", "not graded"),
            ("mean", "mean"), ("median", "median"), ("distribution", "points: students")]
_INTRO = ("{n} submissions; scores from nbgrader's gradebook (grades.csv), each computed by the grader "
          "outside the students' kernels. Notebooks with a course set-up problem are not counted in the "
          "statistics; a student's own timeout, crash or missing notebook is graded as it is.")
_COPIES_NOTE = ("Students whose answers to one answer cell are the same or nearly so, after comments, "
                "spacing and the handed-out stub are removed (similarity: shared fingerprints of the "
                "answers; 'own names abstracted' means renamed variables). Answers shorter than {n} tokens "
                "are not compared: short answers have one natural form. A hint to look, not a verdict; "
                "it changes no score.")
_SANDBOX_NOTE = ("WARNING: graded WITHOUT a sandbox (--no-sandbox) for {who}: their code could read and "
                 "change anything the grader's account can. Use this for trusted code only.")


_BOUNDS_NOTE = "Each sandbox as a whole was bounded by {how}."


def markdown_page(report: ClassReport, rows: list[dict], fails: list[dict]) -> str:
    """The report as Markdown: per task (``rows``), students, problems, failures (``fails``), integrity."""
    def esc(x):
        return str(x).replace("|", "\\|")

    def who(s):
        return f"**{s}**" + (f" ({report.folder(s)})" if report.folder(s) != s else "")
    lines = [f"# Grading report: {ASSIGNMENT}", "", _INTRO.format(n=len(report.students)), ""]
    if report.unsandboxed:
        lines += [_SANDBOX_NOTE.format(who=", ".join(report.unsandboxed)), ""]
    lines += [_BOUNDS_NOTE.format(how=b) for b in report.bounds] + ([""] if report.bounds else [])
    if report.summary is not None:
        lines += ["## Class summary", ""] + [f"{t}  " for t in summary_lines(report)]
        lines += ["", "![class totals](grading_totals.png)", "", "(the numbers: grading_totals.csv)", ""]
    lines += ["## Per task", "", "| " + " | ".join(h for _, h in _COLUMNS) + " |",
              "|" + "---|" * len(_COLUMNS)]
    lines += ["| " + " | ".join(esc(r[k]) for k, _ in _COLUMNS) + " |" for r in rows]
    lines += ["", "![scores per task](grading_scores.png)", "", "## Students", "",
              "| student | folder | score | status | integrity |", "|---|---|---|---|---|"]
    lines += [f"| {esc(r['student'])} | {esc(r['folder'])} | {r['score']} / {r['max_score']} | "
              f"{esc(r['status'])} | {esc(r['integrity'])} |" for r in student_rows(report)]
    if report.roster is not None:
        from .lms_export import roster_markdown

        lines += [""] + roster_markdown(report.roster)[:-1]
    lines += ["", "## Course set-up problems (scores meaningless)", ""]
    lines += [f"- {who(p.student)}, {p.notebook} ({p.kind}): {esc(p.reason)}"
              for p in report.problems if not p.valid] or ["none"]
    lines += ["", "## Stopped by the student's own code (scores valid)", ""]
    lines += [f"- {who(p.student)}, {p.notebook} ({p.kind}): {esc(p.reason)}"
              for p in report.problems if p.valid and p.kind != _NOT_ATTEMPTED] or ["none"]
    lines += ["", "## Not attempted (handed in as released; graded as they are)", ""]
    lines += [f"- {who(p.student)}, {p.notebook}" for p in report.problems
              if p.kind == _NOT_ATTEMPTED] or ["none"]
    if report.not_imported:
        lines += ["", "## Not imported from --submissions", ""]
        lines += [f"- {esc(r.path)} ({r.kind}): {esc(r.reason)}" for r in report.not_imported]
    lines += ["", "## Most common failures", ""]
    for t in report.tasks:
        mine = [f for f in fails if f["cell"] == t.grade_id]
        if mine:
            lines += [f"### {t.label}", ""]
            lines += [f"- {f['students']} × {esc(f['message'])}" for f in mine] + [""]
    lines += ["## Possible copies", "", _COPIES_NOTE.format(n=MIN_TOKENS), ""]
    lines += [f"- {esc(c.task)} ({c.notebook}, {c.cell}): {', '.join(who(s) for s in c.students)}: "
              f"{c.similarity:.0%} alike ({c.compared}, {c.tokens} tokens)"
              + (f"; {esc(c.note())}" if c.note() else "") for c in report.copies] or ["none"]
    lines += ["", "## Integrity", "",
              "What the sandbox refused or the grader noticed (reads and writes outside the submission's "
              "own folder, network, processes started or left behind, the sandbox stopped at its memory or "
              "process limit, answer data from cells that are not "
              "check cells, edited locked cells or grading metadata, links and files that are not regular "
              "in a submission folder, which are never followed or imported, possible copies). None of it "
              "changes a "
              "score.", ""]
    lines += [f"- {who(i.student)}, {i.notebook}, {i.cell}: {i.kind}: {esc(i.detail)}"
              for i in report.integrity] or ["none"]
    return "\n".join(lines) + "\n"


def html_page(report: ClassReport, rows: list[dict], fails: list[dict]) -> str:
    """The same page as :func:`markdown_page`, as one self-contained HTML document."""
    e = html.escape

    def who(s):
        return f"<b>{e(s)}</b>" + (f" ({e(report.folder(s))})" if report.folder(s) != s else "")
    head = "".join(f"<th>{e(h)}</th>" for _, h in _COLUMNS)
    body = "".join("<tr>" + "".join(f"<td>{e(str(r[k]))}</td>" for k, _ in _COLUMNS) + "</tr>" for r in rows)

    def items(problems):
        return "".join(f"<li>{who(p.student)}, {e(p.notebook)} ({e(p.kind)}): {e(p.reason)}</li>"
                       for p in problems) or "<li>none</li>"
    blocks = []
    for t in report.tasks:
        mine = [f for f in fails if f["cell"] == t.grade_id]
        if mine:
            lis = "".join(f"<li>{f['students']} &times; {e(f['message'])}</li>" for f in mine)
            blocks.append(f"<h3>{e(t.label)}</h3><ul>{lis}</ul>")
    table = "".join(f"<tr><td>{e(r['student'])}</td><td>{e(r['folder'])}</td><td>{r['score']} / "
                    f"{r['max_score']}</td><td>{e(r['status'])}</td><td>{e(r['integrity'])}</td></tr>"
                    for r in student_rows(report))
    setup = items(p for p in report.problems if not p.valid)
    own = items(p for p in report.problems if p.valid and p.kind != _NOT_ATTEMPTED)
    blank = "".join(f"<li>{who(p.student)}, {e(p.notebook)}</li>" for p in report.problems
                    if p.kind == _NOT_ATTEMPTED) or "<li>none</li>"
    glance = ("<h2>Class summary</h2>" + "".join(f"<p>{e(t)}</p>" for t in summary_lines(report))
              + "<p><img src='grading_totals.png' alt='histogram of the class totals'></p>"
              "<p>(the numbers: grading_totals.csv)</p>") if report.summary is not None else ""
    skipped = "".join(f"<li>{e(r.path)} ({e(r.kind)}): {e(r.reason)}</li>" for r in report.not_imported)
    skipped = f"<h2>Not imported from --submissions</h2><ul>{skipped}</ul>" if skipped else ""
    integrity = "".join(f"<li>{who(i.student)}, {e(i.notebook)}, {e(i.cell)}: <b>{e(i.kind)}</b>: "
                        f"{e(i.detail)}</li>" for i in report.integrity) or "<li>none</li>"
    copies = "".join(f"<li>{e(c.task)} ({e(c.notebook)}, {e(c.cell)}): "
                     f"{', '.join(who(s) for s in c.students)}: <b>{c.similarity:.0%} alike</b> "
                     f"({e(c.compared)}, {c.tokens} tokens)" + (f"; {e(c.note())}" if c.note() else "")
                     + "</li>" for c in report.copies) or "<li>none</li>"
    roster = ""
    if report.roster is not None:
        from .lms_export import roster_html

        roster = roster_html(report.roster)
    warning = (f"<p style='color:#b3261e'><b>{e(_SANDBOX_NOTE.format(who=', '.join(report.unsandboxed)))}"
               "</b></p>") if report.unsandboxed else ""
    warning += "".join(f"<p>{e(_BOUNDS_NOTE.format(how=b))}</p>" for b in report.bounds)
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>Grading report {ASSIGNMENT}</title>"
            "<style>body{font-family:sans-serif;max-width:60em;margin:auto}table{border-collapse:collapse}"
            "td,th{border:1px solid #ccc;padding:0.2em 0.5em;text-align:left}</style></head><body>"
            f"<h1>Grading report: {ASSIGNMENT}</h1><p>{e(_INTRO.format(n=len(report.students)))}</p>{warning}"
            f"{glance}"
            f"<h2>Per task</h2><table><tr>{head}</tr>{body}</table>"
            "<p><img src='grading_scores.png' alt='scores per task'></p><h2>Students</h2><table><tr>"
            "<th>student</th><th>folder</th><th>score</th><th>status</th><th>integrity</th></tr>"
            f"{table}</table>{roster}"
            f"<h2>Course set-up problems (scores meaningless)</h2><ul>{setup}</ul>"
            f"<h2>Stopped by the student's own code (scores valid)</h2><ul>{own}</ul>"
            f"<h2>Not attempted (handed in as released; graded as they are)</h2><ul>{blank}</ul>{skipped}"
            f"<h2>Most common failures</h2>{''.join(blocks)}"
            f"<h2>Possible copies</h2><p>{e(_COPIES_NOTE.format(n=MIN_TOKENS))}</p><ul>{copies}</ul>"
            f"<h2>Integrity</h2><p>What the sandbox refused or the grader noticed; none of it changes a "
            f"score.</p><ul>{integrity}</ul></body></html>\n")

