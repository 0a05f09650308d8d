"""``hydroservo anticipate``: pre-compensated commands (anticipation)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import typer
from rich.table import Table
from rich.text import Text

from hydroservo.cli.common import (
    FLAG,
    ContourOption,
    DesignOption,
    IndexOption,
    JsonResultOption,
    MachineOption,
    MaxTimeOption,
    ProgressBar,
    SetOption,
    TimeStepDefaultOption,
    ToolRadiusOption,
    ToolTableOption,
    UnitsOption,
    _fmt,
    _ratio_words,
    app,
    console,
    contour_from_options,
    design_from_options,
    given_options,
    max_time_option,
    print_json,
    time_step_option,
    units_option,
)
from hydroservo.io import options
from hydroservo.io.files import json_ready
from hydroservo.io.units import current_report_units


@app.command()
def anticipate(
    ctx: typer.Context,
    design: str | None = DesignOption,
    set_: list[str] | None = SetOption,
    method: str = typer.Option(
        "learning",
        "--method",
        help="learning (default), preshape, reversal, feedforward or optimal (the command "
        "optimized on the nonlinear simulation).",
    ),
    out: Path = typer.Option(
        ..., "--out", help="Folder for command.csv, result.json, robustness.md and the plots."
    ),
    joint: bool = typer.Option(
        False,
        "--joint",
        metavar=FLAG,
        help="feedforward: tune the gain jointly with the five servo parameters.",
    ),
    iterations: int = typer.Option(
        40, "--iterations", help="learning and optimal: iterations at most (1 to 1000)."
    ),
    robust_machines: int = typer.Option(
        0,
        "--robust-machines",
        help="optimal: machines sampled from --uncertainty and optimized on together with "
        "the nominal one, 0 to 64 (default 0: the nominal machine only; see docs/model.md "
        "11).",
    ),
    uncertainty: str = typer.Option(
        "perturbations",
        "--uncertainty",
        help="optimal: uncertainty file or shipped name the machines are sampled from "
        "(default: perturbations, the robustness report's spread; on an SI drive its "
        "plant's).",
    ),
    sampling: str = typer.Option(
        "spread",
        "--sampling",
        help="optimal: spread (the uncertainty's edges first, default) or random.",
    ),
    robust_weight: float = typer.Option(
        1.0,
        "--robust-weight",
        help="optimal: weight of the sampled machines' bound against the nominal machine's "
        "terms, 0 to 1e6 (lower: closer to the nominal optimum, less robust).",
    ),
    seed: int = typer.Option(
        1, "--seed", help="optimal: seed of the sampled machines, 0 to 4294967294."
    ),
    measured: Path | None = typer.Option(
        None,
        "--measured",
        help="learning: the trace of the run just made on the machine (t_s, xc_in, yc_in, "
        "x_in, y_in; mm spellings too): write the next run's command into --out (its "
        "learning.json keeps the record; --machine is the identified machine).",
    ),
    learn: str = typer.Option(
        "mismatch",
        "--learn",
        help="--measured: what is learned: mismatch (the part of the measured error the "
        "--machine model does not predict; from commissioning's command, default) or error "
        "(the whole measured error; from the plain command).",
    ),
    robust: bool = typer.Option(
        True,
        "--robust/--no-robust",
        metavar=FLAG,
        help="Run the command on perturbed machines (robustness.md).",
    ),
    machine: str = MachineOption,
    contour: str = ContourOption,
    tool_radius: float | None = ToolRadiusOption,
    tool_table: Path | None = ToolTableOption,
    index: str = IndexOption,
    dt: float | None = TimeStepDefaultOption,
    as_json: bool = JsonResultOption,
    units: str | None = UnitsOption,
    max_time: float | None = MaxTimeOption,
):
    """Pre-compensate the command (anticipation) so the tool follows the contour closer."""
    max_time_option(max_time)
    chosen_units = units_option(units, machine, contour)
    if measured is not None:
        _learn_from_run(ctx, method, measured, learn, design, set_, machine, contour, out, as_json)
        return
    options.applies("--learn", "learn" in given_options(ctx), False, "with --measured RUN.csv")
    from hydroservo.io.runfolder import claimed
    from hydroservo.studies.anticipate import anticipate as run_anticipate

    flags = {
        "iterations": iterations,
        "joint": joint,
        "robust_machines": robust_machines,
        "uncertainty": uncertainty,
        "sampling": sampling,
        "robust_weight": robust_weight,
        "seed": seed,
    }
    method_options = _method_options(method, flags, given_options(ctx))
    step = time_step_option(dt)
    options.output_folder(out, "--out")
    chosen = design_from_options(design, set_, machine)
    # the lowest index of the runs so far: optimal's result trades some of it for the
    # largest |e_p|, so the final index can be higher
    with claimed(out, "anticipate"), ProgressBar("lowest I run", quiet=as_json) as bar:
        result = run_anticipate(
            chosen,
            method,
            machine=machine,
            contour=contour_from_options(contour, tool_radius, tool_table, chosen_units),
            index=index,
            dt=step,
            robust=robust,
            progress=bar,
            **method_options,
        )
        written = result.save(out)  # the run succeeded: now write
    warning = result.dt_check.warning("the anticipated command at dt =")
    if warning:
        sys.stderr.write(warning + "\n")
        sys.stderr.flush()
    if as_json:
        print_json(json_ready(result.to_dict(command=False)))
        return
    _print_result(result, method, written)


def _learn_from_run(ctx, method, measured, learn, design, set_, machine, contour, out, as_json):
    """``--measured``: one step of learning from measured runs (docs/guides/commission.md)."""
    from hydroservo.errors import InputError
    from hydroservo.io.runfolder import claimed
    from hydroservo.studies.anticipate.measured import (
        MeasuredLearningSettings,
        learn_from_run,
        write_step,
    )

    if method != "learning":
        raise InputError("--measured: applies to --method learning (learning from measured runs)")
    extra = given_options(ctx) & {"iterations", "robust_machines", "joint", "uncertainty"}
    if extra:
        raise InputError(f"--{sorted(extra)[0].replace('_', '-')}: does not apply with --measured")
    options.output_folder(out, "--out")
    options.choice(learn, "--learn", ("mismatch", "error"), "what is learned")
    settings = MeasuredLearningSettings(learn=learn)
    chosen = design_from_options(design, set_, machine)
    with claimed(out, "anticipate"):
        step = learn_from_run(measured, chosen, machine, contour, out, settings)
        written = write_step(step, measured, out)
    if as_json:
        print_json(json_ready(step.to_dict()))
        return
    shown = current_report_units()
    per_mil, small = shown.small / 1e3, shown.small_label
    verdict = "rejected (worse than the best run): from the best run again" if step.rejected else ""
    console.print(
        f"run {len(step.runs)}: largest measured |e_p| {step.run_max_mils * per_mil:.4f} "
        f"{small} (best {step.best_max_mils * per_mil:.4f}) {verdict}"
    )
    console.print(
        f"next command: step {step.step:g}, predicted largest |e_p| "
        f"{step.predicted_max_mils * per_mil:.4f} {small}"
        + ("" if step.step else " (no step helps: the best run's command again)")
    )
    console.print(Text("written: " + ", ".join(str(p) for p in written)))


def _method_options(method: str, flags: dict, given: set[str]) -> dict:
    """The method's own options given on the command line, checked: an option of another
    method, or one of the sampled machines without --robust-machines, is refused by its
    flag."""
    from hydroservo.errors import InputError
    from hydroservo.studies.anticipate import registry
    from hydroservo.studies.anticipate.base import settings_from

    options.choice(method, "--method", tuple(registry.methods()), "method")
    method_options = {k: v for k, v in flags.items() if k in given}
    try:  # the method's settings, named by their flags
        settings_from(registry.get(method), **method_options)
    except InputError as exc:
        key, _, rest = str(exc).partition(":")
        flag = "--" + key.replace("_", "-")
        raise InputError(f"{flag}:{rest}" if key in method_options else str(exc)) from None
    for key in ("uncertainty", "sampling", "robust_weight", "seed"):  # of sampled machines
        options.applies(
            "--" + key.replace("_", "-"),
            key in method_options,
            method_options.get("robust_machines", 0) > 0,
            "with --robust-machines N > 0 (the machines sampled from --uncertainty)",
        )
    return method_options


def _print_result(result, method: str, written) -> None:
    """The table without/with anticipation, the cut, robustness and the files written."""
    from hydroservo.studies.anticipate.robustness import MIN_CUT_PERCENT

    w, a = result.without, result.with_
    shown = current_report_units()  # mils, or um in a mm report
    per_mil, small = shown.small / 1e3, shown.small_label
    table = Table(title=f"Anticipation: {method}")
    for col in ("", "without", "with"):
        table.add_column(col, justify="right")
    table.add_row("index", _fmt(w["index"]), _fmt(a["index"]))
    table.add_row(
        f"max |e_p| ({small})",
        _fmt(w["max_abs_error_mils"] * per_mil, ".3f"),
        _fmt(a["max_abs_error_mils"] * per_mil, ".3f"),
    )
    for i, (p0, p1) in enumerate(zip(w["peaks"], a["peaks"]), 1):
        table.add_row(
            f"peak {i} ({small})",
            _fmt(p0["error_mils"] * per_mil, "+.3f"),
            _fmt(p1["error_mils"] * per_mil, "+.3f"),
        )
    console.print(table)
    cut = result.max_error_cut_percent
    limits = result.details["flow_limited_speed_in_per_s"]
    within = "yes" if result.details["within_flow_limit"] else "NO"
    if not any(v is not None and math.isfinite(v) for v in limits):  # an SI drive's
        within = "no flow limit (SI drive)"
    console.print(
        f"max |e_p| cut {_fmt(cut, '.1f')} %, index "
        f"{_ratio_words(result.index_ratio)}; command within the flow limit: {within}"
    )
    for label, side in (("without", w), ("with", a)):
        if side.get("oscillating") or not side["completed"]:
            console.print(Text(f"{label} anticipation: {side['reason']}"))
    counts = result.robustness_summary()
    if counts:
        worst = counts["worst"]
        console.print(
            f"robustness on {counts['machines']} perturbed machines: cuts the largest "
            f"|e_p| by {MIN_CUT_PERCENT:g} % or more on {counts['beats']}/"
            f"{counts['machines']} (worst: {worst['parameter']} x{worst['factor']}, "
            f"cut {worst['max_error_cut_percent']:.1f} %); lowers the index by "
            f"{MIN_CUT_PERCENT:g} % or more on {counts['lowers_index']}/"
            f"{counts['machines']}"
        )
    sampled = [r["max_error_cut_percent"] for r in result.details.get("sampled_machines", [])]
    if sampled[1:]:  # the nominal machine first
        console.print(
            f"optimized together with {len(sampled) - 1} sampled machines: their largest "
            f"|e_p| cut {min(sampled[1:]):.1f}..{max(sampled[1:]):.1f} % (robustness.md)"
        )
    console.print(Text("written: " + ", ".join(str(p) for p in written)))
