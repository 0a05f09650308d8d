"""Velocity feedforward into the velocity-error junction, as a command for the unchanged servo.

A feedforward u_ff = Kff * K5 * v / KG (the tachometer signal the commanded velocity v
would give; Kff = 1 is full velocity feedforward) added where the velocity error is
formed is the same, for the servo, as the command xc + (1 + Trf s) u_ff / K1: the ripple
filter and K1 are linear. So the result is a command table, and Kff is a parameter that
the optimizers tune alone or jointly with the five servo parameters.

An SI drive's cascade has this feedforward in itself (``ff_velocity``, the share of the
commanded speed added to its speed set point): the method tunes that value on the index
and leaves the command as it is (the result's design carries it). LinuxCNC's PID takes
its feedforward as gains in amperes (``FF1``, ``FF2``), which the optimizer tunes with
the loop (``optimize --parameters``): the method refuses it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydroservo.errors import InputError, SearchFailed
from hydroservo.io import options
from hydroservo.model.design import Design
from hydroservo.motion.command import CommandTable
from hydroservo.studies.anticipate import registry
from hydroservo.studies.anticipate.base import MethodOutput, Reference

__all__ = [
    "feedforward_command",
    "tune_gain",
    "tune_jointly",
    "KFF_BOUNDS",
    "Feedforward",
    "FeedforwardSettings",
]

KFF_BOUNDS = (0.0, 1.5)
CASCADE_FF_BOUNDS = (0.0, 1.0)  # ff_velocity: none to the ideal (beyond: it leads)


def feedforward_command(ref: Reference, design: Design, gain: float) -> np.ndarray:
    """The equivalent command (2, n) of velocity feedforward with gain ``gain``."""
    out = np.empty_like(ref.r)
    for a, axis in enumerate(ref.simulation.machine.axes):
        v = np.gradient(ref.r[a], ref.dt)
        dv = np.gradient(v, ref.dt)
        u_ff_per_k1 = gain * axis.K5 / (axis.KG * design.K1)
        out[a] = ref.r[a] + u_ff_per_k1 * (v + axis.Trf * dv)
    return out


def builder(ref: Reference):
    """``(design, {"Kff": g}) -> CommandTable`` for the optimizers' extra parameter."""

    def build(design: Design, extras: dict) -> CommandTable:
        return ref.table(feedforward_command(ref, design, extras["Kff"]))

    return build


def tune_gain(ref: Reference, design: Design, progress=None) -> tuple[np.ndarray, dict]:
    """The feedforward gain that minimises the index for a fixed design (bounded search)."""
    from scipy.optimize import minimize_scalar

    sim = ref.simulation

    def index(gain: float) -> float:
        ev = sim.run(design, ref.table(feedforward_command(ref, design, gain)))
        if progress:
            progress(ev)
        return ev.index if ev.completed else 1e9

    best = minimize_scalar(index, bounds=KFF_BOUNDS, method="bounded", options={"xatol": 1e-3})
    return feedforward_command(ref, design, best.x), {"Kff": float(best.x)}


def tune_jointly(
    ref: Reference,
    design: Design,
    method: str = "nelder-mead",
    max_evals: int = 1500,
    progress=None,
) -> MethodOutput:
    """The gain tuned together with the five servo parameters by an optimizer, under the
    stability requirement and the time-step check.

    Raises
    ------
    SearchFailed
        No evaluated design met the stability requirement and the time-step check.
    """
    from hydroservo.studies.optimize import ParameterSpace, optimize

    sim = ref.simulation
    space = ParameterSpace.around(design, extra={"Kff": (0.0, *KFF_BOUNDS)})
    result = optimize(
        method=method,
        space=space,
        simulation=sim,
        max_evals=max_evals,
        command_builder=builder(ref),
        progress=(lambda event: progress(None)) if progress else None,
    )
    if not result.success:
        raise SearchFailed(
            f"joint feedforward tuning found no design that meets the "
            f"stability requirement and the time-step check "
            f"({result.nfev} evaluations): {result.message}"
        )
    gain = result.parameters["Kff"]
    servo = result.design
    return MethodOutput(
        feedforward_command(ref, servo, gain),
        {"Kff": gain, "joint": True, "nfev": int(result.nfev)},
        servo,
    )


@dataclass(frozen=True)
class FeedforwardSettings:
    """Settings of velocity feedforward.

    Attributes
    ----------
    joint : bool
        Tune the gain together with the five servo parameters (the result's design is
        the retuned one).
    joint_method : str
        The optimizer of the joint tuning.
    joint_evals : int
        Its simulation budget.
    """

    joint: bool = False
    joint_method: str = "nelder-mead"
    joint_evals: int = 1500

    def __post_init__(self):
        if not isinstance(self.joint, bool):
            raise InputError(f"joint: must be true or false, got {self.joint!r}")
        options.count(self.joint_evals, "joint_evals", 1, options.MAX_EVALS)


def tune_cascade(ref: Reference, design, progress=None) -> MethodOutput:
    """An SI drive cascade's own velocity feedforward ``ff_velocity`` (both axes alike)
    that minimises the index, the command unchanged (bounded search)."""
    from scipy.optimize import minimize_scalar

    sim = ref.simulation
    table = ref.table(ref.r)

    def index(gain: float) -> float:
        ev = sim.run(design.replace(ff_velocity=float(gain)), table)
        if progress:
            progress(ev)
        return ev.index if ev.completed else 1e9

    best = minimize_scalar(
        index, bounds=CASCADE_FF_BOUNDS, method="bounded", options={"xatol": 1e-3}
    )
    gain = float(best.x)
    return MethodOutput(ref.r.copy(), {"ff_velocity": gain}, design.replace(ff_velocity=gain))


def check_drive(design, settings) -> None:
    """On an SI drive the method tunes the controller's ``ff_velocity`` (the cascade's,
    the cylinder's p_ff: a controller whose class declares ``FEEDFORWARD``): the PID and
    the joint tuning are refused (InputError, one line)."""
    if type(design.x).FEEDFORWARD is None:
        raise InputError(
            f"method feedforward: the {design.controller} controller takes its feedforward "
            "as gains (FF1, FF2 in A s/m, A s^2/m): give them with --set, or tune them "
            "with optimize --set FF1=... --parameters P,I,D,FF1"
        )
    if settings.joint:
        raise InputError(
            "joint: on an SI drive the cascade's feedforward is one of its values: tune it "
            "with the loop by optimize --set ff_velocity=0.5 --parameters Kv,Kp,Tn,ff_velocity"
        )


class Feedforward:
    """Velocity feedforward as its equivalent command, the gain alone or jointly tuned."""

    name = "feedforward"
    settings_type = FeedforwardSettings

    def check(self, design, settings: FeedforwardSettings) -> None:
        """Refuse what does not apply to an SI drive's controller (:func:`check_drive`)."""
        if not isinstance(design, Design):
            check_drive(design, settings)

    def compute(
        self, reference: Reference, design: Design, settings: FeedforwardSettings, progress
    ) -> MethodOutput:
        if not isinstance(design, Design):  # an SI drive's cascade: its ff_velocity
            check_drive(design, settings)
            return tune_cascade(reference, design, progress)
        if settings.joint:
            return tune_jointly(
                reference, design, settings.joint_method, settings.joint_evals, progress
            )
        return MethodOutput(*tune_gain(reference, design, progress))


registry.register(Feedforward())
