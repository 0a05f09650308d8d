"""The blended path's cost on long programs (issue 25): build and evaluation, linear in size.

Run: ``PYTHONPATH=$PWD/src python3 benchmarks/bench_blended_path.py``

An S-curve of n arcs of R 0.5 in, 45 deg each, alternating direction (every join a
tangent join where the curvature steps by 4 1/in: a curvature transition), and a zig-zag
of n lines turning 90 deg (every join a corner), at 2 in/s, 500 in/s^3 and a 0.001 in
tolerance. For each, the time to build the path (:func:`blend_path`) and to evaluate it at
1e6 arc lengths, at n = 2,000 and 20,000 in the same run: the ratio of the two (10 for
linear time) is the result, the seconds are this machine's.
"""

from __future__ import annotations

import math
import time
from itertools import pairwise

import numpy as np

from hydroservo.motion.blended_path import blend_path
from hydroservo.motion.contour import Contour
from hydroservo.motion.segments import Arc, Line

R, SPEED, JERK, TOL = 0.5, 2.0, 500.0, 0.001  # in, in/s, in/s^3, in
POINTS = 1_000_000


def s_curve(n: int) -> Contour:
    """n arcs of R, 45 deg each, turning left and right in turn."""
    segs, x, y, heading = [], 0.0, 0.0, 0.0
    sweep = math.pi / 4
    for i in range(n):
        orient = 1.0 if i % 2 == 0 else -1.0
        cx, cy = x - orient * R * math.sin(heading), y + orient * R * math.cos(heading)
        a0 = math.atan2(y - cy, x - cx)
        a1 = a0 + orient * sweep
        end = (cx + R * math.cos(a1), cy + R * math.sin(a1))
        segs.append(Arc((x, y), end, SPEED, (cx, cy), "ccw" if orient > 0 else "cw"))
        x, y, heading = *end, heading + orient * sweep
    return Contour(segs)


def zig_zag(n: int) -> Contour:
    """n lines of 0.05 in turning 90 deg left and right in turn."""
    pts = np.zeros((n + 1, 2))
    steps = np.where(np.arange(n)[:, None] % 2 == 0, [0.05, 0.0], [0.0, 0.05])
    pts[1:] = np.cumsum(steps, axis=0)
    return Contour([Line(tuple(a), tuple(b), SPEED) for a, b in pairwise(pts)])


def measure(contour: Contour) -> tuple[float, float, float]:
    """(build s, evaluate s, largest |unit tangent| - 1) of the contour's path."""
    n = len(contour.segments)
    t0 = time.perf_counter()
    path = blend_path(contour, np.full(n, TOL), np.zeros(n - 1, bool), JERK, np.full(n, SPEED))
    t1 = time.perf_counter()
    _, _, tx, ty, _, _ = path.evaluate(np.linspace(0.0, path.length, POINTS))
    t2 = time.perf_counter()
    return t1 - t0, t2 - t1, float(np.abs(np.hypot(tx, ty) - 1).max())


def main() -> None:
    print("| program | n | build (s) | evaluate 1e6 (s) | build ratio | evaluate ratio |")
    print("|---|---|---|---|---|---|")
    for name, make in (("S-curve of arcs", s_curve), ("zig-zag of lines", zig_zag)):
        small, large = measure(make(2_000)), measure(make(20_000))
        for n, m in ((2_000, small), (20_000, large)):
            ratios = f"{large[0] / small[0]:.1f} | {large[1] / small[1]:.2f}" if n > 2000 else " | "
            print(f"| {name} | {n} | {m[0]:.2f} | {m[1]:.2f} | {ratios} |")


if __name__ == "__main__":
    main()
