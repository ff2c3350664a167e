"""The checks' one piece of state (fingerprints, findings memory) is an explicit, scoped context."""

from __future__ import annotations

import json
import threading

import pytest

from labkit import checks
from labkit import symbols as S
from labkit.checks import context, findings
from labkit.checks._exact import fingerprints
from labkit.instructor.verdicts import HIDDEN_FINGERPRINTS, hidden_points

from . import reference as R

WRONG = S.Ozc - S.dGamma   # a Task 3a answer with one slip


def _salt(path) -> str:
    return json.loads(path.read_text(encoding="utf-8"))["salt"]


def test_the_block_switches_the_fingerprints_and_puts_them_back_even_on_an_error():
    shipped = fingerprints()["salt"]
    assert _salt(HIDDEN_FINGERPRINTS) != shipped
    with pytest.raises(RuntimeError, match="inside"):
        with checks.checking(fingerprints=HIDDEN_FINGERPRINTS) as ctx:
            assert ctx is context.current() and ctx.fingerprints == HIDDEN_FINGERPRINTS
            assert fingerprints()["salt"] == _salt(HIDDEN_FINGERPRINTS)
            raise RuntimeError("inside")
    assert context.current() is context.KERNEL and fingerprints()["salt"] == shipped


def _counts(memory: str) -> tuple[int, int, int]:
    """Times one finding is remembered: inside a block (entered after one attempt) after a second
    attempt there, and after the block; with the level of that second attempt."""
    finding = findings.Finding("Ω_zt", "sign")
    with checks.checking(memory="fresh"):          # the test's own, empty kernel memory
        findings.level("t", finding)
        with checks.checking(memory=memory):
            level = findings.level("t", finding)
            inside = context.current().memory[("t", finding)]
        return inside, context.current().memory[("t", finding)], level


@pytest.mark.parametrize("memory, inside, after, level", [("keep", 2, 2, 2), ("copy", 2, 1, 2),
                                                          ("fresh", 1, 1, 1)])
def test_the_memory_is_shared_copied_or_fresh(memory, inside, after, level):
    assert _counts(memory) == (inside, after, level)


def test_a_verdict_inside_a_kernel_leaves_its_memory_and_points():
    with checks.checking(memory="fresh") as kernel:
        assert not checks.check_trailer_yaw_rate(WRONG).passed
        remembered = dict(kernel.memory)
        assert remembered                                # the student's attempt is remembered
        with hidden_points():
            assert context.current().memory == {}        # the verdict starts from nothing
            checks.check_trailer_yaw_rate(WRONG)
        assert context.current() is kernel and dict(kernel.memory) == remembered
        with hidden_points():
            checks.check_trailer_yaw_rate(WRONG)
        assert dict(kernel.memory) == remembered


def test_two_judgements_at_once_in_one_process_each_see_their_own_context():
    """Two threads, interleaved step by step: module globals would hand one the other's file."""
    barrier = threading.Barrier(2, timeout=60)
    seen: dict[str, list] = {}

    def judge(name, path):
        out = seen.setdefault(name, [])
        with checks.checking(fingerprints=path, memory="fresh"):
            for _ in range(3):
                barrier.wait()                      # both are inside their blocks now
                out.append(fingerprints()["salt"])
                out.append(checks.check_trailer_yaw_rate(R.Ozt).passed)
                findings.level(name, findings.Finding("B", "sign"))
                barrier.wait()
            out.append(sum(context.current().memory.values()))

    threads = [threading.Thread(target=judge, args=("hidden", HIDDEN_FINGERPRINTS)),
               threading.Thread(target=judge, args=("shipped", None))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(120)
    shipped = fingerprints()["salt"]
    assert seen["hidden"] == [_salt(HIDDEN_FINGERPRINTS), True] * 3 + [3]
    assert seen["shipped"] == [shipped, True] * 3 + [3]


def test_a_wrong_argument_is_named():
    with pytest.raises(TypeError, match=r"checking\(fingerprints=...\).*int"):
        with checks.checking(fingerprints=3):
            pass
    with pytest.raises(ValueError, match=r"memory='new'.*'keep', 'fresh' or 'copy'"):
        with checks.checking(memory="new"):
            pass
    assert context.current() is context.KERNEL
