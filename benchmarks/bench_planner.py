"""The planner against what its limits allow (issue 25), and against the velocity steps.

Run: python benchmarks/bench_planner.py [--json] [--acceptance] [--long-sizes N ...] [--servo]

The issue's limits (2 in/s, 20 in/s^2, 500 in/s^3 per axis, a
0.001 in blending tolerance), in one run:

- single moves ``G1 ... F120`` rest to rest of 0.05, 0.2, 1 and 4 in along x and of (1, 1):
  the planner's time (``hydroservo plan``) against ruckig's jerk-limited time-optimal move
  along the same line (the per-axis limits projected on it, the path speed held to the
  feed), and the ratio;
- issue 25's programs (star F24, rounded rectangle, circle, lines and R 0.5 in arcs F120)
  and every shipped example program that plans on the limits: the planner's time against
  TOPP-RA's on the planner's own path within the planner's own velocity and acceleration
  limits and the feed (no jerk limit: a lower bound), and the ratio; the same of a
  jerk-unlimited plan (``plan(..., jerk_limited=False)``) on its own path; the star's exact
  stops by ruckig;
- the checks of each plan's written table: each limit's largest exceedance by divided
  differences at its own spacing (%, negative: not reached; a jerk-unlimited plan: v, a
  and the feed) and the largest distance from the program's lines and arcs (in, exact);
- long serpentine programs of small arcs and lines (benchmarks/long_programs.py; 5,000,
  10,000 and 20,000 arcs, each written as G-code and planned in a fresh process): the
  plan's seconds per 1,000 arcs and its peak memory (tracemalloc, peak RSS growth);
- the acceptance report: one line per item of the issue's acceptance list, the measured
  value, the bound and PASS/FAIL, then ``ACCEPTANCE: all PASS`` or the failures (with
  ``--acceptance`` the exit status is 1 if an item fails; an item not measured, such as
  the long programs with ``--long-sizes`` and no sizes, is said and fails nothing).

Prints Markdown tables and the report (``--acceptance``: the report only; ``--json``: the
numbers as JSON). ``--servo`` prints instead the servo table of docs/guides/part-programs.md:
designs A and B on the example programs, on the paper machine (velocity steps at the
corners) and on examples/machine-limits.toml (the planner): index I, largest |e_p| (mils)
and cycle time t_f (s) of each.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import warnings
from pathlib import Path

import hydroservo as hs
from hydroservo.errors import InputError, Notice
from hydroservo.model.machine import load_machine
from hydroservo.motion.contour import build_contour
from hydroservo.motion.loaders import load_contour
from hydroservo.motion.planner import MotionLimits, plan
from hydroservo.motion.segments import Line

sys.path.insert(0, str(Path(__file__).resolve().parent))
import long_programs
import planner_reference as ref

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
ISSUE_PROGRAMS = (
    EXAMPLES / "star.nc",
    EXAMPLES / "rounded-rectangle.nc",
    EXAMPLES / "circle.nc",
    Path(__file__).resolve().parent / "programs" / "lines-and-arcs.nc",
)
# the other shipped programs (paper-mm.nc is paper.nc in mm, paper-incremental.nc in G91);
# every other examples/*.nc, *.ngc is planned too (:func:`example_programs`)
MORE_EXAMPLES = ("paper.nc", "slot.nc", "part.ngc")
# issue 25's acceptance bounds: planner / ruckig on single moves, planner / TOPP-RA on
# the programs with and without the jerk limit, the largest exceedance of a limit (%), the
# peak memory of the long program's plan (bytes) and the spread of its time per arc
MOVE_BOUND = 1.02
PROGRAM_BOUND = 1.15
UNLIMITED_BOUND = 1.03
EXCEED_BOUND_PCT = 0.5
MEMORY_BOUND_BYTES = 1e9
LINEAR_BOUND = 1.3
# the long programs' sizes (arcs)
LONG_SIZES = (5_000, 10_000, 20_000)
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
    """The issue's limits: 2 in/s, 20 in/s^2, 500 in/s^3 per axis, a 0.001 in tolerance
    (examples/machine-limits.toml's but for its acceleration, 15 in/s^2: what the paper's
    servo follows)."""
    limits = MotionLimits.from_machine(
        load_machine(str(EXAMPLES / "machine-limits.toml")), acceleration=20.0
    )
    assert limits is not None
    return limits


def _planned(contour, limits, jerk_limited: bool = True):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Notice)
        return plan(contour, limits, jerk_limited=jerk_limited)


def move_row(name: str, end: tuple[float, float], limits: MotionLimits) -> dict:
    """One single move ``G1 ... F120`` from the origin to ``end`` (in), rest to rest: the
    planner's time, ruckig's, their ratio, TOPP-RA's and the checks."""
    contour = build_contour(name, [Line((0.0, 0.0), end, MOVE_FEED)], name=name)
    planned = _planned(contour, limits)
    length = contour.segments[0].length
    t_ref = ref.ruckig_time(length, *ref.line_limits(end, limits, MOVE_FEED))
    return {
        "move": name,
        "length_in": length,
        "planner_s": planned.cycle_time,
        "ruckig_s": t_ref,
        "ratio": planned.cycle_time / t_ref,
        "toppra_s": ref.toppra_time(planned),
        **ref.checks(planned),
    }


def move_rows(limits: MotionLimits) -> list[dict]:
    """The single moves: the planner's time, ruckig's, their ratio and the checks."""
    return [move_row(name, end, limits) for name, end in MOVES]


def exact_stops_time(contour, limits: MotionLimits) -> float:
    """ruckig's time of a program with an exact stop at every join, s: each segment's
    straight move (its chord) rest to rest, summed."""
    total = 0.0
    for seg in contour.segments:
        chord = (seg.end[0] - seg.start[0], seg.end[1] - seg.start[1])
        total += ref.ruckig_time(seg.length, *ref.line_limits(chord, limits, seg.speed))
    return total


def example_programs() -> tuple[list[Path], dict[str, str]]:
    """The issue's programs, MORE_EXAMPLES and every other examples/*.nc, *.ngc that loads
    and plans on the limits; and those left out, each with the reason (its one-line
    error)."""
    named = [*ISSUE_PROGRAMS, *(EXAMPLES / name for name in MORE_EXAMPLES)]
    others = sorted(p for p in EXAMPLES.iterdir() if p.suffix in (".nc", ".ngc"))
    limits = machine_limits()
    kept, left_out = list(named), {}
    for path in others:
        if path in named:
            continue
        try:
            _planned(_loaded(path), limits)
        except InputError as err:
            left_out[path.name] = str(err)
            continue
        kept.append(path)
    return kept, left_out


def _loaded(path: Path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Notice)
        return load_contour(str(path))


def program_rows(limits: MotionLimits, paths: list[Path] | None = None) -> list[dict]:
    """The programs: the planner's time, TOPP-RA's on its path, their ratio, the checks;
    the same of a jerk-unlimited plan (``unlimited_*``: its ratio to TOPP-RA on its own
    path, and its checks)."""
    out = []
    for path in paths if paths is not None else example_programs()[0]:
        contour = _loaded(path)
        planned = _planned(contour, limits)
        t_ref = ref.toppra_time(planned)
        free = _planned(contour, limits, jerk_limited=False)
        t_free = ref.toppra_time(free)
        row = {
            "program": path.name,
            "planner_s": planned.cycle_time,
            "toppra_s": t_ref,
            "ratio": planned.cycle_time / t_ref,
            "unlimited_planner_s": free.cycle_time,
            "unlimited_toppra_s": t_free,
            "unlimited_ratio": free.cycle_time / t_free,
            "arc_speed_in_per_s": ref.speed_on_arcs(planned),
        }
        if all(not seg.rapid and seg.speed > 0 for seg in contour.segments) and all(
            type(seg) is Line for seg in contour.segments
        ):
            row["ruckig_exact_stops_s"] = exact_stops_time(contour, limits)
        row.update(ref.checks(planned))
        row.update({f"unlimited_{k}": v for k, v in ref.checks(free).items()})
        out.append(row)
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
        "\n| program | planner (s) | TOPP-RA (s) | ratio | jerk-unlimited planner (s) "
        "| its TOPP-RA (s) | its ratio | ruckig exact stops (s) | speed on arcs (in/s) "
        f"| {checks} |"
    )
    print("|---" * 14 + "|")
    for r in programs:
        stops = r.get("ruckig_exact_stops_s")
        print(
            f"| {r['program']} | {r['planner_s']:.3f} | {r['toppra_s']:.3f} | {r['ratio']:.3f} "
            f"| {r['unlimited_planner_s']:.3f} | {r['unlimited_toppra_s']:.3f} "
            f"| {r['unlimited_ratio']:.3f} | {'' if stops is None else f'{stops:.3f}'} "
            f"| {r['arc_speed_in_per_s']:.3f} | {_check_cells(r)} |"
        )
    print(
        "\njerk-unlimited plans: | program | v over limit (%) | a over limit (%) "
        "| feed over (%) | distance (0.001 in) |"
    )
    print("|---" * 5 + "|")
    for r in programs:
        print(
            f"| {r['program']} | {r['unlimited_velocity_pct']:+.2f} "
            f"| {r['unlimited_acceleration_pct']:+.2f} | {r['unlimited_feed_pct']:+.2f} "
            f"| {r['unlimited_distance_in'] * 1e3:.4f} |"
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
    distance from the program, 0.001 in), ``arc_speed`` (in/s), ``unlimited_planner_s``,
    ``unlimited_toppra_s``, ``unlimited_ratio`` (the jerk-unlimited plan);
    ``star.ruckig_stops_s``."""
    limits = machine_limits()
    out: dict[str, float] = {}
    rows_ = [(r["move"], r) for r in move_rows(limits)]
    rows_ += [(r["program"], r) for r in program_rows(limits)]
    for name, r in rows_:
        key = _key(name)
        for what in (
            "planner_s",
            "ratio",
            "toppra_s",
            "ruckig_s",
            "arc_speed_in_per_s",
            "unlimited_planner_s",
            "unlimited_toppra_s",
            "unlimited_ratio",
        ):
            if what in r and r[what] == r[what]:  # NaN: a program without arcs
                out[f"{key}.{what.replace('_in_per_s', '')}"] = r[what]
        out[f"{key}.a_pct"] = 100.0 + r["acceleration_pct"]
        out[f"{key}.j_pct"] = 100.0 + r["jerk_pct"]
        out[f"{key}.distance_mils"] = 1e3 * r["distance_in"]
        if "ruckig_exact_stops_s" in r:
            out[f"{key}.ruckig_stops_s"] = r["ruckig_exact_stops_s"]
    return out


def long_figures() -> dict[str, float]:
    """The guide's long-program figures (docs/figures.toml, ``planner_long``): per size N
    of LONG_SIZES, ``N.s_per_1000`` (s per 1,000 arcs: a timing), ``N.rss_mb`` (the plan's
    peak RSS growth, MB), ``N.samples_m`` (the table's rows, millions) and ``N.cycle_s``."""
    out: dict[str, float] = {}
    for row in long_rows():
        key = str(row["arcs"])
        out[f"{key}.s_per_1000"] = row["s_per_1000_arcs"]
        out[f"{key}.rss_mb"] = row["rss_growth_bytes"] / 1e6
        out[f"{key}.samples_m"] = row["samples"] / 1e6
        out[f"{key}.cycle_s"] = row["cycle_time_s"]
    return out


def long_rows(sizes=LONG_SIZES) -> list[dict]:
    """The long serpentine programs (benchmarks/long_programs.py), each written as G-code
    into a temporary folder and planned in a fresh process: the plan's wall time (s), per
    1,000 arcs, its peak memory (tracemalloc, and the process's peak RSS growth; bytes)."""
    out = []
    with tempfile.TemporaryDirectory() as folder:
        for arcs in sizes:
            program = long_programs.write_serpentine(Path(folder), arcs)
            got = long_programs.measure_apart(program.path)
            out.append(
                {
                    "arcs": arcs,
                    "lines": program.lines,
                    "s_per_1000_arcs": 1e3 * got["plan_s"] / arcs,
                    **got,
                }
            )
    return out


def _item(name: str, measured: float, bound: float, where: str = "") -> dict:
    """One acceptance item: passed when measured <= bound (None: nothing measured)."""
    passed = None if math.isnan(measured) else bool(measured <= bound)
    return {"item": name, "measured": measured, "bound": bound, "where": where, "pass": passed}


def _worst(rows: list[dict], key: str, name_key: str) -> tuple[float, str]:
    """The largest value of ``key`` over the rows and the row's name (NaN: no rows)."""
    if not rows:
        return math.nan, ""
    top = max(rows, key=lambda r: r[key])
    return float(top[key]), str(top[name_key])


def _worst_exceedance(named: list[tuple[str, dict]], keys: tuple[str, ...]) -> tuple[float, str]:
    """The largest of ``keys`` (% over a limit) over (name, row) pairs, and where."""
    best, where = math.nan, ""
    for name, row in named:
        for key in keys:
            if not (row[key] <= best):  # NaN at the start
                best, where = float(row[key]), f"{name}: {key}"
    return best, where


def acceptance(moves: list[dict], programs: list[dict], long: list[dict]) -> list[dict]:
    """Issue 25's acceptance list, one item each: the measured value, the bound, where
    the worst is, and whether it passes (None: not measured in this run).

    Parameters
    ----------
    moves, programs, long : list of dict
        :func:`move_rows`, :func:`program_rows` and :func:`long_rows` of one run.

    Returns
    -------
    list of dict
        ``item``, ``measured``, ``bound``, ``where``, ``pass``.
    """
    limited = ("velocity_pct", "acceleration_pct", "jerk_pct", "feed_pct")
    free = ("unlimited_velocity_pct", "unlimited_acceleration_pct", "unlimited_feed_pct")
    jerk_rows = [(r["move"], r) for r in moves] + [(r["program"], r) for r in programs]
    items = [
        _item("single moves: planner / ruckig", *_worst(moves, "ratio", "move")[:1], MOVE_BOUND),
        _item(
            "programs, jerk limited: planner / TOPP-RA",
            *_worst(programs, "ratio", "program")[:1],
            PROGRAM_BOUND,
        ),
        _item(
            "programs, jerk unlimited: planner / TOPP-RA",
            *_worst(programs, "unlimited_ratio", "program")[:1],
            UNLIMITED_BOUND,
        ),
        _item(
            "jerk-limited plans: v, a, j, feed over the limit (%)",
            *_worst_exceedance(jerk_rows, limited)[:1],
            EXCEED_BOUND_PCT,
        ),
        _item(
            "jerk-unlimited plans: v, a, feed over the limit (%)",
            *_worst_exceedance([(r["program"], r) for r in programs], free)[:1],
            EXCEED_BOUND_PCT,
        ),
    ]
    items[0]["where"] = _worst(moves, "ratio", "move")[1]
    items[1]["where"] = _worst(programs, "ratio", "program")[1]
    items[2]["where"] = _worst(programs, "unlimited_ratio", "program")[1]
    items[3]["where"] = _worst_exceedance(jerk_rows, limited)[1]
    items[4]["where"] = _worst_exceedance([(r["program"], r) for r in programs], free)[1]
    distances = [(name, r["distance_in"] / r["tolerance_in"]) for name, r in jerk_rows]
    distances += [
        (f"{r['program']} (jerk unlimited)", r["unlimited_distance_in"] / r["tolerance_in"])
        for r in programs
    ]
    far = max(distances, key=lambda d: d[1]) if distances else ("", math.nan)
    items.append(_item("distance from the program / tolerance", far[1], 1.0, far[0]))
    largest = max(long, key=lambda r: r["arcs"]) if long else None
    memory = max(largest["traced_peak_bytes"], largest["rss_growth_bytes"]) if largest else math.nan
    items.append(
        _item(
            "long program: peak memory of its plan (bytes; tracemalloc, RSS growth)",
            memory,
            MEMORY_BOUND_BYTES,
            f"{largest['arcs']} arcs" if largest else "",
        )
    )
    per_arc = [r["s_per_1000_arcs"] for r in long]
    spread = max(per_arc) / min(per_arc) if len(per_arc) > 1 else math.nan
    sizes = "/".join(str(r["arcs"]) for r in long)
    items.append(
        _item("long programs: time per arc, largest / smallest", spread, LINEAR_BOUND, sizes)
    )
    return items


def _shown(value: float) -> str:
    return f"{value:.4f}" if abs(value) < 1e4 else f"{value:.4g}"


def print_acceptance(items: list[dict]) -> None:
    """The acceptance report: one line per item, then the verdict."""
    print("\nacceptance (issue 25), measured in this run:")
    for it in items:
        verdict = {True: "PASS", False: "FAIL", None: "NOT MEASURED"}[it["pass"]]
        where = f" ({it['where']})" if it["where"] else ""
        print(
            f"- {it['item']}: {_shown(it['measured'])} <= {_shown(it['bound'])}{where}: {verdict}"
        )
    failed = [it["item"] for it in items if it["pass"] is False]
    unmeasured = [it["item"] for it in items if it["pass"] is None]
    if failed:
        print("ACCEPTANCE: FAIL: " + "; ".join(failed))
    elif unmeasured:
        print("ACCEPTANCE: all measured PASS; not measured: " + "; ".join(unmeasured))
    else:
        print("ACCEPTANCE: all PASS")


def print_long(long: list[dict]) -> None:
    """The long programs' table."""
    print(
        "\n| arcs (lines) | plan (s) | s per 1,000 arcs | tracemalloc peak (MB) "
        "| RSS growth (MB) | cycle time (s) | samples | bytes per sample |"
    )
    print("|---" * 8 + "|")
    for r in long:
        print(
            f"| {r['arcs']} ({r['lines']}) | {r['plan_s']:.2f} | {r['s_per_1000_arcs']:.3f} "
            f"| {r['traced_peak_bytes'] / 1e6:.1f} | {r['rss_growth_bytes'] / 1e6:.1f} "
            f"| {r['cycle_time_s']:.1f} | {r['samples']:.0f} "
            f"| {r['traced_peak_bytes'] / r['samples']:.0f} |"
        )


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
    parser.add_argument(
        "--acceptance", action="store_true", help="the acceptance report only (no tables)"
    )
    parser.add_argument(
        "--long-sizes",
        type=int,
        nargs="*",
        default=list(LONG_SIZES),
        help="the long programs' sizes, arcs (default: %(default)s; none: not measured)",
    )
    args = parser.parse_args(argv)
    if args.servo:
        print_servo_table()
        return
    limits = machine_limits()
    paths, left_out = example_programs()
    moves, programs = move_rows(limits), program_rows(limits, paths)
    long = long_rows(args.long_sizes)
    items = acceptance(moves, programs, long)
    if args.json:
        print(
            json.dumps(
                {
                    "limits": limits.to_dict(),
                    "moves": moves,
                    "programs": programs,
                    "left_out": left_out,
                    "long": long,
                    "acceptance": items,
                }
            )
        )
        return
    if not args.acceptance:
        print_tables(moves, programs, limits)
        print_long(long)
    planned = ", ".join(path.name for path in paths)
    print(f"\nprograms: {planned}; left out: {'none' if not left_out else ''}")
    for name, why in left_out.items():
        print(f"- {name}: {why}")
    print_acceptance(items)
    if args.acceptance and any(item["pass"] is False for item in items):
        raise SystemExit(1)  # --acceptance: its exit status says whether any item fails


if __name__ == "__main__":
    main()
