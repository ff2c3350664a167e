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
    assert f"graded on 'ann''s variant" in events["03.ipynb"].detail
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
