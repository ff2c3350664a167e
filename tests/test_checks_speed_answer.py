"""labkit.checks.speed_answer: every check that takes a speed reads it with the same words."""

from __future__ import annotations

import numpy as np
import pytest

from labkit import checks
from labkit.checks.findings import Finding
from labkit.checks.speed_answer import speed_answer
from labkit.stability import CriticalSpeed

NOT_SPEEDS = [None, "32", b"32", True, np.bool_(False), [32.0], np.array([31.0, 32.0]), 32 + 0j,
              -3.0, 0, float("nan"), float("inf"),
              CriticalSpeed(vx=30.0, kind="oscillatory", frequency_hz=0.5, eigenvalues=np.zeros(4))]


@pytest.mark.parametrize("value", [32, 32.5, np.float32(32.5), np.int64(32), np.array(32.5)])
def test_every_spelling_of_one_number_is_a_speed(value):
    v = speed_answer(value, "v")
    assert isinstance(v, float) and v == float(np.asarray(value))


@pytest.mark.parametrize("value", NOT_SPEEDS, ids=repr)
def test_what_is_not_a_speed_gets_a_finding_on_the_answer_and_the_same_words_in_6a_and_6b(
        value, model, params):
    finding = speed_answer(value, "v_estimate")
    assert isinstance(finding, Finding) and finding.place == "v_estimate"
    task6a = checks.check_critical_speed_estimate(value, model, params)
    assert not task6a.passed and task6a.message == finding.text()
    moved = params.with_trailer_com(0.5)
    task6b = checks.check_load_moved(moved, value, "divergent", model, params)
    assert speed_answer(value, "v_crit_05").text() in (task6b.message, *task6b.details)
