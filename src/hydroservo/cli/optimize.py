"""``hydroservo optimize``: tune the design under the stability requirement."""

from __future__ import annotations

from contextlib import ExitStack
from pathlib import Path

import typer

from hydroservo.cli.common import (
    FLAG,
    ContourOption,
    DesignOption,
    IndexOption,
    JsonResultOption,
    MachineOption,
    MaxEvalsOption,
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
    given_options,
    max_time_option,
    parse_settings,
    print_json,
    time_step_option,
    units_option,
)
from hydroservo.errors import InputError
from hydroservo.io import options
from hydroservo.model.design import Design


@app.command()
def optimize(
    ctx: typer.Context,
    design: str | None = DesignOption,
    set_: list[str] | None = SetOption,
    method: str = typer.Option(
        "hill-climb", help="hill-climb (the paper's), nelder-mead, powell, l-bfgs-b or cma-es."
    ),
    out: Path | None = typer.Option(
        None, help="Run folder: run.json, history.jsonl, best.toml, result.json (required)."
    ),
    resume: bool = typer.Option(
        False,
        "--resume",
        metavar=FLAG,
        help="Continue the stopped run in --out "
        "(options not given take the stored values; given ones "
        "must match).",
    ),
    max_evals: int = MaxEvalsOption,
    seed: int = typer.Option(
        0,
        help="Seed of a stochastic method (cma-es), 0 to 4294967294; recorded but "
        "ignored by the deterministic ones.",
    ),
    bound: list[str] | None = typer.Option(
        None,
        help="Bounds of one parameter, KEY=LOW:HIGH (repeatable; default a factor 10 either way).",
    ),
    bound_factor: float = typer.Option(
        10.0, help="Default bound factor around the start (above 1, up to 1e6)."
    ),
    compensations: str | None = typer.Option(
        None,
        "--options",
        "--compensations",
        help="Also tune the controller's compensations, comma-separated: ff (FF1, FF2), "
        "backlash, quadrant, ccc (docs/model.md section 12); on an SI drive backlash, "
        "quadrant, ccc (docs/guides/drives.md).",
    ),
    parameters: str | None = typer.Option(
        None,
        "--parameters",
        help="On a machine of SI drive axes: the controller values to tune, comma "
        "separated (default Kv,Kp,Tn; any positive ones, e.g. ff_velocity once it starts "
        "above 0), the same on both axes.",
    ),
    no_stability: bool = typer.Option(
        False, "--no-stability", metavar=FLAG, help="Switch the margin constraint off."
    ),
    gm_min: float = typer.Option(6.0, help="Required gain margin, dB, 0 to 100."),
    pm_min: float = typer.Option(45.0, help="Required phase margin, deg, 0 to 180."),
    machine: str = MachineOption,
    contour: str = ContourOption,
    tool_radius: float | None = ToolRadiusOption,
    tool_table: Path | None = ToolTableOption,
    index: str = IndexOption,
    dt: float | None = TimeStepOption,
    uncertainty: Path | None = typer.Option(
        None,
        help="Robust design: optimize a statistic of the index over machines sampled "
        "from this file.",
    ),
    robust_samples: int = typer.Option(
        32,
        help="Robust design: sampled machines, 1 to 1000 (the same ones at every evaluation).",
    ),
    statistic: str = typer.Option("p90", help="Robust design: pNN or mean+Kstd of the index."),
    workers: int | None = typer.Option(
        None, help="Robust design: local worker processes, 1 to 4 per core."
    ),
    scheduler: str | None = typer.Option(
        None, help="Robust design: 'local' or tcp://host:port (Dask)."
    ),
    as_json: bool = JsonResultOption,
    units: str | None = UnitsOption,
    max_time: float | None = MaxTimeOption,
):
    """Tune K1, T1, T2, K3, Lm (and with --options the compensations), or on a machine of SI
    drive axes its controller's values (--parameters), to minimise the index under the
    stability constraint."""
    max_time_option(max_time)
    chosen_units = units_option(units, machine, contour)
    from hydroservo.studies.optimize import optimize as run_optimize

    given = given_options(ctx)
    v = {
        "method": method,
        "max_evals": max_evals,
        "seed": seed,
        "bound_factor": bound_factor,
        "options": compensations,
        "no_stability": no_stability,
        "gm_min": gm_min,
        "pm_min": pm_min,
        "machine": machine,
        "contour": contour,
        "index": index,
        "dt": dt,
        "uncertainty": uncertainty,
        "robust_samples": robust_samples,
        "statistic": statistic,
        "parameters": _parameter_names(parameters),
    }
    if out is None:
        raise InputError(
            "--out: give --out DIR, the run folder (with --resume: the run to continue)"
        )
    start, bounds = _start_and_bounds(v, given, out, resume, design, set_, bound)
    stability, tuned, step = _checked_settings(v, given, start, bounds, workers, scheduler)
    keys = v["parameters"]
    options.output_folder(out, "--out")
    contour_used = contour_from_options(v["contour"], tool_radius, tool_table, chosen_units)
    simulation = _simulation(v, contour_used, step, workers, scheduler)
    robust = v["uncertainty"] is not None
    with ExitStack() as stack:
        if robust:
            stack.enter_context(simulation)  # starts (and at the end stops) the pool
        bar = stack.enter_context(ProgressBar("best I", quiet=as_json))
        result = run_optimize(
            start,
            v["method"],
            simulation=simulation,
            machine=v["machine"],
            contour=contour_used,
            index=v["index"],
            bounds=bounds,
            bound_factor=v["bound_factor"],
            compensations=tuned,
            parameters=keys,
            stability=stability,
            max_evals=v["max_evals"],
            seed=v["seed"],
            out=out,
            resume=resume,
            progress=bar,
        )
    _print_result(result, start, out, as_json)


def _start_and_bounds(
    v: dict,
    given: set[str],
    out: Path,
    resume: bool,
    design: str | None,
    set_: list[str] | None,
    bound: list[str] | None,
) -> tuple[Design, dict]:
    """The start design and the bounds: from the options, or on ``--resume`` from the
    stored run for the options not given (``v`` is updated with the stored values)."""
    from hydroservo.cli.common import _drive_machine
    from hydroservo.io.runfolder import RunFolder
    from hydroservo.studies.optimize.space import parse_bounds

    kept: dict = {}
    if resume:  # options not given take the stored values; given ones must match (the
        # library's run folder checks the fingerprint)
        stored = RunFolder.stored(out, "optimize", option="--out")
        if stored is None:
            raise InputError(f"--out {out}: no run to resume (no run.json)")
        kept = stored["settings"]
        v.update({k: kept[k] for k in v if k not in given and kept.get(k) is not None})
    drive = _drive_machine(v["machine"])
    if drive is not None:  # an SI drive's controller
        return _drive_start_and_bounds(v, given, kept, drive, design, set_, bound, out)
    if v["parameters"] is not None:
        raise InputError("--parameters: the paper's design tunes its five keys K1 ... Lm")
    if not resume:
        return design_from_options(design, set_), parse_bounds(bound)
    if "compensations" not in given:  # the stored run's tuned compensations
        from hydroservo.model.design import COMPENSATION_OPTIONS

        names = {e[0] for e in kept.get("extra") or []}
        v["options"] = ",".join(o for o, ks in COMPENSATION_OPTIONS.items() if names & set(ks))
    if "design" in given:  # --set alone changes the stored design
        start = design_from_options(design, set_)
    else:
        start = Design.from_mapping(
            {**kept.get("design", {}), **parse_settings(set_)}, source=f"{out / 'run.json'}"
        )
    bounds = (
        parse_bounds(bound)
        if "bound" in given
        else {k: tuple(b) for k, b in (kept.get("bound") or {}).items()}
    )
    return start, bounds


def _drive_start_and_bounds(v, given, kept, drive, design, set_, bound, out):
    """:func:`_start_and_bounds` on a machine of SI drive axes: the start from the machine
    with ``--design``/``--set`` over it, or on ``--resume`` from the stored run (its
    design's values, its tuned ``--parameters``, its bounds)."""
    from hydroservo.model.axes import drive_design
    from hydroservo.model.controllers.compensation import COMPENSATION_OPTIONS
    from hydroservo.studies.optimize.space import design_keys, parse_bounds

    stored_bounds = {k: tuple(b) for k, b in (kept.get("bound") or {}).items()}
    if kept and "parameters" not in given:
        v["parameters"] = tuple(kept.get("parameters") or ()) or None
    if kept and "compensations" not in given:  # the stored run's tuned compensations
        names = {e[0] for e in kept.get("extra") or []}
        v["options"] = ",".join(o for o, ks in COMPENSATION_OPTIONS.items() if names & set(ks))
    if not kept or "design" in given:
        start = design_from_options(design, set_, drive)
    else:
        values = {k: x for k, x in kept.get("design", {}).items() if "." not in k}
        start = drive_design(drive, {**values, **parse_settings(set_)}, f"{out / 'run.json'}")
    if kept and "bound" not in given:
        return start, stored_bounds
    return start, parse_bounds(bound, v["parameters"] or design_keys(start))


def _checked_settings(
    v: dict,
    given: set[str],
    start: Design,
    bounds: dict,
    workers: int | None,
    scheduler: str | None,
):
    """Every setting checked (refused with the option's name): the stability requirement,
    the tuned compensations and the time step."""
    from hydroservo.studies.optimize import METHODS, MIN_EVALS
    from hydroservo.studies.optimize.space import ParameterSpace, parse_options

    options.choice(v["method"], "--method", METHODS, "method")
    options.count(v["max_evals"], "--max-evals", MIN_EVALS, options.MAX_EVALS)
    options.seed(v["seed"], "--seed")
    if not (options.positive(v["bound_factor"], "--bound-factor", options.MAX_BOUND_FACTOR) > 1):
        raise InputError(f"--bound-factor: must be a number > 1, got {v['bound_factor']!r}")
    stability = _stability_option(v["no_stability"], v["gm_min"], v["pm_min"])
    tuned = parse_options(v["options"])
    step = time_step_option(v["dt"])
    options.workers(workers, "--workers")
    options.scheduler(scheduler, "--scheduler")
    options.workers_or_scheduler(workers, scheduler, ("--workers", "--scheduler"))
    if v["uncertainty"] is not None:
        from hydroservo.studies.robust import parse_statistic

        options.count(v["robust_samples"], "--robust-samples", 1, options.MAX_ROBUST_SAMPLES)
        parse_statistic(v["statistic"], "--statistic", v["robust_samples"])
    else:
        for name in ("robust_samples", "statistic", "workers", "scheduler"):
            if name in given:
                raise InputError(
                    f"--{name.replace('_', '-')}: applies only to robust "
                    "design (with --uncertainty)"
                )
    try:
        ParameterSpace.around(start, bounds, v["bound_factor"], keys=v["parameters"])
    except InputError as exc:
        option = "--parameters" if str(exc).startswith("parameters:") else "--bound"
        message = f"{option}: {exc}".replace("--parameters: parameters:", "--parameters:")
        raise InputError(message) from None
    return stability, tuned, step


def _parameter_names(text: str | None) -> tuple[str, ...] | None:
    """``--parameters Kv,Kp`` -> ("Kv", "Kp"); None when not given."""
    if text is None:
        return None
    names = tuple(dict.fromkeys(n.strip() for n in text.split(",") if n.strip()))
    if not names:
        raise InputError("--parameters: name at least one value, e.g. Kv,Kp,Tn")
    return names


def _simulation(v: dict, contour, step: float, workers: int | None, scheduler: str | None):
    """The simulation every evaluation runs: one machine, or (with --uncertainty) the
    robust design's sampled machines."""
    from hydroservo.simulation.run import Simulation

    simulation = Simulation(v["machine"], contour, v["index"], step)
    if v["uncertainty"] is not None:
        from hydroservo.studies.robust import RobustSimulation

        simulation = RobustSimulation.sampled(
            simulation,
            v["uncertainty"],
            v["robust_samples"],
            v["statistic"],
            v["seed"],
            workers,
            scheduler,
        )
    options.scheduler_reachable(scheduler, "--scheduler")
    return simulation


def _print_result(result, start: Design, out: Path, as_json: bool) -> None:
    """result.json (``--json``) or the optimum and the files written; exit 1 when no
    design met the requirements."""
    if as_json:
        print_json({**result.to_dict(), "start": start.as_dict()})
        return
    console.print(f"[bold]{result.method}[/]: {result.message}")
    if result.success:
        console.print(
            f"optimum I = {result.fun:.6g} after {result.nfev} evaluations "
            f"({result.seconds:.1f} s): "
            + "  ".join(f"{k}={x:.6g}" for k, x in result.parameters.items())
        )
        console.print(
            f"written: {out / 'best.toml'}, {out / 'result.json'}, {out / 'history.jsonl'}"
        )
    else:
        console.print("[red]no design met the stability requirement and the time-step check[/]")
        raise typer.Exit(1)
