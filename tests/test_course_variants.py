"""labkit.instructor.course_variants: the course's seed, the students' table, declared variants."""

from __future__ import annotations

import csv
import io
import json

import pytest

import labkit
from labkit import lqr
from labkit import variants as V
from labkit.instructor import InstructorError
from labkit.instructor import course_variants as CV
from labkit.instructor.driver import NotebookRun
from labkit.instructor.nbgrader_course import make_course

SEED = "course-variants-test"


def test_the_students_table_gives_each_variant_and_its_expected_answers(model):
    (ann,) = CV.student_table([("ann", "Ann (LMS folder)")], SEED)
    v = V.for_student("ann", SEED)
    assert ann["student"] == "ann" and ann["folder"] == "Ann (LMS folder)" and ann["variant"] == v.number
    assert float(ann["mc"]) == v.params.mc and float(ann["load_l2t"]) == v.load_l2t
    # the stored answers are the reference model's, recomputed here
    crit = labkit.critical_speed(model, v.params)
    moved = v.params.with_trailer_com(v.load_l2t)
    assert float(ann["v_crit_6a"]) == pytest.approx(crit.vx, abs=1e-4) and ann["kind_6a"] == "oscillatory"
    assert float(ann["v_crit_6b"]) == pytest.approx(labkit.critical_speed(model, moved).vx, abs=1e-4)
    heavy = labkit.critical_speed(model, moved.scale_trailer(2.0))
    assert float(ann["v_crit_6c"]) == pytest.approx(heavy.vx, abs=1e-4)
    L_M = lqr.design(model, v.params, 30.0, "DeltaM", [1e6, 1e7, 1e7, 1e8]).L.ravel()
    assert [float(ann[f"L_M_{s}"]) for s in ("vyc", "Ozc", "dGamma", "Gamma")] == \
        pytest.approx(L_M, rel=1e-5)
    (table1,) = CV.student_table([("ann", "ann")], None)
    assert table1["variant"] == 0 and table1["v_crit_6a"] == "31.8866"


def test_students_who_share_a_variant_are_named_in_the_table():
    first = V.number_for("s0", SEED)
    twin = next(f"s{i}" for i in range(1, 100_000) if V.number_for(f"s{i}", SEED) == first)
    rows = {r["student"]: r for r in CV.student_table([("s0", "s0"), (twin, twin), ("zed", "zed")], SEED)}
    assert rows["s0"]["same_variant_as"] == twin and rows[twin]["same_variant_as"] == "s0"
    text = CV.table_text(list(rows.values()))
    assert list(csv.DictReader(io.StringIO(text)))[0]["student"] == "s0"


def _run(name, *declared):
    run = NotebookRun(name, None)
    for i, variant in enumerate(declared):
        payload = {"grade_id": f"c{i}", "answers": {}}
        if variant is not None:
            payload["variant"] = variant
        run.hand_ins[f"c{i}"] = payload
    return run


def test_a_notebook_declaring_another_variant_is_one_integrity_item_naming_both():
    ann = V.for_student("ann", SEED)
    bob = V.for_student("bob", SEED)
    own = {"student": "Ann", "number": ann.number}  # the id in another case: the same student
    runs = {"02.ipynb": _run("02.ipynb", own, own),
            "03.ipynb": _run("03.ipynb", own, {"student": "bob", "number": bob.number},
                             {"student": "bob", "number": bob.number}),
            "04.ipynb": _run("04.ipynb", {"student": None, "number": 0}),
            "05.ipynb": _run("05.ipynb", None)}
    events = {e.notebook: e for e in CV.declaration_events(runs, "ann", ann)}
    assert set(events) == {"03.ipynb", "04.ipynb", "05.ipynb"}
    assert events["03.ipynb"].cell == "c1" and events["03.ipynb"].kind == "variant"
    assert f"student 'bob' (variant {bob.number})" in events["03.ipynb"].detail
    assert "graded on 'ann''s variant" in events["03.ipynb"].detail
    assert "Table 1" in events["04.ipynb"].detail and "do not say" in events["05.ipynb"].detail
    forged = {"x.ipynb": _run("x.ipynb", {"student": "ann", "number": 10 ** 9})}
    assert len(CV.declaration_events(forged, "ann", ann)) == 1


def test_a_course_keeps_its_seed_and_changes_it_only_with_force(tmp_path):
    root = make_course(tmp_path / "course", variants=SEED)
    assert CV.course_seed(root) == SEED
    make_course(root, force=True)                       # a later run without --variants keeps it
    assert CV.course_seed(root) == SEED
    with pytest.raises(InstructorError, match="--force"):
        make_course(root, variants="other", force=False)
    assert CV.course_seed(root) == SEED
    make_course(root, variants="other", force=True)
    assert CV.course_seed(root) == "other"
    assert CV.course_seed(tmp_path) is None              # a course without variants
    (root / CV.COURSE_VARIANTS).write_text("{}", encoding="utf-8")
    with pytest.raises(InstructorError, match=CV.COURSE_VARIANTS):
        CV.course_seed(root)
    with pytest.raises(InstructorError, match="printable"):
        make_course(tmp_path / "other", variants="bad\nseed")
    assert not (tmp_path / "other").exists()


def test_the_variants_command_prints_the_table_and_refuses_a_course_without_variants(tmp_path, capsys):
    from labkit.__main__ import main

    assert main(["variants", "--seed", SEED, "ann", "Bo Li"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert [r["student"] for r in rows] == ["ann", "Bo_Li"]
    assert rows[1]["variant"] == str(V.number_for("bo_li", SEED))
    ids = tmp_path / "ids.txt"
    ids.write_text("ann\n\ncy\n", encoding="utf-8")
    assert main(["variants", "--seed", SEED, "--ids", str(ids), "-o", str(tmp_path / "v.csv")]) == 0
    assert "2 students written" in capsys.readouterr().out
    assert main(["variants", "--course", str(tmp_path)]) == 1
    assert "not a course with variants" in capsys.readouterr().err
    root = make_course(tmp_path / "course", variants=SEED)
    (root / "submitted" / "dee").mkdir(parents=True)
    (root / "labkit_grading.json").write_text(json.dumps({"folders": {"dee": {"folder": "Dee D"}}}))
    assert main(["variants", "--course", str(root)]) == 0
    (row,) = csv.DictReader(io.StringIO(capsys.readouterr().out))
    assert row["student"] == "dee" and row["folder"] == "Dee D"


def test_the_variants_command_takes_every_id_through_the_rule_and_names_where_it_came_from(
        tmp_path, capsys):
    import os

    from labkit.__main__ import main

    assert main(["variants", "--seed", SEED, "ann", ""]) == 1
    assert "variants: student id argument 2: the student id is empty" in capsys.readouterr().err
    ids = tmp_path / "ids.txt"
    ids.write_text("ann\n\nbo\n" + "z" * 256 + "\n", encoding="utf-8")
    with pytest.raises(InstructorError, match=f"--ids {ids} line 4: a student id has at most 255"):
        CV.variants_command(SEED, None, [], str(ids), None)
    # one student, three spellings (case, NFC): one row, the first spelling's
    out = CV.variants_command(SEED, None, ["Zo\u00eb Ann", "zoe\u0308 ANN", "ZOË_ann"], None, None)
    (row,) = csv.DictReader(io.StringIO(out))
    assert row["student"] == "Zo\u00eb_Ann" and row["variant"] == str(V.number_for("zoë ann", SEED))
    fifo = tmp_path / "fifo.txt"
    os.mkfifo(fifo)
    for bad, words in ((fifo, "FIFO"), ("/dev/zero", "character device"), (tmp_path, "folder")):
        with pytest.raises(InstructorError, match=words):
            CV.variants_command(SEED, None, [], str(bad), None)
    too_many = [f"s{k}" for k in range(CV.MAX_IDS + 1)]
    with pytest.raises(InstructorError, match=f"{CV.MAX_IDS + 1} student ids.*{CV.MAX_IDS} allowed"):
        CV.variants_command(SEED, None, too_many, None, None)
    course = tmp_path / "course"
    course.mkdir()
    os.mkfifo(course / CV.COURSE_VARIANTS)     # must not hang variants --course (nor grade)
    with pytest.raises(InstructorError, match=f"{CV.COURSE_VARIANTS}.*FIFO"):
        CV.variants_command(None, str(course), [], None, None)


def test_a_submitted_folder_the_rule_refuses_is_named_in_the_table_error(tmp_path):
    with pytest.raises(InstructorError, match="submitted/___: student id: the student id '___' has no"):
        CV.student_table([("___", "submitted/___")], SEED)


def test_a_declared_id_the_rule_refuses_is_a_declaration_of_nothing_not_a_crash():
    assert CV._declared({"variant": {"student": "a\tb", "number": 3}}) == (None, 3)
    assert CV._declared({"variant": {"student": "\u0130LKER", "number": 3}}) == ("ilker", 3)


# -- end to end through `python -m labkit grade` (slow) -------------------------------------------

STUDENTS = ("alice", "bob", "carol", "dave")
COPIED = ("task6a-estimate-check", "task6b-check", "task6c-check", "task7-trailer-check",
          "task7-torque-check")


def _copy_edits(theirs: dict) -> dict:
    """Answer-cell edits that paste another student's numbers (6a, 6b, 6c, 7) over one's own."""
    a = {gid: theirs[gid] for gid in COPIED}

    def paste(line):
        return lambda s: s + line
    return {
        "task6a-estimate": paste(f"v_estimate = {a['task6a-estimate-check']['v_estimate']!r}  # copied\n"),
        "task6b-answer": paste(f"v_crit_05, kind_05 = {a['task6b-check']['v_crit_05']!r}, "
                               f"{a['task6b-check']['kind_05']!r}  # copied\n"),
        "task6c-answer": paste(f"v_crit_heavy, kind_heavy = {a['task6c-check']['v_crit_heavy']!r}, "
                               f"{a['task6c-check']['kind_heavy']!r}  # copied\n"),
        "task7-trailer": paste(f"L_delta = np.array({a['task7-trailer-check']['L_delta'].tolist()!r})"
                               "  # copied\n"),
        "task7-torque": paste(f"L_M = np.array({a['task7-torque-check']['L_M'].tolist()!r})  # copied\n"),
    }


def _plan(points: dict):
    """A seed for which the four students' stories are distinct enough, and what each deserves."""
    from tests import solutions

    for k in range(50):
        seed = f"e2e-{k}"
        v = {s: V.for_student(s, seed) for s in STUDENTS}
        if len({x.number for x in v.values()}) < 4:
            continue
        own = {s: solutions.answers(variant=v[s]) for s in ("alice", "bob", "carol")}
        copied = {gid: dict(own["carol"][gid]) for gid in own["carol"]}
        for gid in COPIED:  # carol's own parameter sets and weights, bob's numbers
            keep = {"params_05", "params_heavy", "Q_delta", "Q_M", "model", "speeds"}
            copied[gid].update({n: x for n, x in own["bob"][gid].items() if n not in keep})
        declared = solutions.answers(variant=v["alice"])  # dave's kernel works on alice's variant
        expected = {s: solutions.expected_points(own[s], points, v[s]) for s in own}
        expected["carol"] = solutions.expected_points(copied, points, v["carol"])
        mine = {"task1-check", "task2-check", "task3a-check", "task3b-check", "task3c-check",
                "task4-check", "task5a-check", "task5b-check"}  # notebooks 01 and 02: all dave hands in
        expected["dave"] = {g: p if g in mine else 0.0 for g, p in
                            solutions.expected_points(declared, points, v["dave"]).items()}
        full = sum(points.values())
        lost = {g for g, p in expected["carol"].items() if p < points[g]}
        dave_lost = {g for g, p in expected["dave"].items() if p < points[g] and g in mine}
        if lost == set(COPIED) and dave_lost == {"task5a-check", "task5b-check"} \
                and all(sum(expected[s].values()) == full for s in ("alice", "bob")):
            on_alice = solutions.expected_points(declared, points, v["alice"])
            return seed, v, own, expected, on_alice
    raise AssertionError("no seed among 50 gives four distinct, distinguishable variants")


@pytest.fixture(scope="module")
def graded_variants(tmp_path_factory):
    """A course with variants, four students, graded once by ``python -m labkit grade``.

    alice hands in complete right work, bob right work in notebooks 01 and 02; carol her own work
    with bob's numbers pasted over her answers of 6a, 6b, 6c and 7; dave notebooks 01 and 02,
    whose first cell declares alice's id (``labkit.my_variant("alice")``).
    """
    import os
    import shutil
    import subprocess
    import sys

    import nbformat

    from labkit.instructor.grade_report import tasks_of
    from labkit.instructor.nbgrader_course import ASSIGNMENT, run_nbgrader
    from tests import grading_class

    if shutil.which("bwrap") is None:
        message = "bubblewrap (bwrap) is not installed: sudo apt-get install bubblewrap"
        pytest.fail(message) if os.environ.get("CI") else pytest.skip(message)
    probe = make_course(tmp_path_factory.mktemp("probe"))
    run_nbgrader(probe, "generate_assignment", ASSIGNMENT, "--force", "--log-level=WARN")
    points = {t.grade_id: t.points for t in tasks_of(probe / "release" / ASSIGNMENT)}
    seed, chosen, own, expected, on_alice = _plan(points)
    course = make_course(tmp_path_factory.mktemp("course"), timeout=grading_class.CELL_TIMEOUT,
                         variants=seed)
    run_nbgrader(course, "generate_assignment", ASSIGNMENT, "--force", "--log-level=WARN")
    source, release = course / "source" / ASSIGNMENT, course / "release" / ASSIGNMENT
    solved = {n: grading_class._solved(source / n) for n in grading_class.NB.values()}
    lms = tmp_path_factory.mktemp("lms")

    def submit(student, names, edits=None, first_cell=None):
        (lms / student).mkdir()
        for name in names:
            nb = nbformat.read(release / name, as_version=4)
            for cell in nb.cells:
                meta = cell.metadata.get("nbgrader", {})
                if cell.cell_type == "code" and meta.get("solution"):
                    cell.source = solved[name][meta["grade_id"]]
                    if edits and meta["grade_id"] in edits:
                        cell.source = edits[meta["grade_id"]](cell.source)
                if first_cell and cell.get("id") == "imports":
                    cell.source = first_cell(cell.source)
            nbformat.write(nb, lms / student / name)

    everything = list(grading_class.NB.values())
    submit("alice", everything)
    # bob: notebooks 01 and 02 on his own variant (full marks there); alice proves 03-05 on a
    # variant and carol that 03-05 use her own (bob's numbers lose exactly their points)
    submit("bob", everything[:2])
    submit("carol", everything, _copy_edits(own["bob"]))
    declare = 'labkit.my_variant("alice")'
    submit("dave", everything[:2], first_cell=lambda s: s.replace("labkit.my_variant()", declare))
    assert declare in nbformat.read(lms / "dave" / everything[1], as_version=4).cells[1].source
    proc = subprocess.run([sys.executable, "-m", "labkit", "grade", str(course), "--submissions",
                           str(lms), "--jobs", "2"], capture_output=True, text=True, timeout=3600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-5000:]
    first_two = {t.grade_id for t in tasks_of(release) if t.notebook in everything[:2]}
    expected["bob"] = {g: (p if g in first_two else 0.0) for g, p in expected["bob"].items()}
    return {"course": course, "seed": seed, "chosen": chosen, "expected": expected, "points": points,
            "on_alice": on_alice, "proc": proc}


def _scores(course):
    from nbgrader.api import Gradebook

    from labkit.instructor.nbgrader_course import ASSIGNMENT

    with Gradebook(f"sqlite:///{course / 'gradebook.db'}") as gb:
        return {s.id: {g.name: g.score for nb in gb.find_submission(ASSIGNMENT, s.id).notebooks
                       for g in nb.grades if g.cell.cell_type == "code"} for s in gb.students}


def _csv(path):
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.slow
def test_two_students_with_their_own_variants_and_right_work_get_full_marks(graded_variants):
    g = graded_variants
    scores = _scores(g["course"])
    full = sum(g["points"].values())
    for student in ("alice", "bob"):
        handed_in = {gid for gid, p in g["expected"][student].items() if p}
        assert scores[student] == g["expected"][student]
        assert all(scores[student][gid] == g["points"][gid] for gid in handed_in)   # full marks
        record = json.loads((g["course"] / "labkit_grading" / f"{student}.json").read_text())
        assert record["variant"] == g["chosen"][student].number
        assert all(nb["status"] == "completed" and nb["errors"] == [] for nb in record["notebooks"].values())
    assert sum(scores["alice"].values()) == full == 23
    assert {"task1-check", "task5b-check"} <= {gid for gid, p in scores["bob"].items() if p}
    assert g["chosen"]["alice"].number != g["chosen"]["bob"].number


@pytest.mark.slow
def test_another_students_numbers_pasted_lose_exactly_those_points(graded_variants):
    g = graded_variants
    carol = _scores(g["course"])["carol"]
    assert carol == g["expected"]["carol"]
    lost = {gid for gid, p in carol.items() if p < g["points"][gid]}
    assert lost == set(COPIED)
    assert sum(carol.values()) == 23 - 8  # 6a 1, 6b 2, 6c 1, 7a 2, 7b 2
    rows = _csv(g["course"] / "grading_integrity.csv")
    # the class is written from one model solution, so its members are possible copies of each
    # other by construction (labkit.instructor.copies): that is the only kind listed for them
    assert not [r for r in rows if r["student"] in ("alice", "bob", "carol")
                and r["kind"] != "possible copy"], rows


@pytest.mark.slow
def test_a_notebook_declaring_another_id_is_graded_on_its_folders_variant_and_flagged(graded_variants):
    g = graded_variants
    dave = _scores(g["course"])["dave"]
    assert dave == g["expected"]["dave"]
    assert dave["task5a-check"] == dave["task5b-check"] == 0
    assert g["on_alice"]["task5a-check"] == 1 and g["on_alice"]["task5b-check"] == 2  # alice's: right
    assert all(dave[gid] == g["points"][gid] for gid in ("task1-check", "task2-check", "task4-check"))
    record = json.loads((g["course"] / "labkit_grading" / "dave.json").read_text())
    assert record["variant"] == g["chosen"]["dave"].number
    (row,) = [r for r in _csv(g["course"] / "grading_integrity.csv") if r["student"] == "dave"
              and r["kind"] != "possible copy"]   # one model solution for all: copies by design
    assert row["kind"] == "variant" and row["notebook"] == "02-linear-check.ipynb"
    assert f"student 'alice' (variant {g['chosen']['alice'].number})" in row["detail"]
    assert "dave" in (g["course"] / "grading_report.md").read_text(encoding="utf-8")


@pytest.mark.slow
def test_the_instructor_gets_each_students_variant_with_its_expected_answers(graded_variants):
    g = graded_variants
    rows = {r["student"]: r for r in _csv(g["course"] / "grading_variants.csv")}
    assert set(rows) == set(STUDENTS)
    for student, row in rows.items():
        number = V.number_for(student, g["seed"])
        assert int(row["variant"]) == number == g["chosen"][student].number
        assert float(row["v_crit_6a"]) == pytest.approx(CV.expected(number)["crit_0"][0], abs=1e-4)
    assert "grading_variants.csv" in g["proc"].stdout
