"""The planner against what its limits allow (issue 25), and against the velocity steps.

Run: python benchmarks/bench_planner.py [--json] [--servo]

The limits of examples/machine-limits.toml (2 in/s, 20 in/s^2, 500 in/s^3 per axis, a
0.001 in blending tolerance), in one run:

- single moves ``G1 ... F120`` rest to rest of 0.05, 0.2, 1 and 4 in along x and of (1, 1):
  the planner's time (``hydroservo plan``) against ruckig's jerk-limited time-optimal move
  along the same line (the per-axis limits projected on it, the path speed held to the
  feed), and the ratio;
- issue 25's programs (star F24, rounded rectangle, circle, lines and R 0.5 in arcs F120)
  and the shipped examples: the planner's time against TOPP-RA's on the planner's own
  blended path within its velocity and acceleration limits, the feed and the centripetal
  limit (no jerk limit: a lower bound), and the ratio; the star's exact stops by ruckig;
- the checks of each plan's written table: each limit's largest exceedance by divided
  differences at its own spacing (%, negative: not reached) and the largest distance from
  the program (in).

Prints Markdown tables (``--json``: the numbers as JSON). ``--servo`` prints instead the
servo table of docs/guides/part-programs.md: designs A and B on the example programs, on
the paper machine (velocity steps at the corners) and on examples/machine-limits.toml (the
planner): index I, largest |e_p| (mils) and cycle time t_f (s) of each.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

import hydroservo as hs
from hydroservo.errors import Notice
from hydroservo.model.machine import load_machine
from hydroservo.motion.contour import build_contour
from hydroservo.motion.loaders import load_contour
from hydroservo.motion.planner import MotionLimits, plan
from hydroservo.motion.segments import Line

sys.path.insert(0, str(Path(__file__).resolve().parent))
import planner_reference as ref

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
ISSUE_PROGRAMS = (
    EXAMPLES / "star.nc",
    EXAMPLES / "rounded-rectangle.nc",
    EXAMPLES / "circle.nc",
    Path(__file__).resolve().parent / "programs" / "lines-and-arcs.nc",
)
# the other shipped programs (paper-mm.nc is paper.nc in mm, paper-incremental.nc in G91)
MORE_EXAMPLES = ("paper.nc", "slot.nc", "part.ngc")
# single moves: a name, the end point from the origin (in), the feed (in/s: F120)
MOVES = (
    ("x 0.05 in", (0.05, 0.0)),
    ("x 0.2 in", (0.2, 0.0)),
    ("x 1 in", (1.0, 0.0)),
    ("x 4 in", (4.0, 0.0)),
    ("diagonal (1, 1) in", (1.0, 1.0)),
)
MOVE_FEED = 2.0
PROGRAMS = ("paper.nc", "star.nc", "circle.nc", "rounded-rectangle.nc", "slot.nc")
MACHINES = ("paper", EXAMPLES / "machine-limits.toml")


def rows() -> list[dict]:
    """One row per program and design: the runs on both machines."""
    out = []
    for name in PROGRAMS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Notice)
            sims = [hs.Simulation(machine, EXAMPLES / name) for machine in MACHINES]
        for design in ("A", "B"):
            steps, planned = (sim.run(design) for sim in sims)
            out.append({"program": name, "design": design, "steps": steps, "planned": planned})
    return out


def figures() -> dict[str, float]:
    """The README's table (docs/figures.toml, ``planner_table``): ``PROGRAM.DESIGN.WHAT``
    with PROGRAM the file's stem, WHAT ``index_steps``, ``index_planned``,
    ``max_steps_mils``, ``max_planned_mils``, ``t_f_steps``, ``t_f_planned``; the range of
    the planned cycle time's increase (%) and of B's planned largest |e_p| on the programs
    other than the star (mils)."""
    out: dict[str, float] = {}
    more_time, b_planned = [], []
    for row in rows():
        key = f"{Path(row['program']).stem}.{row['design']}"
        for kind in ("steps", "planned"):
            ev = row[kind]
            out[f"{key}.index_{kind}"] = ev.index
            out[f"{key}.max_{kind}_mils"] = ev.max_abs_error * 1e3
            out[f"{key}.t_f_{kind}"] = ev.t_f
        more_time.append(100 * (row["planned"].t_f / row["steps"].t_f - 1))
        if row["design"] == "B" and row["program"] != "star.nc":  # the smooth programs
            b_planned.append(row["planned"].max_abs_error * 1e3)
    out["more_time_min_pct"], out["more_time_max_pct"] = min(more_time), max(more_time)
    out["B.planned_max_min_mils"], out["B.planned_max_max_mils"] = min(b_planned), max(b_planned)
    return out


def machine_limits() -> MotionLimits:
    """The limits of examples/machine-limits.toml."""
    limits = MotionLimits.from_machine(load_machine(str(EXAMPLES / "machine-limits.toml")))
    assert limits is not None
    return limits


def _planned(contour, limits):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Notice)
        return plan(contour, limits)


def move_rows(limits: MotionLimits) -> list[dict]:
    """The single moves: the planner's time, ruckig's, their ratio and the checks."""
    out = []
    for name, end in MOVES:
        contour = build_contour(name, [Line((0.0, 0.0), end, MOVE_FEED)], name=name)
        planned = _planned(contour, limits)
        length = contour.segments[0].length
        t_ref = ref.ruckig_time(length, *ref.line_limits(end, limits, MOVE_FEED))
        out.append(
            {
                "move": name,
                "length_in": length,
                "planner_s": planned.cycle_time,
                "ruckig_s": t_ref,
                "ratio": planned.cycle_time / t_ref,
                "toppra_s": ref.toppra_time(planned),
                **ref.checks(planned),
            }
        )
    return out


def exact_stops_time(contour, limits: MotionLimits) -> float:
    """ruckig's time of a program with an exact stop at every join, s: each segment's
    straight move (its chord) rest to rest, summed."""
    total = 0.0
    for seg in contour.segments:
        chord = (seg.end[0] - seg.start[0], seg.end[1] - seg.start[1])
        total += ref.ruckig_time(seg.length, *ref.line_limits(chord, limits, seg.speed))
    return total


def program_rows(limits: MotionLimits) -> list[dict]:
    """The programs: the planner's time, TOPP-RA's on its path, their ratio, the checks."""
    out = []
    for path in (*ISSUE_PROGRAMS, *(EXAMPLES / name for name in MORE_EXAMPLES)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Notice)
            contour = load_contour(str(path))
        planned = _planned(contour, limits)
        t_ref = ref.toppra_time(planned)
        row = {
            "program": path.name,
            "planner_s": planned.cycle_time,
            "toppra_s": t_ref,
            "ratio": planned.cycle_time / t_ref,
            "toppra_no_centripetal_s": ref.toppra_time(planned, centripetal=False),
            "arc_speed_in_per_s": ref.speed_on_arcs(planned),
        }
        if all(not seg.rapid and seg.speed > 0 for seg in contour.segments) and all(
            type(seg) is Line for seg in contour.segments
        ):
            row["ruckig_exact_stops_s"] = exact_stops_time(contour, limits)
        out.append({**row, **ref.checks(planned)})
    return out


def _check_cells(row: dict) -> str:
    return (
        f"{row['velocity_pct']:+.2f} | {row['acceleration_pct']:+.2f} | {row['jerk_pct']:+.2f} "
        f"| {row['feed_pct']:+.2f} | {row['distance_in'] * 1e3:.4f}"
    )


def print_tables(moves: list[dict], programs: list[dict], limits: MotionLimits) -> None:
    """The two tables in Markdown."""
    print(
        f"limits: v {limits.velocity[0]:g} in/s, a {limits.acceleration[0]:g} in/s^2, "
        f"j {limits.jerk[0]:g} in/s^3 per axis, tolerance {limits.tolerance:g} in\n"
    )
    checks = (
        "v over limit (%) | a over limit (%) | j over limit (%) | feed over (%) "
        "| distance (0.001 in)"
    )
    print(f"| move F120 | planner (s) | ruckig (s) | ratio | TOPP-RA (s) | {checks} |")
    print("|---" * 11 + "|")
    for r in moves:
        print(
            f"| {r['move']} | {r['planner_s']:.3f} | {r['ruckig_s']:.4f} | {r['ratio']:.3f} "
            f"| {r['toppra_s']:.4f} | {_check_cells(r)} |"
        )
    print(
        f"\n| program | planner (s) | TOPP-RA (s) | ratio | TOPP-RA no centripetal (s) "
        f"| ruckig exact stops (s) | speed on arcs (in/s) | {checks} |"
    )
    print("|---" * 12 + "|")
    for r in programs:
        stops = r.get("ruckig_exact_stops_s")
        print(
            f"| {r['program']} | {r['planner_s']:.3f} | {r['toppra_s']:.3f} | {r['ratio']:.3f} "
            f"| {r['toppra_no_centripetal_s']:.3f} | {'' if stops is None else f'{stops:.3f}'} "
            f"| {r['arc_speed_in_per_s']:.3f} | {_check_cells(r)} |"
        )


def _key(name: str) -> str:
    """A table's row as a figure name: ``x 0.05 in`` -> ``x0.05in``, ``star.nc`` -> ``star``."""
    return (
        Path(name).stem if name.endswith((".nc", ".ngc")) else name.split(" (")[0].replace(" ", "")
    )


def limit_figures() -> dict[str, float]:
    """The guide's tables against ruckig and TOPP-RA (docs/figures.toml,
    ``planner_limits``): ``MOVE.WHAT`` with MOVE ``x0.05in`` ... ``diagonal``, WHAT
    ``planner_s``, ``ruckig_s``, ``ratio``, ``toppra_s``, ``a_pct`` (the largest axis
    acceleration, % of the limit), ``j_pct``; ``PROGRAM.WHAT`` with PROGRAM the file's stem,
    WHAT ``planner_s``, ``toppra_s``, ``ratio``, ``a_pct``, ``distance_mils`` (the largest
    distance from the program, 0.001 in), ``arc_speed`` (in/s); ``star.ruckig_stops_s``."""
    limits = machine_limits()
    out: dict[str, float] = {}
    rows_ = [(r["move"], r) for r in move_rows(limits)]
    rows_ += [(r["program"], r) for r in program_rows(limits)]
    for name, r in rows_:
        key = _key(name)
        for what in ("planner_s", "ratio", "toppra_s", "ruckig_s", "arc_speed_in_per_s"):
            if what in r and r[what] == r[what]:  # NaN: a program without arcs
                out[f"{key}.{what.replace('_in_per_s', '')}"] = r[what]
        out[f"{key}.a_pct"] = 100.0 + r["acceleration_pct"]
        out[f"{key}.j_pct"] = 100.0 + r["jerk_pct"]
        out[f"{key}.distance_mils"] = 1e3 * r["distance_in"]
        if "ruckig_exact_stops_s" in r:
            out[f"{key}.ruckig_stops_s"] = r["ruckig_exact_stops_s"]
    return out


def print_servo_table() -> None:
    """The servo table of docs/guides/part-programs.md (``--servo``)."""
    print(
        "| program | design | I steps | I planned | max abs e_p steps (mils) "
        "| planned (mils) | t_f steps (s) | t_f planned (s) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for row in rows():
        steps, planned = row["steps"], row["planned"]
        print(
            f"| {row['program']} | {row['design']} | {steps.index:.4f} | {planned.index:.4f} "
            f"| {steps.max_abs_error * 1e3:.3f} | {planned.max_abs_error * 1e3:.3f} "
            f"| {steps.t_f:.3f} | {planned.t_f:.3f} |"
        )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the numbers as JSON")
    parser.add_argument("--servo", action="store_true", help="the servo table instead")
    args = parser.parse_args(argv)
    if args.servo:
        print_servo_table()
        return
    limits = machine_limits()
    moves, programs = move_rows(limits), program_rows(limits)
    if args.json:
        print(json.dumps({"limits": limits.to_dict(), "moves": moves, "programs": programs}))
    else:
        print_tables(moves, programs, limits)


if __name__ == "__main__":
    main()
