"""labkit.saved_work: the files that hand results from one notebook to the next."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from labkit import ModelFileError, saved_work
from labkit import symbols as S
from labkit.checks import CheckFailed
from labkit.linear_model import LinearModel

from . import reference as R

ROOT = Path(__file__).resolve().parent.parent


def test_equations_round_trip_in_the_current_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = saved_work.save_equations(R.equations())
    assert path == tmp_path / saved_work.EQUATIONS_FILE
    loaded = saved_work.load_equations()
    assert [e - r for e, r in zip(loaded, R.equations(), strict=True)] == [0, 0, 0, 0]


def test_model_round_trip(tmp_path):
    saved_work.save_student_model(R.model(), tmp_path)
    model = saved_work.load_student_model(tmp_path)
    assert isinstance(model, LinearModel)
    assert (model.M - R.model().M).is_zero_matrix


def test_missing_files_say_which_notebook_to_finish(tmp_path):
    with pytest.raises(saved_work.NotebookOrderError) as info:
        saved_work.load_student_model(tmp_path)
    assert "02-linear-check" in str(info.value) and "to the end" in str(info.value)
    assert "02-linear-check" in info.value._render_traceback_()[0]
    with pytest.raises(saved_work.NotebookOrderError, match="01-derivation"):
        saved_work.load_equations(tmp_path)


def test_saving_nothing_or_invalid_equations_saves_nothing(tmp_path):
    with pytest.raises(CheckFailed, match="nothing saved: no answer yet"):
        saved_work.save_equations(None, tmp_path)
    with pytest.raises(CheckFailed, match="not linear"):
        saved_work.save_equations([R.equations()[0] ** 2, *R.equations()[1:]], tmp_path)
    assert not (tmp_path / saved_work.EQUATIONS_FILE).exists()
    with pytest.raises(TypeError):
        saved_work.save_student_model(R.equations(), tmp_path)


def _digest(body):
    import hashlib

    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


@pytest.mark.parametrize("tamper, words", [
    (lambda doc: doc["equations"][0].update({"sym": "m_t"}), ["checksum"]),
    (lambda doc: "not json at all", ["not valid JSON"]),
    (lambda doc: {**doc, "format": "pickle"}, ["not a labkit model file"]),
])
def test_damaged_or_edited_file_gives_a_clear_error(tmp_path, tamper, words):
    path = saved_work.save_student_model(R.model(), tmp_path)
    doc = json.loads(path.read_text())
    out = tamper(doc)
    path.write_text(out if isinstance(out, str) else json.dumps(doc if out is None else out))
    with pytest.raises(ModelFileError) as info:
        saved_work.load_student_model(tmp_path)
    assert isinstance(info.value, saved_work.StudentModelFileError)
    for w in words + ["02-linear-check"]:
        assert w in str(info.value)


@pytest.mark.parametrize("body, words", [
    ([{"call": [{"sym": "__import__"}, {"num": "1"}]}], ["unexpected operation"]),
    ([{"sym": "os.system"}], ["unknown symbol"]),
    ([{"num": "__import__('os').system('touch pwned')"}], ["bad number"]),
    ([{"num": "1"}] * 4, ["not a valid model"]),
])
def test_crafted_file_with_valid_checksum_is_refused_without_running_anything(tmp_path, body, words):
    path = tmp_path / saved_work.MODEL_FILE
    path.write_text(json.dumps({"format": "labkit-linear-model", "version": 1, "equations": body,
                                "sha256": _digest(body)}))
    with pytest.raises(saved_work.StudentModelFileError) as info:
        saved_work.load_student_model(tmp_path)
    for w in words:
        assert w in str(info.value)
    assert not (tmp_path / "pwned").exists()


def test_deeply_nested_file_is_refused(tmp_path):
    tree = {"num": "1"}
    for _ in range(300):  # deeper than the loader accepts (200)
        tree = {"add": [tree, {"num": "1"}]}
    body = [tree] * 4
    path = tmp_path / saved_work.MODEL_FILE
    path.write_text(json.dumps({"format": "labkit-linear-model", "version": 1, "equations": body,
                                "sha256": _digest(body)}))
    with pytest.raises(saved_work.StudentModelFileError, match="too large or too deeply nested"):
        saved_work.load_student_model(tmp_path)


def test_texts_name_only_notebooks_that_exist():
    """"notebooks 03–05" in a text means 04 and 05 must exist; otherwise say "03 onwards"."""
    existing = {p.name[:2] for p in (ROOT / "notebooks").glob("[0-9][0-9]-*.ipynb")}
    files = [*(ROOT / "labkit").rglob("*.py"), *(ROOT / "notebooks").glob("*.ipynb")]
    for path in files:
        text = path.read_text(encoding="utf-8")
        for first, last in re.findall(r"notebooks? (\d\d)\s*[–-]\s*(\d\d)", text, flags=re.IGNORECASE):
            named = {f"{n:02d}" for n in range(int(first), int(last) + 1)}
            assert named <= existing, f"{path.relative_to(ROOT)}: notebooks {first}–{last}"


def _without_factor_two():
    return [e.xreplace({S.kf: S.kf / 2, S.kr: S.kr / 2, S.kt: S.kt / 2}) for e in R.equations()]


def test_saving_and_loading_a_model_that_fails_task_4_warns(tmp_path):
    """A wrong model travels on only with a plain warning at every hand-off."""
    from labkit.saved_work import FailedCheckWarning

    wrong = _without_factor_two()
    with pytest.warns(FailedCheckWarning, match="do not pass the Task 4 check.*wrong model"):
        saved_work.save_equations(wrong, tmp_path)
    with pytest.warns(FailedCheckWarning, match="notebook 01 saved do not pass"):
        f = saved_work.load_equations(tmp_path)
    with pytest.warns(FailedCheckWarning, match="this model does not pass"):
        saved_work.save_student_model(LinearModel.from_equations(f), tmp_path)
    with pytest.warns(FailedCheckWarning, match="notebook 02 saved does not pass.*wrong model"):
        saved_work.load_student_model(tmp_path)
    # code inside a graded cell loads without the warning: nbgrader fails a cell that writes stderr
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        saved_work.load_equations(tmp_path, warn=False)
        saved_work.load_student_model(tmp_path, warn=False)


def test_a_right_model_travels_on_without_a_warning(tmp_path):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        saved_work.save_equations(R.equations(), tmp_path)
        saved_work.save_student_model(R.model(), tmp_path)
        saved_work.load_equations(tmp_path)
        saved_work.load_student_model(tmp_path)


def _counting_verdicts(monkeypatch):
    """Count the Task 4 verdicts that saved_work asks for."""
    from labkit.checks import linear_system

    calls = []
    judge = linear_system.check_linear_system

    def counted(f):
        calls.append(1)
        return judge(f)

    monkeypatch.setattr(linear_system, "check_linear_system", counted)
    return calls


def test_a_passed_file_is_not_judged_again_on_loading(tmp_path, monkeypatch):
    calls = _counting_verdicts(monkeypatch)
    for save, load in ((saved_work.save_equations, saved_work.load_equations),
                       (saved_work.save_student_model, saved_work.load_student_model)):
        path = save(R.equations() if save is saved_work.save_equations else R.model(), tmp_path)
        note = json.loads(path.read_text())[saved_work.VERDICT_KEY]
        assert note["passed"] is True and note["equations_sha256"] == json.loads(path.read_text())["sha256"]
        calls.clear()
        load(tmp_path)
        assert calls == []  # the verdict of the save is the note's: not computed again


@pytest.mark.parametrize("tamper", [
    lambda note: note.update(equations_sha256="0" * 64),  # a note for other equations
    lambda note: note.update(labkit="0.0.0"),  # judged by another labkit version
    lambda note: note.update(passed="yes"),
])
def test_a_note_that_does_not_fit_is_judged_again(tmp_path, monkeypatch, tamper):
    path = saved_work.save_student_model(R.model(), tmp_path)
    doc = json.loads(path.read_text())
    tamper(doc[saved_work.VERDICT_KEY])
    path.write_text(json.dumps(doc))
    calls = _counting_verdicts(monkeypatch)
    saved_work.load_student_model(tmp_path)
    assert calls == [1]


def test_a_wrong_model_gets_no_note(tmp_path):
    from labkit.saved_work import FailedCheckWarning

    with pytest.warns(FailedCheckWarning):
        path = saved_work.save_equations(_without_factor_two(), tmp_path)
    assert saved_work.VERDICT_KEY not in json.loads(path.read_text())
