"""The ``hydroservo`` command line: subcommands, readable summaries, JSON output.

Bad input (unknown key, invalid value, unreadable file) prints one line naming the
problem and exits with status 2, never a traceback.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any, Optional

import typer
from rich.console import Console
from rich.table import Table

from .design import Design, as_design
from .errors import InputError

app = typer.Typer(add_completion=False, pretty_exceptions_enable=False, no_args_is_help=True,
                  help="Simulate, score and optimize a two-axis hydraulic contouring servo.")
console = Console()
err_console = Console(stderr=True)

DesignOption = typer.Option(None, "--design", "-d",
                            help="Design file (TOML) or shipped name (A, B).")
SetOption = typer.Option(None, "--set", help="Set one design parameter, e.g. --set K1=5.882 "
                         "(repeatable; overrides --design).")
MachineOption = typer.Option("paper", help="Machine file or shipped name.")
ContourOption = typer.Option("paper", help="Contour file or shipped name.")
IndexOption = typer.Option("paper", "--index", help="Index-weights file or shipped name.")


@app.callback()
def root() -> None:
    """hydroservo: the hydraulic contouring servo of "An Application of Parameter
    Optimization to Hydraulic Servo Design", simulated, scored and tuned."""


def parse_settings(settings: list[str] | None) -> dict[str, float]:
    """``["K1=5.8", ...]`` -> ``{"K1": 5.8}``; a malformed item raises ``InputError``."""
    values: dict[str, float] = {}
    for item in settings or []:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise InputError(f"--set {item!r}: expected KEY=VALUE, e.g. K1=5.882")
        try:
            value = float(text)
        except ValueError:
            raise InputError(f"--set {key}: {text!r} is not a number") from None
        if math.isnan(value):
            raise InputError(f"--set {key}: must be a number, not NaN")
        values[key] = value
    return values


def design_from_options(design: str | None, settings: list[str] | None) -> Design:
    """The design given by ``--design`` and/or ``--set`` options."""
    overrides = parse_settings(settings)
    if design is None and not overrides:
        raise InputError("no design: give --design FILE (or A, B) or --set K1=... for all five")
    if design is None:
        return Design.from_mapping(overrides, source="--set")
    base = as_design(design)
    if not overrides:
        return base
    return Design.from_mapping({**base.as_dict(), **overrides},
                               source=f"{design} with --set")


def print_json(data: Any) -> None:
    """Print JSON to standard output (non-finite numbers become null)."""
    sys.stdout.write(json.dumps(data, indent=2, allow_nan=False) + "\n")


def _fmt(value: float, spec: str = ".6g") -> str:
    return "-" if value is None or not math.isfinite(value) else format(value, spec)


def print_evaluation(ev) -> None:
    """A readable summary of one Evaluation."""
    table = Table(title="Evaluation", show_header=False, box=None)
    table.add_row("design", "  ".join(f"{k}={v:.6g}" for k, v in ev.design.as_dict().items()))
    table.add_row("index I", _fmt(ev.index))
    for name, value in ev.terms.items():
        table.add_row(f"  {name}", _fmt(value))
    table.add_row("t_f (s)", _fmt(ev.t_f, ".4f"))
    table.add_row("completed", "yes" if ev.completed else f"no ({ev.reason})")
    table.add_row("max |e_p| (mils)", _fmt(ev.max_abs_error * 1e3, ".4f"))
    console.print(table)
    peaks = ev.peaks()
    if peaks:
        pt = Table(title="Error peaks")
        pt.add_column("#")
        pt.add_column("t (s)", justify="right")
        pt.add_column("e_p (mils)", justify="right")
        for i, (t, e) in enumerate(peaks, 1):
            pt.add_row(str(i), _fmt(t, ".4f"), _fmt(e, "+.3f"))
        console.print(pt)


@app.command()
def evaluate(
    design: Optional[str] = DesignOption,
    set_: Optional[list[str]] = SetOption,
    machine: str = MachineOption,
    contour: str = ContourOption,
    index: str = IndexOption,
    dt: Optional[float] = typer.Option(None, help="Time step, s (default: converged default)."),
    as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
    trace: Optional[Path] = typer.Option(None, help="Write t, x, y, xc, yc, e_p as CSV here."),
    plot: Optional[Path] = typer.Option(None, help="Draw path error and contour into this PNG."),
):
    """Simulate one design on a contour and print its index, terms, t_f and error peaks."""
    from .evaluate import DEFAULT_DT, evaluate as run_evaluate

    chosen = design_from_options(design, set_)
    ev = run_evaluate(chosen, machine=machine, contour=contour, index=index,
                      dt=DEFAULT_DT if dt is None else dt)
    if trace is not None:
        ev.write_trace(trace)
    if plot is not None:
        ev.plot(plot)
    if as_json:
        print_json(ev.to_dict())
    else:
        print_evaluation(ev)
        if trace is not None:
            console.print(f"trace written to {trace}")
        if plot is not None:
            console.print(f"plot written to {plot}")


def main() -> None:
    """Console entry point: run the app, turning bad input into one line and status 2."""
    try:
        app()
    except InputError as exc:
        err_console.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
        sys.exit(2)
    except OSError as exc:
        err_console.print(f"[bold red]error:[/] {exc}", highlight=False, soft_wrap=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
