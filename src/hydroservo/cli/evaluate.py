"""``hydroservo evaluate``: one design on a contour, its index, terms and peaks."""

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
    JsonOption,
    MachineOption,
    MaxTimeOption,
    SetOption,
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
from hydroservo.errors import InputError
from hydroservo.io import options
from hydroservo.io.files import json_ready
from hydroservo.io.units import current_report_units


def print_evaluation(ev) -> None:
    """A readable summary of one Evaluation."""
    table = Table(title="Evaluation", show_header=False, box=None)
    table.add_row("design", "  ".join(f"{k}={v:.6g}" for k, v in ev.design.as_dict().items()))
    table.add_row("index I", _fmt(ev.index))
    for name, value in ev.terms.items():
        table.add_row(f"  {name}", _fmt(value))
    table.add_row("t_f (s)", _fmt(ev.t_f, ".4f"))
    if ev.segment_times is not None:  # a machine with motion limits
        table.add_row("command", "planned within the machine's motion limits")
    table.add_row("completed", "yes" if ev.completed else Text(f"no ({ev.reason})"))
    table.add_row("oscillating", Text(f"YES: {ev.reason}" if ev.oscillating else "no"))
    shown = current_report_units()  # mils, or um in mm
    small = f"{shown.small_label}"
    table.add_row(f"max |e_p| ({small})", _fmt(ev.max_abs_error * shown.small, ".4f"))
    console.print(table)
    peaks = ev.peaks()
    if peaks:
        pt = Table(title="Error peaks")
        pt.add_column("#")
        pt.add_column("t (s)", justify="right")
        pt.add_column(f"e_p ({small})", justify="right")
        for i, (t, e) in enumerate(peaks, 1):
            pt.add_row(str(i), _fmt(t, ".4f"), _fmt(e * shown.small, "+.3f"))
        console.print(pt)


@app.command()
def evaluate(
    design: str | None = DesignOption,
    set_: list[str] | None = SetOption,
    machine: str = MachineOption,
    contour: str = ContourOption,
    tool_radius: float | None = ToolRadiusOption,
    tool_table: Path | None = ToolTableOption,
    index: str = IndexOption,
    dt: float | None = typer.Option(
        None, help="Time step, s, up to 0.1 (default: converged default)."
    ),
    as_json: bool = JsonOption,
    trace: Path | None = typer.Option(None, help="Write t, x, y, xc, yc, e_p as CSV here."),
    trace_states: bool = typer.Option(
        False,
        "--trace-states",
        metavar=FLAG,
        help="--trace: add the servo states per axis (velocity in/s, load pressure psi, "
        "valve current ma, flow-limit flag, friction mode 0 stuck / +-1 sliding).",
    ),
    plot: Path | None = typer.Option(None, help="Draw path error and contour into this PNG."),
    magnification: float | None = typer.Option(
        None,
        help="--plot: draw the tool path with its error magnified this many times, up to "
        "1e9 (default: from the largest error and the contour size).",
    ),
    command: Path | None = typer.Option(
        None,
        help="Follow this command table (CSV "
        "t_s,xc_in,yc_in: s, in; or t_s,xc_mm,yc_mm) instead of the contour's "
        "own command.",
    ),
    units: str | None = UnitsOption,
    max_time: float | None = MaxTimeOption,
):
    """Simulate one design on a contour and print its index, terms, t_f and error peaks."""
    max_time_option(max_time)
    chosen_units = units_option(units, machine, contour)
    import sys

    time_step_option(dt)
    if trace is not None:
        options.output_file(trace, "--trace")
    elif trace_states:
        raise InputError("--trace-states: applies to the trace; give --trace FILE")
    image_option(plot, "--plot")
    if magnification is not None:
        options.positive(magnification, "--magnification", options.MAX_MAGNIFICATION)
        if plot is None:
            raise InputError("--magnification: applies to the plot only; give --plot FILE")
    options.same_file({"--trace": trace, "--plot": plot, "--command": command})
    chosen = design_from_options(design, set_, machine)
    from hydroservo.simulation.evaluate import evaluate_checked  # the kernels: after parsing

    run = {
        "machine": machine,
        "contour": contour_from_options(contour, tool_radius, tool_table, chosen_units),
        "index": index,
        "command": command,
    }
    ev, check = evaluate_checked(
        chosen,
        **run,
        dt=dt,
        trace=trace,
        keep_trace=True if plot is not None else None,
        states=trace_states,
    )
    if plot is not None:
        from hydroservo.io.plots import auto_magnification

        magnification = magnification or auto_magnification([ev])
        ev.plot(plot, magnification=magnification)
    if check is not None and check.warning() is not None:
        sys.stderr.write(check.warning() + "\n")
        sys.stderr.flush()
    if as_json:
        print_json(json_ready({**ev.to_dict(), **({"dt_check": check.to_dict()} if check else {})}))
    else:
        print_evaluation(ev)
        if check is not None:
            console.print(check.summary())
        if trace is not None:
            console.print(f"trace written to {trace}")
        if plot is not None:
            console.print(
                Text(f"plot written to {plot} (tool path error magnified {magnification:g}x)")
            )
