"""Programs with rapids on a machine with motion limits (issue 20): the planned run scores
as the programmed one does, pinned to the pass the command is on and 0 on a rapid, and a
rapid's settle on the planned clock is where the command holds still."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import hydroservo as hs
from hydroservo.model.machine import load_machine
from hydroservo.motion.contour import Contour
from hydroservo.motion.gcode.interpreter import parse_gcode
from hydroservo.motion.segments import Line
from hydroservo.studies.anticipate.residuals import SampleResiduals

ROOT = Path(__file__).parents[2]
LIMITED = ROOT / "examples" / "machine-limits.toml"
CONTOURS = Path(__file__).parents[1] / "data" / "contours"
ONE_RAPID = CONTOURS / "one-rapid.nc"  # the issue's program
RAPID_PASSES = CONTOURS / "rapid-passes.nc"  # four passes, short rapids
TOLERANCE = load_machine(LIMITED).x.blend_tolerance_in  # 0.001 in
ON = 1e-9  # in: a command point this close to a segment is on it
NEAR = 1e-6  # in: moving this close to a rapid's end, the command is on either side
HELD = 1e-12  # in: this close to a rapid's end for two samples, the command holds there


def _distance_to_line(px, py, start, end):
    """Distance (in) of points to the line segment start-end."""
    (sx, sy), (ex, ey) = start, end
    dx, dy = ex - sx, ey - sy
    lam = np.clip(((px - sx) * dx + (py - sy) * dy) / (dx * dx + dy * dy), 0.0, 1.0)
    return np.hypot(px - sx - lam * dx, py - sy - lam * dy)


def _where_the_command_is(contour, xc, yc):
    """For command points in their order, from the geometry alone: the index of the rapid
    the command is on (held at its end: the settle), or the first segment of the pass it
    is on; -1 within ``NEAR`` of a rapid's ends while it moves there (reaching or leaving
    a pass: either, to the nearest step)."""
    segments = contour.segments
    rapids = [i for i, seg in enumerate(segments) if seg.rapid]
    ends = []  # per rapid, per point: distances to its start, its end and its line
    for i in rapids:
        (sx, sy), (ex, ey) = segments[i].start, segments[i].end
        line = _distance_to_line(xc, yc, (sx, sy), (ex, ey))
        to_end = np.hypot(xc - ex, yc - ey)
        # held at the end: there and still there at the next sample (the last sample
        # before it moves on is either side)
        held = (to_end <= HELD) & (np.append(to_end[1:], to_end[-1]) <= HELD)
        ends.append((np.hypot(xc - sx, yc - sy), np.where(held, -1.0, to_end), line))
    out = np.empty(xc.size, dtype=np.int64)
    pass_first, r, on_rapid = 0, 0, False
    for k in range(xc.size):
        out[k] = pass_first
        if r == len(rapids):
            continue
        d_start, d_end, d_line = (d[k] for d in ends[r])
        if d_start <= NEAR or 0.0 <= d_end <= NEAR:
            out[k] = -1
        elif d_line <= ON:
            on_rapid = True
            out[k] = rapids[r]
        elif on_rapid:  # it has left the rapid: into the next pass
            pass_first, r, on_rapid = rapids[r] + 1, r + 1, False
            out[k] = pass_first
    return out


def _the_same_errors_where_the_commands_agree(contour, design="B"):
    """The planned run's samples located on the planned clock, and the same samples on
    the contour's own clock at a time its command is on the same segment: e_p agrees,
    and is 0 wherever the command is on a rapid."""
    planned = hs.Simulation(LIMITED, contour)
    programmed = hs.Simulation("paper", contour)
    tr = planned.run(design).trace
    where = _where_the_command_is(contour, tr.xc, tr.yc)
    keep = where >= 0
    times = contour.times
    t_own = 0.5 * (times[where[keep]] + times[where[keep] + 1])  # inside that segment
    errors = []
    for sim, t in ((planned, tr.t[keep]), (programmed, t_own)):
        n = t.size
        err, xd, yd, vxd, vyd, sd = np.empty((6, n))
        seg = np.empty(n, dtype=np.int64)
        sim.locate(t, tr.x[keep], tr.y[keep], 0, 0.0, err, xd, yd, vxd, vyd, seg, sd)
        errors.append(err)
    rapid = np.array([contour.segments[i].rapid for i in where[keep]])
    assert rapid.any() and (~rapid).any()
    assert np.all(errors[0][rapid] == 0.0)
    np.testing.assert_array_equal(errors[0], errors[1])


def test_the_issue_program_scores_on_a_machine_with_limits_as_programmed(cli):
    # Before: the planned rapid was scored against the passes (max |e_p| 1450 mils,
    # I = 2.2e16): the segment times came from the command's nearest point, which never
    # lies on a rapid, so the rapid began when the command came nearer the next pass.
    planned = hs.Simulation(LIMITED, ONE_RAPID).run("B")
    programmed = hs.Simulation("paper", ONE_RAPID).run("B")
    assert planned.completed and not planned.oscillating
    assert programmed.completed and not programmed.oscillating
    assert programmed.max_abs_error < 1e-5  # 0.006 mil: B settles at the pass's start
    assert planned.max_abs_error <= TOLERANCE
    # both largest errors are the settle at the second pass's start, the same 0.006 mil
    assert planned.max_abs_error == pytest.approx(programmed.max_abs_error, rel=0.05)
    assert planned.index < 1.0
    run = cli("evaluate", "--design", "B", "--contour", ONE_RAPID, "--machine", LIMITED, "--json")
    assert run.returncode == 0, run.stderr
    data = json.loads(run.stdout)
    assert data["completed"] is True and data["oscillating"] is False
    assert data["max_abs_error_mils"] <= TOLERANCE * 1e3


def test_a_planned_rapid_is_zero_and_the_passes_agree_with_the_programmed_clock():
    _the_same_errors_where_the_commands_agree(hs.load_contour(ONE_RAPID))
    _the_same_errors_where_the_commands_agree(hs.load_contour(RAPID_PASSES), "A")


def test_the_plan_enters_a_rapid_when_it_leaves_the_pass_and_the_pass_after_the_settle():
    sim = hs.Simulation(LIMITED, ONE_RAPID)
    table, starts = sim.planned_table, sim.planned.segment_starts
    _, rapid, _ = sim.contour.segments
    assert rapid.rapid and rapid.dwell > 0

    def command_at(t):
        return np.interp(t, table.t, table.xc), np.interp(t, table.t, table.yc)

    spacing = table.t[1] - table.t[0]
    for t, point in ((starts[1], rapid.start), (starts[2], rapid.end)):
        # it comes to rest there (jerk-limited: j h^3 / 6 = 1e-7 in a step before)
        assert np.allclose(command_at(t - spacing), point, rtol=0, atol=NEAR)
        assert np.allclose(command_at(t), point, rtol=0, atol=ON)
        assert not np.allclose(command_at(t + 3 * spacing), point, rtol=0, atol=ON)  # it moves on
    # the rapid's settle belongs to the rapid, as on the contour's own clock: the
    # command holds at the next pass's start for the settle before it enters it
    assert np.allclose(command_at(starts[2] - 0.9 * rapid.dwell), rapid.end, rtol=0, atol=ON)
    assert np.array_equal(sim._seg_t0, starts[:3])
    # anticipation's residual rows take the same clock
    assert np.array_equal(SampleResiduals(sim, 1e-3, 1.0).seg_t0, sim._seg_t0)


@pytest.mark.parametrize("design", ["A", "B"])
def test_passes_joined_by_short_rapids_do_not_oscillate(design):
    # Before: the rapids' settles were looked at on the wrong clock, in the middle of the
    # next rapid's motion, and both designs were flagged "oscillating" (and scored
    # ~200 mils) on the limited machine.
    ev = hs.Simulation(LIMITED, RAPID_PASSES).run(design)
    assert ev.completed and not ev.oscillating, ev.reason
    assert ev.max_abs_error <= 2 * TOLERANCE  # A lags 1.05 mil at the time-optimal plan's corners
    chunked = hs.Simulation(LIMITED, RAPID_PASSES, chunk_steps=997).run(design)
    assert not chunked.oscillating
    assert chunked.index == pytest.approx(ev.index, rel=1e-9)
    assert chunked.max_abs_error == pytest.approx(ev.max_abs_error, rel=1e-9)


def test_a_transient_that_decays_through_a_short_settle_is_no_oscillation():
    # Design A brakes from a rapid; 0.05 s later its velocity error has not yet fallen
    # below the threshold, but it decays without reversing while the command holds
    # still. Before, the reversals of the braking (and one at the settle's end, from the
    # next pass's start) made it "a sustained oscillation", streamed or not.
    segments = [
        Line((0.0, 0.0), (0.3, 0.0), 0.4),
        Line((0.3, 0.0), (0.5, 0.1), 2.0, rapid=True, dwell=0.05, accel=5.0),
        Line((0.5, 0.1), (0.8, 0.1), 0.4),
        Line((0.8, 0.1), (1.0, 0.0), 2.0, rapid=True, dwell=0.05, accel=5.0),
        Line((1.0, 0.0), (1.3, 0.0), 0.4),
    ]
    contour = Contour(segments, name="short settles")
    for chunk_steps in (None, 500):
        ev = hs.Simulation(contour=contour, chunk_steps=chunk_steps).run("A")
        assert ev.completed and not ev.oscillating, ev.reason


def _program(passes, rapids):
    """G-code of passes (lists of (dx, dy) feed moves) joined by rapids (dx, dy)."""
    x = y = 0.0
    lines = ["G20 G17 G90", "G0 X0 Y0"]
    for k, moves in enumerate(passes):
        for dx, dy in moves:
            x, y = x + dx, y + dy
            lines.append(f"G1 X{x:.4f} Y{y:.4f} F24")
        if k < len(rapids):
            x, y = x + rapids[k][0], y + rapids[k][1]
            lines.append(f"G0 X{x:.4f} Y{y:.4f}")
    return "\n".join([*lines, "M30"]) + "\n"


def _move(length, degrees):
    a = math.radians(degrees)
    return length * math.cos(a), length * math.sin(a)


@st.composite
def passes_and_rapids(draw):
    """Two or three passes of one or two feed moves (0.1-0.4 in, corners blended),
    joined by rapids (0.05-0.8 in) at least 20 degrees off the moves either side."""
    n = draw(st.integers(2, 3))
    passes, rapids, heading = [], [], draw(st.floats(0, 360))
    for k in range(n):
        moves = []
        for m in range(draw(st.integers(1, 2))):
            if m > 0:  # a corner within the pass (a pass's first move: off the rapid)
                heading = (heading + draw(st.floats(-150, 150))) % 360
            moves.append(_move(draw(st.floats(0.1, 0.4)), heading))
        passes.append(moves)
        if k < n - 1:
            turn = draw(st.floats(20, 160)) * draw(st.sampled_from([-1, 1]))
            rapid = (heading + turn) % 360
            rapids.append(_move(draw(st.floats(0.05, 0.8)), rapid))
            heading = (rapid + draw(st.floats(20, 160)) * draw(st.sampled_from([-1, 1]))) % 360
    return _program(passes, rapids)


@pytest.mark.slow
@settings(
    max_examples=12, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(passes_and_rapids())
def test_planned_and_programmed_runs_agree_where_their_commands_agree(program):
    contour = parse_gcode(program, "passes")
    assert sum(seg.rapid for seg in contour.segments) >= 1
    _the_same_errors_where_the_commands_agree(contour)
