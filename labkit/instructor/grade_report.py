"""The class report of ``python -m labkit grade``: read the autograded notebooks, write the tables.

Everything here reads what nbgrader left in a course folder (the gradebook, ``release/``,
``submitted/`` and ``autograded/``) and writes, next to ``grades.csv``:

* ``grading_tasks.csv`` — per graded cell: points, students graded, how many earned how many
  points, mean and median, and how many could not be graded;
* ``grading_failures.csv`` — the most common failure messages per task, read from the check
  cells' outputs in the autograded notebooks;
* ``grading_not_graded.csv`` — each student/notebook that could not be graded, with the reason;
* ``grading_students.csv`` — each student's total and status;
* ``grading_scores.png`` — the per-task score distribution;
* ``grading_report.md`` and ``grading_report.html`` — all of it on one page.

Where the tables are taken from: task names and points from the released notebooks' nbgrader
metadata (so any numbered notebooks work, not a fixed list); scores from nbgrader's gradebook.
"""

from __future__ import annotations

import csv
import dataclasses
import html
import io
import re
import statistics
from collections import Counter, defaultdict
from pathlib import Path

import nbformat

from .nbgrader_course import ASSIGNMENT

__all__ = ["ClassReport", "Problem", "Task", "build_report", "cell_failures",
           "notebook_problems", "released_notebooks", "tasks_of", "write_report"]

TOP_FAILURES = 5  # messages listed per task
_TIMEOUT = {"CellTimeoutError", "KeyboardInterrupt", "TimeoutError"}
_CHECK_ERRORS = {"CheckFailed", "AssertionError"}
_SETUP_PREFIX = "labkit setup problem"
_LABEL = re.compile(r"#\s*Check of (.+?)\s*\(\d+(?:\.\d+)? points?\)")
_SUBMISSION_PATH = re.compile(r"\S*/autograded/[^/\s]+/" + ASSIGNMENT)


@dataclasses.dataclass(frozen=True)
class Task:
    """One autograded cell with points: ``label`` from its ``# Check of …`` comment."""

    notebook: str
    grade_id: str
    label: str
    points: float


@dataclasses.dataclass(frozen=True)
class Problem:
    """Why one student's notebook could not be graded (its score is not a grade)."""

    student: str
    notebook: str
    kind: str     # "missing notebook", "timeout", "stopped early", "labkit setup problem", ...
    reason: str


@dataclasses.dataclass(frozen=True)
class ClassReport:
    """The class picture: tasks, scores, problems, failure messages and changed locked cells."""

    tasks: tuple[Task, ...]
    students: tuple[str, ...]
    scores: dict        # student -> {grade_id: score or None}
    totals: dict        # student -> (score, max_score) from the gradebook
    problems: tuple[Problem, ...]
    failures: dict      # grade_id -> [(message, [students])], most common first
    changed: tuple[tuple[str, str, str, str], ...]  # (student, notebook, grade_id, what)

    def not_graded(self, student: str, notebook: str) -> bool:
        return any(p.student == student and p.notebook == notebook for p in self.problems)

    def task_rows(self) -> list[dict]:
        """One dict per task: the per-task table."""
        rows = []
        for t in self.tasks:
            got = [self.scores[s].get(t.grade_id) for s in self.students
                   if not self.not_graded(s, t.notebook)]
            got = [g for g in got if g is not None]
            dist = Counter(got)
            rows.append({
                "task": t.label, "notebook": t.notebook, "cell": t.grade_id, "points": _num(t.points),
                "graded": len(got), "full": sum(g >= t.points for g in got),
                "partial": sum(0 < g < t.points for g in got), "zero": sum(g == 0 for g in got),
                "not_graded": len(self.students) - len(got),
                "mean": f"{statistics.fmean(got):.2f}" if got else "",
                "median": _num(statistics.median(got)) if got else "",
                "distribution": ", ".join(f"{_num(v)} pt: {n}" for v, n in sorted(dist.items())),
            })
        return rows


def released_notebooks(release: Path) -> list[Path]:
    """The released notebooks of the assignment, in name order (the order nbgrader grades)."""
    found = sorted(Path(release).glob("*.ipynb"))
    if not found:
        raise FileNotFoundError(f"no notebooks in {release}")
    return found


def tasks_of(release: Path) -> list[Task]:
    """Every autograded cell with points in the released notebooks, in notebook order."""
    tasks = []
    for path in released_notebooks(release):
        for cell in nbformat.read(path, as_version=4).cells:
            meta = cell.metadata.get("nbgrader", {})
            if cell.cell_type == "code" and meta.get("grade") and not meta.get("solution") \
                    and float(meta.get("points", 0)) > 0:
                found = _LABEL.search(cell.source)
                tasks.append(Task(path.name, meta["grade_id"], found.group(1) if found else meta["grade_id"],
                                  float(meta["points"])))
    return tasks


def notebook_problems(nb, student: str, name: str) -> list[Problem]:
    """Timeouts, a kernel that stopped, and labkit setup problems in one autograded notebook."""
    found = []
    code = [(i, c) for i, c in enumerate(nb.cells) if c.cell_type == "code" and c.source.strip()]
    never = [i for i, c in code if c.get("execution_count") is None and not c.get("outputs")]
    # the kernel stopped when every cell from some point on never ran
    tail = [i for i, _ in code][len(code) - len(never):] if never else []
    if never and tail == never:
        found.append(Problem(student, name, "stopped early",
                             f"{_where(nb.cells[never[0]], never[0])} and the cells after it never ran"))
    for i, cell in enumerate(nb.cells):
        for out in cell.get("outputs", []) if cell.cell_type == "code" else []:
            if out.get("output_type") != "error":
                continue
            ename, evalue = out.get("ename", ""), str(out.get("evalue", ""))
            if ename in _TIMEOUT and not any(p.kind == "timeout" for p in found):
                found.append(Problem(student, name, "timeout", f"{_where(cell, i)} ran longer than "
                                     "the cell time limit and was stopped"))
            elif ename == "DeadKernelError":
                found.append(Problem(student, name, "stopped early", f"the kernel died in {_where(cell, i)}"))
            elif ename == "LabSetupError" or evalue.startswith(_SETUP_PREFIX):
                found.append(Problem(student, name, "labkit setup problem",
                                     f"{_where(cell, i)}: {_clean(evalue)} (a fault of the course set-up, "
                                     "not of the student)"))
    return found


def cell_failures(nb, index: int) -> list[str]:
    """The failure messages of the grade cell ``nb.cells[index]`` (empty if it shows none).

    A check's message (``CheckFailed`` or the hidden test's ``AssertionError``) gives its headline
    without the task name plus one message per detail line; another error is explained by an
    earlier failure in the notebook's own cells (the notebook could not reach the task) or by the
    answer cell before it.
    """
    cell = nb.cells[index]
    messages = []
    for out in cell.get("outputs", []):
        if out.get("output_type") == "error":
            ename, evalue = out.get("ename", ""), str(out.get("evalue", ""))
            if ename in _CHECK_ERRORS and evalue.strip():
                messages += _check_lines(evalue)
            elif ename in _TIMEOUT:
                messages.append("stopped by the cell time limit")
            else:
                messages.append(_explain(nb, index, f"{ename}: {evalue}"))
        elif out.get("output_type") in {"display_data", "execute_result"}:
            text = out.get("data", {}).get("text/plain", "")
            if text.startswith("\N{BALLOT X}"):
                messages += _check_lines(text)
    return list(dict.fromkeys(_clean(m) for m in messages if m.strip()))


def build_report(root: Path, students: list[str], failed: dict) -> ClassReport:
    """Read the course folder after autograding; ``failed``: student -> nbgrader's error lines."""
    release = root / "release" / ASSIGNMENT
    tasks = tasks_of(release)
    names = [p.name for p in released_notebooks(release)]
    released = {n: nbformat.read(release / n, as_version=4) for n in names}
    scores, totals = _gradebook(root, students)
    problems, changed = [], []
    failures: dict[str, dict[str, list[str]]] = defaultdict(lambda: defaultdict(list))
    by_id = {t.grade_id: t for t in tasks}
    for student in students:
        if student in failed:
            problems += _failed_run(student, names, failed[student])
        for name in names:
            submitted = root / "submitted" / student / ASSIGNMENT / name
            if not submitted.is_file():
                problems.append(Problem(student, name, "missing notebook",
                                        f"{name} is not in the submission"))
                continue
            try:
                sub_nb = nbformat.read(submitted, as_version=4)
            except Exception as exc:  # nbformat raises several kinds for a damaged file
                problems.append(Problem(student, name, "unreadable notebook",
                                        f"{name} is not a readable notebook ({type(exc).__name__})"))
                continue
            changed += [(student, name, *c) for c in locked_cell_changes(released[name], sub_nb)]
            graded = root / "autograded" / student / ASSIGNMENT / name
            if not graded.is_file():
                if student not in failed:
                    problems.append(Problem(student, name, "not autograded",
                                            f"no autograded {name}: run the command again"))
                continue
            nb = nbformat.read(graded, as_version=4)
            problems += notebook_problems(nb, student, name)
            for i, cell in enumerate(nb.cells):
                gid = cell.metadata.get("nbgrader", {}).get("grade_id")
                task = by_id.get(gid)
                if task and (scores[student].get(gid) or 0) < task.points:
                    for msg in cell_failures(nb, i) or ["failed without a message in the cell's output"]:
                        failures[gid][msg].append(student)
    problems = _dedupe(problems)
    ordered = {gid: sorted(((m, s) for m, s in msgs.items()), key=lambda kv: (-len(kv[1]), kv[0]))
               for gid, msgs in failures.items()}
    return ClassReport(tuple(tasks), tuple(students), scores, totals, tuple(problems), ordered,
                       tuple(changed))


def locked_cell_changes(released, submitted) -> list[tuple[str, str]]:
    """Locked cells the student really changed: (grade_id, what) for each.

    nbgrader compares checksums and warns for every check cell with hidden tests, even for an
    untouched release (jupyter/nbgrader#1961); comparing the cell's source and grading metadata
    with the released cell shows which of those warnings are real.
    """
    cells = {c.metadata.get("nbgrader", {}).get("grade_id"): c for c in submitted.cells}
    keys = ("grade", "solution", "locked", "points")
    out = []
    for cell in released.cells:
        meta = cell.metadata.get("nbgrader", {})
        if not (meta.get("locked") or (meta.get("grade") and not meta.get("solution"))):
            continue
        mine = cells.get(meta.get("grade_id"))
        if mine is None:
            out.append((meta["grade_id"], "deleted (or its nbgrader metadata removed)"))
        elif mine.source.strip() != cell.source.strip():
            out.append((meta["grade_id"], "its code was edited"))
        elif any(mine.metadata.get("nbgrader", {}).get(k) != meta.get(k) for k in keys):
            out.append((meta["grade_id"], "its grading metadata was edited"))
    return out


def _gradebook(root: Path, students: list[str]) -> tuple[dict, dict]:
    from nbgrader.api import Gradebook, MissingEntry

    scores, totals = {}, {}
    with Gradebook(f"sqlite:///{root / 'gradebook.db'}") as gb:
        for student in students:
            try:
                sub = gb.find_submission(ASSIGNMENT, student)
            except MissingEntry:
                scores[student], totals[student] = {}, (None, None)
                continue
            scores[student] = {g.name: g.score for nb in sub.notebooks for g in nb.grades}
            totals[student] = (sub.score, sub.max_score)
    return scores, totals


def _failed_run(student: str, names: list[str], lines: list[str]) -> list[Problem]:
    """nbgrader's autograde failed: the notebook it was running and every one after it."""
    running = [m.group(1) for ln in lines for m in [re.search(r"Autograding \S*/([^/\s]+\.ipynb)", ln)] if m]
    first = names.index(running[-1]) if running and running[-1] in names else 0
    log = [ln for ln in lines if ln.startswith("nbgrader's log: ")]
    cell = [ln[len("cell: "):] for ln in lines if ln.startswith("cell: ")]
    lines = [ln for ln in lines if ln not in log and not ln.startswith("cell: ")]
    died = any("DeadKernelError" in ln or "Kernel died" in ln for ln in lines)
    slow = any("CellTimeoutError" in ln or "Timeout waiting for" in ln for ln in lines)
    if died:
        kind = "stopped early"
        why = "the kernel died (the notebook ended the Python process or ran out of memory)"
    elif slow:
        kind = "timeout"
        why = ("a cell ran longer than the cell time limit and the kernel did not answer after the "
               "interrupt" + (f" (the cell starting {cell[-1]!r})" if cell else ""))
    else:
        kind, why = "autograde failed", "nbgrader's autograde failed: " + _clean(
            next((ln for ln in reversed(lines) if "Please see" not in ln), "no message"))
    out = [Problem(student, names[first], kind, f"{why} while running {names[first]}; nbgrader "
                   "removed the autograded notebooks, so no feedback, and the gradebook holds only "
                   "the cells that ran before" + (f" ({log[-1]})" if log else ""))]
    out += [Problem(student, n, kind, f"never ran: {names[first]} stopped the autograding")
            for n in names[first + 1:]]
    return out


def _check_lines(text: str) -> list[str]:
    first, *rest = text.strip().splitlines()
    first = first.lstrip("\N{BALLOT X}\N{CHECK MARK} ").strip()
    if re.match(r"Task [^:]*: ", first):
        first = first.split(": ", 1)[1]
    return [first, *(ln.strip()[2:] for ln in rest if ln.strip().startswith("- "))]


def _explain(nb, index: int, error: str) -> str:
    """Why a grade cell raised something other than a check failure."""
    answer = None
    for cell in nb.cells[:index]:
        meta = cell.metadata.get("nbgrader", {})
        errs = [o for o in cell.get("outputs", []) if o.get("output_type") == "error"] \
            if cell.cell_type == "code" else []
        if errs and not meta.get("solution") and not meta.get("grade"):
            e = errs[0]
            return ("not reached: an earlier cell of the notebook failed "
                    f"({e.get('ename')}: {e.get('evalue')})")
        if meta.get("solution") and cell.cell_type == "code":
            answer = errs[0] if errs else None
    if answer is not None and answer.get("ename") in _TIMEOUT:
        return "the answer cell was stopped by the cell time limit"
    if answer is not None and answer.get("ename") != "NotImplementedError":
        return f"the answer cell raised {answer.get('ename')}: {answer.get('evalue')}"
    return error


def _clean(text: str) -> str:
    text = _SUBMISSION_PATH.sub("<submission>", str(text))
    text = re.sub(r"\x1b\[[0-9;]*m", "", text)
    text = " ".join(text.split())
    return text if len(text) <= 240 else text[:239] + "\N{HORIZONTAL ELLIPSIS}"


def _where(cell, index: int) -> str:
    gid = cell.metadata.get("nbgrader", {}).get("grade_id")
    return f"cell {index + 1}" + (f" ({gid})" if gid else "")


def _dedupe(problems: list[Problem]) -> list[Problem]:
    seen, out = set(), []
    for p in problems:
        key = (p.student, p.notebook, p.kind)
        if key not in seen:
            seen.add(key)
            out.append(p)
    return out


def _num(x) -> str:
    return f"{x:g}" if isinstance(x, (int, float)) else str(x)


# -- writing ----------------------------------------------------------------------------------

def write_report(root: Path, report: ClassReport) -> dict[str, Path]:
    """Write the CSV tables, the figure and the Markdown/HTML page; return name -> path."""
    rows = report.task_rows()
    paths = {n: root / f"grading_{n}" for n in
             ("tasks.csv", "failures.csv", "not_graded.csv", "students.csv", "scores.png",
              "report.md", "report.html")}
    _csv(paths["tasks.csv"], rows, list(rows[0]) if rows else ["task"])
    fails = [{"task": t.label, "cell": t.grade_id, "rank": r + 1, "students": len(s),
              "message": m, "who": " ".join(s)}
             for t in report.tasks
             for r, (m, s) in enumerate(report.failures.get(t.grade_id, [])[:TOP_FAILURES])]
    _csv(paths["failures.csv"], fails, ["task", "cell", "rank", "students", "message", "who"])
    _csv(paths["not_graded.csv"], [dataclasses.asdict(p) for p in report.problems],
         ["student", "notebook", "kind", "reason"])
    _csv(paths["students.csv"], _student_rows(report), ["student", "score", "max_score", "status"])
    plot_scores(report, rows).savefig(paths["scores.png"], dpi=100, metadata={"Software": None})
    paths["report.md"].write_text(_markdown(report, rows, fails), encoding="utf-8")
    paths["report.html"].write_text(_html_page(report, rows, fails), encoding="utf-8")
    return paths


def plot_scores(report: ClassReport, rows: list[dict]):
    """Per task, how many students got full, partial, zero points or could not be graded."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    fig = Figure(figsize=(8, 1.4 + 0.42 * max(len(rows), 1)), layout="constrained")
    ax = fig.add_subplot()
    labels = [f"{r['task']} ({r['points']} pt)" for r in rows][::-1]
    left = [0] * len(rows)
    for key, colour, name in (("full", "#2e7d32", "full points"), ("partial", "#f9a825", "partial"),
                              ("zero", "#c62828", "0 points"), ("not_graded", "#9e9e9e", "not graded")):
        values = [r[key] for r in rows][::-1]
        bars = ax.barh(labels, values, left=left, color=colour, label=name)
        ax.bar_label(bars, labels=[str(v) if v else "" for v in values], label_type="center",
                     color="white", fontsize=8)
        left = [a + b for a, b in zip(left, values, strict=True)]
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("students")
    ax.set_xlim(0, max(len(report.students), 1))
    ax.set_title(f"Scores per task ({len(report.students)} submissions)")
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, 1.06), ncols=4, frameon=False, fontsize=8)
    return fig


def _student_rows(report: ClassReport) -> list[dict]:
    out = []
    for s in report.students:
        score, top = report.totals[s]
        why = [f"{p.notebook}: {p.kind}" for p in report.problems if p.student == s]
        out.append({"student": s, "score": "" if score is None else _num(score),
                    "max_score": "" if top is None else _num(top),
                    "status": "NOT GRADED: " + "; ".join(why) if why else "graded"})
    return out


def _csv(path: Path, rows: list[dict], fields: list[str]) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    path.write_text(buf.getvalue(), encoding="utf-8")


_COLUMNS = [("task", "task"), ("points", "points"), ("graded", "graded"), ("full", "full"),
            ("partial", "partial"), ("zero", "0 pt"), ("not_graded", "not graded"),
            ("mean", "mean"), ("median", "median"), ("distribution", "points: students")]


def _markdown(report: ClassReport, rows: list[dict], fails: list[dict]) -> str:
    def esc(x):
        return str(x).replace("|", "\\|")
    lines = [f"# Grading report: {ASSIGNMENT}", "",
             f"{len(report.students)} submissions; scores from nbgrader's gradebook (grades.csv). "
             "Students and notebooks that could not be graded are not counted in the statistics.", "",
             "## Per task", "", "| " + " | ".join(h for _, h in _COLUMNS) + " |",
             "|" + "---|" * len(_COLUMNS)]
    lines += ["| " + " | ".join(esc(r[k]) for k, _ in _COLUMNS) + " |" for r in rows]
    lines += ["", "![scores per task](grading_scores.png)", "", "## Could not be graded", ""]
    lines += [f"- **{p.student}**, {p.notebook} ({p.kind}): {esc(p.reason)}"
              for p in report.problems] or ["none"]
    lines += ["", "## Most common failures", ""]
    for t in report.tasks:
        mine = [f for f in fails if f["cell"] == t.grade_id]
        if mine:
            lines += [f"### {t.label}", ""]
            lines += [f"- {f['students']} × {esc(f['message'])}" for f in mine] + [""]
    lines += ["## Locked cells changed by students", "",
              "nbgrader's \"Attribute 'checksum' … has changed!\" warnings for check cells with hidden "
              "tests are false alarms (jupyter/nbgrader#1961); listed here are only cells whose code or "
              "grading metadata differs from the release (nbgrader grades the released version anyway).", ""]
    lines += [f"- **{s}**, {n}, `{g}`: {w}" for s, n, g, w in report.changed] or ["none"]
    return "\n".join(lines) + "\n"


def _html_page(report: ClassReport, rows: list[dict], fails: list[dict]) -> str:
    e = html.escape
    head = "".join(f"<th>{e(h)}</th>" for _, h in _COLUMNS)
    body = "".join("<tr>" + "".join(f"<td>{e(str(r[k]))}</td>" for k, _ in _COLUMNS) + "</tr>" for r in rows)
    problems = "".join(f"<li><b>{e(p.student)}</b>, {e(p.notebook)} ({e(p.kind)}): {e(p.reason)}</li>"
                       for p in report.problems) or "<li>none</li>"
    blocks = []
    for t in report.tasks:
        mine = [f for f in fails if f["cell"] == t.grade_id]
        if mine:
            items = "".join(f"<li>{f['students']} &times; {e(f['message'])}</li>" for f in mine)
            blocks.append(f"<h3>{e(t.label)}</h3><ul>{items}</ul>")
    changed = "".join(f"<li><b>{e(s)}</b>, {e(n)}, <code>{e(g)}</code>: {e(w)}</li>"
                      for s, n, g, w in report.changed) or "<li>none</li>"
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>Grading report {ASSIGNMENT}</title>"
            "<style>body{font-family:sans-serif;max-width:60em;margin:auto}table{border-collapse:collapse}"
            "td,th{border:1px solid #ccc;padding:0.2em 0.5em;text-align:left}</style></head><body>"
            f"<h1>Grading report: {ASSIGNMENT}</h1><p>{len(report.students)} submissions; scores from "
            "nbgrader's gradebook (grades.csv). Students and notebooks that could not be graded are not "
            f"counted in the statistics.</p><h2>Per task</h2><table><tr>{head}</tr>{body}</table>"
            "<p><img src='grading_scores.png' alt='scores per task'></p>"
            f"<h2>Could not be graded</h2><ul>{problems}</ul><h2>Most common failures</h2>{''.join(blocks)}"
            "<h2>Locked cells changed by students</h2><p>Only cells whose code or grading metadata differs "
            "from the release; nbgrader's checksum warnings for check cells with hidden tests are false "
            f"alarms (jupyter/nbgrader#1961).</p><ul>{changed}</ul></body></html>\n")
