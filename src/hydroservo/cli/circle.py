"""``hydroservo circle``: the circular test (ISO 230-4) of a design, or of measured data."""

from __future__ import annotations

import math
from pathlib import Path

import typer
from rich.table import Table

from hydroservo.cli.common import (
    DesignOption,
    JsonOption,
    MachineOption,
    MaxTimeOption,
    SetOption,
    app,
    console,
    design_from_options,
    given_options,
    image_option,
    max_time_option,
    print_json,
    time_step_option,
    units_option,
)
from hydroservo.errors import InputError
from hydroservo.io import options
from hydroservo.io.column_map import column_map
from hydroservo.io.units import current_report_units, report_dict

MM = 25.4


def _figure_lengths(result) -> tuple[str, ...]:
    """The circular test's figures that are inch lengths without a unit in their names."""
    return (
        *(f"{f}_{d}" for d in result.directions for f in ("F_max", "F_min", "G")),
        "G_b",
        "H",
    )


def report(result) -> dict:
    """``result.to_dict()`` in the report units in force (in mm: every length in mm, the
    inch keys renamed ``_mm``)."""
    data = result.to_dict()
    if current_report_units().is_inch:
        return data
    data = report_dict(data, lengths=_figure_lengths(result))
    data["units"] = data["units"].replace("lengths in inches", "lengths in mm")
    return data


def _length_rows(figures: dict, directions) -> list[tuple[str, float]]:
    rows = []
    for d in directions:
        rows += [(f"F_max_{d}", figures[f"F_max_{d}"]), (f"F_min_{d}", figures[f"F_min_{d}"])]
    rows += [(f"G_{d}", figures[f"G_{d}"]) for d in directions]
    rows += [("G_b", figures["G_b"]), ("H", figures["H"])]
    rows.append(("mean radius change", figures["mean_radius_change"]["in"]))
    b = figures["backlash"]
    rows += [("backlash x (step) *", b["x_in"]), ("backlash y (step) *", b["y_in"])]
    c = figures["cyclic_error"]
    rows += [("cyclic error x", c["x_amplitude_in"]), ("cyclic error y", c["y_amplitude_in"])]
    return rows


def _backlash_note(backlash: dict, units: str) -> str:
    """What the backlash figures are, and (simulated) what they are to the drive's gap."""
    note = (
        "* backlash: the radial step the ballbar sees where the axis reverses (the lost "
        "motion of the tool), fitted to the whole circle (the table of reversals has each "
        "reversal's own), not the gap in the drive"
    )
    if "gear_gap_x_in" not in backlash:
        return note
    gaps = [
        f"{axis} {backlash[f'gear_gap_{axis}_in'] * MM * 1e3:.4g} um"
        + ("" if units == "mm" else f" ({backlash[f'gear_gap_{axis}_in'] * 1e3:.4g} mils)")
        for axis in ("x", "y")
    ]
    return f"{note}: the machine's gear gap is {', '.join(gaps)}, {backlash['gear_gap_method']}"


def _resolution_note(resolution: dict) -> str:
    shown = current_report_units()
    radial_um = resolution["radial_in"] * MM * 1e3
    pitch = resolution["cyclic_pitch_in"] * shown.length
    cyclic = (
        f"cyclic pitches from {pitch:.3g} {shown.length_label} looked for"
        if math.isfinite(pitch)
        else "too far apart for any cyclic pitch"
    )
    return (
        f"resolution: samples up to {resolution['spacing_deg']:.3g} deg apart (a spike "
        f"narrower than {resolution['spike_width_deg']:.3g} deg is not resolved; {cyclic}); "
        f"radial {radial_um:.3g} um: a figure below it prints as 0"
    )


def print_result(result, units: str) -> None:
    """Figures in um (and mils unless ``units`` is mm), estimates, steps and spikes; a
    figure below the data's resolution prints as 0 (``circle.resolution``)."""
    from hydroservo.studies.circle.resolution import figure_text

    f = result.figures
    limits = f["resolution"]
    radial = limits["radial_in"]
    table = Table(title=f"Circular test: {result.source}")
    table.add_column("figure")
    table.add_column("um", justify="right")
    if units != "mm":
        table.add_column("mils", justify="right")
    for name, value in _length_rows(f, result.directions):
        cells = [figure_text(value, radial, MM * 1e3)]
        if units != "mm":
            cells.append(figure_text(value, radial, 1e3))
        table.add_row(name, *cells)
    console.print(table)
    console.print(_backlash_note(f["backlash"], units))
    mismatch = f["servo_mismatch_ms"]
    console.print(
        "servo mismatch (x lag - y lag): "
        + (
            "not estimated (needs both directions)"
            if not math.isfinite(mismatch)
            else f"{figure_text(mismatch, limits['servo_mismatch_ms'])} ms"
        )
    )
    console.print(
        f"squareness: {figure_text(f['squareness']['urad'], limits['squareness_urad'])} urad"
    )
    scale = figure_text(f["scale_mismatch"]["ppm"], limits["scale_mismatch_ppm"])
    console.print(f"scale mismatch (x - y): {scale} ppm")
    console.print(_resolution_note(limits))
    spikes = Table(
        title="Axis reversals: the step that persists (backlash, lateral play) and the "
        "spike above it (stick-slip), fitted together"
    )
    for col in ("direction", "reversal deg", "axis", "step um", "spike um", "spike width deg"):
        spikes.add_column(col, justify="right")
    for s in f["reversal_spikes"]:
        # no width: no spike above the fit's noise, the reading's step or the model's
        # second-order terms (the JSON keeps the value)
        found = math.isfinite(s["width_deg"]) and s["width_deg"] > 0
        height = figure_text(s["height_in"] if found else 0.0, radial, MM * 1e3, "+.3g")
        if not math.isfinite(s["height_in"]):
            height = "-"
        width = "-" if height in ("0", "-") else f"{s['width_deg']:.3g}"
        if height not in ("0", "-") and not s["resolved"]:
            height, width = f">= {height}", f"< {limits['spike_width_deg']:.3g} (not resolved)"
        spikes.add_row(
            s["direction"],
            f"{s['angle_deg']:g}",
            s["axis"],
            figure_text(s["step_in"], radial, MM * 1e3, "+.3g"),
            height,
            width,
        )
    console.print(spikes)
    console.print(
        "spike 0: none above the fit's noise (noise_in in --json) and the reading's step; "
        "- : too few samples near the reversal"
    )
    if result.reasons and not result.completed:
        console.print(f"[red]runs not completed cleanly:[/] {result.reasons}")


def _check_data(data, compare, designed: bool) -> None:
    """--data and --compare go together as they must; every --data file exists."""
    if compare is not None and not data:
        raise InputError("--compare: overlays a simulated test on measured data; give --data")
    if data and designed and compare is None:
        raise InputError("--data: analyses measured runs; use --compare DESIGN to overlay one")
    for path in data or []:
        if not Path(path).is_file():
            raise InputError(f"--data {path}: no such file")


@app.command()
def circle(
    ctx: typer.Context,
    design: str | None = DesignOption,
    set_: list[str] | None = SetOption,
    machine: str = MachineOption,
    radius: float = typer.Option(
        1.0, help="Nominal radius R: in, up to 100 (mm with --units mm, up to 2540)."
    ),
    feed: float = typer.Option(
        40.0, help="Feed F: in/min, up to 10000 (mm/min with --units mm, up to 254000)."
    ),
    directions: str = typer.Option(
        "ccw,cw", help="Directions to run (simulated test): ccw, cw or ccw,cw."
    ),
    units: str | None = typer.Option(
        None,
        "--units",
        metavar="mm|in",
        help="mm or in: the units of --radius, --feed, --pitch, of unlabelled data columns "
        "and of the report (JSON keys _mm in mm; default: the machine file's units, in for "
        "the paper's).",
    ),
    data: list[Path] | None = typer.Option(
        None,
        "--data",
        help="Analyse a measured run (CSV t,x,y or angle_deg,dr or t,dr; repeat for the "
        "other direction) instead of simulating.",
    ),
    columns: str | None = typer.Option(
        None,
        "--columns",
        help="With --data: which column is which, t=Time:ms,x=X1:mm,y=Y1:mm or "
        "angle_deg=A,dr=R:um (t in s or ms or ISO 8601 timestamps), or a TOML column map.",
    ),
    compare: str | None = typer.Option(
        None, "--compare", help="With --data: overlay the simulated test of this design."
    ),
    pitch: float | None = typer.Option(
        None,
        "--pitch",
        help="With --data: lead-screw pitch of both axes for the cyclic error (in, up to "
        "10, or mm; a simulated machine's is in its file).",
    ),
    dt: float | None = typer.Option(
        None, help="Time step of a simulated test, s, up to 0.1 (default: converged default)."
    ),
    out: Path | None = typer.Option(
        None, "--out", help="Write circle.json and circle.png into this folder."
    ),
    as_json: bool = JsonOption,
    plot: Path | None = typer.Option(None, help="Draw the polar plot into this PNG."),
    scale: float | None = typer.Option(
        None,
        "--scale",
        help="Polar plot: radial deviation per ring, um, up to 1e6 (default: from the data).",
    ),
    max_time: float | None = MaxTimeOption,
):
    """The circular test (ISO 230-4): a design's simulated ballbar plot, or a measured one."""
    max_time_option(max_time)
    from hydroservo.io.files import write_text
    from hydroservo.io.runfolder import claimed
    from hydroservo.studies.circle import measured_circular_test, simulate_circular_test
    from hydroservo.studies.circle.result import with_compare

    units = units_option(units, machine if not data or compare else None).inputs.name
    factor = 1.0 / MM if units == "mm" else 1.0
    radius_in = options.positive(radius, "--radius", 100.0 / factor, units) * factor
    feed_in = options.positive(feed, "--feed", 1e4 / factor, f"{units}/min") * factor
    time_step_option(dt)
    image_option(plot, "--plot")
    if scale is not None:
        options.positive(scale, "--scale", 1e6, "um")
    if pitch is not None:
        options.positive(pitch, "--pitch", 10.0 / factor, units)
    given = given_options(ctx)
    simulated = "a simulated test (without --data, or with --compare)"
    options.applies(
        "--pitch",
        pitch is not None,
        bool(data),
        "to measured data (--data); a simulated "
        "machine's cyclic error is in its file ([geometric_errors])",
    )
    options.applies(
        "--directions",
        "directions" in given,
        not data,
        "to a simulated test (measured data give their own directions)",
    )
    options.applies("--columns", columns is not None, bool(data), "to measured data (--data)")
    mapping = None if columns is None else column_map(columns)
    for name in ("dt", "machine"):
        options.applies(
            f"--{name}", name in given, not data or compare is not None, f"to {simulated}"
        )
    options.applies(
        "--scale",
        scale is not None,
        plot is not None or out is not None,
        "to the polar plot (--plot or --out)",
    )
    if out is not None:
        options.output_folder(out, "--out")
    _check_data(data, compare, design is not None or bool(set_))
    with claimed(out, "circle"):  # held, and marked incomplete until written
        if data:
            pitches = (None, None) if pitch is None else (pitch * factor, pitch * factor)
            result = measured_circular_test(data, radius_in, feed_in, units, pitches, mapping)
            if compare is not None:
                simulated = simulate_circular_test(
                    compare, machine, radius_in, feed_in, result.directions, dt, name=compare
                )
                result = with_compare(result, simulated)
        else:
            chosen = design_from_options(design, set_, machine)
            result = simulate_circular_test(
                chosen,
                machine,
                radius_in,
                feed_in,
                directions,
                dt,
                name=design or ("given by --set" if set_ else "the machine's start"),
            )
        drawn = bool(result.runs)  # a design that diverged before any data arc: flagged, no plot
        if out is not None:
            import json

            write_text(out / "circle.json", json.dumps(report(result), indent=2) + "\n")
            if drawn:
                result.plot(out / "circle.png", scale_um=scale)
        if plot is not None and drawn:
            result.plot(plot, scale_um=scale)
    if as_json:
        print_json(report(result))
    elif not drawn:
        console.print(f"[red]the circular test did not complete:[/] {result.reasons}")
    else:
        print_result(result, current_report_units().name)
    written = ([out / "circle.json"] if out else []) + (
        ([out / "circle.png"] if out else []) + ([plot] if plot else []) if drawn else []
    )
    for path in written if not as_json else ():
        console.print(f"written: {path}")
    if not drawn:
        raise typer.Exit(1)
