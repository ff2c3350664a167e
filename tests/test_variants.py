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
