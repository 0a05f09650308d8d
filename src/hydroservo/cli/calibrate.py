"""``hydroservo calibrate``: fit the design to a table of error peaks."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from hydroservo.cli.common import (
    FLAG,
    ContourOption,
    IndexOption,
    JsonOption,
    MachineOption,
    MaxTimeOption,
    ProgressBar,
    SetOption,
    TimeStepOption,
    ToolRadiusOption,
    ToolTableOption,
    UnitsOption,
    _stability_option,
    app,
    console,
    contour_from_options,
    design_from_options,
    max_time_option,
    paper_machine_only,
    print_json,
    time_step_option,
    units_option,
)
from hydroservo.errors import InputError
from hydroservo.io import options
from hydroservo.io.units import current_report_units


@app.command()
def calibrate(
    target: str = typer.Option(
        "table1-initial", help="Peak table file or shipped name (table1-initial, table1-optimized)."
    ),
    design: str = typer.Option(
        "A", "--design", "-d", help="Start design: file (TOML) or shipped name (A, B)."
    ),
    set_: list[str] | None = SetOption,
    method: str = typer.Option(
        "cma-es",
        help="Global search (then polished by Nelder-Mead): "
        "hill-climb, nelder-mead, powell, l-bfgs-b or cma-es.",
    ),
    max_evals: int = typer.Option(
        3000,
        help="Simulation budget of the global search, 7 to 1000000 (the polish adds up to 600).",
    ),
    seed: int = typer.Option(
        0,
        help="Seed of a stochastic search (cma-es), 0 to 4294967294; recorded but "
        "ignored by the deterministic ones.",
    ),
    no_stability: bool = typer.Option(
        False, "--no-stability", metavar=FLAG, help="Fit without requiring the margins."
    ),
    machine: str = MachineOption,
    contour: str = ContourOption,
    tool_radius: float | None = ToolRadiusOption,
    tool_table: Path | None = ToolTableOption,
    index: str = IndexOption,
    dt: float | None = TimeStepOption,
    out: Path | None = typer.Option(
        None, help="Run folder: run.json, the histories, calibrated.toml, result.json."
    ),
    resume: bool = typer.Option(
        False, "--resume", metavar=FLAG, help="Continue the stopped fit in --out (same settings)."
    ),
    as_json: bool = JsonOption,
    units: str | None = UnitsOption,
    max_time: float | None = MaxTimeOption,
):
    """Fit the five parameters so the six error peaks match a peak table (Table 1)."""
    max_time_option(max_time)
    chosen_units = units_option(units, machine, contour)
    from hydroservo.studies.calibrate import calibrate as run_calibrate
    from hydroservo.studies.optimize import METHODS, MIN_EVALS

    options.choice(method, "--method", METHODS, "method")
    options.count(max_evals, "--max-evals", MIN_EVALS, options.MAX_EVALS)
    options.seed(seed, "--seed")
    if resume and out is None:
        raise InputError("--resume: give --out DIR, the folder of the fit to continue")
    paper_machine_only(machine, "calibrate fits the paper servo's K1 ... Lm to a peak table")
    start = design_from_options(design, set_, machine)
    with ProgressBar("best mismatch", quiet=as_json) as bar:
        result = run_calibrate(
            target,
            start,
            method=method,
            max_evals=max_evals,
            seed=seed,
            machine=machine,
            contour=contour_from_options(contour, tool_radius, tool_table, chosen_units),
            index=index,
            dt=time_step_option(dt),
            out=out,
            resume=resume,
            stability=_stability_option(no_stability, 6.0, 45.0),
            progress=bar,
        )
    if as_json:
        print_json(result.to_dict())
        return
    console.print(
        "fitted design: " + "  ".join(f"{k}={v:.6g}" for k, v in result.design.as_dict().items())
    )
    shown = current_report_units()  # mils, or um in a mm report
    per_mil, small = shown.small / 1e3, shown.small_label
    pt = Table(title=f"Peaks: fit vs {result.target_name}")
    for col in (
        "#",
        "t fit (s)",
        "t target (s)",
        f"e_p fit ({small})",
        f"e_p target ({small})",
        f"difference ({small})",
    ):
        pt.add_column(col, justify="right")
    for i, ((t, e), (tr, er)) in enumerate(zip(result.peaks, result.target), 1):
        e, er = e * per_mil, er * per_mil
        pt.add_row(str(i), f"{t:.4f}", f"{tr:.3f}", f"{e:+.3f}", f"{er:+.3f}", f"{e - er:+.3f}")
    console.print(pt)
    console.print(
        f"RMS peak difference {result.fit.rms_mils * per_mil:.3f} {shown.small_unit}; "
        "largest peak-time miss "
        f"{result.fit.max_time_miss:.4f} s; {result.nfev} evaluations"
    )
