"""Shared pieces of the command line: the app, common options, parsing and printing helpers."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import typer
from rich.console import Console

from hydroservo.errors import InputError
from hydroservo.io import options
from hydroservo.model.design import Design, as_design

app = typer.Typer(
    add_completion=False,
    pretty_exceptions_enable=False,
    no_args_is_help=True,
    context_settings={"help_option_names": ["-h", "--help"]},
    help="Simulate, score and optimize a two-axis hydraulic contouring servo.",
)

console = Console(soft_wrap=True)  # long paths are never broken across lines

err_console = Console(stderr=True)

DesignOption = typer.Option(
    None, "--design", "-d", help="Design file (TOML) or shipped name (A, B)."
)

SetOption = typer.Option(
    None,
    "--set",
    help="Set one design parameter, e.g. --set K1=5.882 (repeatable; overrides --design).",
)

MachineOption = typer.Option("paper", help="Machine file or shipped name.")

ContourOption = typer.Option("paper", help="Contour file or shipped name.")

ToolRadiusOption = typer.Option(
    None,
    "--tool-radius",
    help="Tool radius, in, up to 10 (mm with --units mm, up to 254), for cutter "
    "compensation (G41/G42) in a G-code --contour (in the command's units whatever the "
    "program's; a --tool-table entry for the D word wins).",
)

ToolTableOption = typer.Option(
    None,
    "--tool-table",
    help="LinuxCNC tool table (lines 'T1 P1 D0.25 ;comment', diameter D in the command's "
    "units: in, or mm with --units mm) for the D word of G41/G42 in a G-code --contour.",
)

UnitsOption = typer.Option(
    None,
    "--units",
    metavar="mm|in",
    help="Units of the command's lengths and speeds, inputs and reports alike: mm or in "
    "(JSON keys _in and _mils renamed _mm, _in_per_s _mm_per_s; default: the machine "
    "file's units, inches for the paper's; reports in mm for a G21 program).",
)


def units_option(units: str | None, machine: Any = None, contour: Any = None):
    """``--units``: the units of this command's inputs and of its reports (the report
    units are put in force for the command: :func:`hydroservo.io.units.report_units`).

    Without ``--units`` the inputs are in the machine file's units (inches for the paper's
    machine, mm for an SI one: as a CNC reads its settings in machine units) and the
    reports too, or in mm for a G21 program (or a contour file in mm).

    Parameters
    ----------
    units : str or None
        The option's value: ``mm`` or ``in`` (any case).
    machine, contour : str, Machine, Contour or None
        The command's machine and contour, for the defaults (a file that cannot be read
        is left to the command to refuse: the default is then inches).

    Returns
    -------
    CommandUnits
    """
    from typer._click.globals import get_current_context

    from hydroservo.io import units as unit_systems

    if units is not None:
        chosen = unit_systems.check_report_units(str(units).lower(), "--units")
        inputs = reports = chosen
    else:
        inputs = _machine_units(machine)
        reports = "mm" if _contour_units(contour) == "mm" else inputs
    get_current_context().with_resource(unit_systems.report_units(reports))
    return CommandUnits(unit_systems.REPORTS[inputs], unit_systems.REPORTS[reports])


class CommandUnits:
    """The units of one command: ``inputs`` (its options' lengths and speeds) and
    ``reports`` (what it prints and writes), each a
    :class:`hydroservo.io.units.ReportUnits`."""

    def __init__(self, inputs, reports):
        self.inputs, self.reports = inputs, reports

    def inches(self, value: float | None, power: int = 0, per_minute: bool = False):
        """An input length (``power`` 0) or speed (1, per second; ``per_minute``),
        acceleration (2), jerk (3) in inches (per second to the power); None stays None."""
        from hydroservo.io.units import from_report_units

        if value is None:
            return None
        return from_report_units(value, self.inputs.name, power, per_minute)

    def bound(self, inches: float) -> float:
        """An option's largest value in inches, in the input units (for its check)."""
        return inches * self.inputs.length


def _machine_units(machine: Any) -> str:
    """The report units of a machine (name, path or Machine): mm for an SI machine."""
    from hydroservo.io.units import system_report_units

    if machine is None:
        return "in"
    if isinstance(machine, str | Path):
        from hydroservo.model.machine import load_machine

        try:
            machine = load_machine(machine)
        except InputError:
            return "in"  # the command refuses it, in its own words
    return system_report_units(getattr(machine, "units", None))


def _contour_units(contour: Any) -> str:
    """The units a contour was written in: mm for a G21 program or a contour file in mm.
    A G-code or TOML file given by name is read here for it (once more by the command:
    give --units to skip it)."""
    if contour is None or hasattr(contour, "units"):
        return getattr(contour, "units", "in")
    path = Path(str(contour))
    if not path.is_file():
        return "in"  # a shipped name (in inches) or a spec (circle:R=...,units=mm)
    import warnings

    from hydroservo.motion.loaders import load_contour

    try:
        with warnings.catch_warnings():  # its notices: when the command reads it
            warnings.simplefilter("ignore")
            return load_contour(path).units
    except InputError:
        return "in"  # the command refuses it, in its own words


def contour_from_options(
    contour: str,
    tool_radius: float | None,
    tool_table: Path | None,
    units: CommandUnits | None = None,
):
    """The --contour as given, or read with the cutter-compensation options when any is
    given (a Contour, which every command takes in place of the name). ``units``: the
    command's (:func:`units_option`): the tool radius and the tool table's diameters are
    in its input units (inches without). The reader options before the command (--hal,
    --subroutine-path, --block-skip) reach every program read during the command
    (``gcode.reader_defaults``)."""
    if tool_radius is None and tool_table is None:
        return contour
    from hydroservo.io import options
    from hydroservo.motion.loaders import load_contour
    from hydroservo.motion.tool_table import read_tool_table

    inputs = "in" if units is None else units.inputs.name
    if tool_radius is not None:
        largest = options.MAX_TOOL_RADIUS_IN * (1.0 if units is None else units.inputs.length)
        options.at_most(tool_radius, "--tool-radius", largest, inputs)
        options.non_negative(tool_radius, "--tool-radius")
        tool_radius = tool_radius if units is None else units.inches(tool_radius)
    table = None if tool_table is None else read_tool_table(tool_table, inputs)
    return load_contour(contour, tool_radius=tool_radius, tool_table=table)


def _reader_options(
    hal: list[str] | None, subroutine_path: list[Path] | None, block_skip: str | None
) -> None:
    """The G-code reader options given before the command, for every program it reads."""
    from typer._click.globals import get_current_context

    from hydroservo.motion.gcode.interpreter import parse_block_skip, reader_defaults

    options = {
        "hal": parse_settings(hal, "--hal") if hal else None,
        "subroutine_path": list(subroutine_path) if subroutine_path else None,
        "block_skip": None if block_skip is None else parse_block_skip(block_skip, "--block-skip"),
    }
    get_current_context().with_resource(reader_defaults(**options))


IndexOption = typer.Option(
    "auto",
    "--index",
    help="Index-weights file or shipped name "
    "(paper, reversals, circle-gb: the circular test's G_b); auto: the paper's on the "
    "paper's contour, reversals on any other.",
)

# metavar of a flag: typer 0.29 shows every bool option with "<bool>", as if it took a
# value; a blank metavar shows it as the flag it is
FLAG = " "

MaxTimeOption = typer.Option(
    None,
    "--max-time",
    help="Refuse a run of more than this many seconds of simulated (or planned) "
    "motion, checked before anything is allocated (default 14400 s = 4 h, at most "
    "2592000 s = 30 days; long runs are streamed with bounded memory, a one-hour program "
    "takes about 23 s).",
)


TimeStepOption = typer.Option(None, help="Time step, s, up to 0.1 (default: the converged one).")

# --dt as anticipate and sensitivity word its help
TimeStepDefaultOption = typer.Option(
    None, "--dt", help="Time step, s, up to 0.1 (default: the converged default)."
)

JsonOption = typer.Option(False, "--json", metavar=FLAG, help="Print the result as JSON.")

JsonResultOption = typer.Option(
    False, "--json", metavar=FLAG, help="Print result.json to standard output."
)

MaxEvalsOption = typer.Option(2000, help="Simulation budget, 7 to 1000000 (may change on resume).")


def max_time_option(max_time: float | None) -> None:
    """``--max-time``: the limit on simulated time for every simulation of this command."""
    from typer._click.globals import get_current_context

    from hydroservo.io.limits import max_time_limit

    if max_time is None:
        return
    get_current_context().with_resource(max_time_limit(max_time, "--max-time"))


def _print_version(value: bool) -> None:
    if value:
        from hydroservo import __version__

        sys.stdout.write(f"hydroservo {__version__}\n")
        raise typer.Exit()


@app.callback()
def root(
    version: bool = typer.Option(
        False,
        "--version",
        metavar=FLAG,
        is_eager=True,
        callback=_print_version,
        help="Print the installed version and exit.",
    ),
    hal: list[str] = typer.Option(
        None,
        "--hal",
        metavar="PIN=VALUE",
        help="Value of a HAL pin a G-code program reads (#<_hal[PIN]>), PIN=VALUE "
        "(repeatable; before the command: hydroservo --hal PIN=V evaluate ...).",
    ),
    subroutine_path: list[Path] = typer.Option(
        None,
        "--subroutine-path",
        metavar="DIR",
        help="Folder searched for name.ngc when a G-code program calls o<name> it does not "
        "define (after the program's own folder; repeatable; before the command).",
    ),
    block_skip: str = typer.Option(
        None,
        "--block-skip",
        metavar="N,N",
        help="Block-skip switches that are on, 1..9 (e.g. 1,2): G-code lines that begin "
        "/N (/ is /1) are skipped; default all off, every line runs, as on LinuxCNC and "
        "Fanuc with the switch off (before the command).",
    ),
) -> None:
    """hydroservo: the hydraulic contouring servo of "An Application of Parameter
    Optimization to Hydraulic Servo Design", simulated, scored and tuned."""
    _reader_options(hal, subroutine_path, block_skip)


def parse_settings(settings: list[str] | None, option: str = "--set") -> dict[str, float]:
    """``["K1=5.8", ...]`` -> ``{"K1": 5.8}``; a malformed item raises ``InputError``
    naming ``option``."""
    values: dict[str, float] = {}
    for item in settings or []:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise InputError(f"{option} {item!r}: expected KEY=VALUE, e.g. K1=5.882")
        try:
            value = float(text)
        except ValueError:
            raise InputError(f"{option} {key}: {text!r} is not a number") from None
        if math.isnan(value):
            raise InputError(f"{option} {key}: must be a number, not NaN")
        if math.isinf(value):
            raise InputError(f"{option} {key}: must be a finite number, got {text.strip()}")
        values[key] = value
    return values


def design_from_options(design: str | None, settings: list[str] | None, machine=None) -> Design:
    """The design given by ``--design`` and/or ``--set`` options; on a ``--machine`` of SI
    drive axes its controllers' design (``model.axes.drive_design``): the machine's own
    start values, the design file's over them, ``--set``'s over those."""
    from hydroservo.io.units import accept_spellings

    overrides = parse_settings(settings)
    drive = _drive_machine(machine)
    if drive is not None:
        from hydroservo.model.axes import as_drive_design, drive_design

        if design is None:
            return drive_design(drive, overrides, "--set")
        base = as_drive_design(drive, design)
        return base if not overrides else base.replace(**overrides)
    # --set backlash_mm=0.1 overrides a design's backlash_in (hydroservo.io.units)
    overrides = accept_spellings(overrides, Design.model_fields, "--set", False)
    if design is None and not overrides:
        raise InputError("no design: give --design FILE (or A, B) or --set K1=... for all five")
    if design is None:
        return Design.from_mapping(overrides, source="--set")
    base = as_design(design)
    if not overrides:
        return base
    return Design.from_mapping({**base.as_dict(), **overrides}, source=f"{design} with --set")


def paper_machine_only(machine, what: str) -> None:
    """Refuse (one line) a ``--machine`` of SI drive axes for a command that is the paper
    servo's (``what`` says why)."""
    if _drive_machine(machine) is not None:
        raise InputError(
            f"--machine {machine}: {what}; an SI drive's controller is tuned by optimize "
            "(--parameters)"
        )


def _drive_machine(machine):
    """The ``--machine`` loaded if it is one of SI drive axes, else None (the paper's)."""
    if machine is None:
        return None
    from hydroservo.model.machine import Machine, load_machine

    loaded = machine if isinstance(machine, Machine) else load_machine(machine)
    return loaded if loaded.drive else None


def print_json(data: Any, lengths: tuple[str, ...] = ()) -> None:
    """Print JSON to standard output (non-finite numbers become null), in the report
    units in force (in mm the inch keys renamed: :func:`hydroservo.io.units.report_dict`;
    ``lengths``: keys of inch lengths without a unit in their names)."""
    from hydroservo.io.units import report_dict

    data = report_dict(data, lengths=lengths)
    sys.stdout.write(json.dumps(data, indent=2, allow_nan=False) + "\n")


def given_options(ctx: typer.Context) -> set[str]:
    """Names of the parameters given on the command line (not left at their default)."""
    from typer._click.core import ParameterSource

    return {
        name for name in ctx.params if ctx.get_parameter_source(name) is ParameterSource.COMMANDLINE
    }


def time_step_option(dt: float | None, maximum: float = options.MAX_DT) -> float:
    """``--dt``: the converged default, or a positive number up to ``maximum`` s (refused
    otherwise)."""
    from hydroservo.simulation.timestep import DEFAULT_DT

    return DEFAULT_DT if dt is None else options.positive(dt, "--dt", maximum, "s")


def image_option(path: Path | None, name: str) -> Path | None:
    """A plot path (``--plot``, ``--bode``) that can be written, in a known image format."""
    return None if path is None else options.output_file(path, name, options.IMAGE_SUFFIXES)


def _fmt(value: float, spec: str = ".6g") -> str:
    return "-" if value is None or not math.isfinite(value) else format(value, spec)


def _stability_option(no_stability: bool, gm_min: float, pm_min: float):
    from hydroservo.model.stability.margins import StabilityRequirement

    return StabilityRequirement(
        options.non_negative(gm_min, "--gm-min", options.MAX_GAIN_MARGIN_DB, "dB"),
        options.non_negative(pm_min, "--pm-min", options.MAX_PHASE_MARGIN_DEG, "deg"),
        enabled=not no_stability,
    )


def _ratio_words(ratio: float | None) -> str:
    """'2.58x lower' for an index ratio without/with of 2.58, '1.20x higher' below 1."""
    if ratio is None or not math.isfinite(ratio) or ratio <= 0:
        return "not comparable (a run did not complete)"
    if abs(ratio - 1.0) < 5e-3:
        return "unchanged"
    return f"{ratio:.2f}x lower" if ratio > 1 else f"{1 / ratio:.2f}x higher"


class ProgressBar:
    """A rich progress bar on standard error fed by :class:`hydroservo.progress.Progress`
    events: units done of the stage's total, the best value so far, elapsed time.

    Parameters
    ----------
    label : str
        Shown before the best value (e.g. ``"best I"``).
    quiet : bool
        Draw nothing (``--json``).
    """

    def __init__(self, label: str = "best", quiet: bool = False):
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
        )

        self.label = label
        self.bar = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[best]}"),
            TimeElapsedColumn(),
            console=err_console,
            disable=quiet,
        )
        self.task = None
        self.stage = None

    def __enter__(self):
        # the bar starts with the first event: a command refused before any work (its
        # run folder checked by the library) prints its one error line and nothing else
        self.started = False
        return self

    def __exit__(self, *exc):
        if getattr(self, "started", False):
            self.bar.__exit__(*exc)

    def __call__(self, event) -> None:
        if not getattr(self, "started", False):
            self.bar.__enter__()
            self.started = True
        if self.task is None or event.stage != self.stage:
            self.stage = event.stage
            self.task = self.bar.add_task(event.stage or "working", total=event.total, best="")
        shown = "" if event.best is None else f"{self.label} {event.best:.6g}"
        self.bar.update(self.task, completed=event.done, total=event.total, best=shown)
