"""Wall-clock time of the two-direction circular test (ISO 230-4, ccw then cw), warm.

Run: python benchmarks/bench_circle.py [--repeat N]

Times ``simulate_circular_test("A", "paper")`` (R 1 in, F 40 in/min: both directions
simulated and analysed) after a first, compiling run, and one ``evaluate("A")`` on the
paper's contour in the same process as the reference: the ratio is what to compare from
one machine to another (the seconds move with the machine's load, printed beside them).
``figures()`` gives docs/figures.toml's ``circle_time`` (a timing: shown by
``python docs/figures.py circle_time``, never compared).
"""

from __future__ import annotations

import argparse
import os
import time

import hydroservo as hs
from hydroservo.studies.circle import simulate_circular_test

RADIUS_IN, FEED_IN_PER_MIN = 1.0, 40.0


def _best_and_worst(run, repeat: int) -> tuple[float, float]:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return min(times), max(times)


def figures(repeat: int = 5) -> dict[str, float]:
    """Seconds of the two-direction test (``low``, ``high`` over ``repeat`` runs) and its
    ratio to one evaluation of design A on the paper's contour (``ratio``, best of each)."""

    def circle():
        simulate_circular_test("A", "paper", RADIUS_IN, FEED_IN_PER_MIN)

    def evaluation():
        hs.evaluate("A")

    circle()
    evaluation()  # compiled and warm before timing
    low, high = _best_and_worst(circle, repeat)
    reference, _ = _best_and_worst(evaluation, repeat)
    return {"low": low, "high": high, "ratio": low / reference}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    result = figures(args.repeat)
    load = os.getloadavg()[0]
    print(
        f"two-direction circular test: {result['low']:.2f}-{result['high']:.2f} s "
        f"({result['ratio']:.1f}x one evaluation of design A), load average {load:.1f}"
    )


if __name__ == "__main__":
    main()
