"""``hydroservo experiment``: a test motion to measure, as G-code and a command table."""

from __future__ import annotations

from pathlib import Path

import typer

from hydroservo.cli.common import (
    FLAG,
    MaxTimeOption,
    UnitsOption,
    app,
    console,
    max_time_option,
    print_json,
    units_option,
)
from hydroservo.errors import InputError
from hydroservo.io import options
from hydroservo.io.files import write_text


@app.command()
def experiment(
    kind: str = typer.Option(
        ...,
        "--kind",
        help="step, ramp, chirp, circle or reversal (what each identifies: see the printed note).",
    ),
    machine: str = typer.Option(
        "paper",
        help="The machine it is for (file or shipped name): on an SI drive the defaults "
        "suit its plant (a ball screw's chirp rises past its resonance).",
    ),
    out: Path = typer.Option(..., "--out", help="Write the G-code here (e.g. test.nc)."),
    command: Path | None = typer.Option(
        None,
        "--command",
        help="Write its command table here (CSV t_s,xc_in,yc_in, or t_s,xc_mm,yc_mm in mm; "
        "default: next to --out, .csv).",
    ),
    amplitude: float | None = typer.Option(
        None,
        help=f"Size of the motion, in, up to {options.MAX_TEST_AMPLITUDE_IN:g} (mm with "
        f"--units mm, up to {options.MAX_TEST_AMPLITUDE_IN * 25.4:g}).",
    ),
    feed: float | None = typer.Option(
        None,
        help="Feed, in/min, {:g} to {:g} (mm/min with --units mm, {:g} to {:g}).".format(
            *options.TEST_FEED_IN_PER_MIN, *(25.4 * f for f in options.TEST_FEED_IN_PER_MIN)
        ),
    ),
    cycles: int | None = typer.Option(
        None, help=f"Repeats, 1 to {options.MAX_TEST_CYCLES} (step, reversal; default 2)."
    ),
    frequencies: str | None = typer.Option(None, help="Chirp: START:END, Hz (default 2:40)."),
    duration: float | None = typer.Option(
        None,
        help="Chirp: length, s, {:g} to {:g} (default 2).".format(*options.CHIRP_SECONDS),
    ),
    as_json: bool = typer.Option(False, "--json", metavar=FLAG, help="Print a JSON summary."),
    units: str | None = UnitsOption,
    max_time: float | None = MaxTimeOption,
):
    """Write a test motion that excites what is to be identified (G-code + command table)."""
    max_time_option(max_time)
    chosen = units_option(units)
    if not chosen.inputs.is_inch:  # checked in the units given (the library's are inches)
        _check_mm(amplitude, feed, chosen)
    amplitude = chosen.inches(amplitude)  # the G-code is written in inches (G20)
    feed = chosen.inches(feed)
    from hydroservo.studies.identify.experiments import KINDS, make_motion

    options.choice(kind, "--kind", KINDS, "kind")
    options.output_file(out, "--out", ("nc", "ngc", "gcode", "tap"))
    table = out.with_suffix(".csv") if command is None else command
    options.output_file(table, "--command", ("csv",))
    options.same_file({"--out": out, "--command": table})
    band = None
    if frequencies is not None:
        low, sep, high = frequencies.partition(":")
        try:
            band = (float(low), float(high))
        except ValueError:
            raise InputError(
                f"--frequencies: expected START:END in Hz, got {frequencies!r}"
            ) from None
        if not sep:
            raise InputError(f"--frequencies: expected START:END in Hz, got {frequencies!r}")
    motion = make_motion(kind, amplitude, feed, cycles, band, duration, machine=machine)
    write_text(out, motion.gcode)  # both put in place together, or neither
    motion.command.write_csv(table, chosen.reports.name)
    summary = {**motion.to_dict(), "gcode": str(out), "command": str(table)}
    if as_json:
        print_json(summary)
    else:
        console.print(f"{kind}: {motion.note}", markup=False)
        console.print(
            f"written {out} (G-code, {summary['duration_s']:.3g} s) and {table} (command table)"
        )


def _check_mm(amplitude: float | None, feed: float | None, chosen) -> None:
    """--amplitude and --feed in mm, refused beyond their bounds in mm."""
    if amplitude is not None:
        options.positive(
            amplitude, "--amplitude", chosen.bound(options.MAX_TEST_AMPLITUDE_IN), "mm"
        )
    low, high = (chosen.bound(f) for f in options.TEST_FEED_IN_PER_MIN)
    if feed is not None and not (low <= feed <= high):
        raise InputError(f"--feed: must be {low:g} to {high:g} mm/min, got {feed:g}")
