"""``hydroservo tune``: serve the live tuner's page (Panel) on this machine."""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

import typer

from hydroservo.cli.common import (
    FLAG,
    ContourOption,
    DesignOption,
    IndexOption,
    MachineOption,
    SetOption,
    UnitsOption,
    _stability_option,
    app,
    design_from_options,
    time_step_option,
    units_option,
)
from hydroservo.io import options


@app.command()
def tune(
    design: str | None = DesignOption,
    set_: list[str] | None = SetOption,
    machine: str = MachineOption,
    contour: str = ContourOption,
    index: str = IndexOption,
    dt: float | None = typer.Option(
        None, "--dt", help=f"Time step, s, up to {options.MAX_DT:g} (default the converged one)."
    ),
    port: int = typer.Option(
        8765, "--port", help="Port to serve on, 0 to 65535 (0: any free port)."
    ),
    address: str = typer.Option(
        "127.0.0.1",
        "--address",
        help="Interface to listen on (default this machine only; another is served with a "
        "warning, 0.0.0.0 = every interface).",
    ),
    workdir: Path | None = typer.Option(
        None,
        "--workdir",
        help="The one folder the page reads and writes files in, by names relative to it "
        "(default the current directory).",
    ),
    gm_min: float = typer.Option(
        6.0,
        "--gm-min",
        help=f"Gain margin every loop must have, dB, 0 to {options.MAX_GAIN_MARGIN_DB:g}.",
    ),
    pm_min: float = typer.Option(
        45.0,
        "--pm-min",
        help=f"Phase margin every loop must have, deg, 0 to {options.MAX_PHASE_MARGIN_DEG:g}.",
    ),
    no_browser: bool = typer.Option(
        False, "--no-browser", metavar=FLAG, help="Serve without opening the browser."
    ),
    units: str | None = UnitsOption,
):
    """Tune live in the browser: sliders for K1, T1, T2, K3, Lm and the compensations (on
    a machine of SI drive axes, its controller's values and the drive's compensations)
    re-simulate the contour while they move, beside the Bode plots, margins and step
    response of its loops (a PID's or a cylinder's one).

    The page is served to this machine only, its websocket accepts only the page itself,
    and its files (save, load, compare, export) lie in the working folder.

    The page shows lengths and speeds in --units (path errors in um or mils, the contour
    and the circular test in mm or in, a plant's lengths and the compensations' too; its
    design files keep the model's units), default the machine file's: mm for an SI
    machine or a G21 program."""
    began = time.perf_counter()
    chosen_units = units_option(units, machine, contour)
    requirement = _stability_option(False, gm_min, pm_min)
    # without --design or --set: design A, or a drive machine's own start
    chosen = design_from_options(design, set_, machine) if (design or set_) else None
    from hydroservo.app.model import Tuner
    from hydroservo.app.server import check_port, listening_address, page_url
    from hydroservo.app.workdir import WorkingFolder

    folder = WorkingFolder(workdir)
    warning = listening_address(address, str(folder.root))
    tuner = Tuner(
        chosen,
        machine,
        contour,
        None if index == "auto" else index,
        time_step_option(dt),
        requirement,
        folder,
        chosen_units.reports,
    )
    tuner.frame()  # compiles and checks the set-up before anything is served
    check_port(address, port)
    from hydroservo.app.server import serve

    server = serve(tuner, port=port, address=address, show=not no_browser)
    server.start()
    if warning is not None:
        sys.stderr.write(warning + "\n")
    url = page_url(address, server.port)
    sys.stdout.write(f"hydroservo tune: serving {url} ({time.perf_counter() - began:.1f} s)\n")
    sys.stdout.write(f"files in {folder.root}; press Ctrl+C to stop\n")
    sys.stdout.flush()
    signal.signal(signal.SIGTERM, _interrupt)  # a terminated server stops as on Ctrl+C
    try:
        from hydroservo.io.files import immediate

        with immediate():  # the page's saves are written when asked, not at the end
            server.io_loop.start()
    except KeyboardInterrupt:
        pass
    finally:
        from hydroservo.app import circle_view

        server.stop()
        circle_view.shutdown()


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt
