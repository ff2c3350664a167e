"""The committed fingerprint file is in sync with the reference and holds numbers only."""

from __future__ import annotations

import json
import re
from fractions import Fraction

import pytest
import sympy as sp

from labkit import checks
from labkit import symbols as S
from labkit.checks._exact import CODE_NAME, fingerprints
from labkit.checks.equation_terms import _MISTAKES as MISTAKES
from labkit.instructor.verdicts import HIDDEN_FINGERPRINTS, hidden_points

from . import make_fingerprints
from . import reference as R


def regrade(check: str, *args) -> None:
    """A check at the instructor's points, as the grader's verdict runs it; AssertionError if failed."""
    with hidden_points():
        result = getattr(checks, check)(*args)
    if not result.passed:
        raise AssertionError(str(result))


RATIONAL = re.compile(r"^-?\d+(/\d+)?$")
HASH = re.compile(r"^[0-9a-f]{16}$")
STRUCTURE = {"format", "version", "salt", "points", "derivation", "linear_system", "reference",
             "mutants", "test_point", "A", "B", "vx", "x", "u", "dx_correct",
             "task1", "task2", "task3a", "task3b", "task3c"}


@pytest.mark.parametrize("path, seed", [(make_fingerprints.OUTPUT, make_fingerprints.SEED),
                                        (make_fingerprints.HIDDEN_OUTPUT, make_fingerprints.HIDDEN_SEED)],
                         ids=["shipped", "hidden"])
def test_committed_file_is_in_sync_with_the_reference(path, seed):
    """Fails after a change to tests/reference.py or the checks: run python -m tests.make_fingerprints."""
    text = make_fingerprints.render(make_fingerprints.build(seed))
    committed = path.read_text(encoding="utf-8")
    assert committed == text, f"{path} is stale: python -m tests.make_fingerprints"


def test_hidden_points_are_not_the_shipped_ones():
    """A student can read the shipped points in the release; the hidden tests use others."""
    assert HIDDEN_FINGERPRINTS == make_fingerprints.HIDDEN_OUTPUT
    shipped = json.loads(make_fingerprints.OUTPUT.read_text(encoding="utf-8"))
    hidden = json.loads(HIDDEN_FINGERPRINTS.read_text(encoding="utf-8"))
    assert shipped["salt"] != hidden["salt"]
    for name in shipped["points"][0]:
        values = {p[name] for p in shipped["points"]}
        assert not values & {p[name] for p in hidden["points"]}, name  # no value shared
    assert shipped["test_point"] == hidden["test_point"]  # the course's test point is public


def _tuned(values):
    """A factor that is zero at each of ``values`` of mc (and nowhere else)."""
    return sp.Mul(*[S.mc - sp.Rational(v) for v in values])


def test_an_answer_tuned_to_the_shipped_points_fails_the_hidden_test():
    """The deliberate attack: a wrong term chosen to vanish at every shipped point."""
    shipped_mc = [p["mc"] for p in fingerprints()["points"]]
    attack = R.Ozt + _tuned(shipped_mc) * S.vyc  # Ω_zt with a term in v_yc that should not be there
    assert checks.check_trailer_yaw_rate(attack).passed  # the visible check cannot see it ...
    with pytest.raises(AssertionError, match="Task 3a"):
        regrade("check_trailer_yaw_rate", attack)  # ... the hidden test can
    regrade("check_trailer_yaw_rate", R.Ozt)  # a right answer passes there too
    f = R.equations()
    attack4 = [f[0] + _tuned(shipped_mc) * S.Gamma, *f[1:]]
    assert checks.check_linear_system(attack4).passed
    with pytest.raises(AssertionError, match="Task 4"):
        regrade("check_linear_system", attack4)
    regrade("check_linear_system", f)


def test_judging_leaves_the_notebook_s_checks_on_the_shipped_points():
    regrade("check_trailer_yaw_rate", R.Ozt)
    shipped = json.loads(make_fingerprints.OUTPUT.read_text(encoding="utf-8"))
    assert fingerprints()["salt"] == shipped["salt"]  # this module's copy is not switched over


def _walk(node, keys, leaves):
    if isinstance(node, dict):
        for k, v in node.items():
            keys.append(k)
            _walk(v, keys, leaves)
    elif isinstance(node, list):
        for v in node:
            _walk(v, keys, leaves)
    else:
        leaves.append(node)


def test_file_holds_no_expression():
    data = json.loads(make_fingerprints.OUTPUT.read_text(encoding="utf-8"))
    keys, leaves = [], []
    _walk(data, keys, leaves)
    allowed_keys = STRUCTURE | set(CODE_NAME.values()) | set(MISTAKES)
    assert set(keys) <= allowed_keys, set(keys) - allowed_keys
    for leaf in leaves:
        if isinstance(leaf, str):
            assert leaf == "labkit-fingerprints" or RATIONAL.match(leaf) or HASH.match(leaf), leaf
        else:
            assert isinstance(leaf, int | float) and not isinstance(leaf, bool), leaf


def test_points_cover_both_signs_of_l2t_and_no_zero_parameter():
    points = fingerprints()["points"]
    signs = {Fraction(p["l2t"]) > 0 for p in points}
    assert signs == {True, False}
    assert all(Fraction(v) != 0 for p in points for v in p.values())


def test_every_stored_mistake_changes_the_model_and_has_a_description():
    data = fingerprints()["linear_system"]
    assert set(data["mutants"]) == set(make_fingerprints.MUTANTS) <= set(MISTAKES)
    models = [json.dumps(data["reference"])] + [json.dumps(m) for m in data["mutants"].values()]
    assert len(set(models)) == len(models)


def test_judging_at_the_hidden_points_leaves_the_modules_and_the_shipped_points():
    import sys

    import labkit

    before = {k: v for k, v in sys.modules.items() if k.startswith("labkit.checks")}
    regrade("check_trailer_yaw_rate", R.Ozt)
    with pytest.raises(AssertionError):
        regrade("check_trailer_yaw_rate", S.Ozc)
    after = {k: v for k, v in sys.modules.items() if k.startswith("labkit.checks")}
    assert after == before and labkit.checks is before["labkit.checks"]
    shipped = json.loads(make_fingerprints.OUTPUT.read_text(encoding="utf-8"))
    assert fingerprints()["salt"] == shipped["salt"]
