"""Checks for Tasks 6b and 6c: the trailer's load moved forward, and a heavier trailer.

Each check takes what the student built (the parameter set) and found (the critical speed and its
kind) and judges both against the student's *own* model at the right parameters (Table 1, or the
student's own variant of it, whose Task 6b load position may differ from 0.5 m:
:func:`labkit.variants.load_l2t_for`), so the answer
cannot be a number pasted from somewhere: a speed passes only if it is that model's critical
speed at parameters that were varied the right way.  Recognised slips are named by place and
kind (:mod:`labkit.checks.findings`): the speed of the unloaded case, km/h for m/s, a trailer made
longer instead of its load moved, the load moved backwards, the inertia left out of the scaling.
A speed or kind that is right for the student's own (wrong) parameters is no second mistake: the
parameters' finding says that it follows from them, and nothing else is said about it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from ..linear_model import LinearModel
from ..params import PARAMETER_INFO, Params
from ..stability import CriticalSpeed, critical_speed
from ..variants import LOAD_L2T, load_l2t_for, number_of
from .findings import Finding, failed, passed
from .result import CheckResult, never_raises, setup_problem
from .speed_answer import speed_answer
from .wrong_model import wrong_model_note

__all__ = ["check_load_moved", "check_heavier_trailer", "SPEED_TOLERANCE", "KIND_SPELLINGS",
           "LOAD_L2T", "HEAVY_FACTOR"]

TASK6B = "Task 6b (critical speed with the load moved forward)"
TASK6C = "Task 6c (critical speed of a heavier trailer)"
# LOAD_L2T (from labkit.variants): the exercise's load position for Task 6b with Table 1 [m]
#: the factor on mt and It in Task 6c
HEAVY_FACTOR = 2.0
#: accepted distance from the exact critical speed [m/s]: an exact computation lands within
#: 1e-9 m/s; reading the crossing off a damping plot of the course's grid (0.49 m/s apart) by eye
#: is good to about 1 m/s.  The nearest recognised slip (a trailer made longer instead of its load
#: moved) lies 2.5 m/s away at Table 1, so the slips stay apart.
SPEED_TOLERANCE = 1.0  # [m/s]
#: how the kind of instability may be written (lower case, surrounding spaces ignored)
KIND_SPELLINGS = {
    "oscillatory": "oscillatory", "oscillating": "oscillatory", "oscillation": "oscillatory",
    "snaking": "oscillatory",
    "divergent": "divergent", "divergence": "divergent", "diverging": "divergent",
}
_V_MAX = 200.0  # m/s, highest speed searched (well above both tasks' answers)


@never_raises(TASK6B)
def check_load_moved(params_05: Any, v_crit_05: Any, kind_05: Any, model: LinearModel,
                     params: Params) -> CheckResult:
    """Task 6b: parameters with the CoM moved forward, their critical speed and kind.

    Parameters
    ----------
    params_05 : Params
        The student's parameters: ``params`` with the trailer's CoM moved to the load position
        (``l2t = 0.5`` m for Table 1, the variant's ``load_l2t`` for a variant), ``L_t`` kept.
    v_crit_05 : int or float
        The critical speed the student found for them [m/s].
    kind_05 : str
        ``"oscillatory"`` or ``"divergent"`` (see :data:`KIND_SPELLINGS`).
    model : LinearModel
        The student's own model.
    params : Params
        Table 1, or the student's variant.
    """
    answers = {"params_05": params_05, "v_crit_05": v_crit_05, "kind_05": kind_05}
    return _check(TASK6B, _moved, "with the CoM {load:g} m ahead of the axle", answers, model,
                  params)


@never_raises(TASK6C)
def check_heavier_trailer(params_heavy: Any, v_crit_heavy: Any, kind_heavy: Any,
                          model: LinearModel, params: Params) -> CheckResult:
    """Task 6c: the load of 6b (``l2t = 0.5`` m for Table 1) with mt and It doubled; speed and kind.

    Parameters
    ----------
    params_heavy : Params
        ``params`` with the CoM at the load position of 6b (L_t kept) and mt, It multiplied by 2.
    v_crit_heavy : int or float
        Its critical speed [m/s].
    kind_heavy : str
        ``"oscillatory"`` or ``"divergent"``.
    model, params
        As for :func:`check_load_moved`.
    """
    answers = {"params_heavy": params_heavy, "v_crit_heavy": v_crit_heavy,
               "kind_heavy": kind_heavy}
    return _check(TASK6C, _heavier, "of the heavier trailer", answers, model, params)


# ---------------------------------------------------------------------------------------------
# what each task asks for, and the slips recognised beside it


def _moved(params: Params, load: float) -> tuple[Params, dict[str, Params]]:
    """Task 6b: the right parameters, and those of each recognised slip by name."""
    return params.with_trailer_com(load), {
        "longer": params.replace(l2t=load),
        "backwards": params.with_trailer_com(-load),
        "unmoved": params,
    }


def _heavier(params: Params, load: float) -> tuple[Params, dict[str, Params]]:
    """Task 6c: the right parameters, and those of each recognised slip by name."""
    moved = params.with_trailer_com(load)
    return moved.scale_trailer(HEAVY_FACTOR), {
        "mass only": moved.replace(mt=moved.mt * HEAVY_FACTOR),
        "inertia only": moved.replace(It=moved.It * HEAVY_FACTOR),
        "not moved": params.scale_trailer(HEAVY_FACTOR),
        "inverse": moved.scale_trailer(1 / HEAVY_FACTOR),
        "unscaled": moved,
    }


#: a critical speed that is the one of a slip's parameters: (kind, why), ``{load}`` filled in
_SPEED_SLIPS = {
    "unmoved": ("wrong", "this is the critical speed with the CoM over the axle (l2t = 0), not of "
                         "l2t = {load:g} m"),
    "longer": ("wrong", "this is the critical speed of a longer trailer (l1t kept): moving the "
                        "load keeps L_t = l1t + l2t"),
    "backwards": ("sign", "this is the critical speed with the load moved backwards; l2t is "
                          "positive when the CoM is ahead of the axle"),
    "unscaled": ("wrong", "this is the critical speed of 6b, before the trailer's mass was changed"),
    "not moved": ("wrong", "this is the critical speed of the heavier trailer with its CoM over the "
                           "axle; the load of 6b stays {load:g} m ahead of the axle"),
    "inverse": ("factor", "this is the critical speed of a lighter trailer: the factor multiplies "
                          "mt and It"),
}


def _check(task: str, variation: Any, what: str, answers: dict[str, Any], model: Any,
           params: Any) -> CheckResult:
    """Judge the three answers of 6b or 6c (parameters, speed, kind: in that order)."""
    problem = setup_problem(task, model=model, params=params)
    if problem is not None:
        return problem
    load = load_l2t_for(params)
    right, known = variation(params, load)
    (p_name, p_given), (v_name, v_given), (k_name, k_given) = answers.items()
    findings = _params_findings(p_given, p_name, right, params, known)
    slips = {key: (known[key], Finding(v_name, kind, why=why.format(load=load)))
             for key, (kind, why) in _SPEED_SLIPS.items() if key in known}
    return _judge(task, model, right, slips, findings, v_given, v_name, k_given, k_name,
                  what.format(load=load), p_given if findings else None)


_PARAM_SLIPS = {
    "longer": ("wrong", "l2t is right but l1t was kept, so the trailer got longer; moving the "
                        "load keeps L_t = l1t + l2t (Params.with_trailer_com)"),
    "backwards": ("sign", "the CoM was moved towards the back; l2t is positive when the CoM is "
                          "ahead of the axle"),
    "unmoved": ("wrong", "the trailer's CoM has not been moved"),
    "not moved": ("wrong", "the trailer's CoM is over its axle; keep the load of 6b"),
    "mass only": ("missing", "the yaw inertia It was not scaled with the mass"),
    "inertia only": ("missing", "the mass mt was not scaled with the inertia"),
    "inverse": ("factor", "the trailer got lighter: the factor multiplies mt and It"),
    "unscaled": ("wrong", "the trailer's mass and inertia are those of Table 1"),
}


def _params_findings(given: Any, name: str, right: Params, table1: Params,
                     known: dict[str, Params]) -> list[Finding] | CheckResult:
    """What is wrong with a parameter set (empty list: right)."""
    if given is None:
        return [Finding(name, "no answer")]
    if not isinstance(given, Params):
        return [Finding(name, "type", why=(
            f"it is a {type(given).__name__}; build it from params with with_trailer_com / "
            "scale_trailer"))]
    if _same(given, right):
        return []
    base = "Table 1" if number_of(table1) is None else "your variant"
    for key, candidate in known.items():
        if _same(given, candidate):
            kind, why = _PARAM_SLIPS[key]
            return [Finding(name, kind, why=why.replace("Table 1", base))]
    changed = [k for k in PARAMETER_INFO if not math.isclose(getattr(given, k), getattr(right, k),
                                                            rel_tol=1e-12, abs_tol=1e-12)]
    verb = "differs" if len(changed) == 1 else "differ"
    return [Finding(name, "wrong", why=f"{', '.join(changed)} {verb} from what the task asks "
                                       f"(start from params, {base})")]


def _same(a: Params, b: Params) -> bool:
    return all(math.isclose(getattr(a, k), getattr(b, k), rel_tol=1e-12, abs_tol=1e-12)
               for k in PARAMETER_INFO)


def _judge(task: str, model: LinearModel, right: Params, slips: dict, findings: list[Finding],
           v_answer: Any, v_name: str, kind_answer: Any, kind_name: str, what: str,
           wrong_params: Any = None) -> CheckResult:
    """Judge the speed and the kind after the parameters (``findings``: what is wrong with them).

    ``wrong_params`` are the student's parameters when they are not the task's: a speed and a
    kind that are right for *them* follow from that one slip, and are said to do so in the
    parameters' own finding instead of being counted as two more mistakes.
    """
    crit = critical_speed(model, right, v_max=_V_MAX)
    warning = wrong_model_note(model, "these results are")
    if crit is None or crit.vx == 0.0:
        state = "stays stable up to" if crit is None else "is unstable at every speed up to"
        return CheckResult(task, False, f"your model {state} {_V_MAX:g} m/s {what}, so it has no "
                                        "critical speed there; revisit your equations in "
                                        "notebooks 01 and 02 and their checks",
                           (*(f.text() for f in findings), *warning))
    findings = list(findings)
    v = speed_answer(v_answer, v_name)
    own = _own_critical_speed(model, wrong_params)
    follows = []  # the answers that are right for the student's own (wrong) parameters
    if own is not None and not isinstance(v, Finding) and abs(v - crit.vx) > SPEED_TOLERANCE \
            and abs(v - own.vx) <= SPEED_TOLERANCE:
        follows.append(v_name)
    elif isinstance(v, Finding):
        findings.append(v)
    else:
        findings += _speed_findings(v, v_name, crit, model, slips)
    # a kind is right if it is the task's, and follows from the parameters if it is theirs
    kind = _kind_findings(kind_answer, kind_name, crit)
    if kind and own is not None and not _kind_findings(kind_answer, kind_name, own):
        follows.append(kind_name)
    else:
        findings += kind
    if follows:
        findings[0] = _with_consequences(findings[0], follows)
    if not findings:
        return passed(task, f"the critical speed and its kind {what}, from your model", warning)
    return failed(task, findings, details=warning)


def _own_critical_speed(model: LinearModel, params: Any) -> CriticalSpeed | None:
    """The critical speed of the student's own parameter set, if it is one and has one."""
    if not isinstance(params, Params):
        return None
    own = critical_speed(model, params, v_max=_V_MAX)
    return None if own is None or own.vx == 0.0 else own


def _with_consequences(finding: Finding, names: list[str]) -> Finding:
    """The parameters' finding, saying that the answers ``names`` follow from it."""
    if len(names) == 1:
        note = (f"{names[0]} is right for the parameters you built, so it follows from this slip "
                "alone; find it again once the parameters are right")
    else:
        note = (f"{' and '.join(names)} are right for the parameters you built, so they follow "
                "from this slip alone; find them again once the parameters are right")
    return dataclasses.replace(finding, why=f"{finding.why}; {note}" if finding.why else note)


def _speed_findings(v: float, name: str, crit: CriticalSpeed, model: LinearModel,
                    slips: dict) -> list[Finding]:
    if abs(v - crit.vx) <= SPEED_TOLERANCE:
        return []
    for p, finding in slips.values():  # the specific slips first: a km/h match may be chance
        other = critical_speed(model, p, v_max=_V_MAX)
        if other is not None and abs(v - other.vx) <= SPEED_TOLERANCE:
            return [finding]
    if abs(v / 3.6 - crit.vx) <= SPEED_TOLERANCE:
        return [Finding(name, "units", why="it looks like km/h; the speed is asked in m/s")]
    return [Finding(name, "value", why=(
        "at that speed no eigenvalue of A crosses into the right half-plane; look for the lowest "
        "speed at which a damping ratio becomes negative"))]


def _kind_findings(value: Any, name: str, crit: CriticalSpeed) -> list[Finding]:
    if value is None:
        return [Finding(name, "no answer")]
    if not isinstance(value, str):
        return [Finding(name, "type", why=f"it is a {type(value).__name__}; write the kind as "
                                          "text, e.g. in quotes")]
    word = value.strip().lower()
    if word not in KIND_SPELLINGS:
        return [Finding(name, "name", why=f"unknown kind `{value.strip()}`; the kinds are "
                                          "'oscillatory' and 'divergent'")]
    if KIND_SPELLINGS[word] != crit.kind:
        return [Finding(name, "wrong", why=(
            "the kind does not match the eigenvalue that crosses at the critical speed: is it "
            "real, or one of a complex pair?"))]
    return []
