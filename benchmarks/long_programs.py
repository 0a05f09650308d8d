"""Long G-code programs for the planner's memory and linear-time acceptance (issue 25).

:func:`write_serpentine` writes a real G-code file (read back by ``load_contour``) of
``arcs`` small arcs and some lines along a serpentine: S-curves of arcs of R 0.05 to
0.5 in sweeping 15 to 75 degrees, each arc turning the other way from the last (tangent
joins with a curvature step), every ``KINK_EVERY``-th join a corner of 10 to 40 degrees
(non-tangent), a line of 0.05 to 0.3 in after every ``LINE_EVERY``-th arc (tangent), and
the feed changed every ``FEED_EVERY`` blocks (F60 to F240, in/min). The generator is
seeded, so a size is always the same program; the heading stays within about +-90 degrees
of +x, so the program runs along x.

Used by benchmarks/bench_planner.py (``--long``); tests/motion/test_planner_reference.py
checks a small one.
"""

from __future__ import annotations

import json
import math
import resource
import subprocess
import sys
import tempfile
import time
import tracemalloc
import warnings
from pathlib import Path
from typing import NamedTuple

import numpy as np

# Arc radius range, in; sweep range, degrees.
RADIUS_IN = (0.05, 0.5)
SWEEP_DEG = (15.0, 75.0)
# Every KINK_EVERY-th join between two arcs is a corner of KINK_DEG degrees (non-tangent).
KINK_EVERY = 5
KINK_DEG = (10.0, 40.0)
# A line of LINE_IN in (tangent) after every LINE_EVERY-th arc.
LINE_EVERY = 4
LINE_IN = (0.05, 0.3)
# The feed (in/min) changes every FEED_EVERY blocks.
FEED_EVERY = 50
FEED_IN_PER_MIN = (60.0, 240.0)
# Decimals of the written coordinates (in): 1e-7 in, far below the 0.001 in tolerance.
DECIMALS = 7


class Serpentine(NamedTuple):
    """What :func:`write_serpentine` wrote (a named tuple: the module loads by its path,
    outside ``sys.modules``, where a dataclass cannot).

    Attributes
    ----------
    path : Path
        The G-code file.
    arcs, lines : int
        Arc and line blocks (the rapid to the start not counted).
    tangent : ndarray of bool
        Per join between two consecutive cutting blocks: designed tangent (True) or a
        corner (False), in the file's order.
    """

    path: Path
    arcs: int
    lines: int
    tangent: np.ndarray


# Arcs of the warm-up program planned before the clock starts.
WARM_UP_ARCS = 200


def _fmt(value: float) -> str:
    return f"{value:.{DECIMALS}f}".rstrip("0").rstrip(".") or "0"


def write_serpentine(folder: Path, arcs: int, seed: int = 25) -> Serpentine:
    """Write a serpentine program of ``arcs`` arcs and some lines into ``folder``.

    Parameters
    ----------
    folder : Path
        Where to write ``serpentine-<arcs>.nc`` (a temporary folder).
    arcs : int
        The number of arcs (G2/G3 blocks), at least 1.
    seed : int
        The generator's seed.

    Returns
    -------
    Serpentine
    """
    if arcs < 1:
        raise ValueError(f"arcs: at least 1, got {arcs}")
    rng = np.random.default_rng(seed)
    x, y, heading = 0.0, 0.0, 0.0
    turn = 1.0  # +1: counter-clockwise (G3)
    lines_out = ["(serpentine of small arcs and lines: the planner's long-program benchmark)"]
    lines_out += ["G20 G17 G90", "G0 X0 Y0"]
    tangent: list[bool] = []
    blocks = n_lines = 0
    feed = None
    for k in range(arcs):
        if blocks % FEED_EVERY == 0:
            feed = float(rng.uniform(*FEED_IN_PER_MIN))
        word = f" F{feed:.0f}" if blocks % FEED_EVERY == 0 else ""
        if k > 0:
            kink = k % KINK_EVERY == 0
            tangent.append(not kink)
            if kink:  # a corner, turned back towards +x
                heading -= math.copysign(math.radians(rng.uniform(*KINK_DEG)), heading or 1.0)
        radius = float(rng.uniform(*RADIUS_IN))
        sweep = math.radians(rng.uniform(*SWEEP_DEG))
        if abs(heading + turn * sweep) > math.radians(90.0):
            turn = -turn  # keep running along x
        cx, cy = x - turn * radius * math.sin(heading), y + turn * radius * math.cos(heading)
        heading += turn * sweep
        ex = cx + turn * radius * math.sin(heading)
        ey = cy - turn * radius * math.cos(heading)
        ex, ey = round(ex, DECIMALS), round(ey, DECIMALS)
        code = "G3" if turn > 0 else "G2"
        lines_out.append(f"{code} X{_fmt(ex)} Y{_fmt(ey)} I{_fmt(cx - x)} J{_fmt(cy - y)}{word}")
        x, y = ex, ey
        blocks += 1
        turn = -turn
        if (k + 1) % LINE_EVERY == 0 and k + 1 < arcs:
            length = float(rng.uniform(*LINE_IN))
            x = round(x + length * math.cos(heading), DECIMALS)
            y = round(y + length * math.sin(heading), DECIMALS)
            lines_out.append(f"G1 X{_fmt(x)} Y{_fmt(y)}")
            tangent.append(True)
            blocks += 1
            n_lines += 1
    lines_out.append("M2")
    path = Path(folder) / f"serpentine-{arcs}.nc"
    path.write_text("\n".join(lines_out) + "\n")
    return Serpentine(path=path, arcs=arcs, lines=n_lines, tangent=np.array(tangent, dtype=bool))


def _rss_bytes() -> float:
    """The process's peak resident set so far, bytes (``ru_maxrss`` is in KiB on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024.0


def measure(path: Path) -> dict[str, float]:
    """Plan one program on examples/machine-limits.toml, twice: timed alone, then under
    tracemalloc.

    Parameters
    ----------
    path : Path
        The G-code file.

    Returns
    -------
    dict
        ``plan_s``: the plan's wall time, s (the first run, without tracemalloc);
        ``rss_growth_bytes``: the process's peak RSS growth over that run, bytes;
        ``traced_peak_bytes``: tracemalloc's peak around the second run, bytes (Python
        and NumPy allocations); ``cycle_time_s``, ``samples``, ``segments``.
    """
    from bench_planner import machine_limits
    from hydroservo.motion.loaders import load_contour
    from hydroservo.motion.planner import plan

    limits = machine_limits()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        contour = load_contour(str(path))
        # warm up on a short program of the same kind: every import, every compiled kernel
        # loaded from numba's cache, before the clock starts (a fixed cost, not the plan's)
        with tempfile.TemporaryDirectory() as folder:
            plan(load_contour(str(write_serpentine(Path(folder), WARM_UP_ARCS).path)), limits)
        rss0 = _rss_bytes()  # everything imported and compiled (numba) before
        start = time.perf_counter()
        planned = plan(contour, limits)
        plan_s = time.perf_counter() - start
        rss_growth = _rss_bytes() - rss0
        out = {
            "plan_s": plan_s,
            "rss_growth_bytes": rss_growth,
            "cycle_time_s": planned.cycle_time,
            "samples": float(planned.t.size),
            "segments": float(len(contour.segments)),
        }
        del planned
        tracemalloc.start()
        plan(contour, limits)
        out["traced_peak_bytes"] = float(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    return out


def measure_apart(path: Path) -> dict[str, float]:
    """:func:`measure` in a fresh Python process (its peak RSS is this plan's alone)."""
    done = subprocess.run(
        [sys.executable, __file__, str(path)], capture_output=True, text=True, check=False
    )
    if done.returncode != 0:
        raise RuntimeError(f"{path.name}: the measuring process failed: {done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    print(json.dumps(measure(Path(sys.argv[1]))))
