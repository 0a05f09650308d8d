"""Write the example "measurements" of examples/worn.toml: what its encoders and a
ballbar would log, so the README's `identify` and `circle --data` commands run as shown.

Run from the repository: python examples/make_measurements.py

- rev-measured.csv: the reversal experiment of the README
  (`hydroservo experiment --kind reversal --amplitude 0.02 --feed 12 --cycles 1
  --out rev.nc`) run by design A on the worn machine, logged at 1 kHz: t_s, xc_in,
  yc_in, x_in, y_in, with 2e-6 in of Gaussian noise on the measured positions;
- circle-measured.csv: examples/circle.nc run the same way (the held-out validation);
- ballbar-ccw.csv, ballbar-cw.csv: the circular test (R 1 in, F 40 in/min) of design A on
  the worn machine as a ballbar logs it: angle_deg, dr_um every 0.2 deg over the 360 deg
  data arc, with 0.05 um of noise.
The noise is seeded: the files are the same every time.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from hydroservo.cli import main
from hydroservo.studies.circle import simulate_circular_test

HERE = Path(__file__).resolve().parent
WORN = HERE / "worn.toml"
EXPERIMENT = ["--kind", "reversal", "--amplitude", "0.02", "--feed", "12", "--cycles", "1"]
LOG_PERIOD_S = 1e-3
POSITION_NOISE_IN = 2e-6
BALLBAR_STEP_DEG = 0.2
BALLBAR_NOISE_UM = 0.05


def _measure(run: list[str], out: Path, seed: int) -> None:
    """Run design A on the worn machine, keep every 1 ms, add the noise, write ``out``."""
    with tempfile.TemporaryDirectory() as tmp:
        trace = Path(tmp) / "trace.csv"
        argv = ["evaluate", "--design", "A", "--machine", str(WORN), *run, "--trace", str(trace)]
        if main([*argv, "--json"]) != 0:
            raise SystemExit(f"evaluate failed: {argv}")
        a = np.genfromtxt(trace, delimiter=",", names=True)
    keep = np.flatnonzero(np.diff(np.floor(a["t_s"] / LOG_PERIOD_S + 1e-9), prepend=-1) > 0)
    a = a[keep]
    rng = np.random.default_rng(seed)
    x = a["x_in"] + rng.normal(0.0, POSITION_NOISE_IN, a.size)
    y = a["y_in"] + rng.normal(0.0, POSITION_NOISE_IN, a.size)
    np.savetxt(
        out,
        np.column_stack([a["t_s"], a["xc_in"], a["yc_in"], x, y]),
        delimiter=",",
        header="t_s,xc_in,yc_in,x_in,y_in",
        comments="",
        fmt=["%.4f", "%.7f", "%.7f", "%.7f", "%.7f"],
    )


def _ballbar(seed: int) -> None:
    test = simulate_circular_test("A", WORN, radius_in=1.0, feed_in_per_min=40.0)
    rng = np.random.default_rng(seed)
    for run in test.runs:
        start = float(run.theta[0])
        grid = start + run.turn * np.radians(np.arange(0.0, 360.0, BALLBAR_STEP_DEG))
        order = np.argsort(run.theta)
        dr_um = np.interp(grid, run.theta[order], run.dr_in[order]) * 25.4e3
        dr_um += rng.normal(0.0, BALLBAR_NOISE_UM, grid.size)
        np.savetxt(
            HERE / f"ballbar-{run.direction}.csv",
            np.column_stack([np.degrees(grid), dr_um]),
            delimiter=",",
            header="angle_deg,dr_um",
            comments="",
            fmt=["%.2f", "%.3f"],
        )


def write_all() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        rev = Path(tmp) / "rev.nc"
        if main(["experiment", *EXPERIMENT, "--out", str(rev)]) != 0:
            raise SystemExit("experiment failed")
        _measure(
            ["--contour", str(rev), "--command", str(rev.with_suffix(".csv"))],
            HERE / "rev-measured.csv",
            seed=1,
        )
    _measure(["--contour", str(HERE / "circle.nc")], HERE / "circle-measured.csv", seed=2)
    _ballbar(seed=3)


if __name__ == "__main__":
    write_all()
