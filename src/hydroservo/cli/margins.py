"""``hydroservo margins``: the linearised loops' margins, crossovers, poles and closed-loop
figures (bandwidth, Kv, following error, resonance peaks, disk margins)."""

from __future__ import annotations

import math
from pathlib import Path

import typer
from rich.table import Table

from hydroservo.cli.common import (
    FLAG,
    DesignOption,
    MachineOption,
    SetOption,
    UnitsOption,
    _fmt,
    app,
    console,
    design_from_options,
    image_option,
    print_json,
    units_option,
)
from hydroservo.errors import InputError
from hydroservo.io.units import current_report_units


@app.command()
def margins(
    design: str | None = DesignOption,
    set_: list[str] | None = SetOption,
    machine: str = MachineOption,
    contour: str = typer.Option(
        "paper", help="Contour file or shipped name whose feed the following error is at."
    ),
    gm_min: float = typer.Option(
        6.0, "--gm-min", help="Gain margin every loop must have, dB, 0 to 100."
    ),
    pm_min: float = typer.Option(
        45.0, "--pm-min", help="Phase margin every loop must have, deg, 0 to 180."
    ),
    bode: Path | None = typer.Option(
        None,
        "--bode",
        help="Draw the Bode plot of both loops here (PNG, SVG or PDF): open loops with "
        "their margins marked, closed loops dash-dotted.",
    ),
    in_hz: bool = typer.Option(
        False, "--hz", metavar=FLAG, help="Frequencies in Hz in the tables and the plot."
    ),
    as_json: bool = typer.Option(
        False, "--json", metavar=FLAG, help="Print the margins as JSON (rad/s and Hz)."
    ),
    units: str | None = UnitsOption,
    piston_position: str | None = typer.Option(
        None,
        "--piston-position",
        help="A cylinder axis: where it is linearised, a fraction of the stroke from the "
        "retracted end (0 to 1, default 0.5: mid-stroke) or a length from it with its unit "
        "(120mm, 4in).",
    ),
    direction: str | None = typer.Option(
        None,
        "--direction",
        metavar="extend|retract",
        help="A cylinder axis: the direction of the slow move it is linearised in (its "
        "valve's flow gains; default extend).",
    ),
):
    """Gain and phase margins, crossovers, closed-loop poles, bandwidth, Kv, following
    error, resonance peaks and disk margins of the linearised loops: each controller's
    own (the paper's and the cascade's velocity and position loops; a PID's or a
    cylinder's position loop), discrete where it is sampled, a cylinder's at a stated
    piston position and direction."""
    from hydroservo.cli.common import _stability_option
    from hydroservo.model.machine import load_machine
    from hydroservo.model.stability.operating import parse_operating_point
    from hydroservo.motion.loaders import load_contour
    from hydroservo.simulation.margins import margins as loop_margins

    image_option(bode, "--bode")
    units_option(units, machine, contour)
    requirement = _stability_option(False, gm_min, pm_min)
    operating = None
    if piston_position is not None or direction is not None:
        operating = parse_operating_point(piston_position, direction)
        _check_operating(load_machine(machine), operating, piston_position is not None)
    chosen = design_from_options(design, set_, machine)
    path_contour = load_contour(contour)
    try:
        result = loop_margins(
            chosen,
            machine,
            requirement=requirement,
            compare=True,
            contour=path_contour,
            operating=operating,
        )
        data = result.to_dict()  # every figure computed before anything is written
    except InputError as exc:
        raise InputError(f"--machine {machine}: {exc}") from None
    if bode is not None:
        result.plot(path=bode, hz=in_hz, closed_loop=True)
    if as_json:
        print_json(data)
        return
    scale, unit = (1 / (2 * math.pi), "Hz") if in_hz else (1.0, "rad/s")
    _print_margins(result, requirement, scale, unit)
    _print_closed_loops(result, scale, unit)
    if bode is not None:
        console.print(f"Bode plot written to {bode}")


def _check_operating(machine, operating, position_given: bool) -> None:
    """Refuse (one line naming the option) an operating point on a machine without a
    cylinder axis, or a piston position outside a cylinder's stroke."""
    from hydroservo.model.stability.operating import is_cylinder

    option = "--piston-position" if position_given else "--direction"
    cylinders = [a.plant for a in machine.axes if machine.drive and is_cylinder(a.plant)]
    if not cylinders:
        kind = machine.x.plant_name if machine.drive else "the paper's servo"
        raise InputError(
            f"{option}: applies to a cylinder axis (machine {machine.name}: {kind}, one "
            "linearisation)"
        )
    for plant in cylinders:
        try:
            operating.arguments(plant)
        except InputError as exc:
            raise InputError(f"{option}: {str(exc).removeprefix('piston position: ')}") from None


def _linearisation(result) -> str:
    """What the loops are the linearisation of: a drive's own discrete model, and a
    cylinder's operating point (in the report units)."""
    if result.machine is None or not result.machine.drive:
        return "rigid shaft; shaft spring for comparison"
    points = result.operating_points()
    if result.rigid_screw is not None:
        return "discrete linearisation of the two-mass ball screw; rigid screw for comparison"
    if not points:
        return f"discrete linearisation of the {result.machine.x.plant_name} axis"
    shown = current_report_units()
    point = points["x"]
    where = shown.length_text(point["piston_position_in"], ".4g")
    return (
        f"discrete linearisation with the piston at {where} from the retracted end "
        f"({100 * point['piston_position_fraction']:.4g} % of the stroke), "
        f"{point['direction']}ing; hydraulic natural frequency there "
        f"{point['natural_frequency_rad_s']:.4g} rad/s ({point['natural_frequency_hz']:.4g} Hz)"
    )


def _loop_table(title: str, result) -> tuple[Table, list[tuple[str, str]]]:
    """A table with one column per axis and loop the controller has (rows: quantities)."""
    columns = [(a, loop) for a in result.axis_names for loop in result.loops]
    if result.axis_names == ("x",):
        title += "; both axes are the same machine (y as x)"
    table = Table(title=title)
    table.add_column("", justify="left")
    for a, loop in columns:
        table.add_column(f"{a} {loop}", justify="right")
    return table, columns


def _print_margins(result, requirement, scale: float, unit: str) -> None:
    table, columns = _loop_table(f"Loop margins ({_linearisation(result)})", result)
    rigid = [result.loop(a, loop, "rigid") for a, loop in columns]
    rows = [
        ("gain margin (dB)", [f"{m.gain_margin_db:.2f}" for m in rigid]),
        ("phase margin (deg)", [f"{m.phase_margin_deg:.2f}" for m in rigid]),
        (f"gain crossover ({unit})", [_fmt(m.gain_crossover * scale, ".4g") for m in rigid]),
        (f"phase crossover ({unit})", [_fmt(m.phase_crossover * scale, ".4g") for m in rigid]),
        ("closed loop", ["stable" if m.closed_loop_stable else "UNSTABLE" for m in rigid]),
        ("meets requirement", ["yes" if requirement.loop_met(m) else "NO" for m in rigid]),
    ]
    if result.spring is not None:  # the paper's servo: its shaft-spring variant
        spring = [result.loop(a, loop, "spring") for a, loop in columns]
        rows += [
            ("shaft spring: GM (dB)", [f"{m.gain_margin_db:.2f}" for m in spring]),
            ("shaft spring: PM (deg)", [f"{m.phase_margin_deg:.2f}" for m in spring]),
        ]
    if result.rigid_screw is not None:  # a ball screw: its screw made rigid
        names = list(result.axis_names)
        screw = [getattr(result.rigid_screw[names.index(a)], loop) for a, loop in columns]
        rows += [
            ("rigid screw: GM (dB)", [f"{m.gain_margin_db:.2f}" for m in screw]),
            ("rigid screw: PM (deg)", [f"{m.phase_margin_deg:.2f}" for m in screw]),
        ]
    for label, cells in rows:
        table.add_row(label, *cells)
    console.print(table)
    every = "both loops" if len(result.loops) == 2 else "its loop"
    console.print(
        f"meets {requirement.gain_margin_db:g} dB / {requirement.phase_margin_deg:g} "
        f"deg on {every}: " + ("yes" if result.meets_requirement else "[red]no[/]")
    )
    for a in result.axis_names:
        for loop in result.loops:
            poles = sorted(result.loop(a, loop, "rigid").poles, key=lambda p: -p.real)[:4]
            console.print(
                f"{a} {loop} loop, slowest closed-loop poles: "
                + ", ".join(f"{p.real:.1f}{p.imag:+.1f}j" for p in poles)
            )


def _print_closed_loops(result, scale: float, unit: str) -> None:
    what = "rigid shaft" if result.spring is not None else "the same linearisation"
    table, columns = _loop_table(f"Closed loops T = L/(1+L) ({what})", result)
    figures = [result.closed_loop(a, loop, "rigid") for a, loop in columns]
    shown = current_report_units()  # in/min and mils, or mm/min and um
    feed = result.feed_in_per_s * shown.length
    errors = [
        _fmt(shown.small * result.following_error_in(a, "rigid"), ".4g")
        if loop == "position"
        else "-"
        for a, loop in columns
    ]
    rows = (
        (f"bandwidth, -3 dB ({unit})", [_fmt(f.bandwidth * scale, ".4g") for f in figures]),
        ("L(0)", ["inf" if f.dc_gain == math.inf else _fmt(f.dc_gain, ".4g") for f in figures]),
        ("Kv (1/s)", [_fmt(f.kv, ".4g") for f in figures]),
        (
            f"following error at {feed * 60:g} {shown.speed_label('min')} "
            f"({shown.small_label.removesuffix('s')})",
            errors,
        ),
        (
            f"resonance peaks (dB at {unit})",
            [
                ", ".join(
                    f"{p.gain_db:.2f} at {p.frequency * scale:.4g}" for p in f.resonance_peaks
                )
                or "none"
                for f in figures
            ],
        ),
        ("disk margin", [_fmt(f.disk_margin, ".3f") for f in figures]),
        ("disk gain margin (dB)", [_fmt(f.disk_gain_margin_db, ".2f") for f in figures]),
        ("disk phase margin (deg)", [_fmt(f.disk_phase_margin_deg, ".2f") for f in figures]),
    )
    for label, cells in rows:
        table.add_row(label, *cells)
    console.print(table)
