"""The committed fingerprint file is in sync with the reference and holds numbers only."""

from __future__ import annotations

import json
import re
from fractions import Fraction

from labkit.checks import MISTAKES
from labkit.checks._exact import CODE_NAME, fingerprints

from . import make_fingerprints

RATIONAL = re.compile(r"^-?\d+(/\d+)?$")
HASH = re.compile(r"^[0-9a-f]{16}$")
STRUCTURE = {"format", "version", "salt", "points", "derivation", "linear_system", "reference",
             "mutants", "test_point", "A", "B", "vx", "x", "u", "dx_correct",
             "task1", "task2", "task3a", "task3b", "task3c"}


def test_committed_file_is_in_sync_with_the_reference():
    """Fails after a change to tests/reference.py or the checks: run python -m tests.make_fingerprints."""
    text = make_fingerprints.render(make_fingerprints.build())
    committed = make_fingerprints.OUTPUT.read_text(encoding="utf-8")
    assert committed == text, "labkit/data/fingerprints.json is stale: python -m tests.make_fingerprints"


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
