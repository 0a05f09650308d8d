"""``hydroservo response``: a step, ramp or sine-sweep response of one axis, the nonlinear
machine overlaid on its linear model."""

from __future__ import annotations

import math
from pathlib import Path

import typer
from rich.table import Table

from hydroservo.cli.common import (
    FLAG,
    DesignOption,
    MachineOption,
    MaxTimeOption,
    SetOption,
    UnitsOption,
    _fmt,
    app,
    console,
    design_from_options,
    given_options,
    image_option,
    max_time_option,
    print_json,
    time_step_option,
    units_option,
)
from hydroservo.errors import InputError
from hydroservo.io import options
from hydroservo.io.units import current_report_units


def _frequencies(text: str | None) -> list[float] | None:
    """``--frequencies "1, 2.5, 10"`` -> [1.0, 2.5, 10.0] (Hz)."""
    from hydroservo.studies.response import MAX_FREQUENCIES

    if text is None:
        return None
    values = []
    for item in text.split(","):
        try:
            value = float(item)
        except ValueError:
            raise InputError(
                f"--frequencies: {item.strip()!r} is not a number (give Hz, e.g. 1,5,20)"
            ) from None
        if not (math.isfinite(value) and value > 0):
            raise InputError(f"--frequencies: {value:g} is not a positive frequency (Hz)")
        values.append(value)
    if len(values) > MAX_FREQUENCIES:
        raise InputError(
            f"--frequencies: at most {MAX_FREQUENCIES} frequencies (one run each), "
            f"got {len(values)}"
        )
    return values


@app.command()
def response(
    ctx: typer.Context,
    design: str | None = DesignOption,
    set_: list[str] | None = SetOption,
    kind: str = typer.Option("step", "--kind", help="step, ramp or frequency (stepped sines)."),
    amplitude: float | None = typer.Option(
        None,
        "--amplitude",
        help="Step height or sine amplitude, in, up to 0.5 (mm with --units mm, up to 12.7; "
        "default 0.01 in); ramp speed, in/s, up to 1000 (mm/s, up to 25400; default the "
        "contour's feed).",
    ),
    axis: str = typer.Option("x", "--axis", help="The axis commanded: x or y."),
    machine: str = MachineOption,
    contour: str = typer.Option(
        "paper",
        help="Ramp: contour file or shipped name whose feed is the ramp's default speed.",
    ),
    frequencies: str | None = typer.Option(
        None,
        "--frequencies",
        help="Sine frequencies, Hz, comma-separated, at most 100, each up to a twentieth "
        "of the Nyquist frequency (default: 7 from a tenth to three times the linear "
        "position loop's bandwidth).",
    ),
    duration: float | None = typer.Option(
        None,
        "--duration",
        help="Simulated time of a step or ramp, s, up to 3600 (default: settled).",
    ),
    dt: float | None = typer.Option(
        None,
        "--dt",
        help="Time step, s, up to 0.01 (default 2e-4; on an SI drive axis its position "
        "cycle, and a whole number of velocity cycles).",
    ),
    plot: Path | None = typer.Option(
        None, "--plot", help="Draw the overlay here (PNG, SVG or PDF)."
    ),
    in_hz: bool = typer.Option(
        False,
        "--hz",
        metavar=FLAG,
        help="Frequency response: frequencies in Hz in the table and the plot.",
    ),
    as_json: bool = typer.Option(
        False, "--json", metavar=FLAG, help="Print the response as JSON (with its samples)."
    ),
    units: str | None = UnitsOption,
    max_time: float | None = MaxTimeOption,
):
    """Simulate one axis of the nonlinear machine (a step, a ramp or stepped sines) and
    overlay the linear model's prediction: where backlash, friction and the flow limit
    depart from it."""
    max_time_option(max_time)
    from hydroservo.studies.response import (
        DEFAULT_SINE_IN,
        DEFAULT_STEP_IN,
        MAX_AMPLITUDE_IN,
        MAX_DT,
        MAX_DURATION_S,
        MAX_RAMP_SPEED,
        RESPONSE_KINDS,
    )
    from hydroservo.studies.response import response as simulate_response

    if kind not in RESPONSE_KINDS:
        raise InputError(f"--kind: must be one of {', '.join(RESPONSE_KINDS)}, got {kind!r}")
    if axis not in ("x", "y"):
        raise InputError(f"--axis: must be x or y, got {axis!r}")
    given = given_options(ctx)
    options.applies("--contour", "contour" in given, kind == "ramp", "to --kind ramp (its speed)")
    chosen_units = units_option(units, machine, contour if kind == "ramp" else None)
    if amplitude is not None:  # in the input units: checked there, then in inches
        largest, unit = (MAX_RAMP_SPEED, "in/s") if kind == "ramp" else (MAX_AMPLITUDE_IN, "in")
        label = unit.replace("in", chosen_units.inputs.length_label)
        options.positive(amplitude, "--amplitude", chosen_units.bound(largest), label)
        amplitude = chosen_units.inches(amplitude, 1 if kind == "ramp" else 0)
    options.applies("--hz", in_hz, kind == "frequency", "to --kind frequency")
    from hydroservo.motion.loaders import load_contour

    image_option(plot, "--plot")
    chosen = design_from_options(design, set_, machine)
    feed_contour = load_contour(contour)
    step = None if dt is None else time_step_option(dt, MAX_DT)  # None: the axis's default
    settings: dict = {"axis": axis, "dt": step}
    if kind == "frequency":
        if duration is not None:
            raise InputError("--duration: a sine sweep sets its own time (use --frequencies)")
        settings["frequencies_hz"] = _frequencies(frequencies)
        settings["amplitude"] = DEFAULT_SINE_IN if amplitude is None else amplitude
    else:
        if frequencies is not None:
            raise InputError("--frequencies: only for --kind frequency")
        settings["duration"] = duration
        if kind == "ramp":
            settings["contour"] = feed_contour
            settings["amplitude"] = amplitude
        else:
            settings["amplitude"] = DEFAULT_STEP_IN if amplitude is None else amplitude
    if settings.get("duration") is not None:
        options.positive(settings["duration"], "--duration", MAX_DURATION_S, "s")
    result = simulate_response(chosen, kind, machine, **settings)
    if plot is not None:
        if kind == "frequency":
            result.plot(path=plot, hz=in_hz)
        else:
            result.plot(path=plot)
    if as_json:
        print_json(result.to_dict())
        return
    if kind == "frequency":
        _print_sweep(result, in_hz)
    else:
        _print_time(result)
    if plot is not None:
        console.print(f"plot written to {plot}")


def _print_time(result) -> None:
    shown = current_report_units()
    unit = shown.length_label if result.kind == "step" else shown.speed_label()
    console.print(
        f"{result.kind} of {result.amplitude * shown.length:g} {unit} on the {result.axis} "
        "axis, machine "
        f"{result.machine_name!r}: {result.reason}"
    )
    metrics = result.metrics()
    table = Table(title=f"{result.kind} response: nonlinear machine and linear model")
    table.add_column("", justify="left")
    table.add_column(result.machine_name, justify="right")
    table.add_column("linear model", justify="right")
    if result.kind == "step":
        rows = (
            ("rise time 10-90 % (ms)", "rise_time_s", 1e3, ".4g"),
            ("overshoot (%)", "overshoot_pct", 1.0, ".3g"),
            ("settling time 2 % (ms)", "settling_time_s", 1e3, ".4g"),
        )
    else:
        rows = (
            (f"final following error ({shown.small_unit})", "final_lag_in", shown.small, ".5g"),
        )
    for label, key, scale, spec in rows:
        table.add_row(
            label,
            _fmt(scale * metrics["nonlinear"][key], spec),
            _fmt(scale * metrics["linear"][key], spec),
        )
    console.print(table)
    if result.kind == "ramp":
        from hydroservo.model.design import Design

        what = (
            "v/Kv"
            if isinstance(result.design, Design)
            else "of the closed loop, its feedforward on"
        )
        console.print(
            f"linear steady lag {what}: {shown.small_text(result.steady_lag_linear, '.5g')}"
        )
    console.print(
        f"largest |nonlinear - linear|: {shown.small_text(result.departure_in, '.4g')} = "
        f"{100 * result.relative_departure:.3g} % of {shown.small_text(result.scale_in, '.4g')}"
    )


def _print_sweep(result, in_hz: bool) -> None:
    import numpy as np

    unit = "Hz" if in_hz else "rad/s"
    freqs = result.frequencies_hz if in_hz else result.frequencies
    table = Table(
        title=f"x/xc of the {result.axis} axis, sines of "
        f"{current_report_units().small_text(result.amplitude, 'g')}: "
        f"{result.machine_name!r} measured, linear model"
    )
    for col in (
        f"frequency {unit}",
        "gain dB",
        "linear dB",
        "phase deg",
        "linear deg",
        "departure %",
        "residual %",
    ):
        table.add_column(col, justify="right")
    for k, f in enumerate(freqs):
        g, lin = result.nonlinear[k], result.linear[k]
        table.add_row(
            f"{f:.4g}",
            _fmt(20 * np.log10(abs(g)), ".2f"),
            f"{20 * np.log10(abs(lin)):.2f}",
            _fmt(float(result.phase_deg[k]), ".1f"),
            f"{result.linear_phase_deg[k]:.1f}",
            _fmt(100 * result.relative_error[k], ".3g"),
            _fmt(100 * result.distortion[k], ".3g"),
        )
    console.print(table)
    console.print(
        f"largest departure |G/G_linear - 1|: {100 * result.relative_departure:.3g} %"
        + ("" if result.completed else " (a run stopped early: its row is blank)")
    )
    wild = [f"{f:.4g}" for f, r in zip(freqs, result.distortion) if r > 0.5]
    if wild:
        console.print(
            f"[red]residual above 50 % at {', '.join(wild)} {unit}[/]: the axis does not "
            "follow a sine of this amplitude there (flow limit, a limit cycle); the fitted "
            "gain is no frequency response"
        )
    if not result.linear_stable:
        console.print("[red]the linear model is unstable[/]: its x/xc is no steady state")
