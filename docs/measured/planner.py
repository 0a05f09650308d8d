"""Figures of the trajectory planner (README "Command the motion like a CNC")."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

import hydroservo as hs
from hydroservo.errors import Notice
from hydroservo.motion.planner import MotionLimits
from hydroservo.motion.planner import plan as plan_motion

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"


def star_plan() -> dict[str, float]:
    """``hydroservo plan examples/star.nc --accel 20 --jerk 500 --tolerance 0.001``: its
    cycle time (s), largest per-axis v, a, j, deviation (in) and the share of the time each
    limit binds (%)."""
    limits = MotionLimits.from_machine(
        hs.load_machine("paper"), acceleration=20.0, jerk=500.0, tolerance=0.001
    )
    data = plan_motion(hs.load_contour(EXAMPLES / "star.nc"), limits).to_dict()
    out = {"cycle_s": data["cycle_time_s"], "deviation_in": data["max_deviation_in"]}
    for key, name in (
        ("max_velocity_in_per_s", "v"),
        ("max_acceleration_in_per_s2", "a"),
        ("max_jerk_in_per_s3", "j"),
    ):
        out[f"{name}_x"], out[f"{name}_y"] = data[key]
    for name, share in data["binding_shares"].items():
        out[f"share.{name.split(' ')[0]}"] = 100.0 * share
    return out


def _corner_speeds(planned) -> tuple[int, float]:
    """How many corners the plan stops at, and the median slowest speed (in/s) at the
    others (within 0.05 s of each corner, away from the start and the end)."""
    speed = np.hypot(np.diff(planned.xc), np.diff(planned.yc)) / planned.spacing
    middle = 0.5 * (planned.t[1:] + planned.t[:-1])
    slowest = [
        speed[np.abs(middle - tc) < 0.05].min()
        for tc in planned.corner_times
        if 0.1 < tc < planned.cycle_time - 0.1
    ]
    stopped = [v for v in slowest if v < 1e-3]
    blended = [v for v in slowest if v >= 1e-3]
    return len(stopped), float(np.median(blended)) if blended else float("nan")


def cycle_times() -> dict[str, float]:
    """Planned (v 2 in/s, a 20 in/s^2, j 500 in/s^3, tolerance 0.001 in) and programmed
    cycle times (s) of the paper's contour, the star and the circle; per program the
    corners it stops at and the median slowest speed at the blended ones (in/s)."""
    limits = MotionLimits.from_machine(
        hs.load_machine("paper"), velocity=2.0, acceleration=20.0, jerk=500.0, tolerance=0.001
    )
    out = {}
    for name in ("paper", "star", "circle"):
        contour = hs.load_contour(EXAMPLES / f"{name}.nc")
        planned = plan_motion(contour, limits)
        out[f"{name}.planned_s"] = planned.cycle_time
        out[f"{name}.programmed_s"] = contour.duration
        out[f"{name}.stopped"], out[f"{name}.corner_speed"] = _corner_speeds(planned)
    return out


def command_route() -> dict[str, float]:
    """Design B on the star: the index of a planned table given by ``--command`` (scored
    on the contour's own clock) and of the machine-file route, both on the limits of
    examples/machine-limits.toml."""
    star = hs.load_contour(EXAMPLES / "star.nc")
    machine = EXAMPLES / "machine-limits.toml"
    limits = MotionLimits.from_machine(hs.load_machine(machine))
    table = plan_motion(hs.motion.planner.with_lead_out(star), limits).to_command_table()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Notice)
        by_table = hs.evaluate("B", contour=star, command=table).index
        by_machine = hs.evaluate("B", contour=star, machine=machine).index
    return {"command": by_table, "machine": by_machine}


def learning_on_limits() -> dict[str, float]:
    """Learning (2 iterations) for design B on the paper's contour on
    examples/machine-limits.toml: index and largest |e_p| (mils) without and with."""
    machine = EXAMPLES / "machine-limits.toml"
    r = hs.anticipate("B", "learning", machine=machine, iterations=2, robust=False)
    return {
        "index_without": r.without["index"],
        "index_with": r.with_["index"],
        "max_without_mils": r.without["max_abs_error_mils"],
        "max_with_mils": r.with_["max_abs_error_mils"],
    }
