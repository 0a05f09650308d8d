"""``hydroservo plan``: plan a program's motion within the machine's limits, write the table."""

from __future__ import annotations

import math
from pathlib import Path

import typer

from hydroservo.cli.common import (
    FLAG,
    MachineOption,
    MaxTimeOption,
    ToolRadiusOption,
    ToolTableOption,
    UnitsOption,
    _fmt,
    app,
    console,
    contour_from_options,
    image_option,
    max_time_option,
    print_json,
    units_option,
)
from hydroservo.io import options
from hydroservo.io.files import json_ready


@app.command()
def plan(
    program: str = typer.Argument(..., help="Part program (G-code) or contour file."),
    machine: str = MachineOption,
    tool_radius: float | None = ToolRadiusOption,
    tool_table: Path | None = ToolTableOption,
    velocity: float | None = typer.Option(
        None,
        "--velocity",
        help="Largest axis velocity, in/s, up to 10000 (mm/s with --units mm, up to 254000; "
        "both axes; overrides the machine).",
    ),
    accel: float | None = typer.Option(
        None,
        "--accel",
        help="Largest axis acceleration, in/s^2, up to 1e7 (mm/s^2 with --units mm, up to "
        "2.54e8; both axes).",
    ),
    jerk: float | None = typer.Option(
        None,
        "--jerk",
        help="Largest axis jerk, in/s^3, up to 1e10 (mm/s^3 with --units mm, up to 2.54e11; "
        "both axes).",
    ),
    tolerance: float | None = typer.Option(
        None,
        "--tolerance",
        help="Path blending tolerance, in, up to 1 (mm with --units mm, up to 25.4; G64 P; "
        "default the machine's).",
    ),
    exact_stop: bool = typer.Option(
        False, "--exact-stop", metavar=FLAG, help="Stop at every corner (G61) instead of blending."
    ),
    feed_override: float = typer.Option(
        100.0,
        "--feed-override",
        help="The operator's feed override, % of the programmed feeds, 1 to 200 (the axes' "
        "limits still hold).",
    ),
    rapid_override: float = typer.Option(
        100.0, "--rapid-override", help="The rapid override, % of the rapid velocity, 1 to 100."
    ),
    lead_out: bool = typer.Option(
        False,
        "--lead-out",
        metavar=FLAG,
        help="Go on past the program's end along its last tangent (as the contour's own "
        "command does), for a table to simulate with evaluate --command.",
    ),
    out: Path = typer.Option(
        ...,
        "--out",
        help="Write the command table here (CSV t_s,xc_in,yc_in; t_s,xc_mm,yc_mm in mm).",
    ),
    plot: Path | None = typer.Option(
        None,
        "--plot",
        help="Draw the speed along the path, coloured by the limit that binds, here (PNG, "
        "SVG or PDF).",
    ),
    as_json: bool = typer.Option(False, "--json", metavar=FLAG, help="Print the numbers as JSON."),
    units: str | None = UnitsOption,
    max_time: float | None = MaxTimeOption,
):
    """Plan the motion of a program like a CNC: jerk-limited feed, blended corners, the
    per-axis limits of the machine (or of the options); write the command table."""
    max_time_option(max_time)
    from hydroservo.errors import InputError
    from hydroservo.model.machine import load_machine
    from hydroservo.motion.loaders import load_contour
    from hydroservo.motion.planner import MOTION_LIMIT_BOUNDS, MotionLimits, with_lead_out
    from hydroservo.motion.planner import plan as plan_motion

    chosen = units_option(units, machine, program)
    shown = chosen.inputs  # the options' units
    overrides = {}
    for name, value, option, power in (
        ("velocity", velocity, "--velocity", 1),
        ("acceleration", accel, "--accel", 2),
        ("jerk", jerk, "--jerk", 3),
        ("tolerance", tolerance, "--tolerance", 0),
    ):
        if value is not None:
            largest, unit = MOTION_LIMIT_BOUNDS[name]
            if not shown.is_inch:
                largest, unit = chosen.bound(largest), unit.replace("in", shown.length_label)
            options.positive(value, option, largest, unit)
            overrides[name] = chosen.inches(value, power)
    _overrides_checked(feed_override, rapid_override)
    options.output_file(out, "--out", ("csv",))
    image_option(plot, "--plot")
    contour = contour_from_options(program, tool_radius, tool_table, chosen)
    if isinstance(contour, str):
        contour = load_contour(program)
    limits = MotionLimits.from_machine(load_machine(machine), **overrides)
    if limits is None:
        raise InputError(
            f"--machine {machine}: gives no acceleration and jerk limits "
            "(max_acceleration_in_per_s2, max_jerk_in_per_s3); give --accel and --jerk"
        )
    path = with_lead_out(contour) if lead_out else contour
    result = plan_motion(
        path,
        limits,
        exact_stop=exact_stop,
        feed_override=feed_override / 100.0,
        rapid_override=rapid_override / 100.0,
    )
    report = chosen.reports
    result.to_command_table().write_csv(out, report.name)
    if plot is not None:
        result.plot(path=plot)
    data = result.to_dict()
    if as_json:
        print_json(json_ready({**data, "table": str(out)}))
        return
    console.print(f"cycle time {data['cycle_time_s']:.4f} s ({contour.name})", highlight=False)
    size = report.length  # the report's units per inch
    for label, key, power in (
        ("velocity", "max_velocity_in_per_s", 1),
        ("acceleration", "max_acceleration_in_per_s2", 2),
        ("jerk", "max_jerk_in_per_s3", 3),
    ):
        x, y = (v * size for v in data[key])
        limit = [size * v if v else float("inf") for v in data["limits"][key]]
        console.print(
            f"largest {label}: x {_fmt(x, '.5g')}, y {_fmt(y, '.5g')} "
            f"{report.speed_label('s', power)} "
            f"(limits {_fmt(limit[0], '.5g')}, {_fmt(limit[1], '.5g')})",
            highlight=False,
        )
    tolerance = f"tolerance {limits.tolerance * size:g} {report.length_label}"
    if data["max_tolerance_in"] > limits.tolerance:
        tolerance += f"; the program's G64 P up to {data['max_tolerance_in'] * size:g}"
    console.print(
        f"largest deviation from the programmed path: {data['max_deviation_in'] * size:.3g} "
        f"{report.length_label} ({tolerance})",
        highlight=False,
    )
    shares = ", ".join(f"{name} {share:.0%}" for name, share in data["binding_shares"].items())
    console.print(f"what limits the speed (share of the time): {shares}", highlight=False)
    console.print(f"command table written to {out}", highlight=False)
    if plot is not None:
        console.print(f"speed plot written to {plot}", highlight=False)


def _overrides_checked(feed_override: float, rapid_override: float) -> None:
    """--feed-override and --rapid-override (%) within a CNC's ranges, or one line, exit 2."""
    from hydroservo.errors import InputError
    from hydroservo.motion.planner import FEED_OVERRIDE_RANGE, RAPID_OVERRIDE_RANGE

    for value, option, (low, high) in (
        (feed_override, "--feed-override", FEED_OVERRIDE_RANGE),
        (rapid_override, "--rapid-override", RAPID_OVERRIDE_RANGE),
    ):
        if not (math.isfinite(value) and 100.0 * low <= value <= 100.0 * high):
            raise InputError(
                f"{option}: must be from {100.0 * low:g} to {100.0 * high:g} %, got {value:g}"
            )
