"""``hydroservo compare``: command shaping against the controller's compensations on one
contour, as a table (comparison.md), JSON and a bar chart."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table
from rich.text import Text

from hydroservo.cli.common import (
    FLAG,
    ContourOption,
    DesignOption,
    MachineOption,
    MaxTimeOption,
    SetOption,
    UnitsOption,
    app,
    console,
    design_from_options,
    err_console,
    max_time_option,
    print_json,
    units_option,
)
from hydroservo.io import options
from hydroservo.io.units import current_report_units


@app.command()
def compare(
    design: str | None = DesignOption,
    set_: list[str] | None = SetOption,
    machine: str = MachineOption,
    contour: str = ContourOption,
    evals: int = typer.Option(
        400, "--evals", help="Simulation budget of each tuning, 7 to 1000000."
    ),
    seed: int = typer.Option(0, "--seed", help="Seed of the tunings (CMA-ES), 0 to 4294967294."),
    anticipation: bool = typer.Option(
        True,
        "--anticipation/--no-anticipation",
        help="Include the optimal and learning commands (the slow rows).",
    ),
    out: Path | None = typer.Option(
        None, "--out", help="Write comparison.md, comparison.json and comparison.png here."
    ),
    as_json: bool = typer.Option(False, "--json", metavar=FLAG, help="Print the table as JSON."),
    units: str | None = UnitsOption,
    max_time: float | None = MaxTimeOption,
):
    """Design with none, optimal and learning commands, each compensation tuned, and all
    compensations: index and largest |e_p| on the nominal and the perturbed machines."""
    max_time_option(max_time)
    units_option(units, machine, contour)
    from hydroservo.cli.common import _drive_machine
    from hydroservo.io.runfolder import claimed
    from hydroservo.simulation.run import Simulation
    from hydroservo.studies.comparison import compare as run_comparison
    from hydroservo.studies.optimize import MIN_EVALS

    options.count(evals, "--evals", MIN_EVALS, options.MAX_EVALS)
    options.seed(seed, "--seed")
    if out is not None:
        options.output_folder(out, "--out")
    default = None if _drive_machine(machine) is not None else "B"  # a drive: its own start
    chosen = design_from_options(design or (default if not set_ else None), set_, machine)
    Simulation(machine, contour)  # read both now: a bad file is refused before the run

    def shown(row) -> None:  # progress, on standard error beside the table
        if not as_json:
            err_console.print(f"  {row.label}: {row.seconds:.1f} s", highlight=False)

    with claimed(out, "compare"):  # held, and marked incomplete until written
        result = run_comparison(
            chosen,
            machine,
            contour,
            evals,
            seed,
            anticipation,
            progress=shown,
            name=design or ("given by --set" if set_ else default or "the machine's start"),
        )
        written = result.save(out) if out is not None else []
    if as_json:
        print_json(result.to_dict())
        return
    shown = current_report_units()  # mil, or um in a mm report
    small = shown.small_unit
    table = Table(title=f"design {result.design}: nominal and worst of the perturbed machines")
    for col in ("with", "I", f"max |e_p| ({small})", "worst I", f"worst max |e_p| ({small})"):
        table.add_column(col, justify="left" if col == "with" else "right")
    for r in result.rows:
        label = r.label.split(" (`")[0]  # the command that makes the row: in comparison.md
        if r.note:
            table.add_row(label, "-", "-", "-", r.note)
            continue
        table.add_row(
            label,
            f"{r.index:.4g}",
            f"{r.max_error_in * shown.small:.3f}",
            f"{r.worst_index:.4g}",
            f"{r.worst_max_error_in * shown.small:.3f}",
        )
    console.print(table)
    for r in result.rows:
        if r.flag:
            console.print(Text(f"{r.label.split(' (`')[0]}: flagged, {r.flag}"))
    console.print(f"best: {result.best.label}")
    for path in written:
        console.print(f"written: {path}")
