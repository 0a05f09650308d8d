"""Robustness of an anticipated command: the same command on machines that differ from the
model it was tuned on (+-10 % in JL, TF, thetaD, B and +-20 % backlash; on an SI drive
what its plant declares: a ball screw's mass, stiffness, inertia and friction +-10 %,
backlash +-20 %, a cylinder's bulk modulus +-20 %, ...: :func:`perturbations_of`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from hydroservo.model.design import Design
from hydroservo.motion.command import CommandTable
from hydroservo.simulation.run import Simulation

__all__ = [
    "MIN_CUT_PERCENT",
    "PERTURBATIONS",
    "perturbations_of",
    "robustness",
    "robustness_markdown",
]

# A command beats no anticipation on a machine when it cuts the largest |e_p| by at least
# this much (a difference in the last digits is no improvement) and does not oscillate.
MIN_CUT_PERCENT = 1.0

PERTURBATIONS: tuple[tuple[str, float], ...] = (
    ("JL", 0.9),
    ("JL", 1.1),
    ("TF", 0.9),
    ("TF", 1.1),
    ("thetaD", 0.9),
    ("thetaD", 1.1),
    ("B", 0.9),
    ("B", 1.1),
    ("thetaD", 0.8),
    ("thetaD", 1.2),
)


def perturbations_of(machine) -> tuple[tuple[str, float], ...]:
    """The perturbed machines' (key, factor) for ``machine``: ``PERTURBATIONS`` for the
    paper's servo; for an SI drive each value its plant class declares as varying
    (``PERTURBED``: key and spread, :mod:`hydroservo.model.axes`) less and more by its
    spread, without the values it does not have (0: a preloaded nut, no cogging), which
    scaling would not change."""
    if not machine.drive:
        return PERTURBATIONS
    plant = machine.x.plant
    return tuple(
        (key, factor)
        for key, spread in type(plant).PERTURBED
        if getattr(plant, key) != 0.0
        for factor in (1 - spread, 1 + spread)
    )


def robustness(
    simulation: Simulation,
    design: Design,
    command: CommandTable,
    perturbations: Sequence[tuple[str, float]] | None = None,
    baseline_design: Design | None = None,
    progress=None,
) -> list[dict[str, Any]]:
    """Max |e_p| and index without and with the command on each perturbed machine
    (``perturbations``: default :func:`perturbations_of` the simulation's machine).

    ``baseline_design`` is the servo without anticipation (default: ``design``). Per row:
    ``beats_no_anticipation`` (the largest |e_p| cut by at least ``MIN_CUT_PERCENT``,
    completed and not oscillating) and ``lowers_index`` (the index lower by at least
    ``MIN_CUT_PERCENT``, completed and not oscillating). ``progress`` is called with each
    machine's row as it is done.
    """
    rows = []
    base_design = baseline_design or design
    if perturbations is None:
        perturbations = perturbations_of(simulation.machine)
    for key, factor in perturbations:
        sim = simulation.with_machine(simulation.machine.scaled(key, factor))
        without, with_ = sim.run(base_design), sim.run(design, command)
        cut = 100 * (1 - with_.max_abs_error / without.max_abs_error)
        sound = with_.completed and not with_.oscillating
        rows.append(
            {
                "parameter": key,
                "factor": factor,
                "max_error_without_mils": without.max_abs_error * 1e3,
                "max_error_with_mils": with_.max_abs_error * 1e3,
                "index_without": without.index,
                "index_with": with_.index,
                "completed": with_.completed,
                "oscillating": with_.oscillating,
                "max_error_cut_percent": cut,
                "beats_no_anticipation": sound and cut >= MIN_CUT_PERCENT,
                "lowers_index": sound
                and with_.index <= (1 - MIN_CUT_PERCENT / 100) * without.index,
            }
        )
        if progress:
            progress(rows[-1])
    return rows


def _fmt(value, spec: str = ".4g") -> str:
    return "-" if value is None or not math.isfinite(value) else format(value, spec)


def robustness_markdown(
    rows: Sequence[dict[str, Any]],
    method: str,
    nominal: tuple[dict, dict] | None = None,
    sampled: Sequence[dict[str, Any]] = (),
) -> str:
    """The robustness rows as a Markdown report: the nominal machine first (``nominal``:
    the ``to_dict`` of the runs without and with the command), then the perturbed
    machines, then (``sampled``) the machines the command was optimised on."""
    lines = [
        f"# Robustness of the anticipated command ({method})",
        "",
        "The command tuned on the nominal machine"
        + (" and the sampled machines below" if sampled else "")
        + ", run on machines that differ from it.",
        "",
        f"A machine counts as beaten when the largest |e_p| falls by at least "
        f"{MIN_CUT_PERCENT:g} % (and the run neither fails nor oscillates).",
        "",
        "| parameter | factor | max abs e_p without (mils) | with (mils) | cut % | "
        "index without | index with | beats no anticipation | index lower |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    if nominal is not None:
        w, a = nominal
        cut = 100 * (1 - a["max_abs_error_mils"] / w["max_abs_error_mils"])
        lines.append(
            f"| nominal | 1.00 | {w['max_abs_error_mils']:.3f} | "
            f"{a['max_abs_error_mils']:.3f} | {cut:.1f} | {_fmt(w['index'])} | "
            f"{_fmt(a['index'])} | - | - |"
        )
    for r in rows:
        lines.append(
            f"| {r['parameter']} | {r['factor']:.2f} | "
            f"{r['max_error_without_mils']:.3f} | "
            f"{r['max_error_with_mils']:.3f} | {r['max_error_cut_percent']:.1f} | "
            f"{_fmt(r['index_without'])} | {_fmt(r['index_with'])} | "
            f"{'yes' if r['beats_no_anticipation'] else 'NO'} | "
            f"{'yes' if r.get('lowers_index') else 'NO'} |"
        )
    if sampled:
        lines += [
            "",
            "## Machines the command was optimised on",
            "",
            "Drawn from the uncertainty (factors of the nominal x axis's values).",
            "",
            "| machine | factors | max abs e_p without (mils) | with (mils) | cut % | "
            "index without | index with |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in (r for r in sampled if r["machine"] != "nominal"):
            factors = ", ".join(f"{k} x{v:.3f}" for k, v in r["factors"].items()) or "-"
            lines.append(
                f"| {r['machine']} | {factors} | {r['max_error_without_mils']:.3f} | "
                f"{r['max_error_with_mils']:.3f} | {r['max_error_cut_percent']:.1f} | "
                f"{_fmt(r['index_without'])} | {_fmt(r['index_with'])} |"
            )
    return "\n".join(lines) + "\n"
