"""Notebooks 01–05 tell each student the truth about their own variant (issue 26).

Every notebook is executed (nbclient, a copy in a temporary folder, solutions in place) under
Table 1 and under three variants picked for what makes Table 1's sentences false: one without a
hand-over on the stability map (load 0.75 m), one with its load far forward (0.8 m) whose car
oversteers on its own and spins on the slippery road, and one with its load far back (0.4 m)
that spins too.  Then

* every markdown sentence that quotes a number with a unit either says it is Table 1's or
  quotes one of the course's own constants (speeds, inputs, limits the exercise fixes), and
* every printed sentence that states a parameter-dependent number or claim is recomputed here
  for that variant, from the reference model, and must agree.

Slow (four times five notebooks); select one variant with ``-k`` (``-k no_handover``).
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

import labkit
from labkit import performance, studies, variants
from tests import reference

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
SEED = "labkit-prose-test"
#: name -> (student id, the variant number it gets under SEED); None: no seed, Table 1
CASES = {
    "table1": None,
    "no_handover": ("s580", 347),
    "load_far_forward": ("s158", 109),
    "load_far_back": ("s692", 466),
}
NOTEBOOKS = ["01-derivation", "02-linear-check", "03-stability", "04-trailer-load", "05-lqr"]
#: numbers with units that the exercise itself fixes (test point, inputs, limits, design and
#: sweep speeds, map ranges): the same for every variant
COURSE_CONSTANTS = {"0.1 m/s", "0.1°", "1 kN·m", "1 m/s", "1.6 m", "10 s", "15°", "1°", "2 m/s",
                    "200 m/s", "3 m/s", "30 m/s", "3°", "4 s", "45 m/s", "5 %", "50 m/s", "5°"}
QUOTED = re.compile(r"(?<![\w.])[-−]?\d+(?:\.\d+)?\s*(?:m/s|km/h|Hz|kN·m|N·m|m|s|%|°|kg)(?![\w/])")
MODEL = labkit.LinearModel.from_equations(reference.equations())


@contextlib.contextmanager
def _environment(case):
    keep = {k: os.environ.get(k) for k in (variants.SEED_VARIABLE, variants.STUDENT_VARIABLE,
                                           "MPLBACKEND", "PYTHONPATH")}
    for k in keep:
        os.environ.pop(k, None)
    if case is not None:
        os.environ[variants.SEED_VARIABLE] = SEED
        os.environ[variants.STUDENT_VARIABLE] = case[0]
    os.environ["PYTHONPATH"] = str(ROOT)   # the kernel imports this checkout's labkit
    try:
        yield
    finally:
        for k, v in keep.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@pytest.fixture(scope="module", params=list(CASES))
def executed(request, tmp_path_factory):
    """(variant, {notebook: nbformat notebook}) after running all five under that variant."""
    import nbformat
    from nbclient import NotebookClient

    case = CASES[request.param]
    if case is None:
        var = variants.variant(0)
    else:
        assert variants.number_for(case[0], SEED) == case[1], "the id no longer picks that variant"
        var = variants.variant(case[1])
    folder = tmp_path_factory.mktemp(f"nb-{request.param}")
    for name in NOTEBOOKS:
        shutil.copy(ROOT / "notebooks" / f"{name}.ipynb", folder)
    done = {}
    with _environment(case):
        for name in NOTEBOOKS:
            nb = nbformat.read(folder / f"{name}.ipynb", as_version=4)
            NotebookClient(nb, timeout=300, startup_timeout=120, kernel_name="python3",
                           resources={"metadata": {"path": str(folder)}}).execute()
            done[name] = nb
    return var, done


def _printed(nb) -> str:
    parts = []
    for cell in nb.cells:
        for out in cell.get("outputs", []) if cell.cell_type == "code" else []:
            if out.output_type == "stream":
                parts.append(out.text)
            elif "text/plain" in out.get("data", {}):
                parts.append(out.data["text/plain"])
    return "\n".join(parts)


def _line(text: str, start: str) -> str:
    lines = [ln for ln in text.splitlines() if ln.startswith(start)]
    assert lines, f"no printed line starts with {start!r}"
    return lines[0]


def test_markdown_quotes_only_course_constants_or_says_table1(executed):
    _, done = executed
    wrong = []
    for name, nb in done.items():
        for cell in nb.cells:
            if cell.cell_type != "markdown":
                continue
            for sentence in re.split(r"(?<=[.!?])\s+", cell.source):
                if "Table 1" in sentence:
                    continue
                wrong += [(name, cell.get("id"), q, sentence[:100]) for q in QUOTED.findall(sentence)
                          if q not in COURSE_CONSTANTS]
    assert not wrong, f"numbers quoted as if they held for every variant: {wrong}"


def test_02_shows_this_variant_and_its_test_point(executed):
    var, done = executed
    text = _printed(done["02-linear-check"])
    assert f"Task 6b moves the trailer's load forward to l2t = {var.load_l2t:g} m" in text
    if var.number:
        assert f"variant {var.number} of {variants.pool_size()}" in text
        assert f"{var.params.mt:>10g}" in _line(text, "mt ")
    for k, row in enumerate(ln for ln in text.splitlines() if re.match(r"x\d = ", ln)):
        assert float(row.split()[-1]) == pytest.approx(var.dx_correct[k], abs=5e-5)


def test_03_critical_speed_frequency_and_slippery_release(executed):
    var, done = executed
    text = _printed(done["03-stability"])
    crit = labkit.critical_speed(MODEL, var.params)
    assert str(crit) in text
    predicted = float(re.search(r"predicted by eigenvalues: ([\d.]+) Hz", text).group(1))
    simulated = float(re.search(r"simulated snaking: +([\d.]+) Hz", text).group(1))
    assert predicted == pytest.approx(crit.frequency_hz, abs=0.006)
    assert simulated == pytest.approx(predicted, abs=0.05)   # "what the crossing pair predicts"
    assert predicted < 1.0                                  # "well below one swing per second"
    run = labkit.simulate(var.params, crit.vx - 4.0, 15.0, Gamma0=np.radians(15.0),
                          tire="saturating", mu=0.3)
    assert f"μ = 0.3: {performance.describe_swing(run, t_after=10.0)}" in text
    assert "low_speed" not in text


def test_04_load_position_handover_and_the_two_runs(executed):
    var, done = executed
    p, load = var.params, var.load_l2t
    text = _printed(done["04-trailer-load"])
    moved = p.with_trailer_com(load)
    assert f"l2t = {load:g} m: {labkit.critical_speed(MODEL, moved)}" in text
    bounds = studies.stability_boundaries(MODEL, p, "l2t", np.linspace(-1.0, 2.0, 301), v_max=200.0)
    assert studies.describe_handover(bounds, p) in text
    # the hitch-angle sentence: the divergent run's Γ stays smaller, changes sign a few times at
    # most, and the heading turns further than in the snaking run
    rows = [re.search(r"\|Γ\| up to ([\d.]+)°, (\d+) sign changes .* heading ([+-]\d+)°", ln)
            for ln in text.splitlines() if "sign changes after the steering input" in ln]
    (g_osc, n_osc, h_osc), (g_div, n_div, h_div) = [tuple(map(float, r.groups())) for r in rows]
    assert g_div < g_osc and n_div <= 3 < n_osc and abs(h_div) > abs(h_osc)
    # l2t = 0: "inf" for a car that understeers alone, else a divergence above the snaking
    first = next(ln for ln in text.splitlines() if ln.startswith("l2t = 0 ") and "closed form" in ln)
    closed = float(re.search(r"closed form +(\S+) m/s", first).group(1))
    understeers = p.kf * p.l1c - p.kr * p.l2c < 0
    assert math.isinf(closed) == understeers
    assert closed > labkit.critical_speed(MODEL, p).vx
    # sensitivities: l2t positive over the axle, negative at the load; m_t negative on both sides
    sens = [studies.critical_speed_sensitivities(MODEL, q).as_dict() for q in (p, moved)]
    assert sens[0]["l2t"] > 0 > sens[1]["l2t"]
    assert sens[0]["mt"] < 0 and sens[1]["mt"] < 0
    assert f"l2t {sens[0]['l2t']:+.2f}" in _line(text, "l2t = 0: l2t")
    assert f"l2t {sens[1]['l2t']:+.2f}" in _line(text, f"l2t = {load:g} m: l2t")


def test_05_load_range_reaches_this_variants_load(executed):
    var, done = executed
    text = _printed(done["05-lqr"])
    load = var.load_l2t
    diverge = labkit.critical_speed(MODEL, var.params.with_trailer_com(load), v_max=50.0)
    assert f"l2t = {load:.2f} m: uncontrolled divergent from {diverge.vx:.2f} m/s" in text
    # "neither actuator comes near its limit" (5° and 3 kN·m) on the course's input
    found = re.search(r"largest δt: ([\d.]+)°, largest ΔM: ([\d.]+) kN·m", text)
    assert float(found.group(1)) < 2.5 and float(found.group(2)) < 1.5
