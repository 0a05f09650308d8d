"""Shape ratios of the planner's G2 corner blends (issue 25): the grid behind ALPHA, BETA.

For symmetric line-line corners of 90 and 144 deg, each (alpha, beta) of the grid is sized
to the same deviation (the tolerance, 0.001 in) and measured on the blend: its peak
curvature kappa (1/in) and peak curvature rate dkappa/ds (1/in^2). A blend is fast when
both are small: the centripetal speed limit goes as kappa^-1/2, the jerk's as
(dkappa/ds)^-1/3. Printed relative to the best of the grid per corner.

Run: ``PYTHONPATH=$PWD/src python3 benchmarks/blend_shapes.py``.
"""

import math

import numpy as np

from hydroservo.motion import blended_path as bp
from hydroservo.motion.contour import Contour
from hydroservo.motion.segments import Line

TOL = 0.001  # in


def corner(turn_deg: float) -> Contour:
    """Two 1 in lines meeting at the origin with a turn of ``turn_deg``."""
    t = math.radians(turn_deg)
    return Contour([Line((-1.0, 0.0), (0.0, 0.0), 2.0),
                    Line((0.0, 0.0), (math.cos(t), math.sin(t)), 2.0)])  # fmt: skip


def measure(contour: Contour) -> tuple[float, float, float]:
    """(ell in, peak kappa 1/in, peak |dkappa/ds| 1/in^2) of the blend at TOL."""
    path = bp.blend_path(contour, np.full(2, TOL), np.zeros(1, bool), 500.0, np.full(2, 2.0))
    i = int(np.flatnonzero(path.kind == 2)[0])
    s = np.linspace(path.starts[i], path.starts[i + 1], 4001)
    _, _, _, _, k, dk = path.evaluate(s)
    return 0.5 * (path.starts[i + 1] - path.starts[i]), np.abs(k).max(), np.abs(dk).max()


def main() -> None:
    grid = np.round(np.arange(0.10, 0.61, 0.05), 2)
    saved = bp.SHAPE_ALPHA, bp.SHAPE_BETA
    worst: dict[tuple[float, float], float] = {}
    for turn in (90.0, 144.0):
        rows = []
        for a in grid:
            for b in grid:
                if a + b > 1.0:
                    continue
                bp.SHAPE_ALPHA, bp.SHAPE_BETA = (a, a), (b, b)
                rows.append((a, b, *measure(corner(turn))))
        bp.SHAPE_ALPHA, bp.SHAPE_BETA = saved
        table = np.array(rows)
        kbest, dkbest = table[:, 3].min(), table[:, 4].min()
        print(f"turn {turn:.0f} deg, deviation {TOL} in: best kappa {kbest:.1f} 1/in, "
              f"best dkappa/ds {dkbest:.0f} 1/in^2")  # fmt: skip
        score = np.maximum(table[:, 3] / kbest, np.sqrt(table[:, 4] / dkbest))
        for r, sc in zip(table, score):
            worst[r[0], r[1]] = max(worst.get((r[0], r[1]), 0.0), sc)
        for r in table[np.argsort(score)[:6]]:
            print(f"  alpha {r[0]:.2f} beta {r[1]:.2f}: ell {r[2]:.5f} in, "
                  f"kappa x{r[3] / kbest:.3f}, dkappa/ds x{r[4] / dkbest:.3f}")  # fmt: skip
    print("both corners, the worse of max(kappa ratio, sqrt(dkappa/ds ratio)):")
    for (a, b), sc in sorted(worst.items(), key=lambda x: x[1])[:6]:
        print(f"  alpha {a:.2f} beta {b:.2f}: x{sc:.3f}")


if __name__ == "__main__":
    main()
