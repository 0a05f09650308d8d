"""``hydroservo sensitivity``: normalised sensitivities to every parameter."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table
from rich.text import Text

from hydroservo.cli.common import (
    FLAG,
    ContourOption,
    DesignOption,
    IndexOption,
    MachineOption,
    MaxTimeOption,
    ProgressBar,
    SetOption,
    TimeStepDefaultOption,
    ToolRadiusOption,
    ToolTableOption,
    UnitsOption,
    _fmt,
    app,
    console,
    contour_from_options,
    design_from_options,
    image_option,
    max_time_option,
    print_json,
    time_step_option,
    units_option,
)
from hydroservo.io import options
from hydroservo.io.files import json_ready


@app.command()
def sensitivity(
    design: str | None = DesignOption,
    set_: list[str] | None = SetOption,
    machine: str = MachineOption,
    contour: str = ContourOption,
    tool_radius: float | None = ToolRadiusOption,
    tool_table: Path | None = ToolTableOption,
    index: str = IndexOption,
    dt: float | None = TimeStepDefaultOption,
    out: Path | None = typer.Option(
        None, "--out", help="Folder for sensitivity.json and tornado.png."
    ),
    plot: Path | None = typer.Option(
        None, "--plot", help="Draw the tornado plot here (PNG, SVG or PDF)."
    ),
    as_json: bool = typer.Option(
        False, "--json", metavar=FLAG, help="Print the sensitivities as JSON."
    ),
    units: str | None = UnitsOption,
    max_time: float | None = MaxTimeOption,
):
    """What matters most? Normalised sensitivities of the index and peaks to every parameter."""
    max_time_option(max_time)
    chosen_units = units_option(units, machine, contour)
    from hydroservo.io.runfolder import claimed
    from hydroservo.studies.sensitivity import sensitivity as run_sensitivity

    step = time_step_option(dt)
    image_option(plot, "--plot")
    if out is not None:
        options.output_folder(out, "--out")
    chosen = design_from_options(design, set_, machine)
    with claimed(out, "sensitivity"), ProgressBar(quiet=as_json) as bar:
        result = run_sensitivity(
            chosen,
            machine=machine,
            contour=contour_from_options(contour, tool_radius, tool_table, chosen_units),
            index=index,
            dt=step,
            progress=bar,
        )
        written = result.save(out) if out is not None else []
        if plot is not None:
            result.plot(path=plot)
    if result.dt_check is not None and result.dt_check.warning():
        import sys

        sys.stderr.write(result.dt_check.warning() + "\n")
        sys.stderr.flush()
    if as_json:
        print_json(json_ready(result.to_dict()))
        return
    table = Table(title="Normalised sensitivities (dQ/Q)/(dp/p)")
    table.add_column("parameter")
    for q in result.quantities:
        table.add_column(q.replace("max_abs_error", "max|e|"), justify="right")
    for row in result.rows:
        table.add_row(
            row["parameter"], *(_fmt(v, "+.2f") if v is not None else "-" for v in row["values"])
        )
    console.print(table)
    if plot is not None:
        console.print(Text(f"tornado plot written to {plot}"))
    if result.dt_check is not None:
        console.print(result.dt_check.summary())
    if written:
        console.print(Text("written: " + ", ".join(str(p) for p in written)))
