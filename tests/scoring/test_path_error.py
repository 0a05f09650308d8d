"""Property tests of the path-error geometry (the paper's PEROR)."""

import math
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import hydroservo as hs
from hydroservo.motion.segments import Arc, Line
from hydroservo.scoring.path_error import nearest_point

PAPER = hs.load_contour("paper")
GEO = PAPER.geometry
LINES = [i for i, s in enumerate(PAPER.segments) if isinstance(s, Line)]
ARCS = [i for i, s in enumerate(PAPER.segments) if isinstance(s, Arc)]
offsets = st.floats(min_value=-0.003, max_value=0.003).filter(lambda d: abs(d) > 1e-7)


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(LINES), st.floats(0.2, 0.8), offsets)
def test_offset_along_left_normal_of_a_line(i, frac, d):
    seg = PAPER.segments[i]
    ux, uy = seg.tangent(False)
    bx, by = seg.start[0] + frac * seg.length * ux, seg.start[1] + frac * seg.length * uy
    err, qx, qy, dx, dy, _, _ = nearest_point(bx - d * uy, by + d * ux, GEO)
    assert math.isclose(err, d, abs_tol=1e-12)
    assert math.isclose(qx, bx, abs_tol=1e-12) and math.isclose(qy, by, abs_tol=1e-12)
    assert math.isclose(dx, ux, abs_tol=1e-12) and math.isclose(dy, uy, abs_tol=1e-12)


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(ARCS), st.floats(0.05, 0.95), offsets)
def test_offset_along_left_normal_of_the_arc(i, frac, d):
    seg = PAPER.segments[i]
    bx, by = (float(v) for v in seg.point_at(np.array(frac * seg.length)))
    cx, cy = seg.center
    r = math.hypot(bx - cx, by - cy)
    nx, ny = (bx - cx) / r, (by - cy) / r
    left = -seg.orient  # a clockwise arc has its left on the outside
    err, *_ = nearest_point(bx + left * d * nx, by + left * d * ny, GEO)
    assert math.isclose(err, d, abs_tol=1e-12)


def test_extended_ends():
    first, last = PAPER.segments[0], PAPER.segments[-1]
    ux, uy = first.tangent(False)
    err, *_ = nearest_point(
        first.start[0] - 0.05 * ux - 0.001 * uy, first.start[1] - 0.05 * uy + 0.001 * ux, GEO
    )
    assert math.isclose(err, 0.001, abs_tol=1e-12)
    err, *_ = nearest_point(last.end[0] + 0.05, last.end[1] - 0.002, GEO)
    assert math.isclose(err, -0.002, abs_tol=1e-12)


@settings(max_examples=300, deadline=None)
@given(
    st.sampled_from(range(1, len(PAPER.segments))), st.floats(0.02, 0.98), st.floats(1e-6, 0.003)
)
def test_vertex_wedge_is_outside_the_turn(k, frac, d):
    t_in = PAPER.segments[k - 1].tangent(True)
    t_out = PAPER.segments[k].tangent(False)
    turn = t_in[0] * t_out[1] - t_in[1] * t_out[0]
    if abs(turn) < 1e-6:
        return  # tangent join (point 3): no wedge
    # The wedge outside the corner: directions w with w.t_in >= 0 and w.t_out <= 0, from
    # the outward normal of the incoming segment, turning with the corner.
    theta = math.atan2(turn, t_in[0] * t_out[0] + t_in[1] * t_out[1])
    right = -1.0 if turn > 0 else 1.0
    angle = math.atan2(t_in[1], t_in[0]) + right * math.pi / 2 + frac * theta
    w = (math.cos(angle), math.sin(angle))
    assert w[0] * t_in[0] + w[1] * t_in[1] >= -1e-9 and w[0] * t_out[0] + w[1] * t_out[1] <= 1e-9
    vx, vy = PAPER.segments[k].start
    err, qx, qy, dx, dy, _, _ = nearest_point(vx + d * w[0], vy + d * w[1], GEO)
    assert math.isclose(abs(err), d, rel_tol=1e-9)
    assert math.copysign(1.0, err) == (-1.0 if turn > 0 else 1.0)  # left turn: outside right
    assert math.isclose(qx, vx, abs_tol=1e-12) and math.isclose(qy, vy, abs_tol=1e-12)
    # Travel direction: perpendicular to (tool - vertex), along the motion.
    assert abs(dx * w[0] + dy * w[1]) < 1e-9
    assert dx * (t_in[0] + t_out[0]) + dy * (t_in[1] + t_out[1]) > 0


def test_overshoot_sides_are_table_2():
    # Table 2: tool right is overshoot before 0.2 s and from 0.75 s on, tool left between.
    times = PAPER.times
    sides = PAPER.overshoot_sides
    for t, expected in [(0.05, -1), (0.15, -1), (0.3, 1), (0.65, 1), (0.77, -1)]:
        seg = int(np.searchsorted(times, t, side="right")) - 1
        assert sides[seg] == expected, t


def test_after_a_rapid_the_error_is_measured_on_the_pass_the_command_is_on(tmp_path):
    # Two passes of one outline 0.05 in apart (the programmed edge, then the same edge with
    # cutter compensation), joined by a rapid back to the start: the second pass must be
    # scored against itself, not against the first (which is 50 mils away).
    from hydroservo.motion.loaders import load_contour

    source = Path(__file__).parents[1] / "data" / "gcode" / "pocket-compensation.ngc"
    program = tmp_path / "two-passes.ngc"
    program.write_text("\n".join(source.read_text().splitlines()[:16]) + "\n")
    contour = load_contour(program, tool_radius=0.05)
    assert [s.rapid for s in contour.segments].count(True) == 1
    ev = hs.evaluate("B", contour=contour)
    assert ev.completed and not ev.oscillating
    assert ev.max_abs_error < 0.002  # in (the servo's own error, well under the 0.05 gap)


def test_a_closed_outline_after_a_rapid_is_scored_from_its_start(tmp_path):
    # A rapid ends at the start of a closed square, which is also its end. The tool comes
    # off the first pass a little above y = 0 (inside the square), so it is nearer the
    # square's closing edge than its first one; a search widened by the rapid's large
    # error settled on that edge and stayed (39 mils on the first edge, the distance to
    # the closing one). The search now stays at the pass's start while the command is on
    # the rapid.
    program = tmp_path / "square-after-rapid.nc"
    program.write_text(
        "G20 G90 F24\nG0 X0 Y0.1\nG1 X0.05 Y0.05\nG1 X0.1 Y0\nG0 X0.3\n"
        "G1 X0.5\nG1 Y0.2\nG1 X0.3\nG1 Y0\nM2\n"
    )
    ev = hs.evaluate("A", contour=program)
    assert ev.completed and not ev.oscillating  # the servo settles in the rapid's hold
    assert ev.max_abs_error < 0.005  # in (2.4 mils, the servo's own; was 39)
