"""labkit.errors: problems of the course's set-up are recognisable as such."""

from __future__ import annotations

import importlib

import pytest

import labkit
from labkit.errors import MARKER, LabSetupError, require_data_file


def test_the_message_starts_with_the_marker():
    assert str(LabSetupError("no params.yaml")) == MARKER + "no params.yaml"
    assert str(LabSetupError(MARKER + "once")) == MARKER + "once"  # never twice
    assert MARKER.startswith("labkit setup problem (not the student's answer): ")


def test_a_missing_dependency_is_a_setup_problem(monkeypatch):
    real = importlib.import_module

    def broken(name, *args):
        if name == "labkit.stability":
            raise ModuleNotFoundError("No module named 'scipy'", name="scipy")
        return real(name, *args)

    monkeypatch.setattr(importlib, "import_module", broken)
    monkeypatch.delitem(labkit.__dict__, "stability_sweep", raising=False)
    with pytest.raises(LabSetupError, match=r"'scipy' \(a package labkit depends on\)") as info:
        labkit.stability_sweep  # noqa: B018 - the lazy import is what is tested
    assert str(info.value).startswith(MARKER)


def test_a_missing_data_file_is_a_setup_problem():
    assert require_data_file("fingerprints.json").is_file()
    with pytest.raises(LabSetupError, match="labkit/data/nothing.json is missing"):
        require_data_file("nothing.json")


def test_a_missing_fingerprint_file_stops_a_check_as_a_setup_problem(tmp_path):
    """A check must not turn a broken installation into a failed answer (a silent 0 when grading)."""
    from labkit import checks

    from . import reference as R

    assert checks.check_trailer_yaw_rate(R.Ozt).passed  # the shipped file works
    with checks.checking(fingerprints=tmp_path / "fingerprints.json"):  # a file not there
        with pytest.raises(LabSetupError, match="fingerprint file"):
            checks.check_trailer_yaw_rate(R.Ozt)
        (tmp_path / "fingerprints.json").write_text('{"format": "something else"}')
        with pytest.raises(LabSetupError, match="not a labkit fingerprint file"):
            checks.check_trailer_yaw_rate(R.Ozt)
    assert checks.check_trailer_yaw_rate(R.Ozt).passed
