"""What Tasks 1–3 expect: the variables of each answer, and the physics pointers of its terms.

The checks of :mod:`labkit.checks.derivation` read an answer with these tables: which variables
it is written in, which symbols may appear in its coefficients, and, for each wrong term, where
in the physics to look (never the corrected term; see :mod:`labkit.checks.findings`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

from .. import symbols as S
from ._exact import CODE_NAME

__all__ = [
    "BalanceSpec", "ItemsSpec", "TASK1", "TASK2", "TASK3A", "TASK3B", "TASK3C", "FRAME_SIGN",
    "STATE_VARS", "PARAM_VARS", "STATE_HINTS", "GAMMA_FLIP", "CONVENTION", "SLIP_DEFINITION",
]


@dataclasses.dataclass(frozen=True)
class BalanceSpec:
    """A pair of equations of motion (force balance, moment balance)."""

    key: str
    task: str
    variables: tuple[str, ...]          # code names; the two pivots (derivatives) first
    roles: tuple[str, str]              # what the equation with each pivot is
    coefficients: tuple[str, ...]       # symbols allowed in coefficients
    hints: Mapping[tuple[str, str], str]
    symbol_hints: Mapping[str, str]
    start: str                          # where to begin when an equation holds none of its terms

    @property
    def pivots(self) -> tuple[str, str]:
        return self.variables[0], self.variables[1]


@dataclasses.dataclass(frozen=True)
class ItemsSpec:
    """One or more expressions, each unique (no scaling allowed)."""

    key: str
    task: str
    items: tuple[str, ...]              # names of the expected expressions
    labels: tuple[str, ...]             # how to call them in messages
    hints: Mapping[tuple[str, str], str]
    units: tuple[str, ...]              # what each expression is, with its unit (units slips)
    start: str                          # where to begin when an answer holds none of its terms
    flips: tuple[str, ...] = ("gamma",)  # mistaken conventions to recognise


_CAR_OUTSIDE = "Task 1 is about the car alone; the trailer acts on it only through Fyhc"
_TIRE_LATER = "keep the axle forces as Fyf, Fyr, Fyt here: the tire model comes in Task 4"
_STEER = "the steering angle acts through the slip angle, that is through the axle force"

TASK1 = BalanceSpec(
    key="task1",
    task="Task 1 (car equations of motion)",
    variables=("vyc_dot", "Ozc_dot", "vyc", "Ozc", "Fyf", "Fyr", "Fyhc", "DeltaM"),
    roles=("lateral force balance", "yaw moment balance"),
    coefficients=("mc", "Ic", "l1c", "l2c", "l3c", "vx"),
    hints={
        ("vyc_dot", "Ozc"): "the car's axes turn with it: think about what happens to the "
                            "forward velocity v_x when the frame turns",
        ("vyc_dot", "Fyf"): "every lateral force on the car enters, positive to the left",
        ("vyc_dot", "Fyr"): "every lateral force on the car enters, positive to the left",
        ("vyc_dot", "Fyhc"): "the hitch force is a lateral force on the car like the axle forces",
        ("vyc_dot", "DeltaM"): "a moment has no place in a force balance",
        ("Ozc_dot", "Fyf"): "the moment of the front axle force about the car's CoM: measure its lever arm "
                            "in the sketch, and mind on which side of the CoM the axle sits",
        ("Ozc_dot", "Fyr"): "the moment of the rear axle force about the car's CoM: measure its lever arm "
                            "in the sketch, and mind on which side of the CoM the axle sits",
        ("Ozc_dot", "Fyhc"): "the moment of the hitch force about the car's CoM: measure its lever arm in "
                             "the sketch, and mind on which side of the CoM the hitch sits",
        ("Ozc_dot", "DeltaM"): "ΔM turns the car directly, counter-clockwise positive",
        ("Ozc_dot", "Ozc"): "a yaw balance about the CoM holds the moments of the forces and the "
                            "yaw acceleration",
        ("vyc_dot", "vyc"): "v_yc enters only later, through the slip angles",
        ("Ozc_dot", "vyc"): "v_yc enters only later, through the slip angles",
    },
    symbol_hints={
        **dict.fromkeys(("kf", "kr", "kt", "alpha_f", "alpha_r", "alpha_t"), _TIRE_LATER),
        **dict.fromkeys(("delta_f", "delta_t"), _STEER),
        **dict.fromkeys(("mt", "It", "l1t", "l2t", "Fyt", "Fyht", "vyt", "Ozt", "vyt_dot",
                         "Ozt_dot", "dGamma", "Gamma", "dGamma_dot", "Gamma_dot"), _CAR_OUTSIDE),
    },
    start="draw the car alone with every force on it and the moment of each about its CoM",
)

_TRAILER_OWN = "write Task 2 in the trailer's own quantities (vyt, Ozt, ...); Task 3 links them to the car"

TASK2 = BalanceSpec(
    key="task2",
    task="Task 2 (trailer equations of motion)",
    variables=("vyt_dot", "Ozt_dot", "vyt", "Ozt", "Fyt", "Fyht"),
    roles=("lateral force balance", "yaw moment balance"),
    coefficients=("mt", "It", "l1t", "l2t", "vx"),
    hints={
        ("vyt_dot", "Ozt"): "the trailer's axes turn with it: think about what happens to the "
                            "forward velocity v_x when the frame turns",
        ("vyt_dot", "Fyt"): "every lateral force on the trailer enters, positive to the left",
        ("vyt_dot", "Fyht"): "the hitch force is a lateral force on the trailer like the axle force",
        ("Ozt_dot", "Fyt"): "the moment of the trailer axle force about the trailer's CoM: measure its "
                            "lever arm in the sketch, and mind on which side of the CoM the "
                            "axle sits",
        ("Ozt_dot", "Fyht"): "the moment of the hitch force about the trailer's CoM: measure its lever "
                             "arm in the sketch, and mind on which side of the CoM the hitch sits",
        ("Ozt_dot", "Ozt"): "a yaw balance about the CoM holds the moments of the forces and the "
                            "yaw acceleration",
        ("vyt_dot", "vyt"): "v_yt enters only later, through the slip angle",
        ("Ozt_dot", "vyt"): "v_yt enters only later, through the slip angle",
    },
    symbol_hints={
        "Fyhc": "use the hitch force acting on the trailer, Fyht",
        **dict.fromkeys(("kf", "kr", "kt", "alpha_f", "alpha_r", "alpha_t"), _TIRE_LATER),
        **dict.fromkeys(("delta_f", "delta_t"), _STEER),
        **dict.fromkeys(("vyc", "Ozc", "vyc_dot", "Ozc_dot", "dGamma", "Gamma", "dGamma_dot",
                         "Gamma_dot", "mc", "Ic", "l1c", "l2c", "l3c", "Fyf", "Fyr"), _TRAILER_OWN),
    },
    start="draw the trailer alone with every force on it and the moment of each about its CoM",
)

# Task 3b, the frame-change term: v_yt is measured along the trailer's axes, which turn relative to
# the car's at the rate Γ̇.  Where the term comes from, without saying what it is:
_FRAME = ("v_yt is measured along the trailer's axes, which turn relative to the car's at the "
          "rate Γ̇: the car's forward speed v_x, seen in the trailer frame, has a sideways part "
          "that depends on Γ; differentiate it before you set Γ = 0")
FRAME_SIGN = ("work out which way the sideways part of the car's forward speed v_x points in the "
              "trailer frame when Γ > 0, that is with the trailer turned to the left of the car, "
              "and keep that sign when you differentiate")

TASK3A = ItemsSpec(
    key="task3a", task="Task 3a (trailer yaw rate Ω_zt)", items=("Ozt",), labels=("Ω_zt",),
    hints={
        ("Ozt", "Ozc"): "the trailer's heading is the car's heading plus the hitch angle",
        ("Ozt", "dGamma"): "differentiate the definition Γ = ψ_t − ψ_c",
    },
    units=("a yaw rate, in rad/s",),
    start="start from the definition of the hitch angle in the sign conventions at the top",
)
TASK3B = ItemsSpec(
    key="task3b", task="Task 3b (trailer lateral acceleration v̇_yt)", items=("vyt_dot",),
    labels=("v̇_yt",),
    hints={
        ("vyt_dot", "vyc_dot"): "start from the lateral velocity of the hitch point",
        ("vyt_dot", "Ozc_dot"): "check the lever arms from the car CoM to the hitch and from the "
                                "hitch to the trailer CoM, and which yaw rate each turns with",
        ("vyt_dot", "dGamma_dot"): "Γ̈ turns the trailer about the hitch: check the lever arm "
                                  "that carries it to the trailer's CoM, in the sketch",
        ("vyt_dot", "dGamma"): _FRAME,
        ("vyt_dot", "Gamma"): "Γ = 0 is assumed in 3b",
        ("vyt_dot", "Ozc"): "the answer is wanted in the accelerations v̇_yc, Ω̇_zc, Γ̈ (and the "
                            "frame term)",
    },
    units=("an acceleration, in m/s²",),
    start="start from the lateral velocity of the hitch point and follow it to the trailer's CoM",
)
TASK3C = ItemsSpec(
    key="task3c", task="Task 3c (slip angles)", items=("alpha_f", "alpha_r", "alpha_t"),
    labels=("α_f", "α_r", "α_t"),
    flips=("gamma", "sign"),
    hints={
        ("alpha_f", "delta_f"): "the front wheels are steered by δf",
        ("alpha_f", "vyc"): "the slip angle is set by how the front axle moves, not the CoM",
        ("alpha_f", "Ozc"): "the car's yaw rate moves the front axle sideways: check that "
                             "lever arm in the sketch",
        ("alpha_r", "vyc"): "the slip angle is set by how the rear axle moves, not the CoM",
        ("alpha_r", "Ozc"): "the car's yaw rate moves the rear axle sideways: check that "
                             "lever arm in the sketch, and which way it moves the axle",
        ("alpha_r", "delta_f"): "the rear wheels are not steered",
        ("alpha_t", "delta_t"): "the trailer wheels are steered by δt",
        ("alpha_t", "Gamma"): "the car's velocity at the hitch, seen in the trailer frame, is "
                              "turned by the hitch angle",
        ("alpha_t", "Ozc"): "the car's yaw rate moves the trailer axle through several lever "
                            "arms along car and trailer: check each of them",
        ("alpha_t", "dGamma"): "Γ̇ turns the trailer about the hitch: check the lever arm from "
                               "the hitch to the trailer axle",
        ("alpha_t", "vyc"): "the trailer axle moves sideways with the hitch point, which moves "
                            "with the car",
        ("alpha_t", "delta_f"): "the front steering does not reach the trailer wheel",
    },
    units=("an angle, in rad",) * 3,
    start="start from how a slip angle is defined in the sign conventions at the top",
)

# states, their derivatives and inputs: what kinematic answers are written in
STATE_VARS = tuple(CODE_NAME[s] for s in (*S.STATE_DERIVATIVES, *S.STATES, *S.INPUTS))
PARAM_VARS = (*S.PARAMETERS, "vx")
STATE_HINTS = {
    **dict.fromkeys(("vyt", "Ozt", "vyt_dot", "Ozt_dot"),
                    "express it with the car's states and the hitch angle, which is what "
                    "Task 3 asks for"),
    **dict.fromkeys(("Fyf", "Fyr", "Fyt", "Fyhc", "Fyht"), "no forces in the kinematics"),
    **dict.fromkeys(("alpha_f", "alpha_r", "alpha_t"), "write the slip angle itself"),
}
GAMMA_FLIP = {"Gamma": -1, "dGamma": -1, "dGamma_dot": -1, "Gamma_dot": -1}
CONVENTION = ("the course measures the hitch angle as Γ = ψ_t − ψ_c, trailer yaw minus car yaw, "
              "so Γ grows when the trailer turns left relative to the car")
SLIP_DEFINITION = ("see how the slip angle is measured in the sign conventions at the top: a "
                   "positive α gives a force to the left")
