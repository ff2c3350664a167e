"""The sentences notebooks 03 and 04 print about results that depend on the student's variant
(issue 26): a hand-over or its absence, and what is left of a released swing."""

import numpy as np
import pytest

import labkit
from labkit import performance, studies, variants
from tests import reference

MODEL = labkit.LinearModel.from_equations(reference.equations())
LOADS = np.linspace(-1.0, 2.0, 61)


def _bounds(number):
    params = variants.variant(number).params
    return params, studies.stability_boundaries(MODEL, params, "l2t", LOADS, v_max=200.0)


def test_a_hand_over_is_named_with_its_speed_and_hitch_share():
    params, bounds = _bounds(0)
    assert len(bounds.handover) == 1
    (l2t, v), = bounds.handover
    text = studies.describe_handover(bounds, params)
    assert text.startswith(f"hand-over at l2t = {l2t:.3f} m: {v:.0f} m/s")
    assert f"{100 * l2t / params.Lt:.1f} %" in text


def test_without_a_hand_over_the_stable_gap_is_named():
    # variant 347: between the snaking and the divergent branch nothing starts below 200 m/s
    params, bounds = _bounds(347)
    assert bounds.handover == ()
    gap = bounds.values[np.isnan(bounds.critical)]
    assert gap.size
    text = studies.describe_handover(bounds, params)
    assert text.startswith("no hand-over below 200 m/s")
    assert f"from l2t = {gap.min():.2f} m to {gap.max():.2f} m" in text
    assert "hand-over at" not in text


def test_describe_handover_refuses_other_studies():
    params = variants.variant(0).params
    by_mass = studies.stability_boundaries(MODEL, params, "trailer_scale", [1.0, 2.0])
    with pytest.raises(ValueError, match="name 'l2t'"):
        studies.describe_handover(by_mass, params)
    with pytest.raises(TypeError, match="bounds must be a StabilityBoundaries"):
        studies.describe_handover(None, params)


def _release(number):
    params = variants.variant(number).params
    crit = labkit.critical_speed(MODEL, params)
    return labkit.simulate(params, crit.vx - 4.0, 15.0, Gamma0=np.radians(15.0),
                           tire="saturating", mu=0.3)


def test_a_swing_that_lasts_is_given_in_degrees_after_the_time():
    run = _release(0)
    assert run.status == "end_time"
    peak = np.degrees(np.abs(run.Gamma[run.t > 10.0]).max())
    assert performance.describe_swing(run, 10.0) == (
        f"the hitch angle still swings by up to ±{peak:.0f}° after 10 s (it started at 15°)")


def test_a_run_that_spins_to_no_forward_speed_says_so():
    run = _release(109)   # on mu = 0.3 this car-trailer spins before 10 s
    assert run.status == "low_speed" and run.t_stop < 10.0
    text = performance.describe_swing(run, 10.0)
    assert text.startswith(f"the run ended at {run.t_stop:.1f} s, before 10 s")
    assert "spun" in text and "swings by" not in text
    turn = np.degrees(run.psi_c[-1] - run.psi_c[0])
    assert f"turned by {turn:+.0f}°" in text


def test_describe_swing_names_a_bad_argument():
    with pytest.raises(TypeError, match="run must be a SimulationResult"):
        performance.describe_swing("run")
    with pytest.raises(ValueError, match="t_after"):
        performance.describe_swing(_release(0), -1.0)
