"""Long programs: time per simulated second at 2k and 20k segments, and peak memory.

Run: python benchmarks/bench_long.py [--sizes 2000 20000] [--kinds zigzag arcs] [--hour]

Each case runs in a fresh subprocess (so its peak resident memory, ``ru_maxrss``, is its
own), after a warm-up evaluation that loads the compiled kernels. Two programs are built
in code: a zig-zag of short lines, and a chain of small arcs (alternating semicircles).
The time per simulated second should not grow with the length (ratio ~1), and the peak
memory of a 20,000-arc program should stay well under 1 GB.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time

ZIGZAG_STEP = 0.01  # in, length of each short line
ZIGZAG_SPEED = 0.5  # in/s
ARC_RADIUS = 0.01  # in
ARC_SPEED = 0.67  # in/s: 47 ms per semicircle, as the 20,000 arcs in 943 s


def zigzag(n: int):
    """n short lines, alternately 30 deg above and below the x axis."""
    from hydroservo.motion.contour import Contour
    from hydroservo.motion.segments import Line

    dx, dy = ZIGZAG_STEP * math.cos(math.pi / 6), ZIGZAG_STEP * math.sin(math.pi / 6)
    segments, x, y = [], 0.0, 0.0
    for i in range(n):
        end = (x + dx, y + (dy if i % 2 == 0 else -dy))
        segments.append(Line((x, y), end, ZIGZAG_SPEED))
        x, y = end
    return Contour(segments, name=f"zigzag{n}")


def arcs(n: int):
    """n small semicircles along x, alternately above and below (an S-chain)."""
    from hydroservo.motion.contour import Contour
    from hydroservo.motion.segments import Arc

    segments, x = [], 0.0
    for i in range(n):
        direction = "cw" if i % 2 == 0 else "ccw"
        end = (x + 2 * ARC_RADIUS, 0.0)
        segments.append(Arc((x, 0.0), end, ARC_SPEED, (x + ARC_RADIUS, 0.0), direction))
        x = end[0]
    return Contour(segments, name=f"arcs{n}")


def case(kind: str, n: int) -> dict:
    """One evaluation of design A on a built program, timed (run in a subprocess)."""
    import resource

    import hydroservo as hs
    from hydroservo.io.limits import max_time_limit

    hs.evaluate("A")  # load the compiled kernels
    contour = (zigzag if kind == "zigzag" else arcs)(n)
    start = time.perf_counter()
    with max_time_limit(1e5):
        sim = hs.Simulation("paper", contour)
        ev = sim.run("A")
        summary = ev.to_dict()
    seconds = time.perf_counter() - start
    return {
        "kind": kind,
        "segments": n,
        "simulated_s": float(contour.duration),
        "wall_s": seconds,
        "wall_per_simulated_s": seconds / contour.duration,
        "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "index": summary["index"],
        "max_abs_error_mils": summary["max_abs_error_mils"],
        "completed": summary["completed"],
    }


def run_case(kind: str, n: int) -> dict:
    code = f"import bench_long, json; print(json.dumps(bench_long.case({kind!r}, {n})))"
    out = subprocess.run(
        [sys.executable, "-c", code],
        check=True,
        capture_output=True,
        text=True,
        cwd=__file__.rsplit("/", 1)[0] or ".",
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def figures(small: int = 2000, large: int = 20000, hour: bool = True) -> dict[str, float]:
    """For docs/figures.toml (``long_programs``, timings): ``KIND.N.wall_s`` and
    ``KIND.N.peak_mb`` per case, ``KIND.ratio`` (time per simulated second, large against
    small) and the one-hour program's ``hour.wall_s``, ``hour.peak_mb``, ``hour.arcs``."""
    out: dict[str, float] = {}
    for kind in ("zigzag", "arcs"):
        rows = [run_case(kind, n) for n in (small, large)]
        for n, r in zip((small, large), rows):
            out[f"{kind}.{n}.wall_s"] = r["wall_s"]
            out[f"{kind}.{n}.peak_mb"] = r["peak_mb"]
            out[f"{kind}.{n}.simulated_s"] = r["simulated_s"]
        out[f"{kind}.ratio"] = rows[1]["wall_per_simulated_s"] / rows[0]["wall_per_simulated_s"]
    if hour:
        n = math.ceil(3600.0 / (math.pi * ARC_RADIUS / ARC_SPEED))
        r = run_case("arcs", n)
        out.update({"hour.arcs": n, "hour.wall_s": r["wall_s"], "hour.peak_mb": r["peak_mb"]})
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs=2, default=(2000, 20000))
    parser.add_argument("--kinds", nargs="*", default=("zigzag", "arcs"))
    parser.add_argument("--hour", action="store_true", help="also a one-hour program of small arcs")
    args = parser.parse_args()
    small, large = args.sizes
    for kind in args.kinds:
        rows = [run_case(kind, n) for n in (small, large)]
        for r in rows:
            print(
                f"{kind:7s} {r['segments']:6d} segments: {r['simulated_s']:8.1f} s simulated, "
                f"{r['wall_s']:7.2f} s wall, {1e3 * r['wall_per_simulated_s']:6.2f} ms per "
                f"simulated s, peak {r['peak_mb']:7.0f} MB, index {r['index']}, "
                f"max|e_p| {r['max_abs_error_mils']:.4f} mils"
            )
        ratio = rows[1]["wall_per_simulated_s"] / rows[0]["wall_per_simulated_s"]
        print(f"{kind:7s} time per simulated s, {large} vs {small}: {ratio:.2f}x")
    if args.hour:
        n = math.ceil(3600.0 / (math.pi * ARC_RADIUS / ARC_SPEED))
        r = run_case("arcs", n)
        print(
            f"one hour: {n} arcs, {r['simulated_s']:.0f} s simulated, {r['wall_s']:.1f} s wall, "
            f"peak {r['peak_mb']:.0f} MB, completed {r['completed']}"
        )


if __name__ == "__main__":
    main()
