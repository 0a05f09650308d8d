"""``hydroservo reproduce``: the paper's study and its report."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from hydroservo.cli.common import (
    FLAG,
    ContourOption,
    IndexOption,
    MachineOption,
    MaxEvalsOption,
    MaxTimeOption,
    ProgressBar,
    SetOption,
    TimeStepOption,
    ToolRadiusOption,
    ToolTableOption,
    UnitsOption,
    _ratio_words,
    app,
    console,
    contour_from_options,
    design_from_options,
    max_time_option,
    paper_machine_only,
    print_json,
    time_step_option,
    units_option,
)
from hydroservo.errors import InputError
from hydroservo.io import options
from hydroservo.io.units import current_report_units
from hydroservo.model.design import as_design


@app.command()
def reproduce(
    out: Path = typer.Option(Path("results"), help="Run folder for the report, figures and data."),
    design: str = typer.Option(
        "A",
        "--design",
        "-d",
        help="Start design (file or shipped name), or 'calibrated' to fit Table 1 first.",
    ),
    set_: list[str] | None = SetOption,
    method: str = typer.Option(
        "hill-climb", help="Optimizer (default: the paper's hill climbing)."
    ),
    max_evals: int = MaxEvalsOption,
    seed: int = typer.Option(
        0,
        help="Seed of the stochastic parts (cma-es, the calibration), 0 to 4294967294; "
        "recorded but ignored by the deterministic methods.",
    ),
    machine: str = MachineOption,
    contour: str = ContourOption,
    tool_radius: float | None = ToolRadiusOption,
    tool_table: Path | None = ToolTableOption,
    index: str = IndexOption,
    dt: float | None = TimeStepOption,
    resume: bool = typer.Option(
        False,
        "--resume",
        metavar=FLAG,
        help="Continue a stopped study in --out (same settings) without repeating its evaluations.",
    ),
    as_json: bool = typer.Option(False, "--json", metavar=FLAG, help="Print the summary as JSON."),
    units: str | None = UnitsOption,
    max_time: float | None = MaxTimeOption,
):
    """The paper's study: start design, hill climbing, the Table-1 comparison and a report."""
    max_time_option(max_time)
    chosen_units = units_option(units, machine, contour)
    from hydroservo.studies.optimize import METHODS, MIN_EVALS
    from hydroservo.studies.reproduce import CALIBRATED
    from hydroservo.studies.reproduce import reproduce as run_study

    options.choice(method, "--method", METHODS, "method")
    options.count(max_evals, "--max-evals", MIN_EVALS, options.MAX_EVALS)
    options.seed(seed, "--seed")
    paper_machine_only(machine, "reproduce is the paper's study of its servo (Table 1)")
    if design == CALIBRATED:
        if set_:
            raise InputError("--set: applies to a design, not to --design calibrated")
        start = CALIBRATED
    else:
        try:
            start = design_from_options(design, set_, machine) if set_ else design
            as_design(start)
        except InputError as exc:
            raise InputError(f"--design: {exc}") from None
    with ProgressBar("best", quiet=as_json) as bar:
        study = run_study(
            start,
            out=out,
            method=method,
            max_evals=max_evals,
            seed=seed,
            machine=machine,
            contour=contour_from_options(contour, tool_radius, tool_table, chosen_units),
            index=index,
            dt=time_step_option(dt),
            resume=resume,
            progress=bar,
        )
    if as_json:
        data = study.to_dict()
        print_json(
            {
                k: data[k]
                for k in (
                    "start_name",
                    "method",
                    "start",
                    "optimum",
                    "reduction_percent",
                    "index_reduction_factor",
                    "meets_paper_reductions",
                    "paper",
                )
            }
        )
        return
    if study.optimum is None:
        console.print("[red]no design met the stability requirement[/]")
        raise typer.Exit(1)
    shown = current_report_units()  # mils, or um in a mm report
    per_mil = shown.small / 1e3
    table = Table(title=f"Table 1: error peaks, start vs optimum ({shown.small_label})")
    for col in (
        "#",
        "start t (s)",
        "start e_p",
        "optimum t (s)",
        "optimum e_p",
        "reduction %",
        "paper reduction %",
    ):
        table.add_column(col, justify="right")
    paper = study.paper["reduction_percent"] if study.meets_paper_reductions is not None else []
    for i, (p0, p1, r) in enumerate(
        zip(study.start["peaks"], study.optimum["peaks"], study.reduction_percent), 1
    ):
        table.add_row(
            str(i),
            f"{p0['t_s']:.4f}",
            f"{p0['error_mils'] * per_mil:+.3f}",
            f"{p1['t_s']:.4f}",
            f"{p1['error_mils'] * per_mil:+.3f}",
            f"{r:.1f}",
            f"{paper[i - 1]:.1f}" if paper else "-",
        )
    console.print(table)
    console.print(
        f"index {study.start['index']:.5g} -> {study.optimum['index']:.5g} "
        f"({_ratio_words(study.index_reduction_factor)}); report: {out / 'report.md'}"
    )
