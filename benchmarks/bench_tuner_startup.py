"""How long ``hydroservo tune`` takes to serve, against a command of the same start.

Run: python benchmarks/bench_tuner_startup.py [--repeat 3] [--max-ratio R]

Times, in a new process each, ``hydroservo tune --no-browser --port 0`` until it prints
``serving URL`` (then stops it), and ``hydroservo evaluate --design A`` to its end: both
start Python, import the package and compile or load the simulation, so their ratio
says what the tuner's page adds (Panel, Bokeh, the first frame) whatever the machine's
load; the seconds alone follow the load (3-5 s quiet here, 13-32 s at load averages 3-8).
Prints the median seconds of each and the ratio; with ``--max-ratio`` exits 1 if the
ratio is above it. The tests assert no time (tests/app/test_tuner_browser.py reports it).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time

COMMAND = [sys.executable, "-m", "hydroservo.cli"]
HANG_S = 600.0  # a server that never says it serves


def tune_seconds(folder: str) -> float:
    """Seconds from starting ``tune --port 0`` to its ``serving`` line."""
    began = time.perf_counter()
    process = subprocess.Popen(
        [*COMMAND, "tune", "--no-browser", "--port", "0", "--workdir", folder],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        for line in process.stdout:
            if "serving http" in line:
                return time.perf_counter() - began
            if time.perf_counter() - began > HANG_S:
                break
        raise SystemExit(f"hydroservo tune did not serve (exit status {process.poll()})")
    finally:
        process.terminate()
        process.wait(30)


def evaluate_seconds() -> float:
    """Seconds of ``evaluate --design A`` (start, import, simulation, print)."""
    began = time.perf_counter()
    subprocess.run(
        [*COMMAND, "evaluate", "--design", "A"], check=True, capture_output=True, timeout=HANG_S
    )
    return time.perf_counter() - began


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="runs of each (median shown)")
    parser.add_argument("--max-ratio", type=float, help="exit 1 above this tune/evaluate ratio")
    args = parser.parse_args()
    tune, evaluate = [], []
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(max(1, args.repeat)):  # interleaved: both see the same load
            evaluate.append(evaluate_seconds())
            tune.append(tune_seconds(folder))
    t, e = statistics.median(tune), statistics.median(evaluate)
    runs = ", ".join(f"{s:.2f}" for s in tune)
    print(f"tune serves after {t:.2f} s (median of {len(tune)}: {runs})")
    print(f"evaluate --design A: {e:.2f} s (median of {len(evaluate)})")
    print(f"ratio tune / evaluate: {t / e:.2f}")
    if args.max_ratio is not None and t / e > args.max_ratio:
        raise SystemExit(f"ratio {t / e:.2f} is above --max-ratio {args.max_ratio}")


if __name__ == "__main__":
    main()
