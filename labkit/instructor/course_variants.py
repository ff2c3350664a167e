"""Per-student variants on the instructor's side: the course's seed, the students' table, integrity.

A course gives each student their own parameter set (:mod:`labkit.variants`) when it has a
*seed*: ``python -m labkit course COURSE --variants SEED`` stores it in
``COURSE/labkit_variants.json`` and ``python -m labkit release DIR --variants SEED`` writes it
into the release (``labkit/data/course_variants.json``); both must get the same seed.  Grading
reads it from the course folder (:func:`course_seed`), runs each submission's kernels with that
seed and the submission's own student id, and judges every answer on the variant of that id.

* :func:`student_table` / :func:`write_table` — the instructor's CSV: each student's variant,
  its parameters, the expected critical speeds (Tasks 6a–6c) and the LQR gains of notebook 05's
  suggested weights (Task 7), from ``labkit/instructor/variants_expected.json`` (computed from
  the reference model when the pool was made; never in the release), and which students share
  a variant (the pool is finite: in a class of 200, some pairs do);
* :func:`declaration_events` — a notebook whose hand-ins declare another variant than its
  folder's student has (an id typed or passed in the notebook, a changed environment): one
  integrity item per notebook; the score is still that of the folder's variant.
"""

from __future__ import annotations

import csv
import functools
import io
import json
from pathlib import Path
from typing import Any

from labkit import variants as V
from labkit._validate import read_json_file
from labkit.params import PARAMETER_INFO

from . import InstructorError

__all__ = ["COURSE_VARIANTS", "course_seed", "write_course_seed", "write_release_seed",
           "expected", "student_table", "write_table", "declaration_events", "variants_command",
           "TABLE_FIELDS"]

#: in the course folder: the seed of a course with variants
COURSE_VARIANTS = "labkit_variants.json"
EXPECTED_FILE = Path(__file__).resolve().parent / "variants_expected.json"
_STATES = ("vyc", "Ozc", "dGamma", "Gamma")
TABLE_FIELDS = (["student", "folder", "variant", *PARAMETER_INFO, "load_l2t",
                 "v_crit_6a", "kind_6a", "v_crit_6b", "kind_6b", "v_crit_6c", "kind_6c"]
                + [f"L_delta_{s}" for s in _STATES] + [f"L_M_{s}" for s in _STATES] + ["same_variant_as"])


def course_seed(root: Path) -> str | None:
    """The variant seed of the course folder ``root``, or None for a course without variants."""
    path = Path(root) / COURSE_VARIANTS
    if not path.exists():
        return None
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        if doc.get("format") != V.COURSE_FORMAT:
            raise ValueError(f"format {doc.get('format')!r}")
        return V.check_seed(doc["seed"], str(path))
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise InstructorError(f"{path} is not a labkit variant file ({exc}); make it again with "
                              "python -m labkit course COURSE --variants SEED --force, or delete "
                              "it for a course without variants") from None


def _document(seed: str) -> str:
    return json.dumps({"format": V.COURSE_FORMAT, "seed": seed}, indent=1) + "\n"


def write_course_seed(root: Path, seed: str, *, force: bool = False, log=None) -> None:
    """Store ``seed`` in the course folder; a different seed already there only with ``force``."""
    try:
        seed = V.check_seed(seed, "--variants")
    except ValueError as exc:
        raise InstructorError(str(exc)) from None
    path = Path(root) / COURSE_VARIANTS
    old = course_seed(root) if path.exists() else None
    if old == seed:
        return
    if old is not None and not force:
        raise InstructorError(f"{path} holds another variant seed ({old!r}); a new seed gives every "
                              "student other parameters: pass --force to change it")
    path.write_text(_document(seed), encoding="utf-8")
    if log is not None:
        log(f"variants: the course gives each student their own parameters (seed {seed!r}, "
            f"{path.name}); make the release with the same seed: python -m labkit release DIR "
            f"--variants {seed}")


def write_release_seed(package: Path, seed: str) -> Path:
    """Write ``seed`` into a copied package folder (``labkit/data/course_variants.json``)."""
    try:
        seed = V.check_seed(seed, "--variants")
    except ValueError as exc:
        raise InstructorError(str(exc)) from None
    path = Path(package) / "data" / V.COURSE_FILE.name
    path.write_text(_document(seed), encoding="utf-8")
    return path


@functools.cache
def _expected() -> dict:
    doc = read_json_file(EXPECTED_FILE, what="the variants' expected answers",
                         advice="regenerate them with python -m tests.make_variants",
                         error=InstructorError)
    return doc["variants"]


def expected(number: int) -> dict:
    """The expected answers of variant ``number`` (critical speeds and kinds, gains)."""
    try:
        return _expected()[str(int(number))]
    except KeyError:
        raise InstructorError(f"{EXPECTED_FILE} has no variant {number}: it does not belong to "
                              f"this pool ({V.POOL_FILE}); regenerate both with "
                              "python -m tests.make_variants") from None


def student_table(students: list[tuple[str, str]], seed: str | None) -> list[dict]:
    """One row per (student id, folder name): variant, parameters, expected answers."""
    rows, by_number = [], {}
    for sid, folder in students:
        chosen = V.for_student(sid, seed) if seed else V.variant(0)
        by_number.setdefault(chosen.number, []).append(sid)
        answers = expected(chosen.number)
        row = {"student": sid, "folder": folder, "variant": chosen.number,
               **{k: f"{v:g}" for k, v in chosen.params.to_dict().items()},
               "load_l2t": f"{chosen.load_l2t:g}"}
        for task, key in (("6a", "crit_0"), ("6b", "crit_load"), ("6c", "crit_heavy")):
            crit = answers[key]
            row[f"v_crit_{task}"] = "" if crit is None else f"{crit[0]:.4f}"
            row[f"kind_{task}"] = "" if crit is None else crit[1]
        for gain in ("L_delta", "L_M"):
            for state, value in zip(_STATES, answers[gain], strict=True):
                row[f"{gain}_{state}"] = f"{value:.6g}"
        rows.append(row)
    for row in rows:
        others = [s for s in by_number[row["variant"]] if s != row["student"]]
        row["same_variant_as"] = " ".join(others) if seed else ""
    return rows


def table_text(rows: list[dict]) -> str:
    """The student table as CSV text."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=TABLE_FIELDS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def write_table(path: Path, rows: list[dict]) -> Path:
    """The student table as a CSV file."""
    Path(path).write_text(table_text(rows), encoding="utf-8")
    return Path(path)


def variants_command(seed: str | None, course: str | None, ids: list[str], id_file: str | None,
                     output: str | None) -> str:
    """``python -m labkit variants``: the table for the given ids; the CSV text, or a note."""
    if course is not None:
        root = Path(course).expanduser().resolve()
        seed = course_seed(root)
        if seed is None:
            raise InstructorError(f"{root} has no {COURSE_VARIANTS}: it is not a course with "
                                  "variants (python -m labkit course COURSE --variants SEED)")
    try:
        seed = V.check_seed(seed, "--seed")
    except ValueError as exc:
        raise InstructorError(str(exc)) from None
    students = list(ids)
    if id_file is not None:
        try:
            text = Path(id_file).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise InstructorError(f"--ids {id_file}: cannot be read ({exc})") from None
        students += [line.strip() for line in text.splitlines() if line.strip()]
    names = {}
    if not students and course is not None:
        from .submissions import folders

        submitted = root / "submitted"
        students = sorted(p.name for p in submitted.iterdir() if p.is_dir()) if submitted.is_dir() else []
        try:
            state = json.loads((root / "labkit_grading.json").read_text(encoding="utf-8"))
            names = folders(state)
        except (OSError, ValueError):
            names = {}
    if not students:
        raise InstructorError("no student ids: give them as arguments or with --ids FILE")
    bad = [s for s in students if len(s) > 255]
    if bad:
        raise InstructorError(f"a student id has at most 255 characters: {bad[0][:40]!r}...")
    rows = student_table([(V.student_id(s), names.get(s, s)) for s in students], seed)
    if output is None:
        return table_text(rows)
    write_table(Path(output), rows)
    return f"{len(rows)} students written to {output}\n"


def declaration_events(runs: dict, student: str, chosen) -> list:
    """Integrity events: notebooks whose hand-ins declare another variant than ``chosen``.

    ``runs``: notebook name -> :class:`labkit.instructor.driver.NotebookRun`; ``chosen`` the
    variant of the folder's student ``student``, on which the notebook is graded.
    """
    from .driver import Event

    out = []
    for name, run in runs.items():
        for gid, payload in run.hand_ins.items():
            found = _declared(payload)
            if found == (V.student_id(student).casefold(), chosen.number):
                continue
            out.append(Event(name, gid, "variant", f"{_describe(found, payload)}, not on the "
                             f"variant of its folder's student {student!r} (variant "
                             f"{chosen.number}); graded on {student!r}'s variant"))
            break  # one item per notebook: its first check cell that declares another
    return out


def _declared(payload: Any) -> tuple[str | None, int | None] | None:
    """(student key, number) a hand-in declares, or None when it declares nothing readable."""
    info = payload.get("variant") if isinstance(payload, dict) else None
    if not isinstance(info, dict):
        return None
    who, number = info.get("student"), info.get("number")
    if who is not None and not (isinstance(who, str) and 0 < len(who) <= 255):
        return None
    if isinstance(number, bool) or not isinstance(number, int) or not 0 <= number <= V.pool_size():
        return None
    return (V.student_id(who).casefold() if who else None), number


def _describe(found, payload) -> str:
    if found is None:
        return "the notebook's hand-ins do not say which parameters it worked on"
    who, number = found
    if number == 0:
        return "the notebook worked on Table 1 (no student id in its kernel)"
    raw = payload["variant"]["student"]
    return f"the notebook worked on the parameters of student {str(raw)[:60]!r} (variant {number})"
