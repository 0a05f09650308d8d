"""``hydroservo montecarlo``: the index over machines drawn from an uncertainty file."""

from __future__ import annotations

import sys
from pathlib import Path

import typer
from rich.table import Table

from hydroservo.cli.common import (
    FLAG,
    ContourOption,
    DesignOption,
    IndexOption,
    MachineOption,
    MaxTimeOption,
    ProgressBar,
    SetOption,
    ToolRadiusOption,
    ToolTableOption,
    UnitsOption,
    _fmt,
    app,
    console,
    contour_from_options,
    design_from_options,
    max_time_option,
    print_json,
    time_step_option,
    units_option,
)
from hydroservo.io import options
from hydroservo.io.files import json_ready
from hydroservo.io.units import current_report_units


@app.command()
def montecarlo(
    design: str | None = DesignOption,
    set_: list[str] | None = SetOption,
    uncertainty: Path = typer.Option(
        ..., "--uncertainty", help="Uncertainty file (TOML): a distribution per machine parameter."
    ),
    samples: int = typer.Option(1000, "--samples", help="Number of sampled machines, 1 to 100000."),
    seed: int = typer.Option(
        0, "--seed", help="Seed, 0 to 4294967294: the same seed draws the same machines."
    ),
    out: Path | None = typer.Option(
        None,
        "--out",
        help="Run folder: run.json, "
        "samples.jsonl (written as results arrive), "
        "summary.json, result.json, histograms.png.",
    ),
    resume: bool = typer.Option(
        False,
        "--resume",
        metavar=FLAG,
        help="Continue the stopped run in --out (same settings): only the missing samples run.",
    ),
    workers: int | None = typer.Option(
        None, "--workers", help="Local worker processes, 1 to 4 per core (default: all cores)."
    ),
    scheduler: str | None = typer.Option(
        None,
        "--scheduler",
        help="'local' (a Dask LocalCluster) or tcp://host:port (an existing Dask scheduler).",
    ),
    machine: str = MachineOption,
    contour: str = ContourOption,
    tool_radius: float | None = ToolRadiusOption,
    tool_table: Path | None = ToolTableOption,
    index: str = IndexOption,
    dt: float | None = typer.Option(
        None,
        "--dt",
        help="Time step, s, up to 0.1 (default: the converged default; another is checked "
        "against dt/4).",
    ),
    as_json: bool = typer.Option(
        False, "--json", metavar=FLAG, help="Print the statistics as JSON."
    ),
    units: str | None = UnitsOption,
    max_time: float | None = MaxTimeOption,
):
    """How sure is this design? The index and peaks over machines drawn from an uncertainty file."""
    max_time_option(max_time)
    chosen_units = units_option(units, machine, contour)
    from hydroservo.errors import InputError
    from hydroservo.studies.montecarlo import montecarlo as run_montecarlo
    from hydroservo.studies.uncertainty import load_uncertainty

    if resume and out is None:
        raise InputError("--resume: needs --out DIR, the folder of the run to continue")
    options.count(samples, "--samples", 1, options.MAX_SAMPLES)
    options.seed(seed, "--seed")
    options.workers(workers, "--workers")
    options.scheduler(scheduler, "--scheduler")
    options.workers_or_scheduler(workers, scheduler, ("--workers", "--scheduler"))
    step = time_step_option(dt)
    chosen = design_from_options(design, set_, machine)
    spread = load_uncertainty(uncertainty)
    options.scheduler_reachable(scheduler, "--scheduler")
    with ProgressBar("lowest I", quiet=as_json) as bar:
        result = run_montecarlo(
            chosen,
            spread,
            samples,
            seed,
            out=out,
            workers=workers,
            scheduler=scheduler,
            resume=resume,
            progress=bar,
            machine=machine,
            contour=contour_from_options(contour, tool_radius, tool_table, chosen_units),
            index=index,
            dt=step,
        )
    stats = result.statistics
    if result.dt_check is not None:
        stats = {**stats, "dt_check": result.dt_check.to_dict()}
        if result.dt_check.warning():
            sys.stderr.write(result.dt_check.warning() + "\n")
            sys.stderr.flush()
    if as_json:
        print_json(json_ready(stats))
        return
    table = Table(title=f"Monte Carlo: {samples} machines from {uncertainty} (seed {seed})")
    for col in ("", "mean", "std", "p50", "p90", "max"):
        table.add_column(col, justify="right")
    shown = current_report_units()  # mils, or um in a mm report
    per_mil = shown.small / 1e3
    rows = [
        ("index", stats["index"], 1.0),
        (f"max |e_p| {shown.small_label}", stats["max_abs_error_mils"], per_mil),
    ]
    rows += [
        (f"|peak {k + 1}| {shown.small_label}", p, per_mil)
        for k, p in enumerate(stats["peaks_mils"])
        if p["mean"] is not None
    ]
    for name, s, scale in rows:
        table.add_row(
            name,
            *(
                _fmt(s[k] * scale) if s[k] is not None else "-"
                for k in ("mean", "std", "p50", "p90", "max")
            ),
        )
    console.print(table)
    console.print(
        f"completed {stats['completed']}, diverged, incomplete or oscillating "
        f"{stats['diverged']} (oscillating {stats.get('oscillating', 0)})"
    )
    if "goals" in stats:
        g = stats["goals"]
        console.print(
            "share meeting the Fig. 3 goals: all "
            + f"{100 * g['all']:.1f} %; "
            + ", ".join(
                f"{k} {100 * g[k]:.1f} %"
                for k in ("overshoot", "undershoot", "velocity_error", "flat")
            )
        )
    if stats["variance_ranking"]:
        console.print(
            "what matters (share of the variance of log I): "
            + ", ".join(
                f"{r['parameter']} {100 * r['variance_share']:.0f} %"
                for r in stats["variance_ranking"]
            )
        )
    if result.dt_check is not None:
        console.print(result.dt_check.summary())
