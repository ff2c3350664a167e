"""The answers the solution cells compute, and their expected grades, computed here in-process.

An independent check of the grader: :func:`answers` builds every check cell's answers the way
the notebooks' solution cells do (from the reference equations, or from equations a test has
changed on purpose), without a kernel, a sandbox or a hand-in; :func:`expected_points` judges
them by calling ``labkit.checks`` directly at the instructor's points.  The end-to-end tests
compare the grader's gradebook with these numbers (carry-forward included: checks that judge
with the student's own model are given that model).
"""

from __future__ import annotations

import warnings
from typing import Any

import control
import numpy as np

import labkit
from labkit import checks
from labkit.checks import checking
from labkit.instructor.verdicts import HIDDEN_FINGERPRINTS
from tests import reference

SPEEDS = np.linspace(1, 50, 100)  # the course's sweep, as notebooks 03 and 05 make it
Q_DELTA, Q_M = [1, 10, 10, 100], [1e6, 1e7, 1e7, 1e8]  # the solution cells' weights


def answers(f: list | None = None, *, actuator_swap: bool = False, v_estimate: float | None = None,
            l2t: float | None = None, scale: float = 2.0, variant=None) -> dict[str, dict[str, Any]]:
    """grade id -> {name: value} as the solution cells compute them from the equations ``f``.

    At the parameters of ``variant`` (a :class:`labkit.variants.Variant`; default Table 1), with
    the trailer's CoM moved to ``l2t`` in Task 6b (default: the variant's load position).
    """
    from labkit import variants

    variant = variants.variant(0) if variant is None else variant
    f = reference.equations() if f is None else f
    params = variant.params
    load = variant.load_l2t
    l2t = load if l2t is None else l2t
    model = labkit.LinearModel.from_equations(f)
    tp = checks.test_point(variant)
    M1, D1, C1 = model.matrices(params, tp.vx)
    A, B = np.linalg.solve(M1, D1), np.linalg.solve(M1, C1)
    sweep = labkit.stability_sweep(model, params, SPEEDS)
    if v_estimate is None:
        v_estimate = float(sweep.speeds[np.argmax(sweep.min_damping < 0)])
    moved = params.with_trailer_com(l2t)
    heavy = params.with_trailer_com(load).scale_trailer(scale)
    crit_05, crit_heavy = labkit.critical_speed(model, moved), labkit.critical_speed(model, heavy)
    A30, B30 = model.state_space(params, 30.0)
    cols = (2, 1) if actuator_swap else (1, 2)
    L_delta = control.lqr(A30, B30[:, [cols[0]]], np.diag(Q_DELTA), 1.0)[0]
    L_M = control.lqr(A30, B30[:, [cols[1]]], np.diag(Q_M), 1.0)[0]
    r = reference
    return {
        "task1-check": {"car": r.car}, "task2-check": {"trailer": r.trailer},
        "task3a-check": {"Ozt_expr": r.Ozt}, "task3b-check": {"vyt_dot_expr": r.vyt_dot},
        "task3c-check": {"slip_angles": [r.alpha_f, r.alpha_r, r.alpha_t]},
        "task4-check": {"f": f},
        "task5a-check": {"A": A, "B": B, "M": M1, "D": D1, "C": C1, "f": f},
        "task5b-check": {"dx": A @ tp.x + B @ tp.u, "f": f, "A": A, "B": B},
        "task6a-estimate-check": {"v_estimate": v_estimate, "model": model, "speeds": SPEEDS},
        # a model without a critical speed: the solution cell stops at `.vx`, the stubs' None stay
        "task6b-check": {"params_05": moved, "v_crit_05": getattr(crit_05, "vx", None),
                         "kind_05": getattr(crit_05, "kind", None), "model": model},
        "task6c-check": {"params_heavy": heavy, "v_crit_heavy": getattr(crit_heavy, "vx", None),
                         "kind_heavy": getattr(crit_heavy, "kind", None), "model": model},
        "task7-trailer-check": {"L_delta": L_delta, "Q_delta": Q_DELTA, "model": model},
        "task7-torque-check": {"L_M": L_M, "Q_M": Q_M, "model": model},
    }


def expected_points(given: dict[str, dict[str, Any]], points: dict[str, float],
                    variant=None) -> dict[str, float]:
    """grade id -> points, judging ``given`` with ``labkit.checks`` at the instructor's points,
    at the parameters of ``variant`` (default Table 1)."""
    from labkit import variants

    variant = variants.variant(0) if variant is None else variant
    params, vx = variant.params, checks.test_point(variant).vx
    calls = {
        "task1-check": lambda a: checks.check_car_equations(a["car"]),
        "task2-check": lambda a: checks.check_trailer_equations(a["trailer"]),
        "task3a-check": lambda a: checks.check_trailer_yaw_rate(a["Ozt_expr"]),
        "task3b-check": lambda a: checks.check_trailer_acceleration(a["vyt_dot_expr"]),
        "task3c-check": lambda a: checks.check_slip_angles(a["slip_angles"]),
        "task4-check": lambda a: checks.check_linear_system(a["f"]),
        # M, D, C of the student's own equations at the judged parameters (as the grader rebuilds them)
        "task5a-check": lambda a: checks.check_state_matrices(
            a["A"], a["B"], *labkit.LinearModel.from_equations(a["f"]).matrices(params, vx)),
        "task5b-check": lambda a: checks.check_test_point(a["dx"], a["A"], a["B"], a["f"],
                                                          variant=variant),
        # judged on the course's plot, whatever `speeds` the kernel handed in beside the estimate
        "task6a-estimate-check": lambda a: checks.check_critical_speed_estimate(
            a["v_estimate"], a["model"], params, SPEEDS),
        "task6b-check": lambda a: checks.check_load_moved(a["params_05"], a["v_crit_05"], a["kind_05"],
                                                          a["model"], params),
        "task6c-check": lambda a: checks.check_heavier_trailer(
            a["params_heavy"], a["v_crit_heavy"], a["kind_heavy"], a["model"], params),
        "task7-trailer-check": lambda a: checks.check_lqr_gain(a["L_delta"], a["Q_delta"], a["model"], params,
                                                               "delta_t"),
        "task7-torque-check": lambda a: checks.check_lqr_gain(a["L_M"], a["Q_M"], a["model"], params,
                                                              "DeltaM"),
    }
    out = {}
    with checking(fingerprints=HIDDEN_FINGERPRINTS), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for gid, value in given.items():
            with checking(memory="fresh"):
                out[gid] = points[gid] if value is not None and calls[gid](value).passed else 0.0
    return out


def hand_in_of(gid: str, given: dict[str, Any], folder) -> dict:
    """The hand-in a check cell would send for the in-process answers ``given`` of ``gid``.

    The files the notebooks hand on (equations, model) are written with ``LinearModel.save`` into
    ``folder`` and handed in as their text, as :func:`labkit.handin.saved_model` does.
    """
    from pathlib import Path

    from labkit.handin import encode
    from labkit.saved_work import EQUATIONS_FILE, MODEL_FILE

    def file(model, name):
        path = model.save(Path(folder) / name)
        return {"file": {"name": name, "text": path.read_text(encoding="utf-8")}}

    names = {"task5a-check": ("A", "B"), "task5b-check": ("dx",),
             "task6a-estimate-check": ("v_estimate", "speeds"),
             "task6b-check": ("params_05", "v_crit_05", "kind_05"),
             "task6c-check": ("params_heavy", "v_crit_heavy", "kind_heavy"),
             "task7-trailer-check": ("L_delta", "Q_delta"), "task7-torque-check": ("L_M", "Q_M")}
    if gid not in names:
        return {"grade_id": gid, "answers": {k: encode(v) for k, v in given.items()}}
    out = {k: encode(given[k]) for k in names[gid]}
    if gid in ("task5a-check", "task5b-check"):
        f = given.get("f") or reference.equations()
        out["equations"] = file(labkit.LinearModel.from_equations(f), EQUATIONS_FILE)
    else:
        out["model"] = file(given["model"], MODEL_FILE)
    return {"grade_id": gid, "answers": out}


def derive(car: list, trailer: list, slip_angles: list | None = None, *, Ozt=None, vyt_dot=None,
           tire_factor: int = 2) -> list:
    """The four Task 4 equations from Task 1–3 answers, as notebook 01's solution cell does it."""
    import sympy as sp

    from labkit import symbols as S

    r = reference
    slip_angles = slip_angles or [r.alpha_f, r.alpha_r, r.alpha_t]
    n = tire_factor
    tires = {S.Fyf: n * S.kf * S.alpha_f, S.Fyr: n * S.kr * S.alpha_r, S.Fyt: n * S.kt * S.alpha_t}
    slips = dict(zip([S.alpha_f, S.alpha_r, S.alpha_t], slip_angles, strict=True))
    kinematics = {S.Ozt: r.Ozt if Ozt is None else Ozt, S.Ozt_dot: S.Ozc_dot + S.dGamma_dot,
                  S.vyt_dot: r.vyt_dot if vyt_dot is None else vyt_dot}
    lateral, yaw = [e.subs(kinematics) for e in trailer]
    Fyht = sp.solve(lateral, S.Fyht)[0]
    hitch = {S.Fyhc: -Fyht, S.Fyht: Fyht}
    f = [e.subs(hitch).subs(tires).subs(slips) for e in (car[0], car[1], yaw)]
    return [sp.expand(-e) for e in f] + [S.dGamma - S.Gamma_dot]
