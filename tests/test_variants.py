"""Per-student parameter variants (labkit.variants): the pool's story, the choice, the session.

The pool's four story conditions are checked here for the variants of 200 student ids with the
reference model and labkit's exact critical-speed method (written out again, not taken from the
generator), and each variant's ``dx_correct`` against the independent derivation of
``tests/mechanics.py`` (sympy.physics.mechanics).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

import labkit
from labkit import checks, lqr
from labkit import variants as V
from tests import mechanics

SEED = "tsfs02-test-course"
IDS = [f"student{i:03d}" for i in range(200)]
Q_DELTA, Q_M = [1, 10, 10, 100], [1e6, 1e7, 1e7, 1e8]  # notebook 05's suggested weights


@pytest.fixture(autouse=True)
def _no_session(monkeypatch, tmp_path):
    """Every test starts without a chosen variant, a seed, an id or a saved id file."""
    for name in (V.SEED_VARIABLE, V.STUDENT_VARIABLE, V.HUB_VARIABLE):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setattr(V, "_session", None)
    monkeypatch.chdir(tmp_path)


# -- the pool ---------------------------------------------------------------------------------

def test_for_200_ids_the_labs_story_holds_by_the_exact_critical_speed_method(model):
    numbers = set()
    for sid in IDS:
        v = V.for_student(sid, SEED)
        numbers.add(v.number)
        p, where = v.params, f"{sid} (variant {v.number})"
        assert p.l2t == 0.0, where
        crit = labkit.critical_speed(model, p, v_max=200.0)
        assert crit.kind == "oscillatory" and 20.0 <= crit.vx <= 45.0, (where, crit)  # Task 6a
        moved = p.with_trailer_com(v.load_l2t)
        assert moved.Lt == pytest.approx(p.Lt, rel=1e-12) and v.load_l2t > 0, where
        loaded = labkit.critical_speed(model, moved, v_max=200.0)
        assert loaded.kind == "divergent" and loaded.vx <= 50.0, (where, loaded)       # Task 6b
        heavy = labkit.critical_speed(model, moved.scale_trailer(2.0), v_max=200.0)
        heavy_0 = labkit.critical_speed(model, p.scale_trailer(2.0), v_max=200.0)
        assert heavy.vx < loaded.vx and heavy_0.vx < crit.vx, where                     # Task 6c
        for actuator, Q in (("delta_t", Q_DELTA), ("DeltaM", Q_M)):                        # Task 7
            design = lqr.design(model, p, 30.0, actuator, Q)
            assert lqr.fixed_gain_critical_speed(model, p, design, 50.0) is None, (where, actuator)
    assert len(numbers) >= 150  # 200 ids over 500 variants: about 165 distinct, never a handful


def test_each_variants_dx_correct_is_the_independent_derivation_at_its_parameters():
    tp = checks.test_point(V.variant(0))
    for sid in IDS:
        v = V.for_student(sid, SEED)
        A, B = mechanics.linear_state_space(v.params, tp.vx)
        exact = A @ tp.x + B @ tp.u
        # two derivations in floating point: agreement to rounding (1e-9 relative leaves room
        # for a few hundred ulps of the matrix solves), where a changed term would be off by %
        np.testing.assert_allclose(v.dx_correct, exact, rtol=1e-9, atol=0, err_msg=sid)
    assert np.allclose(V.variant(0).dx_correct, [-72.5829, -396.7133, 396.6950, 1.0])  # the course's


#: how far a regenerated number may be from the committed one, relative.  The drawn parameters
#: are rounded data-sheet values and products of them (exact in IEEE arithmetic: compared
#: exactly); dx_correct, the critical speeds and the LQR gains come out of LAPACK, whose kernels
#: OpenBLAS picks for the CPU at run time, so their last digits differ between machines
#: (measured: 6.5e-15 relative for dx_correct under SkylakeX against the committed Haswell
#: file).  1e-10 leaves four decades for the Riccati gains' conditioning, while any change of
#: the generator (another rounding, test point, weight or design speed) moves them by far more.
REGENERATED_RTOL = 1e-10


def _differences(got, want, where="", rtol=REGENERATED_RTOL):
    """Where two JSON trees differ: structure, text and whole numbers exactly, floats to rtol."""
    if isinstance(want, float) or isinstance(got, float):
        ok = isinstance(got, (int, float)) and isinstance(want, (int, float)) and \
            not isinstance(got, bool) and abs(got - want) <= rtol * abs(want)
        return [] if ok else [f"{where}: {got!r} != {want!r}"]
    if isinstance(want, dict):
        if not isinstance(got, dict) or set(got) != set(want):
            return [f"{where}: keys {sorted(got) if isinstance(got, dict) else got!r} != {sorted(want)}"]
        return [d for k in want for d in _differences(got[k], want[k], f"{where}.{k}", rtol)]
    if isinstance(want, list):
        if not isinstance(got, list) or len(got) != len(want):
            return [f"{where}: {got!r} != {want!r}"]
        return [d for k, (g, w) in enumerate(zip(got, want, strict=True))
                for d in _differences(g, w, f"{where}[{k}]", rtol)]
    return [] if got == want and type(got) is type(want) else [f"{where}: {got!r} != {want!r}"]


def test_the_comparison_of_regenerated_data_can_fail():
    assert _differences({"a": [1, 2.0]}, {"a": [1, 2.0 * (1 + 1e-13)]}) == []
    assert _differences({"a": [1, 2.0]}, {"a": [1, 2.0 * (1 + 1e-8)]}) != []
    assert _differences({"a": [2, 2.0]}, {"a": [1, 2.0]}) != []          # a whole number: exact
    assert _differences({"a": "x"}, {"a": "y"}) != [] and _differences({"a": 1}, {"b": 1}) != []
    assert _differences([1.0], [1.0, 2.0]) != [] and _differences(True, 1) != []


def test_the_pool_is_what_its_generator_makes_from_the_reference():
    from tests import make_variants

    pool, expected = make_variants.build(n=4)
    committed = json.loads(V.POOL_FILE.read_text(encoding="utf-8"))
    for row in committed["variants"][:4]:      # number, parameters, load: exact, not computed
        assert row[:3] == pool["variants"][row[0] - 1][:3]
    assert _differences(committed["variants"][:4], pool["variants"], "variants") == []
    assert _differences({k: v for k, v in committed.items() if k != "variants"},
                        {k: v for k, v in pool.items() if k != "variants"}, "pool") == []
    from labkit.instructor.course_variants import expected as stored

    for n in range(5):
        assert _differences(stored(n), expected["variants"][str(n)], f"expected[{n}]") == []


def test_the_release_data_holds_parameters_and_dx_correct_only_never_an_expected_answer():
    from labkit.instructor.course_variants import expected

    pool = json.loads(V.POOL_FILE.read_text(encoding="utf-8"))
    assert set(pool) == {"format", "version", "generator", "seed", "names", "table1", "variants"}
    assert all(len(row) == 4 and len(row[1]) == 12 and len(row[3]) == 4 for row in pool["variants"])
    shipped = set()
    for path in V.POOL_FILE.parent.glob("*.json"):
        shipped |= set(_numbers(json.loads(path.read_text(encoding="utf-8"))))
    answers = []
    for n in range(V.pool_size() + 1):
        e = expected(n)
        answers += [e[k][0] for k in ("crit_0", "crit_load", "crit_heavy")] + e["L_delta"] + e["L_M"]
    found = [x for x in answers if any(abs(x - y) <= 1e-6 * abs(x) for y in shipped)]
    assert found == [], found[:5]
    assert not list(V.POOL_FILE.parent.glob("*expected*"))


def _numbers(tree):
    if isinstance(tree, bool):
        return
    if isinstance(tree, (int, float)):
        yield float(tree)
    elif isinstance(tree, dict):
        for value in tree.values():
            yield from _numbers(value)
    elif isinstance(tree, list):
        for value in tree:
            yield from _numbers(value)


# -- choosing a variant -------------------------------------------------------------------------

def test_a_students_variant_is_fixed_by_seed_and_id_never_table_1_and_ignores_case():
    n = V.number_for("Zoë Åberg", SEED)
    assert 1 <= n <= V.pool_size() == 500
    assert V.number_for("zoë_åberg", SEED) == V.number_for("ZOË ÅBERG", SEED) == n
    assert V.for_student("Zoë Åberg", SEED).student == "Zoë_Åberg"  # as the grader names the folder
    moved = sum(V.number_for(s, "another course") != V.number_for(s, SEED) for s in IDS)
    assert moved >= 190  # another course's seed gives (nearly) everyone another variant
    with pytest.raises(ValueError, match="seed"):
        V.number_for("ann", "")
    with pytest.raises(ValueError, match="student id"):
        V.number_for("   ", SEED)


# -- the student id rule (one rule for every source of an id) ---------------------------------

def test_the_id_rule_normalises_unicode_first_so_every_spelling_of_a_name_is_one_student():
    composed, decomposed = "Zo\u00eb \u00c5berg", "Zoe\u0308 A\u030aberg"   # typed / macOS
    assert composed != decomposed
    assert V.student_id(decomposed) == V.student_id(composed) == "Zo\u00eb_\u00c5berg"
    assert V.number_for(decomposed, SEED) == V.number_for(composed, SEED)
    # marks NFC cannot compose stay with their letter (Devanagari vowel sign i, U+093F)
    assert V.student_id("\u0905\u0928\u093f\u0932 K") == "\u0905\u0928\u093f\u0932_K"
    assert V.student_id("  ann / lee ") == "ann_lee" and V.student_id(".bo.") == "bo"


def test_ids_are_compared_without_case_and_dotted_capital_i_is_i():
    # casefold alone gives "i" + U+0307 for U+0130; the rule folds it to "i" as it folds "I"
    spellings = ["\u0130lker", "I\u0307lker", "ILKER", "ilker", "Ilker"]
    assert {V._key(s) for s in spellings} == {"ilker"}
    assert len({V.number_for(s, SEED) for s in spellings}) == 1
    assert V.student_id("\u0130lker") == "\u0130lker"        # the id shown keeps its spelling
    assert V._key("\u0131lker") == "\u0131lker"              # dotless ı is a letter of its own
    assert V.number_for("\u0131lker", SEED) != V.number_for("ilker", SEED)
    assert V._key("STRASSE") == V._key("stra\u00dfe") == "strasse"


def test_plain_ascii_ids_keep_their_variant_numbers():
    # the hash of the rule's key: for ASCII ids it is the key of before (lower case, runs of
    # other characters as one _), so the committed tables and earlier courses keep their numbers
    import hashlib

    for sid in ["ann", "Bo Li", "student042", "j.doe@uni.se", "x--y", "A  B"]:
        key = V.student_id(sid).lower()
        digest = hashlib.sha256(f"labkit-variant\n{SEED}\n{key}".encode()).digest()
        assert V.number_for(sid, SEED) == 1 + int.from_bytes(digest[:8], "big") % 500, sid


@pytest.mark.parametrize("bad, words", [
    ("", "is empty"), ("   ", "is empty"), ("_-_", "no letter or digit"), ("!!!", "no letter or digit"),
    ("a" * 256, "at most 255 characters, got 256"), ("ann\nbob", "more than one line"),
    ("ann\u2028bob", "more than one line"), ("ann\tbob", "U+0009"), ("ann\x00", "U+0000"),
])
def test_the_id_rule_refuses_what_cannot_be_an_id_and_names_the_source(bad, words):
    with pytest.raises(ValueError) as info:
        V.student_id(bad, "SOMEWHERE")
    assert str(info.value).startswith("SOMEWHERE: ") and words in str(info.value)
    with pytest.raises(ValueError, match="student id"):
        V.number_for(bad, SEED)
    assert V.student_id("a" * 255) == "a" * 255         # the limit itself is an id


def test_every_source_of_an_id_names_itself_when_it_is_refused(monkeypatch):
    from labkit.errors import LabSetupError

    monkeypatch.setenv(V.SEED_VARIABLE, SEED)
    for variable in (V.STUDENT_VARIABLE, V.HUB_VARIABLE):
        monkeypatch.setenv(variable, "x" * 300)
        with pytest.raises(LabSetupError, match=f"{variable}: a student id has at most 255"):
            labkit.my_variant()
        monkeypatch.delenv(variable)
    with pytest.raises(ValueError, match=r"my_variant\(student\): the student id is empty"):
        labkit.my_variant("")
    monkeypatch.setattr("builtins.input", lambda prompt: "y" * 300)
    with pytest.raises(ValueError, match="typed: a student id has at most 255.*not cut"):
        labkit.my_variant()
    assert not (V.Path.cwd() / V.STUDENT_FILE).exists()     # a refused id is not saved
    (V.Path.cwd() / V.STUDENT_FILE).write_text("ann\nbob\n", encoding="utf-8")
    with pytest.raises(ValueError) as info:
        labkit.my_variant()
    assert f"{V.STUDENT_FILE}: the student id 'ann\\nbob' is more than one line" in str(info.value)
    (V.Path.cwd() / V.STUDENT_FILE).write_text("  Ann Lee\n", encoding="utf-8")
    assert labkit.my_variant().student == "Ann_Lee"           # one line, its line end is fine


def test_a_saved_id_file_that_is_not_a_small_regular_file_is_refused_unread(monkeypatch, tmp_path):
    monkeypatch.setenv(V.SEED_VARIABLE, SEED)
    path = V.Path.cwd() / V.STUDENT_FILE
    os.mkfifo(path)
    with pytest.raises(ValueError, match="FIFO"):
        labkit.my_variant()
    with pytest.raises(ValueError, match="FIFO"):           # never opened for writing either
        labkit.my_variant("ann")
    path.unlink()
    path.symlink_to("/dev/zero")
    with pytest.raises(ValueError, match="character device"):
        labkit.my_variant()
    path.unlink()
    path.write_bytes(b"a" * 2 ** 20)
    with pytest.raises(ValueError, match="1048576 bytes is far too large"):
        labkit.my_variant()
    monkeypatch.setenv(V.STUDENT_VARIABLE, "folder")        # the grader's id comes first:
    assert labkit.my_variant().student == "folder"           # the file is not even read


def test_an_absent_release_seed_file_means_no_variants_anything_else_there_is_an_error(
        monkeypatch, tmp_path):
    from labkit.errors import LabSetupError

    path = tmp_path / "course_variants.json"
    monkeypatch.setattr(V, "COURSE_FILE", path)
    assert V.course_seed() is None
    for make, words in ((os.mkfifo, "FIFO"), (os.mkdir, "is a folder"),
                        (lambda p: p.symlink_to("/dev/zero"), "character device"),
                        (lambda p: p.symlink_to(tmp_path / "gone"), "no such file"),
                        (lambda p: p.write_text("[1]"), "not an object")):
        make(path)
        with pytest.raises(LabSetupError) as info:
            V.course_seed()
        assert str(path) in str(info.value) and words in str(info.value)
        (path.rmdir if path.is_dir() and not path.is_symlink() else path.unlink)()


def test_a_damaged_pool_is_a_set_up_error_naming_the_file_and_the_part(monkeypatch, tmp_path):
    from labkit.errors import LabSetupError

    good = json.loads(V.POOL_FILE.read_text(encoding="utf-8"))
    damages = [
        (lambda d: d.update(variants={"1": d["variants"][0]}), "not a list of rows"),
        (lambda d: d.update(variants=[]), "zero rows"),
        (lambda d: d["variants"].__setitem__(0, d["variants"][0][:3]), "row 1 must be"),
        (lambda d: d["variants"][2][1].pop(), "row 3's parameters must be a list of 12"),
        (lambda d: d["variants"][0].__setitem__(0, 2), "row 1 has the number 2, not 1"),
        (lambda d: d["variants"][4][3].__setitem__(0, "x"), "row 5's dx_correct must be finite"),
        (lambda d: d["table1"].pop("dx_correct"), "table1's dx_correct"),
        (lambda d: d["variants"][0][1].__setitem__(0, -5.0), "variant 1's parameters are not usable"),
    ]
    for damage, words in damages:
        doc = json.loads(json.dumps(good))
        damage(doc)
        path = tmp_path / "variants.json"
        path.write_text(json.dumps(doc), encoding="utf-8")
        monkeypatch.setattr(V, "POOL_FILE", path)
        V._pool.cache_clear()
        V._numbers.cache_clear()
        with pytest.raises(LabSetupError) as info:
            V.variant(1)
            V.number_for("ann", SEED)
        assert str(path) in str(info.value) and words in str(info.value), str(info.value)
    V._pool.cache_clear()
    V._numbers.cache_clear()


def test_a_variant_shows_its_parameters_next_to_table_1():
    v = V.for_student("ann", SEED)
    text = str(v)
    assert text.startswith(f"Parameters of student ann: variant {v.number} of 500")
    mc_row = next(line for line in text.splitlines() if line.startswith("mc "))
    assert mc_row.split()[2:4] == ["1700", f"{v.params.mc:g}"]
    assert f"l2t = {v.load_l2t:g} m (Table 1: 0.5 m)" in text
    assert f"<b>{v.params.mc:g}</b>" in v._repr_html_()
    plain = str(V.variant(0))
    assert "no per-student variants" in plain and "yours" not in plain


def test_without_a_seed_everyone_gets_table_1_and_nothing_is_printed(capsys, monkeypatch):
    monkeypatch.setenv(V.STUDENT_VARIABLE, "ann")
    v = labkit.my_variant("bob")
    assert v.number == 0 and not v.seeded and v.params == labkit.load_params()
    assert capsys.readouterr().out == "" and not (V.Path.cwd() / V.STUDENT_FILE).exists()


def test_the_id_comes_from_the_argument_the_grader_the_saved_file_or_the_hub(monkeypatch, capsys):
    monkeypatch.setenv(V.SEED_VARIABLE, SEED)
    monkeypatch.setenv(V.HUB_VARIABLE, "hubuser")
    assert labkit.my_variant().student == "hubuser"
    (V.Path.cwd() / V.STUDENT_FILE).write_text("typed", encoding="utf-8")
    assert labkit.my_variant().student == "typed"           # typed once beats the hub's name
    monkeypatch.setenv(V.STUDENT_VARIABLE, "folder")
    assert labkit.my_variant().student == "folder"          # the grader's id beats both
    chosen = labkit.my_variant("declared")                  # and an explicit id beats all
    assert chosen.student == "declared" and V.current() is chosen
    assert (V.Path.cwd() / V.STUDENT_FILE).read_text(encoding="utf-8") == "declared"
    assert "Parameters of student declared" in capsys.readouterr().out


def test_an_id_is_asked_for_once_and_kept_for_the_next_notebooks(monkeypatch):
    monkeypatch.setenv(V.SEED_VARIABLE, SEED)
    asked = []
    monkeypatch.setattr("builtins.input", lambda prompt: asked.append(prompt) or "  ann  ")
    assert labkit.my_variant().student == "ann"
    monkeypatch.setattr(V, "_session", None)       # the next notebook: a new kernel
    assert labkit.my_variant().student == "ann" and len(asked) == 1


def test_without_an_id_the_notebooks_run_on_table_1_and_say_so(monkeypatch, capsys):
    monkeypatch.setenv(V.SEED_VARIABLE, SEED)

    def no_stdin(prompt):
        raise RuntimeError("StdinNotImplementedError: this frontend does not support input")

    monkeypatch.setattr("builtins.input", no_stdin)
    v = labkit.my_variant()
    assert v.number == 0 and v.seeded and v.student is None
    assert capsys.readouterr().out.startswith("No student id given: these notebooks use Table 1")


def test_the_checks_of_task_5b_use_the_sessions_variant_and_6b_6c_the_variants_load(model, monkeypatch):
    from tests import reference

    monkeypatch.setenv(V.SEED_VARIABLE, SEED)
    monkeypatch.setenv(V.STUDENT_VARIABLE, "ann")
    v = labkit.my_variant()
    tp = checks.test_point()
    assert np.array_equal(tp.dx_correct, v.dx_correct)
    A, B = model.state_space(v.params, tp.vx)
    assert checks.check_test_point(A @ tp.x + B @ tp.u, A, B, reference.equations()).passed
    A1, B1 = model.state_space(labkit.load_params(), tp.vx)  # Table 1's numbers in a variant's lab
    wrong = checks.check_test_point(A1 @ tp.x + B1 @ tp.u, A1, B1, reference.equations())
    assert not wrong.passed and "the values of your variant" in wrong.message
    assert V.load_l2t_for(v.params) == v.load_l2t and V.load_l2t_for(labkit.load_params()) == 0.5
    moved = v.params.with_trailer_com(v.load_l2t)
    crit = labkit.critical_speed(model, moved)
    assert checks.check_load_moved(moved, crit.vx, crit.kind, model, v.params).passed
    half = v.params.with_trailer_com(0.5)  # Table 1's load position on this variant
    if v.load_l2t != 0.5:
        c = labkit.critical_speed(model, half, v_max=200.0)
        assert not checks.check_load_moved(half, getattr(c, "vx", 30.0), "divergent", model, v.params).passed


def test_a_damaged_course_file_is_a_set_up_problem_naming_the_file(monkeypatch, tmp_path):
    from labkit.errors import LabSetupError

    bad = tmp_path / "course_variants.json"
    bad.write_text('{"format": "something else"}', encoding="utf-8")
    monkeypatch.setattr(V, "COURSE_FILE", bad)
    with pytest.raises(LabSetupError, match="course_variants.json"):
        V.course_seed()
    monkeypatch.setenv(V.SEED_VARIABLE, "x" * 300)
    with pytest.raises(ValueError, match="LABKIT_VARIANTS_SEED"):
        V.course_seed()


# -- the notebooks on a variant ---------------------------------------------------------------

def _id_for(number: int, seed: str) -> str:
    """A student id that the seed gives variant ``number`` (found by trying ids in turn)."""
    for k in range(200 * V.pool_size()):
        if V.number_for(f"walker{k}", seed) == number:
            return f"walker{k}"
    raise AssertionError(f"no id up to walker{k} gets variant {number}")


@pytest.mark.slow
@pytest.mark.parametrize("extreme", ["lowest", "highest"])
def test_the_source_notebooks_run_clean_on_the_variants_with_the_lowest_and_highest_critical_speed(
        extreme, tmp_path):
    """Notebooks 01–05 with the instructor's solutions, in order from fresh kernels, on the two
    variants of the pool furthest from Table 1 in the story's speed (the critical speed of 6a):
    no cell raises, and notebook 02 says whose parameters these are."""
    import shutil

    import nbformat
    from nbclient import NotebookClient

    from labkit.instructor import source_notebooks

    expected = json.loads((Path(labkit.__file__).parent / "instructor" / "variants_expected.json")
                          .read_text())["variants"]
    ranked = sorted((v["crit_0"][0], int(n)) for n, v in expected.items() if n != "0")
    number = ranked[0][1] if extreme == "lowest" else ranked[-1][1]
    student = _id_for(number, SEED)
    folder = tmp_path / "notebooks"
    folder.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("MPLBACKEND", V.HUB_VARIABLE)}
    env.update({V.SEED_VARIABLE: SEED, V.STUDENT_VARIABLE: student, "OPENBLAS_NUM_THREADS": "1"})
    printed = {}
    for source in source_notebooks():
        path = folder / source.name
        shutil.copy2(source, path)
        nb = nbformat.read(path, as_version=4)
        NotebookClient(nb, timeout=300, kernel_name="python3", allow_errors=True,
                       resources={"metadata": {"path": str(folder)}}).execute(env=env)
        errors = [(k, o.get("ename"), o.get("evalue")) for k, c in enumerate(nb.cells)
                  for o in c.get("outputs", []) if o.get("output_type") == "error"]
        assert errors == [], f"{source.name} on variant {number} ({student}): {errors}"
        printed[source.name[:2]] = "".join(o.get("text", "") for c in nb.cells
                                           for o in c.get("outputs", []))
    assert f"Parameters of student {student}: variant {number}" in printed["02"]
