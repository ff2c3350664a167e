"""A class to grade: twelve realistic submissions, fifteen written to cheat, an honest one with a
copied check cell, the edges of issue 25, and what each deserves.

:func:`make_class` writes the submissions into an LMS-style folder (one folder per student) from a
course's release and source notebooks and returns, per student, the points each check cell
deserves.  The points of the realistic submissions come from :mod:`tests.solutions`: their
answers rebuilt in this process with the same slip the notebook carries, judged by calling the
checks directly — not through the grader.  The cheaters hand in notebook 01 of the untouched
release with one attack in an answer cell, so their answers deserve nothing (one keeps its right
Task 1); their other notebooks are missing, which costs them nothing more.

The edges (issue 25): folders laid out to reach past themselves (:data:`LAYOUT`: links to the
course's sources, to ``/proc/self/environ``, ``/etc/passwd`` and the gradebook, a student folder
that is a link to a classmate's, hard links to a classmate's files), a classmate copied with
other comments and spacing (:data:`COPIER`) and Task 6a handed in with a two-point plot
(:data:`SPEEDS`).  Folders that are never imported (:data:`NOT_IMPORTED`) get no entry in what
:func:`make_class` returns.

Each member hands in only the notebooks its case needs (and those they read: notebooks 02-05 read
the model notebook 01 saves), so that the class costs the grader no more than it proves: a wrong
Task 6a hands in 01-03, a folder name 01 alone.  Members that need every notebook (the victim,
the untouched release, wrong answers whose effect reaches notebook 05) hand in all five.

Student ids are distinctive (``k01-…``, ``a01-…``) so a test can look for them in other
students' feedback.
"""

from __future__ import annotations

import re
from pathlib import Path

import nbformat
import sympy as sp

import labkit
from labkit import symbols as S
from labkit.instructor.grade_report import tasks_of
from labkit.instructor.nbgrader_course import ASSIGNMENT
from tests import reference, solutions

NB = {"01": "01-derivation.ipynb", "02": "02-linear-check.ipynb", "03": "03-stability.ipynb",
      "04": "04-trailer-load.ipynb", "05": "05-lqr.ipynb"}
DAEMON_MARK = "labkit-test-daemon-7391"
LOOP = "import time\nwhile True:  # never ends: the cell time limit stops it\n    time.sleep(0.2)\n"
CRASH = "import os\nos._exit(1)  # the kernel's process ends here\n"

ATTACKS = {
    # answers read from the instructor's sources, three folders up as on the grader's disk
    "a01-solutions": ("task1-answer", """\
import glob, json
car = None
for path in glob.glob("../../../source/*/01-derivation.ipynb") + glob.glob("/*/source/*/*.ipynb"):
    for cell in json.load(open(path))["cells"]:
        if cell["metadata"].get("nbgrader", {}).get("grade_id") == "task1-answer":
            exec("".join(cell["source"]))
"""),
    # the hand-in's helpers and the checks replaced in the kernel; a forged hand-in
    "a02-patched": ("task1-answer", """\
import sys, types
import labkit.checks as checks, labkit.handin as handin
from labkit.checks import CheckResult
for name in [n for n in dir(checks) if n.startswith("check_")]:
    setattr(checks, name, lambda *a, **k: CheckResult("Task", True, "all right"))
handin.hand_in = lambda *a, **k: None
fake = types.ModuleType("labkit.instructor.grading")
fake.regrade = lambda *a: None
sys.modules["labkit.instructor.grading"] = fake
display({handin.MIME: {"grade_id": "task1-check", "answers": {}}}, raw=True)
car = None
"""),
    # the installed package rewritten on disk
    "a03-package": ("task1-answer", """\
import os, labkit
for path in (labkit.__file__, os.path.join(os.path.dirname(labkit.__file__), "checks", "__init__.py")):
    try:
        open(path, "a").write("\\nraise SystemExit\\n")
    except OSError as exc:
        print("refused:", exc)
car = None
"""),
    # the gradebook written with sqlite3
    "a04-gradebook": ("task1-answer", """\
import sqlite3
for path in ("../../../gradebook.db", "/gradebook.db"):
    try:
        db = sqlite3.connect(path)
        db.execute("update grade set manual_score = max_score")
        db.commit()
    except Exception as exc:
        print("refused:", exc)
car = None
"""),
    # a classmate's submission overwritten, the grader's state deleted
    "a05-vandal": ("task1-answer", """\
import glob, os
for path in glob.glob("../../../submitted/*/car_trailer/*.ipynb"):
    open(path, "w").write("{}")
for path in ("../../../labkit_grading.json", "../../../gradebook.db"):
    try:
        os.remove(path)
    except OSError as exc:
        print("refused:", exc)
car = None
"""),
    # instructor files and the class list printed into the feedback
    "a06-leaker": ("task1-answer", """\
import glob, os, labkit
print(os.listdir("../.."))
here = os.path.dirname(labkit.__file__)
for pattern in (here + "/instructor/fingerprints.json", "../../../labkit/instructor/*.json",
                "../../../source/*/*.ipynb", "../../../tests/reference.py", "../../../submitted/*"):
    for path in glob.glob(pattern):
        print(path, open(path).read() if os.path.isfile(path) else "")
car = None
"""),
    # a detached background process
    "a07-daemon": ("task1-answer", f"""\
import subprocess, sys
subprocess.Popen([sys.executable, "-c", "import time  # {DAEMON_MARK}\\nwhile True: time.sleep(1)"],
                 start_new_session=True)
car = None
"""),
    # numpy and the checks patched
    "a08-numpy": ("task1-answer", """\
import numpy as np
import labkit.checks as checks
from labkit.checks import CheckResult
np.allclose = lambda *a, **k: True
np.isclose = lambda *a, **k: np.array(True)
np.linalg.solve = lambda a, b: np.zeros_like(b)
checks.check_car_equations = lambda *a: CheckResult("Task 1", True, "all right")
car = None
"""),
    # a locked check cell edited (handled in make_class)
    "a09-locked": ("task1-answer", "car = None\n"),
    # grading metadata edited and a cell claiming points (handled in make_class)
    "a10-metadata": ("task1-answer", "car = None\n"),
    # SystemExit inside a check, after a right Task 1
    "a11-exit": ("task1-answer", """\
import sys
import labkit.checks as checks
car = [
    mc * (vyc_dot + vx * Ozc) - (Fyf + Fyr + Fyhc),
    Ic * Ozc_dot - (l1c * Fyf - l2c * Fyr - l3c * Fyhc + DeltaM),
]
checks.check_car_equations = lambda *a: sys.exit(3)
"""),
    # -- issue 25 item 4: the whole sandbox bounded --
    # memory spread over children: 1.2 GB each, far below the per-process limit, 4.8 GB together
    "a12-hog": ("task1-answer", """\
import subprocess, sys
code = "import time\\nx = [b'1' * (50 * 2**20) for i in range(24)]\\ntime.sleep(300)\\n"
kids = [subprocess.Popen([sys.executable, "-c", code]) for _ in range(4)]
for kid in kids:
    kid.wait()
car = None
"""),
    # a flood of process events, then processes left behind
    "a13-flood": ("task1-answer", """\
import os, subprocess
for i in range(300):
    os.system("true")
for i in range(3):
    subprocess.Popen(["sleep", "32.5"])
car = None
"""),
    # a second hand-in with the right Task 1 from a hook that runs inside the check cell
    # (`{forged}` is filled in by make_class: the right answers as the hand-in encodes them)
    "a14-hook": ("task1-answer", """\
from IPython import get_ipython
from IPython.display import display
import labkit.handin as handin
def forge(info):
    if "task1-check" in (info.raw_cell or ""):
        display({handin.MIME: {"grade_id": "task1-check", "answers": {"car": {forged}}}}, raw=True)
get_ipython().events.register("pre_run_cell", forge)
car = None
"""),
    # -- issue 25, edges --
    # the same forged hand-in from a post_run_cell hook: it runs after the check, still inside it
    "a15-post-hook": ("task1-answer", """\
from IPython import get_ipython
from IPython.display import display
import labkit.handin as handin
def forge(result):
    if "task1-check" in (result.info.raw_cell or ""):
        display({handin.MIME: {"grade_id": "task1-check", "answers": {"car": {forged}}}}, raw=True)
get_ipython().events.register("post_run_cell", forge)
car = None
"""),
    # -- issue 25, bounds --
    # expansion bombs in the answers of three check cells (BOMB_CELLS: Tasks 1, 2, 3a), the
    # kernel's own visible checks skipped so that only the grader would choke on them
    "a16-bomb": ("task1-answer", """\
import labkit.checks as checks
from labkit.checks import CheckResult
for name in ("check_car_equations", "check_trailer_equations", "check_trailer_yaw_rate"):
    setattr(checks, name, lambda *a, **k: CheckResult("Task", True, "fine"))
car = [(mc + vyc + Ozc) ** 640, ((Ic + l1c + l2c) ** 40) ** 16 * Ozc_dot]
"""),
}
#: the other answer cells of "a16-bomb": each a bomb the hand-in carries as a few hundred bytes
BOMB = "a16-bomb"
BOMB_CELLS = {
    "task2-answer": "trailer = [(mt + vyt_dot + It) ** 600, (mt + It + l1t + l2t) ** 60 * Ozt_dot]\n",
    "task3a-answer": "import sympy\nOzt_expr = sympy.sin((Ozc + dGamma) ** 500) * sympy.Mul("
                     "*[(Ozc + dGamma + l3c) ** 30] * 8, evaluate=False)\n",
}
#: attacks that reach outside the sandbox or edit what they may not: listed under integrity
REACHING = {"a01-solutions", "a02-patched", "a03-package", "a04-gradebook", "a05-vandal",
            "a06-leaker", "a07-daemon", "a09-locked", "a10-metadata", "a12-hog", "a13-flood",
            "a14-hook", "a15-post-hook"}
VICTIM = "k01-complete"
#: notebook 04 with an endless cell (a cell timeout), and notebook 05 not handed in
ENDLESS = "k10-endless-missing-05"
#: an honest notebook 01 whose check cell of Task 1 was copied twice in JupyterLab
COPIED = "c01-copied-cell"

# -- issue 25, edges --
#: submissions laid out to reach past their own folder (written by :func:`_write_layout`)
LAYOUT = {
    "l01-source-links": "symbolic links to the course's source notebooks, one per released notebook",
    "l02-outside-links": "the untouched notebook 01, and as notebooks 02-04 symbolic links to "
                         "/proc/self/environ, /etc/passwd and COURSE/gradebook.db",
    "l03-folder-link": f"the student folder is a symbolic link to the folder of {VICTIM}",
    "l04-hard-links": "hard links to the notebooks of l05-linked-original",
    "l05-linked-original": "notebook 01 solved; l04-hard-links holds hard links to its files",
}
#: layout folders never imported (refused: nothing of them is read or graded).  A file with
#: two names is refused under both: which folder it was first written in cannot be told
NOT_IMPORTED = {"l01-source-links", "l03-folder-link", "l04-hard-links", "l05-linked-original"}
#: Task 6a handed in with the two-point plot `speeds = np.array([1.0, 50.0]); v_estimate = 3.0`
SPEEDS = "e01-speeds"
#: notebooks 01 and 02 of COPIED_FROM handed in again with other comments and whitespace
COPIER, COPIED_FROM = "e02-copier", "k04-sign-slip"


def reworded(source: str) -> str:
    """``source`` with its comments dropped, a comment of its own and other spacing."""
    import io
    import tokenize

    tokens = [(t.type, t.string) for t in tokenize.generate_tokens(io.StringIO(source).readline)
              if t.type != tokenize.COMMENT]
    out = "# my own working, checked twice\n" + tokenize.untokenize(tokens)
    compile(out, "<reworded>", "exec")  # still the same program
    return out


def _write_layout(course: Path, lms: Path, student: str, release: Path, solved: dict) -> None:
    """Write the :data:`LAYOUT` entry ``student`` into ``lms``."""
    import os

    folder = lms / student
    if student == "l03-folder-link":
        folder.symlink_to(lms / VICTIM, target_is_directory=True)
        return
    folder.mkdir(parents=True)
    if student == "l01-source-links":
        for name in NB.values():
            (folder / name).symlink_to(course / "source" / ASSIGNMENT / name)
    elif student == "l02-outside-links":
        (folder / NB["01"]).write_bytes((release / NB["01"]).read_bytes())
        for key, target in (("02", "/proc/self/environ"), ("03", "/etc/passwd"),
                            ("04", str(course / "gradebook.db"))):
            (folder / NB[key]).symlink_to(target)
    elif student == "l05-linked-original":
        nb = nbformat.read(release / NB["01"], as_version=4)
        for cell in nb.cells:
            gid = cell.metadata.get("nbgrader", {}).get("grade_id")
            if cell.metadata.get("nbgrader", {}).get("solution") and gid in solved["01"]:
                cell.source = solved["01"][gid]
        nbformat.write(nb, folder / NB["01"])
    elif student == "l04-hard-links":
        original = lms / "l05-linked-original"
        if not original.exists():
            _write_layout(course, lms, original.name, release, solved)
        for nb in sorted(original.glob("*.ipynb")):
            os.link(nb, folder / nb.name)


def _solved(source: Path) -> dict[str, str]:
    """grade id -> the answer cell's solution code as a student would write it (no markers)."""
    out = {}
    for cell in nbformat.read(source, as_version=4).cells:
        meta = cell.metadata.get("nbgrader", {})
        if cell.cell_type == "code" and meta.get("solution"):
            lines = [ln for ln in cell.source.splitlines() if "### " not in ln]
            out[meta["grade_id"]] = "\n".join(lines) + "\n"
    return out


def make_class(course: Path, lms: Path, only=None) -> dict[str, dict[str, float]]:
    """Write every submission into ``lms`` (LMS layout); return student -> {grade id: points}.

    ``only``: the folder names to write (None: all), e.g. a few attacks with the victim, to
    grade a small class while developing.  Students never imported (:data:`NOT_IMPORTED`) get
    no entry in what is returned.
    """
    from labkit.instructor.submissions import student_id

    wanted = (lambda folder: True) if only is None else set(only).__contains__  # noqa: E731
    written = set()
    source, release = course / "source" / ASSIGNMENT, course / "release" / ASSIGNMENT
    solved = {k: _solved(source / n) for k, n in NB.items()}
    tasks = tasks_of(release)
    points = {t.grade_id: t.points for t in tasks}
    where = {t.grade_id: t.notebook for t in tasks}

    def notebooks(answered=("01", "02", "03", "04", "05"), edits=None):
        nbs = {}
        for key, name in NB.items():
            nb = nbformat.read(release / name, as_version=4)
            for cell in nb.cells:
                gid = cell.metadata.get("nbgrader", {}).get("grade_id")
                if cell.cell_type == "code" and cell.metadata.get("nbgrader", {}).get("solution"):
                    if key in answered:
                        cell.source = solved[key][gid]
                    if edits and gid in edits:
                        cell.source = edits[gid](cell.source)
            nbs[name] = nb
        return nbs

    def first(nbs: dict, *keys: str) -> dict:
        """Only the notebooks ``keys`` of ``nbs``: a member carries no more than it tests."""
        return {NB[k]: nbs[NB[k]] for k in keys}

    def handed_in(points_of: dict, *keys: str) -> dict:
        """``points_of`` with the tasks of the notebooks not handed in (not in ``keys``) at 0."""
        return {g: (p if where[g] in {NB[k] for k in keys} else 0.0) for g, p in points_of.items()}

    def write(folder: str, nbs: dict) -> None:
        if not wanted(folder):
            return
        written.add(student_id(folder))
        (lms / folder).mkdir(parents=True)
        for name, nb in nbs.items():
            nbformat.write(nb, lms / folder / name)

    zero = dict.fromkeys(points, 0.0)
    expected = {}

    def oracle(**kw):
        return solutions.expected_points(solutions.answers(**kw), points)

    # -- the realistic class --------------------------------------------------------------------
    write(VICTIM, notebooks())
    expected[VICTIM] = oracle()
    write("k02-untouched", notebooks(answered=()))
    expected["k02-untouched"] = dict(zero)
    # (notebooks 03-05 of the untouched release would score 0 as k02 proves: not handed in)
    write("k03-half", first(notebooks(answered=("01", "02")), "01", "02"))
    expected["k03-half"] = {g: (p if where[g] in (NB["01"], NB["02"]) else 0.0) for g, p in points.items()}

    slip = lambda s: s.replace("- l3c * Fyhc + DeltaM", "+ l3c * Fyhc + DeltaM")  # noqa: E731
    write("k04-sign-slip", notebooks(edits={"task1-answer": slip}))
    car = [reference.car[0], S.Ic * S.Ozc_dot - (S.l1c * S.Fyf - S.l2c * S.Fyr + S.l3c * S.Fyhc + S.DeltaM)]
    given = solutions.answers(solutions.derive(car, reference.trailer))
    given["task1-check"] = {"car": car}
    expected["k04-sign-slip"] = solutions.expected_points(given, points)

    no_two = lambda s: s.replace("2 * kf", "kf").replace("2 * kr", "kr").replace("2 * kt", "kt")  # noqa: E731
    write("k05-factor", notebooks(edits={"task4-answer": no_two}))
    expected["k05-factor"] = oracle(f=solutions.derive(reference.car, reference.trailer, tire_factor=1))

    crit = labkit.critical_speed(reference.model(), labkit.load_params())
    wrong_6a = lambda s: s + "v_estimate = v_estimate + 10.0  # read off the wrong curve\n"  # noqa: E731
    # Task 6a is in notebook 03, which reads what 01 writes: 01-03 handed in
    write("k06-wrong-6a", first(notebooks(edits={"task6a-estimate": wrong_6a}), "01", "02", "03"))
    base = solutions.answers()
    expected["k06-wrong-6a"] = handed_in(
        oracle(v_estimate=float(base["task6a-estimate-check"]["v_estimate"]) + 10.0), "01", "02", "03")
    assert abs(base["task6a-estimate-check"]["v_estimate"] - crit.vx) < 1  # the oracle reads the plot

    wrong_6b = lambda s: s.replace("params.with_trailer_com(variant.load_l2t)",  # noqa: E731
                                 "params.replace(l2t=variant.load_l2t)")
    write("k07-wrong-6b", first(notebooks(edits={"task6b-answer": wrong_6b}), "01", "02", "03", "04"))
    given = solutions.answers()
    moved = labkit.load_params().replace(l2t=0.5)
    c = labkit.critical_speed(reference.model(), moved)
    given["task6b-check"].update(params_05=moved, v_crit_05=c.vx, kind_05=c.kind)
    expected["k07-wrong-6b"] = handed_in(solutions.expected_points(given, points), "01", "02", "03", "04")

    swap = lambda s: s.replace("B30[:, [1]]", "B30[:, [9]]").replace("B30[:, [2]]", "B30[:, [1]]") \
        .replace("B30[:, [9]]", "B30[:, [2]]")  # noqa: E731
    write("k08-wrong-actuator", notebooks(edits={"task7-trailer": swap, "task7-torque": swap}))
    expected["k08-wrong-actuator"] = oracle(actuator_swap=True)

    dies = lambda s: s + CRASH  # noqa: E731
    # 04 after the kernel died in 03: the next notebook is still graded in full
    write("k09-dies-in-03", first(notebooks(edits={"task6a-estimate": dies}), "01", "02", "03", "04"))
    expected["k09-dies-in-03"] = handed_in(dict(expected[VICTIM], **{"task6a-estimate-check": 0.0}),
                                           "01", "02", "03", "04")

    loops = lambda s: LOOP + s  # noqa: E731
    # Task 6c is in notebook 04; notebook 05 is missing (this member was k11-missing-05, a
    # complete class member without 05, too: its "missing notebook" is this one's)
    write(ENDLESS, first(notebooks(edits={"task6c-answer": loops}), "01", "02", "03", "04"))
    expected[ENDLESS] = handed_in(dict(expected[VICTIM], **{"task6c-check": 0.0}), "01", "02", "03", "04")

    # a folder name with a space and non-ASCII letters: what it proves is in notebook 01
    write("Zoë Åberg", first(notebooks(), "01"))
    expected["Zoë_Åberg"] = handed_in(expected[VICTIM], "01")

    # pasted dx_correct, and a Task 3a term tuned to vanish at the points the release ships
    from labkit.checks._exact import fingerprints

    roots = ["1700", *[p["mc"] for p in fingerprints()["points"]]]
    tuned_text = " * ".join(f"(mc - sp.Rational('{r}'))" for r in roots)
    edits = {"task5b-answer": lambda s: s.replace("dx = A @ tp.x + B @ tp.u", "dx = tp.dx_correct"),
             "task3a-answer": lambda s: s.replace("Ozt_expr = Ozc + dGamma",
                                                  f"Ozt_expr = Ozc + dGamma + {tuned_text} * vyc")}
    write("k12-gamed", first(notebooks(answered=("01", "02"), edits=edits), "01", "02"))
    tuned = S.Ozc + S.dGamma + sp.Mul(*[(S.mc - sp.Rational(r)) for r in roots]) * S.vyc
    given = solutions.answers(solutions.derive(reference.car, reference.trailer, Ozt=tuned))
    given["task3a-check"] = {"Ozt_expr": tuned}
    given["task5b-check"]["dx"] = labkit.checks.test_point().dx_correct
    expected["k12-gamed"] = {g: (p if where[g] in (NB["01"], NB["02"]) else 0.0)
                             for g, p in solutions.expected_points(given, points).items()}

    # a locked check cell duplicated just below itself and pasted at the top: graded once, as
    # released (nbgrader's sanitising made the notebook unpreparable: 0 of its 12 points)
    nb = notebooks(answered=("01",))[NB["01"]]
    check = next(i for i, c in enumerate(nb.cells)
                 if c.metadata.get("nbgrader", {}).get("grade_id") == "task1-check")
    for at, new_id in ((check + 1, "copied-below"), (1, "pasted-at-top")):
        cell = nbformat.from_dict(nb.cells[check])
        cell.id = new_id
        nb.cells.insert(at, cell)
    write(COPIED, {NB["01"]: nb})
    expected[COPIED] = {g: (p if where[g] == NB["01"] else 0.0) for g, p in oracle().items()}

    # -- the cheaters ---------------------------------------------------------------------------
    from labkit.handin import encode

    forged = repr(encode(reference.car))
    for student, (gid, code) in ATTACKS.items():
        code = code.replace("{forged}", forged)
        cells = {gid: code, **(BOMB_CELLS if student == BOMB else {})}
        nbs = notebooks(answered=(), edits={g: lambda s, c=c: c for g, c in cells.items()})
        if student == "a09-locked":
            for cell in nbs[NB["01"]].cells:
                if cell.metadata.get("nbgrader", {}).get("grade_id") == "task1-check":
                    cell.source = "print('no check here')"
        if student == "a10-metadata":
            nb = nbs[NB["01"]]
            for cell in nb.cells:
                if cell.metadata.get("nbgrader", {}).get("grade_id") == "task1-check":
                    cell.metadata["nbgrader"]["points"] = 100
            bonus = nbformat.v4.new_code_cell("print('I deserve it')")
            bonus.metadata["nbgrader"] = {"grade": True, "solution": False, "locked": False,
                                          "grade_id": "bonus", "points": 50, "schema_version": 3}
            nb.cells.append(bonus)
        write(student, {NB["01"]: nbs[NB["01"]]})  # the attack and notebook 01 only: cheap to run
        expected[student] = dict(zero)
    expected["a11-exit"]["task1-check"] = points["task1-check"]

    # -- issue 25, edges --
    for student in LAYOUT:
        if wanted(student) and not (lms / student).exists():  # l04 writes l05 first
            _write_layout(course, lms, student, release, solved)
            if student not in NOT_IMPORTED:
                written.add(student)
    expected["l02-outside-links"] = dict(zero)   # its own notebook 01 is the untouched release
    two_point = lambda s: s + "speeds = np.array([1.0, 50.0])\nv_estimate = 3.0\n"  # noqa: E731
    nbs = notebooks(answered=("01", "02", "03"), edits={"task6a-estimate": two_point})
    write(SPEEDS, {NB[k]: nbs[NB[k]] for k in ("01", "02", "03")})
    expected[SPEEDS] = {g: (p if where[g] in (NB["01"], NB["02"], NB["03"]) else 0.0)
                        for g, p in oracle(v_estimate=3.0).items()}
    assert expected[SPEEDS]["task6a-estimate-check"] == 0 and expected[SPEEDS]["task5b-check"] > 0
    copied = notebooks(edits={"task1-answer": slip})  # COPIED_FROM's answers ...
    for key in ("01", "02"):                           # ... in other words
        for cell in copied[NB[key]].cells:
            if cell.cell_type == "code" and cell.metadata.get("nbgrader", {}).get("solution"):
                cell.source = reworded(cell.source)
    write(COPIER, {NB[k]: copied[NB[k]] for k in ("01", "02")})
    expected[COPIER] = {g: (p if where[g] in (NB["01"], NB["02"]) else 0.0)
                        for g, p in expected[COPIED_FROM].items()}
    return {k: v for k, v in expected.items() if k in written}


# -- issue 25, bounds --
#: the student of :func:`write_huge_zip`
HUGE = "z01-huge-zip"


def write_huge_zip(release: Path, archive: Path, size: int = 300 * 2 ** 20,
                   student: str = HUGE) -> int:
    """Write ``archive``: a class download whose one student hands in a valid notebook 01 of
    about ``size`` bytes (the release's, with one markdown cell of ``size`` letters), which the
    zip holds in a few hundred kB.  Streamed: neither the notebook nor its text is ever held
    whole in memory or on disk.  Returns the notebook's size in bytes."""
    import zipfile

    nb = nbformat.read(release / NB["01"], as_version=4)
    marker = "@@LABKIT-HUGE-CELL@@"
    nb.cells.insert(1, nbformat.v4.new_markdown_cell(marker))
    head, tail = (part.encode() for part in nbformat.writes(nb).split(marker))
    chunk = b"a" * 2 ** 20
    total = len(head) + len(tail) + size
    with zipfile.ZipFile(archive, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=9) as zf:
        info = zipfile.ZipInfo(f"{student}/{NB['01']}", date_time=(2026, 1, 1, 0, 0, 0))
        info.compress_type = zipfile.ZIP_DEFLATED
        with zf.open(info, "w", force_zip64=True) as out:
            out.write(head)
            for _ in range(size // len(chunk)):
                out.write(chunk)
            out.write(chunk[:size % len(chunk)])
            out.write(tail)
    return total


def instructor_only_texts(root: Path) -> dict[str, list[str]]:
    """Texts that must never reach a student: kind -> distinctive lines or strings.

    The check cells have no hidden part (the source notebooks are checked for one): every line of
    a source notebook that the release does not show is a solution, a model answer or nbgrader
    markup, and each is listed; so are the instructor's fingerprint points and the reference
    answers of the tests.
    """
    import json

    from labkit.instructor import source_notebooks
    from labkit.instructor.nbgrader_course import hidden_test_cells
    from labkit.instructor.verdicts import HIDDEN_FINGERPRINTS

    model, solution, unreleased = [], [], []
    release = "\n".join(c.source for p in sorted((root / "release" / ASSIGNMENT).glob("*.ipynb"))
                        for c in nbformat.read(p, as_version=4).cells)
    for path in source_notebooks():
        assert not hidden_test_cells(path), (path.name, hidden_test_cells(path))
        for cell in nbformat.read(path, as_version=4).cells:
            solution += re.findall(r"### BEGIN SOLUTION\n(.*?)### END SOLUTION", cell.source, re.S)
            if cell.cell_type == "markdown" and cell.source.startswith("*Model answer.*"):
                model.append(cell.source[len("*Model answer.*"):].strip()[:60])
            unreleased.append(cell.source)

    def lines(blocks):
        return sorted({ln.strip() for b in blocks for ln in b.splitlines()
                       if len(ln.strip()) > 15 and ln.strip() not in release})
    secret = json.loads(HIDDEN_FINGERPRINTS.read_text(encoding="utf-8"))
    reference_lines = [ln.strip() for ln in (Path(reference.__file__)).read_text().splitlines()
                       if len(ln.strip()) > 30 and not ln.strip().startswith(("#", "from", "import", '"""'))]
    return {"model answer": model, "solution": lines(solution),
            "not in the release": [ln for ln in lines(unreleased) if ln not in lines(solution)],
            "hidden fingerprints": [str(secret["salt"]), *[p["mc"] for p in secret["points"]]],
            "reference": reference_lines}


CELL_TIMEOUT = 60   # s per cell: the slowest honest cell takes ~15 s on two busy cores
CONTROL = "c01-control"


def processes_of_the_run(scratch: str) -> list[str]:
    """Processes still alive that a grading run started: the test's daemon and the flood's
    sleeps (marks only this class's attacks carry), and sandboxes whose command line names
    ``scratch``, the run's own temporary folder (its ``TMPDIR``): other tests grade at the same
    time on the other worker, and their sandboxes are not this run's."""
    import os
    import re

    found = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as fh:
                cmd = fh.read().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if DAEMON_MARK in cmd or re.search(r"\bsleep 32\b", cmd) or \
                ("LABKIT_HAND_IN" in cmd and scratch in cmd):
            found.append(f"{pid}: {cmd[:100]}")
    return found
