"""``hydroservo identify``: fit machine parameters to measured traces."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.table import Table

from hydroservo.cli import measured
from hydroservo.cli.common import (
    FLAG,
    MachineOption,
    MaxTimeOption,
    ProgressBar,
    _fmt,
    app,
    console,
    max_time_option,
    print_json,
    time_step_option,
    units_option,
)
from hydroservo.errors import InputError
from hydroservo.io import options
from hydroservo.io.units import current_report_units

# the signals in lengths and speeds (in, in/s inside): what a mm report converts
LENGTH_SIGNALS = ("x", "y", "vx", "vy")


def report(result) -> dict:
    """``result.to_dict()`` in the report units in force: in mm, the noise, resolution and
    residual RMS of the positions and velocities in mm and mm/s (and ``units`` says so)."""
    data = result.to_dict()
    shown = current_report_units()
    if shown.is_inch:
        return data
    for info in data["experiments"]:
        for table in ("noise", "noise_floor", "rounding_floor", "residual_rms"):
            values = info.get(table) or {}
            for name in LENGTH_SIGNALS:
                if isinstance(values.get(name), float):
                    values[name] *= shown.length
        for name, steps in (info.get("resolution") or {}).items():
            if name in LENGTH_SIGNALS:
                for key in ("step", "coarsest_step"):
                    steps[key] *= shown.length
    units = data["units"]
    for name in LENGTH_SIGNALS:
        units[name] = units[name].replace("in", shown.length_label)
    return data


def _shown_signal(name: str, value: float) -> float:
    """A signal's value (its unit inside) in the report units (positions and speeds)."""
    return value * current_report_units().length if name in LENGTH_SIGNALS else value


def split_data(item: str, option: str) -> tuple[Path, str | None]:
    """``file.csv`` or ``file.csv:design.toml`` -> (path, design or None); a shipped
    measurement's name (``michigan_mill_01``) stands for its file."""
    from hydroservo.io.column_map import shipped_measurement, shipped_measurements

    for path, design in ((item, None), item.rpartition(":")[::2]):
        if path and Path(path).is_file():
            return Path(path), design
        if path and shipped_measurement(path) is not None:
            return shipped_measurement(path), design
    shipped = ", ".join(shipped_measurements())
    raise InputError(f"{option} {item}: no such measurement file (shipped: {shipped})")


def parse_noise(items: list[str] | None) -> dict[str, float]:
    """``["x=2e-6", ...]`` -> ``{"x": 2e-6}`` (a signal's noise level, its unit)."""
    from hydroservo.studies.identify.measurement import SIGNALS

    noise = {}
    for item in items or []:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or name not in SIGNALS:
            raise InputError(
                f"--noise {item!r}: expected SIGNAL=LEVEL with SIGNAL one of {', '.join(SIGNALS)}"
            )
        noise[name] = options.positive(_number(text, "--noise"), f"--noise {name}")
    return noise


def _number(text: str, option: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise InputError(f"{option}: {text!r} is not a number") from None


def _print_residuals(info: dict) -> None:
    """One experiment's residual RMS per signal against its noise floor (the noise each
    sample is fitted with) and its rounding's own ``q / sqrt(12)``, in the report units."""
    from hydroservo.studies.identify.signals import SIGNAL_UNITS

    floors, rounding = info.get("noise_floor", {}), info.get("rounding_floor", {})
    for name, rms in info["residual_rms"].items():
        unit = SIGNAL_UNITS[name]
        if name in LENGTH_SIGNALS:
            unit = unit.replace("in", current_report_units().length_label, 1)
        line = f"{info['label']}: {name} residual RMS {_shown_signal(name, rms):.3g} {unit}"
        floor = floors.get(name)
        if floor:
            line += f", {rms / floor:.3g}x its noise floor {_shown_signal(name, floor):.3g} {unit}"
            if rounding.get(name):
                shown = _shown_signal(name, rounding[name])
                line += f" (its rounding's q/sqrt(12) {shown:.3g} {unit})"
        console.print(line, markup=False)


def print_result(result) -> None:
    """The estimates, their intervals, warnings and validation, readably."""
    for notice in result.notices:
        console.print(f"notice: {notice}", markup=False)
    table = Table(title="Identified parameters")
    columns = ["parameter", "start", "estimate", "95 % interval", "from"]
    if result.bootstrap is not None:
        columns.append(f"bootstrap ({result.bootstrap['samples']})")
    for column in columns:
        table.add_column(column, justify="left" if column in ("parameter", "from") else "right")
    for p in result.parameters:
        cells = [
            f"{p.name} ({p.unit})" if p.unit else p.name,
            _fmt(p.start),
            _fmt(p.value),
            f"[{_fmt(p.ci95[0])}, {_fmt(p.ci95[1])}]",
            p.interval,
        ]
        if result.bootstrap is not None:
            boot = p.bootstrap_ci95
            cells.append("-" if boot is None else f"[{_fmt(boot[0])}, {_fmt(boot[1])}]")
        table.add_row(*cells)
    console.print(table)
    from hydroservo.studies.identify.lag import Z_95

    for info in result.experiments:
        _print_residuals(info)
        steps = {
            k: r["step"] if r["coarsest_step"] <= r["step"] * 1.001 else r["coarsest_step"]
            for k, r in info.get("resolution", {}).items()
            if r["step"]
        }
        if steps:
            shown = ", ".join(f"{k} {_shown_signal(k, v):.3g}" for k, v in steps.items())
            console.print(f"{info['label']}: resolution (coarsest step) {shown}", markup=False)
        for axis, lag in info.get("following_lag", {}).items():
            if "model" in lag:
                data, model = lag["data"], lag["model"]
                console.print(
                    f"{info['label']}: {axis} lag {1e3 * data['lag_s']:.4g} +- "
                    f"{1e3 * Z_95 * data['sd_s']:.2g} ms (95 %) from the data, "
                    f"{1e3 * model['lag_s']:.4g} +- {1e3 * Z_95 * model['sd_s']:.2g} ms "
                    f"identified: they " + ("agree" if lag["agrees"] else "DISAGREE"),
                    markup=False,
                )
    if not result.stable:
        console.print("identified machine: UNSTABLE (see the warning)", markup=False)
    v = result.validation
    if v is not None:
        console.print(
            f"validation {v['source']}: following-error fit "
            f"{_fmt(v['following_error_fit_pct_before'], '.2f')} % -> "
            f"{_fmt(v['following_error_fit_pct_after'], '.2f')} %"
            + (
                f", path-error fit {_fmt(v['path_error_fit_pct_before'], '.2f')} % -> "
                f"{_fmt(v['path_error_fit_pct_after'], '.2f')} %"
                if "path_error_fit_pct_before" in v
                else ""
            )
        )
    for w in result.warnings:
        console.print(f"warning: {w}", markup=False)
    console.print(
        f"fit: {result.fit_info['cost_evaluations']} simulations, "
        f"{result.fit_info['elapsed_s']:.3g} s"
    )


@app.command()
def identify(
    data: list[str] = typer.Option(
        ...,
        "--data",
        help="A measured experiment: CSV t,xc,yc,x,y (s, in) with optional "
        "vx,vy,px,py,ix,iy, any table with --columns, or a shipped one (michigan_mill_01); "
        "FILE:DESIGN for one run with its own design (repeatable: each its own experiment).",
    ),
    columns: str | None = measured.ColumnsOption,
    sample_period: float | None = measured.SamplePeriodOption,
    rate: float | None = measured.RateOption,
    scale: list[str] | None = measured.ScaleOption,
    window: str | None = measured.WindowOption,
    rows: str | None = measured.RowsOption,
    design: str | None = typer.Option(
        None,
        "--design",
        "-d",
        help="The design the experiments ran with (file or A, B; on an SI drive machine "
        "its controller values, default the machine file's).",
    ),
    machine: str = MachineOption,
    fit: str | None = typer.Option(
        None,
        "--fit",
        help="Machine keys to fit, comma-separated (TF.x: one axis; default TF,thetaD,JL,B; "
        "on an SI drive its plant's and controller's keys, default e.g. "
        "mass,k_axial,friction_coulomb,J_motor for a ball screw).",
    ),
    bound: list[str] | None = typer.Option(
        None, "--bound", help="NAME=LOW:HIGH (default: a factor 10 of the start; repeatable)."
    ),
    per_axis: bool = typer.Option(
        False, "--per-axis", metavar=FLAG, help="Fit every key on x and y separately."
    ),
    validate: str | None = typer.Option(
        None, "--validate", help="A held-out measurement (FILE or FILE:DESIGN) to predict."
    ),
    units: str | None = typer.Option(
        None,
        "--units",
        metavar="mm|in",
        help="mm or in: the unit of positions without a unit of their own, and of the "
        "report's positions and speeds (JSON in mm; default: the machine file's units).",
    ),
    noise: list[str] | None = typer.Option(
        None, "--noise", help="SIGNAL=LEVEL, a known noise level (default: from the data)."
    ),
    global_evaluations: int | None = typer.Option(
        None,
        "--global-evaluations",
        help="CMA-ES evaluations, 0 to 1000000 (default 40 per parameter).",
    ),
    seed: int = typer.Option(
        0, "--seed", help="Seed of the global stage and the bootstrap, 0 to 4294967294."
    ),
    bootstrap: int = typer.Option(
        0,
        "--bootstrap",
        help=f"Block-bootstrap refits, 0 to {options.MAX_BOOTSTRAP} (default 0: none; 20 shows "
        f"intervals beside the Jacobian's, 100 or more their quantiles).",
    ),
    dt: float | None = typer.Option(
        None, help="Simulation time step, s, up to 0.1 (default: the largest the data need)."
    ),
    out: Path | None = typer.Option(
        None, "--out", help="Write machine.toml, uncertainty.toml, identify.json, report.md here."
    ),
    as_json: bool = typer.Option(False, "--json", metavar=FLAG, help="Print identify.json."),
    max_time: float | None = MaxTimeOption,
):
    """Fit machine parameters to measured traces, with 95 % intervals and validation."""
    max_time_option(max_time)
    from hydroservo.io.runfolder import claimed
    from hydroservo.studies.identify import identify as run_identify
    from hydroservo.studies.identify.measurement import load_measurement
    from hydroservo.studies.identify.parameters import parse_bounds
    from hydroservo.studies.identify.reading import summary_lines

    step = time_step_option(dt)
    chosen = units_option(units, machine)
    # not given: the columns' own units decide (xc_in, x_mm; a unitless column in inches)
    units = None if units is None else chosen.inputs.name
    if out is not None:
        options.output_folder(out, "--out")
    options.at_most(global_evaluations, "--global-evaluations", options.MAX_EVALS)
    if global_evaluations is not None:
        options.count(global_evaluations, "--global-evaluations", minimum=0)
    options.seed(seed, "--seed")
    options.count(bootstrap, "--bootstrap", minimum=0, maximum=options.MAX_BOOTSTRAP)
    reading = measured.reading(columns, sample_period, rate, scale, window, rows)
    names = None if fit is None else [n for n in fit.split(",") if n.strip()]
    if names is not None and not names:
        raise InputError("--fit: give at least one machine key, e.g. --fit TF,thetaD")
    # designs are read by the study, on the machine (a drive's are its controller values)
    experiments = []
    for item in data:
        path, own = split_data(item, "--data")
        m = load_measurement(path, units, measured.for_file(reading, path))
        experiments.append((m, own) if own else m)
    held_out = None
    if validate is not None:
        path, own = split_data(validate, "--validate")
        m = load_measurement(path, units, measured.for_file(reading, path))
        held_out = (m, own) if own else m
    if not as_json:
        for m in [e[0] if isinstance(e, tuple) else e for e in experiments]:
            for line in summary_lines(m.summary()):
                console.print(line, markup=False, highlight=False)
    # held, and marked incomplete until written
    with claimed(out, "identify"), ProgressBar("cost", quiet=as_json) as bar:
        result = run_identify(
            experiments,
            design=design,
            machine=machine,
            fit_names=names,
            per_axis=per_axis,
            bounds=parse_bounds(bound),
            noise=parse_noise(noise),
            validate=held_out,
            global_evaluations=global_evaluations,
            seed=seed,
            dt=None if dt is None else step,  # not given: the fit chooses it
            bootstrap=bootstrap,
            progress=bar,
        )
        if out is not None:
            result.save(out)
    if as_json:
        print_json(report(result))
    else:
        print_result(result)
        if out is not None:
            console.print(
                f"written to {out}: machine.toml, uncertainty.toml, identify.json, report.md"
            )
