"""``hydroservo commission``: experiments -> measure -> identify -> optimal command."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.text import Text

from hydroservo.cli.common import (
    DesignOption,
    JsonResultOption,
    UnitsOption,
    app,
    console,
    design_from_options,
    given_options,
    print_json,
    units_option,
)
from hydroservo.io import options
from hydroservo.io.units import current_report_units

MAX_NOISE_IN = 0.01  # in: the stand-in's largest measurement noise


@app.command()
def commission(
    ctx: typer.Context,
    design: str | None = DesignOption,
    real: str | None = typer.Option(
        None,
        "--machine",
        help="The machine that plays the real one (a machine file or name): the proposed "
        "experiments are simulated on it and measured, the command scored on it.",
    ),
    data: list[Path] | None = typer.Option(
        None,
        "--data",
        help="Measured runs of the proposed experiments instead (t_s, xc_in, yc_in, x_in, "
        "y_in; repeat); `hydroservo commission --out DIR` without either writes the "
        "experiments' G-code to run.",
    ),
    start: str = typer.Option(
        "paper",
        "--start-machine",
        help="The machine the fit starts from (its other values stay; default paper).",
    ),
    contour: str = typer.Option("paper", "--contour", help="The contour the command is for."),
    noise: float = typer.Option(
        2e-6,
        "--noise",
        help="--machine: the measurement noise (Gaussian, on x and y), in (mm with --units "
        "mm), above 0 up to 0.01 in.",
    ),
    seed: int = typer.Option(
        0, "--seed", help="--machine: seed of the measurement noise, 0 to 4294967294."
    ),
    out: Path = typer.Option(
        ...,
        "--out",
        help="Folder for the experiments, the measured runs, identify/ and command/.",
    ),
    as_json: bool = JsonResultOption,
    units: str | None = UnitsOption,
):
    """Commission a machine: measure the proposed experiments, identify, and compute the
    optimal command on the identified machine (docs/guides/commission.md)."""
    from hydroservo.io.runfolder import claimed
    from hydroservo.studies import commission as cm

    chosen_units = units_option(units, real or start, contour)
    noise = options.positive(chosen_units.inches(noise), "--noise", MAX_NOISE_IN, "in")
    options.seed(seed, "--seed")
    given = given_options(ctx)
    for name in ("noise", "seed"):
        options.applies(f"--{name}", name in given, real is not None, "with --machine")
    options.applies("--data", bool(data), real is None, "without --machine")
    options.output_folder(out, "--out")
    chosen = design_from_options(design, None, start)
    if real is None and not data:
        with claimed(out, "commission"):
            written = cm.write_experiments(out)
        console.print("run these on the machine, log t_s, xc_in, yc_in, x_in, y_in at 1 kHz:")
        console.print(Text("written: " + ", ".join(str(p) for p in written)))
        console.print(f"then: hydroservo commission --design ... --data {out}/<kind>.csv ...")
        return
    with claimed(out, "commission"):
        result = cm.commission(
            chosen,
            truth=real,
            data=data or None,
            machine=start,
            contour=contour,
            noise=noise,
            seed=seed,
        )
        written = cm.save(result, out)
    if as_json:
        print_json(result.to_dict())
        return
    _print(result, written)


def _print(result, written) -> None:
    """The identified values, the command's cut on the identified (and real) machine."""
    for p in result.identification.parameters:
        console.print(f"identified {p.name} = {p.value:.6g} (start {p.start:.6g})")
    a = result.anticipation
    shown = current_report_units()
    per_mil, small = shown.small / 1e3, shown.small_label
    console.print(
        f"on the identified machine: largest |e_p| "
        f"{a.without['max_abs_error_mils'] * per_mil:.4f} -> "
        f"{a.with_['max_abs_error_mils'] * per_mil:.4f} {small} "
        f"({a.max_error_cut_percent:.1f} % cut)"
    )
    if result.on_truth is not None:
        t = result.on_truth
        errors = ", ".join(f"{k} {v:+.2f} %" for k, v in t["identified_error_percent"].items())
        console.print(
            f"on the real machine: {t['plain_max_mils'] * per_mil:.4f} -> "
            f"{t['max_mils'] * per_mil:.4f} {small} ({t['cut_percent']:.1f} % cut); "
            f"identified against real: {errors}"
        )
    console.print(Text("written: " + ", ".join(str(p) for p in written)))
