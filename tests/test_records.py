"""The grader's named records: the same strings as before, and the hand-in names tied to judges."""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from labkit.instructor import driver, grade_report, records, source_notebooks, verdicts
from labkit.instructor.records import EventKind, GradeId, RunStatus

HAND_IN = re.compile(r"""\bhand_in\(\s*["']([^"']+)["']""")


def _hand_in_names() -> dict[str, list[str]]:
    """name -> notebooks whose code cells call ``hand_in(name, ...)`` (the source notebooks)."""
    out: dict[str, list[str]] = {}
    for path in source_notebooks():
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
        for cell in doc["cells"]:
            if cell["cell_type"] == "code":
                for name in HAND_IN.findall("".join(cell["source"])):
                    out.setdefault(name, []).append(Path(path).name)
    return out


def test_every_hand_in_of_the_notebooks_has_a_judge_and_every_judge_a_hand_in():
    names = _hand_in_names()
    assert names, "no hand_in call found in the source notebooks"
    assert all(len(where) == 1 for where in names.values()), names   # each name handed in once
    assert set(names) - set(verdicts.JUDGES) == set(), "hand-ins without a judge"
    assert set(verdicts.JUDGES) - set(names) == set(), "judges without a hand-in"
    assert set(GradeId) == set(verdicts.JUDGES)
    assert all(type(k) is GradeId for k in verdicts.JUDGES)          # keyed by the constants
    assert all(type(k) is GradeId for k in verdicts.CONTEXT)


def test_the_constants_are_their_strings_in_comparisons_json_and_text():
    run = driver.NotebookRun("a.ipynb", None)
    assert run.status == "completed" and type(run.status) is RunStatus
    run.status = "memory limit"                                      # what the watcher assigns
    assert run.status is RunStatus.MEMORY_LIMIT and run.status in records.STOPPED
    assert json.dumps({"status": run.status}) == '{"status": "memory limit"}'
    assert f"{run.status}" == "memory limit" and str(run.status) == "memory limit"
    event = driver.Event("a.ipynb", "cell 1", "left behind", "sleep 100")
    assert event.kind is EventKind.LEFT_BEHIND and event.kind == "left behind"
    assert json.loads(json.dumps(event.__dict__))["kind"] == "left behind"


def test_a_status_or_kind_the_grader_does_not_know_is_refused_by_name():
    run = driver.NotebookRun("a.ipynb", None)
    with pytest.raises(ValueError, match=r"status 'finished' is not one the grader knows.*'completed'"):
        run.status = "finished"
    with pytest.raises(ValueError, match=r"event kind 'leftover' is not one.*records.py EventKind"):
        driver.Event("a.ipynb", "cell 1", "leftover", "")


def test_the_dropped_events_line_reads_as_before():
    run = driver.NotebookRun("a.ipynb", None)
    for _ in range(driver._PER_KIND + 2):
        run.note("cell 1", "output", "cut")
    run.count_dropped()
    assert run.events[-1].detail.startswith("2 more 'output' event(s) not listed")


def _literals(module) -> set[str]:
    tree = ast.parse(Path(module.__file__).read_text(encoding="utf-8"))
    return {n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)}


def test_the_report_matches_statuses_by_the_constants_not_by_literals():
    left = _literals(grade_report) & {str(s) for s in RunStatus if s is not RunStatus.COMPLETED}
    assert left == set(), f"grade_report.py spells these statuses as literals: {sorted(left)}"


def test_the_records_module_needs_nothing_outside_the_standard_library():
    tree = ast.parse(Path(records.__file__).read_text(encoding="utf-8"))
    imported = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    imported |= {n.module.split(".")[0] for n in ast.walk(tree)
                 if isinstance(n, ast.ImportFrom) and n.level == 0 and n.module}
    assert imported <= set(sys.stdlib_module_names), imported - set(sys.stdlib_module_names)
    assert not any(isinstance(n, ast.ImportFrom) and n.level for n in ast.walk(tree))
    code = ("import importlib.util as u, sys; s = u.spec_from_file_location('r', "   # loaded alone
            f"{str(records.__file__)!r}); m = sys.modules['r'] = u.module_from_spec(s); "
            "s.loader.exec_module(m); print(sorted(m.GradeId)[0], 'labkit' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["task1-check", "False"]
