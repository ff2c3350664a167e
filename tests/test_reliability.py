"""Every bad input of the probe gets a clear error naming the argument, or the right answer.

One test per case of ``tests/reliability_cases.py`` (input → the expected refusal, verdict or
answer, judged independently), each run in a forked process with a time limit, so a case that
hangs fails instead of blocking the suite; and the "could not be analysed" contract for every
public check: wrong arity, None and wrong types give a failed result that says so, never a raw
TypeError.  ``benchmarks/probe_reliability.py`` prints the same list as a classification.
"""

from __future__ import annotations

import numpy as np
import pytest

from labkit import checks

from . import reliability_cases as RC

#: generous: the slowest case (building a panel) takes ~2 s on a loaded machine; a hang is minutes
TIME_LIMIT = 120.0


@pytest.fixture(scope="module")
def env(tmp_path_factory):
    return RC.make_env(tmp_path_factory.mktemp("reliability"))


@pytest.mark.parametrize("case", RC.CASES, ids=[c.name for c in RC.CASES])
def test_each_case_is_refused_clearly_or_answered_right(case, env):
    verdict, detail, _ = RC.run(case, env, TIME_LIMIT)
    expected = "handled" if isinstance(case.expect, RC.Answer) else "clear"
    assert verdict == expected, f"{case.name} ({case.was} before): {verdict}: {detail}"


CONTRACT = RC.contract_cases()


@pytest.mark.parametrize("case", CONTRACT, ids=[c.name for c in CONTRACT])
def test_every_check_says_could_not_be_analysed_instead_of_raising(case, env):
    verdict, detail = RC.evaluate(case, env)
    assert verdict == "clear", f"{case.name}: {verdict}: {detail}"


def test_the_contract_covers_every_public_check():
    covered = {c.name.split("(")[0] for c in CONTRACT}
    assert covered == {n for n in checks.__all__ if n.startswith("check_")}
    assert len(covered) >= 12


def test_the_classifier_can_fail(env):
    """The judge is not a rubber stamp: a raw error, a wrong answer and a hang are named so."""
    raw = RC.Case("raw", "test", lambda e: [][1], RC.Refusal(ValueError, ("x",)))
    assert RC.evaluate(raw, env)[0] == "unclear"
    wrong = RC.Case("wrong", "test", lambda e: 1.0, RC.Answer(lambda v, e: v == 2.0, "two"))
    assert RC.evaluate(wrong, env)[0] == "silently wrong"
    answered = RC.Case("answered", "test", lambda e: 1.0, RC.Refusal(ValueError, ()))
    assert RC.evaluate(answered, env)[0] == "silently wrong"
    noisy = RC.Case("noisy", "test", lambda e: np.float64(1.0) / 0.0, RC.Answer(lambda v, e: True, ""))
    assert RC.evaluate(noisy, env)[0] == "unclear"
    import time

    hang = RC.Case("hang", "test", lambda e: time.sleep(30), RC.Answer(lambda v, e: True, ""))
    assert RC.run(hang, env, timeout=0.5)[0] == "hang"
