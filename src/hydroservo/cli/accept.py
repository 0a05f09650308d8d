"""``hydroservo accept``: a machine's acceptance from its measured circular tests (ISO
230-4): pass/fail against a tolerance file, the ranked faults, the trends; report.html,
report.pdf and accept.json."""

from __future__ import annotations

from pathlib import Path

import typer

from hydroservo.cli.common import app, console
from hydroservo.errors import InputError
from hydroservo.io import options
from hydroservo.io.column_map import column_map

MM = 25.4


def _units(units: str | None, machine: str | None) -> str:
    """--units, else the machine file's (as ``circle``), else mm (the ISO test's units)."""
    from hydroservo.cli.common import units_option

    if units is None and machine is None:
        units = "mm"
    return units_option(units, machine).inputs.name


def _machine_given(machine: str | None) -> None:
    """--machine is read (a file that cannot be read is refused) and named in the report."""
    if machine is not None:
        from hydroservo.model.machine import load_machine

        load_machine(machine)


@app.command()
def accept(
    data: list[Path] = typer.Option(
        ...,
        "--data",
        help="A measured run (a circle --data file; repeat: ccw and cw, several feeds or radii).",
    ),
    radius: float | None = typer.Option(
        None,
        help="Nominal radius R of every run: mm (in with --units in), up to 2540 "
        "(default: the conditions', else from the data).",
    ),
    feed: float | None = typer.Option(
        None,
        help="Feed F of every run: mm/min (in/min with --units in), up to 254000 "
        "(default: the conditions', else from the data's times).",
    ),
    conditions: Path | None = typer.Option(
        None, "--conditions", help="The test conditions, TOML (examples/accept-conditions.toml)."
    ),
    tolerances: Path | None = typer.Option(
        None, "--tolerances", help="The limits, TOML (examples/accept-tolerances.toml)."
    ),
    machine: str | None = typer.Option(
        None,
        "--machine",
        help="The machine file (identified or designed): named in the report, the "
        "predicted fix's machine (default: the shipped ballscrew, identified from the "
        "circle), its units the default.",
    ),
    fix: bool = typer.Option(
        True,
        "--fix/--no-fix",
        help="Predict the fix of each test (about 35 s a test: the machine identified "
        "from the measured circle, the servo faults' settings simulated).",
    ),
    history: Path | None = typer.Option(
        None, "--history", help="A folder of earlier reports (accept.json) of this machine."
    ),
    units: str | None = typer.Option(
        None,
        "--units",
        metavar="mm|in",
        help="mm or in: of --radius, --feed, unlabelled data columns and the report "
        "(default: the machine file's, else mm).",
    ),
    columns: str | None = typer.Option(
        None, "--columns", help="Which column is which (as circle --columns)."
    ),
    pitch: float | None = typer.Option(
        None,
        "--pitch",
        help="Lead-screw pitch of both axes for the cyclic error: mm, up to 254 (in with "
        "--units in, up to 10).",
    ),
    out: Path = typer.Option(
        ..., "--out", help="Write report.html, report.pdf and accept.json into this folder."
    ),
):
    """Accept a machine by its circular tests (ISO 230-4): PASS/FAIL and the report.

    Exits 1 when the verdict is FAIL (the report is written all the same).
    """
    from hydroservo.cli.common import ProgressBar
    from hydroservo.io.runfolder import claimed
    from hydroservo.io.units import report_units
    from hydroservo.studies.accept import accept as run_accept
    from hydroservo.studies.accept import load_conditions, load_tolerances

    chosen = _units(units, machine)
    factor = 1.0 / MM if chosen == "mm" else 1.0
    radius_in = None
    if radius is not None:
        radius_in = options.positive(radius, "--radius", 100.0 / factor, chosen) * factor
    feed_in = None
    if feed is not None:
        feed_in = options.positive(feed, "--feed", 1e4 / factor, f"{chosen}/min") * factor
    pitches = (None, None)
    if pitch is not None:
        p = options.positive(pitch, "--pitch", 10.0 / factor, chosen) * factor
        pitches = (p, p)
    for path in data:
        if not Path(path).is_file():
            raise InputError(f"--data {path}: no such file")
    for option, path in (("--conditions", conditions), ("--tolerances", tolerances)):
        if path is not None and not Path(path).is_file():
            raise InputError(f"{option} {path}: no such file")
    stated = None if conditions is None else load_conditions(conditions)
    limits = None if tolerances is None else load_tolerances(tolerances)
    mapping = None if columns is None else column_map(columns)
    _machine_given(machine)
    options.output_folder(out, "--out")
    with (
        report_units(chosen),
        claimed(out, "accept"),  # held, INCOMPLETE until written
        ProgressBar("simulated tests") as bar,
    ):
        found = run_accept(
            data,
            radius_in=radius_in,
            feed_in_per_min=feed_in,
            units=chosen,
            conditions=stated,
            tolerances=limits,
            columns=mapping,
            pitch_in=pitches,
            history=history,
            machine_file=machine,
            fix=fix,
            progress=bar,
        )
        written = found.write(out)
    for line in found.summary():
        console.print(line, markup=False, highlight=False)
    for path in written:
        console.print(f"written: {path}", markup=False, highlight=False)
    if found.verdict["result"] == "FAIL":
        raise typer.Exit(1)
