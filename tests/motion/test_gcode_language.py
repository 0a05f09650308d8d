"""The G-code language (issue 11): program numbers, dwells, offsets, canned cycles, full
circles, # parameters and expressions, O-word control flow and M98 subprograms.

Each program in tests/data/gcode/language/ (written for this project) is read into its
contour and compared with the segments worked out by hand from the program's text."""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.errors import Notice
from hydroservo.motion.gcode.expressions import ExprError, Parameters, Reader
from hydroservo.motion.gcode.interpreter import (
    RAPID_SETTLE_TIME,
    Interpreter,
    parse_gcode,
    read_gcode,
)
from hydroservo.motion.segments import Arc

PROGRAMS = Path(__file__).parents[1] / "data" / "gcode" / "language"
S = RAPID_SETTLE_TIME

# (kind, end point, dwell): L a feed line, R a rapid, CW/CCW an arc.
EXPECTED = {
    "program-number-dwell.nc": [("L", (0.2, 0), 0.5), ("L", (0.2, 0.1), 0)],
    "offsets.nc": [
        ("L", (1.1, 0), 0),
        ("L", (0.2, 0), 0),
        ("L", (0.3, 0), 0),
        ("L", (0.4, 0), 0),
        ("L", (0.4, 0.1), 0),
        ("R", (0.4, 0), S),
        ("R", (0, 0), S),
        ("L", (0.9, 0), 0),
    ],
    "arc-centre-modes.nc": [
        ("CCW", (0, 1), 0),
        ("CCW", (-1, 0), 0),
        ("CW", (-1, 0), 0),
        ("CW", (-1, 0), 0),
    ],
    "expressions.nc": [
        ("L", (0.5, 0), 0),
        ("L", (0.5, 0.1), 0),
        ("L", (0.45, 0.1), 0),
        ("L", (0.45, 0.2), 0),
        ("L", (0.75, 0.2), 0),
        ("L", (2.25, 0.2), 0),
        ("L", (2.25, 0.4), 0),
    ],
    "o-word-flow.nc": [
        ("L", (0.1, 0), 0),
        ("L", (0.2, 0), 0),
        ("L", (0.3, 0), 0),
        ("L", (0.3, 0.1), 0),
        ("L", (0.25, 0.1), 0),
        ("L", (0.2, 0.1), 0),
        ("L", (0.2, 0.2), 0),
        ("L", (0.2, 0.4), 0),
    ],
    "fanuc-subprogram.nc": [
        ("L", (0.1, 0), 0),
        ("L", (0.1, 0.1), 0),
        ("L", (0.2, 0.1), 0),
        ("L", (0.2, 0.2), 0),
        ("L", (0, 0), 0),
    ],
    # Each hole holds the plunge R -> Z at F30 (0.5 in/s) and the retract at the rapid
    # speed (2 in/s): 0.15 in deep in G90 (R0.05 to Z-0.1), 0.1 in in G91 (Z-0.1 below R).
    "canned-cycles.nc": [
        ("L", (0.1, 0), 0),
        ("R", (0.2, 0), S + 0.3 + 0.075),
        ("R", (0.3, 0), S + 0.3 + 0.075),
        ("R", (0.4, 0), S + 0.3 + 0.075 + 0.25),
        ("R", (0.5, 0), S + 0.2 + 0.05),
        ("R", (0.6, 0), S + 0.2 + 0.05),
        ("L", (0.6, 0.1), 0),
    ],
}


def kind(segment) -> str:
    if isinstance(segment, Arc):
        return segment.direction.upper()
    return "R" if segment.rapid else "L"


def test_every_program_has_its_expectation():
    assert sorted(p.name for p in PROGRAMS.glob("*.nc")) == sorted(EXPECTED)


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_program_reads_into_its_contour(name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Notice)
        contour = read_gcode(PROGRAMS / name)
    got = [(kind(s), s.end, s.dwell) for s in contour.segments]
    assert [k for k, _, _ in got] == [k for k, _, _ in EXPECTED[name]]
    for (_, end, dwell), (_, want_end, want_dwell) in zip(got, EXPECTED[name], strict=True):
        assert end == pytest.approx(want_end, abs=1e-12)
        assert dwell == pytest.approx(want_dwell, abs=1e-12)


def test_full_circles_and_arc_centres():
    contour = read_gcode(PROGRAMS / "arc-centre-modes.nc")
    assert all(s.center == pytest.approx((0, 0), abs=1e-12) for s in contour.segments)
    assert [s.sweep for s in contour.segments] == pytest.approx(
        [math.pi / 2] * 2 + [2 * math.pi] * 2
    )


def test_other_axes_are_one_notice_not_an_error():
    program = "G20 G1 X0.1 F24 A10\nG1 Y0.1 B5 W1\n"
    with pytest.warns(
        Notice, match=r"line 1: word 'A10': the axes A B C U V W are ignored"
    ) as seen:
        contour = parse_gcode(program, "axes.nc")
    assert len([w for w in seen if issubclass(w.category, Notice)]) == 1
    assert [s.end for s in contour.segments] == [(0.1, 0.0), (0.1, 0.1)]


# Expressions worked out by hand (LinuxCNC precedence: ** above * / MOD above + - above
# comparisons above AND OR XOR; a unary minus belongs to the value after it).
@pytest.mark.parametrize(
    "text, value",
    [
        ("[1 + 2 * 3]", 7.0),
        ("[2 ** 3 ** 2]", 64.0),  # left to right: (2**3)**2
        ("[-2 ** 2]", 4.0),  # (-2)**2
        ("[2 * 3 ** 2]", 18.0),
        ("[7 MOD 3 + 1]", 2.0),
        ("[-7 MOD 3]", 2.0),  # LinuxCNC: the result is made positive
        ("[1 + 2 GT 2]", 1.0),  # comparison below + -
        ("[1 LT 2 AND 3 LT 2]", 0.0),
        ("[1 OR 0 XOR 1]", 0.0),  # (1 OR 0) XOR 1
        ("[ATAN[-1]/[-1]]", -135.0),
        ("[ACOS[0] + ASIN[1]]", 180.0),
        ("[COS[60] * 2]", 1.0),
        ("[ROUND[-2.5] + FIX[-2.5] + FUP[-2.5]]", -3.0 - 3.0 - 2.0),
        ("[EXP[LN[5]]]", 5.0),
        ("[#1 + #<a> + #<_g>]", 1.0 + 2.0 + 3.0),
        ("[#[1 + 1]]", 10.0),  # #2 by a computed number
        ("[##2 + ##1]", 0.0 + 1.0),  # #[#2] = #10 (never set: 0), #[#1] = #1 = 1
    ],
)
def test_expressions_match_hand_values(text, value):
    params = Parameters()
    params.set(1, 1.0)
    params.set(2, 10.0)
    params.set("a", 2.0)
    params.set("_g", 3.0)
    assert Reader(text, 0, params).value() == pytest.approx(value, abs=1e-12)


@pytest.mark.parametrize(
    "text, message",
    [
        ("[1/0]", "division by zero"),
        ("[SQRT[-1]]", "outside its domain"),
        ("[#<nope>]", "parameter #<nope> is not defined"),
        ("[#5602]", "parameter number 5602 is not 1..5601"),
        ("[FOO[1]]", "unknown function 'FOO'"),
        ("[1 +]", "malformed"),
        ("[" * 100 + "1" + "]" * 100, "nested too deeply"),
    ],
)
def test_bad_expressions(text, message):
    with pytest.raises(ExprError, match=re.escape(message)):
        Reader(text, 0, Parameters()).value()


def test_numbered_parameters_are_local_in_a_call_and_named_ones_scoped():
    program = (
        "G20 F30\n#1 = 0.3\n#<_x> = 0\n"
        "o<s> sub\n#<local> = [#1 * 2]\n#<_x> = #<local>\no<s> endsub\n"
        "o<s> call [0.05]\nG1 X#<_x> Y#1\n"
    )
    contour = parse_gcode(program, "scope.nc")
    assert contour.segments[-1].end == pytest.approx((0.1, 0.3))  # #1 back to 0.3
    with pytest.raises(hs.InputError, match=r"line 9: word 'X#<local>': parameter #<local>"):
        parse_gcode(program.replace("X#<_x>", "X#<local>"), "scope.nc")


def test_fanuc_macro_calls_pass_their_arguments_as_locals():
    """G65 P L (Custom Macro B, argument specification I): A sets #1, B #2, X #24, ...,
    local to the call (each repeat starts from the arguments again); M99 returns."""
    program = (
        "%\nO1000\nG20 G90 F20.\nG0 X0 Y0\n#1 = 7\n"
        "G65 P9010 A1.0 B0.5\n"
        "G65 P9010 A0.5 B0.25 L2\n"
        "G1 X#1\nM30\n"
        "O9010 (rectangle #1 x #2 from the current point)\n"
        "G91 G1 X#1\nY#2\nX-#1\nY-#2\nG90\n#1 = 99\nM99\n%\n"
    )
    contour = parse_gcode(program, "macro.nc")
    ends = [tuple(np.round(s.end, 9)) for s in contour.segments]
    big = [(1.0, 0.0), (1.0, 0.5), (0.0, 0.5), (0.0, 0.0)]
    small = [(0.5, 0.0), (0.5, 0.25), (0.0, 0.25), (0.0, 0.0)]
    assert ends == big + small + small + [(7.0, 0.0)]  # the main program's #1 is its own


def test_a_subprogram_the_main_program_reaches_is_a_definition():
    """As Mach3/Mach4 read a file (pcb2gcode's output, in this form): the subprograms sit
    between the main program's lines and its M2; reached in the main flow, one is skipped
    up to its last M99, and the main program goes on after it."""
    program = (
        "G20 G90 F30\nG0 X0 Y0\nM98 P200\nG0 X0 Y0\n"
        "O200 (main subroutine)\nG65 P1 A1 B0\nG65 P1 A1 B1\nM99\n"
        "O1 (G01 subroutine)\nG1 X#1 Y#2\nM99\n"
        "G1 X2 Y2\nM2\n"
    )
    contour = parse_gcode(program, "mach.ngc")
    ends = [tuple(np.round(s.end, 9)) for s in contour.segments if not s.rapid]
    assert ends == [(1.0, 0.0), (1.0, 1.0), (2.0, 2.0)]
    # an O number with no M99 after it is no subprogram: the program reads on
    after = parse_gcode("G20 G90 F30\nG0 X0 Y0\nG1 X1\nO1000\nG1 X5\nM30\n", "own.ngc")
    assert after.segments[-1].end == pytest.approx((5.0, 0.0))
    preamble = parse_gcode("G20\nO1000\nG90 F30\nG1 X1\nM30\n", "pre.ngc")
    assert preamble.segments[-1].end == pytest.approx((1.0, 0.0))
    # a named parameter is no M99: the subprogram runs to its own
    named = "G20 F30\nG1 X1\nO5\n#<_m99> = 1\nG1 X9\nM99\nG1 X2\nM2\n"
    ends = [s.end[0] for s in parse_gcode(named, "named.ngc").segments]
    assert ends == pytest.approx([1.0, 2.0])


@pytest.mark.parametrize(
    "text, message",
    [
        ("G20 F30\no100 if [1]\nG1 X1\n", "line 2: word 'o100': 'o100 if' has no 'o100 endif'"),
        ("G20 F30\no1 do\nG1 X1\n", "line 2: word 'o1': 'o1 do' has no 'o1 while'"),
        ("G20 F30\no100 else\n", "line 2: word 'o100': 'o100 else' without its 'o100 if'"),
        (
            "G20 F30\no<a> sub\no<a> endsub\no<a> sub\no<a> endsub\n",
            "line 4: word 'o<a>': subroutine o<a> defined twice",
        ),
        ("G20 F30\no<a> return\n", "line 2: word 'o<a>': 'o<a> return' outside a subroutine"),
        ("G20 F30\no1 if [#<x>]\no1 endif\n", "line 2: word 'o1': parameter #<x> is not defined"),
        ("G20 F30\no1 if\no1 endif\n", "line 2: word 'o1': 'if' needs a [ ] expression"),
        ("G20 F30\nG1 X1\nM98 P7\n", "line 3: word 'P7': no subprogram O7 in this file"),
        ("G20 F30\nG1 X1\nM99\n", "line 3: word 'M99': M99 outside an M98 or G65 subprogram"),
        ("G20 F30\nG65 X1\n", "line 2: word 'G65': G65 needs a P word"),
        ("G20 F30\nG65 P12\nM30\nO12\nG1 X1\n", "line 2: the subprogram this G65 calls has no M99"),
        ("G20 F30\nM98 P12\nM30\nO12\nG1 X1\n", "line 2: the subprogram this M98 calls has no M99"),
        ("G20 F30\nG65 P12 A1\n", "line 2: word 'P12': no subprogram O12 in this file"),
        ("G20 F30\nG65 P12 G1 A1\nM30\nO12\nM99\n", "word 'G1': a G65 line takes only"),
        ("G20 F30\nG65 P12 A1 A2\nM30\nO12\nM99\n", "word 'A2': argument A given twice"),
        ("G20 F30\nG65 P12 L1.5\nM30\nO12\nM99\n", "word 'L1.5': L must be a whole number"),
        ("G20 F30\nG1 X1\nG4\n", "line 3: word 'G4': a dwell needs a P word"),
        ("G20 F30\nG1 X1\nG1 X2 Q1\n", "line 3: word 'Q1': unknown word 'Q1' here"),
        ("G20 F30\nG1 X1\nG18 G2 X0 Z1 I1\n", "line 3: word 'I1': arc radius does not fit"),
        ("G20 F30\nG1 X1\nG41 D1\n", "line 3: word 'G41': cutter compensation needs the"),
        ("G20 F30\nG1 X1\nG81 X2 Z-1\n", "line 3: word 'G81': a canned cycle needs its R and Z"),
        ("G20\nG0 X1\nG81 X2 Z-1 R1\n", "line 3: word 'G81': a canned cycle without a feed"),
        ("G20 F30\no<r> sub\no<r> call\no<r> endsub\no<r> call\n", "calls nested deeper than 100"),
    ],
)
def test_control_flow_refusals_name_the_line_and_word(text, message):
    with pytest.raises(hs.InputError, match=re.escape(message)):
        parse_gcode(text, "flow.nc")


def test_a_loop_that_comes_back_as_it_left_is_refused_on_its_second_pass():
    # the loop moves X to 1 and back: every pass starts from the same state, so it never
    # ends; it is refused at once, naming its lines, whatever the bound
    program = "G20 F30\nG0 X0 Y0\no1 while [1]\nG1 X1\nG1 X0\no1 endwhile\nM2\n"
    interp = Interpreter("flow.nc", max_repeated_lines=10**8)
    with pytest.raises(hs.InputError) as refused:
        interp.run(program)
    assert str(refused.value).startswith(
        "flow.nc: line 3: the loop from line 3 ('o1 while [1]') to line 6: it comes back to "
        "its first line as it left it"
    )
    assert len(interp.moves) == 4  # two passes read, no more


@pytest.mark.parametrize(
    "loop",
    [
        "o1 while [1]\n#1 = [#1 + 1]\no1 endwhile\n",
        "N10 #1 = [#1 + 1]\nGOTO 10\n",  # Fanuc: a GOTO back
        "WHILE [1 EQ 1] DO2\n#1 = [#1 + 1]\nEND2\n",  # Fanuc: WHILE ... DO ... END
    ],
)
def test_a_loop_whose_state_changes_is_refused_at_the_bound_of_lines_run_again(loop):
    program = "G20 F30\nG1 X1\n#1 = 0\n" + loop + "M2\n"
    last = 3 + loop.count("\n")
    interp = Interpreter("flow.nc", max_repeated_lines=1000)
    with pytest.raises(hs.InputError) as refused:
        interp.run(program)
    message = str(refused.value)
    assert message.startswith("flow.nc: line 4: the loop from line 4 (")
    assert f"to line {last}: the program still runs after 1,000 lines run again" in message
    # the passes run: 1000 lines again (and the program's own lines once) over the body
    assert interp.params.get(1) == pytest.approx(1000 / (last - 3), abs=3)


def test_every_line_of_a_long_program_runs_once_whatever_the_bound():
    # the bound is on lines run again: a straight program longer than it is read whole
    program = "G20 G90 F30\nG0 X0 Y0\n" + "".join(
        f"G1 X{(i % 2) * 0.1:.1f} Y{i * 0.001:.3f}\n" for i in range(1, 301)
    )
    contour = Interpreter("long.nc", max_repeated_lines=10).run(program)
    assert len(contour.segments) == 300


@pytest.mark.parametrize("bound", [-1, 1.5, True, 10**9])
def test_the_bound_of_lines_run_again_is_checked(bound):
    with pytest.raises(hs.InputError, match="max_repeated_lines must be a whole number"):
        parse_gcode("G20 F30\nG1 X1\n", max_repeated_lines=bound)


def test_a_loop_of_many_passes_runs():
    program = (
        "G20 G90 F30\nG0 X0 Y0\n#1 = 0\no1 repeat [200]\n#1 = [#1 + 0.001]\nG1 X#1\no1 endrepeat\n"
    )
    contour = parse_gcode(program, "many.nc")
    assert len(contour.segments) == 200 and contour.segments[-1].end[0] == pytest.approx(0.2)


def test_g28_moves_only_the_axes_named():
    base = "G20 G90 F30\nG0 X0 Y0\nG1 X0.3 Y0.2\n#5161 = 0.1\n"
    # G28 Z0 moves Z alone; G28 Y0 brings Y home (#5162 = 0) through Y0; G28 to (0.1, 0).
    contour = parse_gcode(base + "G28 Z0\nG1 X0.4\nG28 Y0\nG1 X0.5\nG28\nG1 Y0.1\n", "home.nc")
    ends = [(kind(s), s.end) for s in contour.segments]
    assert ends == [
        ("L", (0.3, 0.2)),
        ("L", (0.4, 0.2)),
        ("R", (0.4, 0.0)),
        ("L", (0.5, 0.0)),
        ("R", (0.1, 0.0)),
        ("L", (0.1, 0.1)),
    ]


def test_block_delete_lines_run_as_with_the_switch_off():
    contour = parse_gcode("G20 F30\n/G1 X0.1\n  / G1 Y0.1\n", "slash.nc")
    assert [s.end for s in contour.segments] == [(0.1, 0.0), (0.1, 0.1)]


def test_m_codes_that_do_not_move_the_axes_take_their_value_words():
    # LinuxCNC: M52 P1 (adaptive feed on), M66 P0 L3 Q5 (wait for an input), M100 P1 Q2 (a
    # user code): accepted without effect on XY; a P on an M code that takes none is refused.
    program = "G20 G90\nM52 P1\nM66 P0 L3 Q5\nM100 P1 Q2\nG1 X0.1 F24\nG1 Y0.1\nM2\n"
    contour = parse_gcode(program, "m.nc")
    assert [s.end for s in contour.segments] == [(0.1, 0.0), (0.1, 0.1)]
    with pytest.raises(hs.InputError, match=r"line 2: word 'P1'"):
        parse_gcode("G20 G90\nM3 P1\nG1 X0.1 F24\n", "m.nc")


# --- LinuxCNC features the corpus has (tests/data/gcode/linuxcnc/, written for this project)

LINUXCNC = Path(__file__).parents[1] / "data" / "gcode" / "linuxcnc"
TOL = 1e-5  # the reader's chord tolerance for splines and plane projections (in)


def _command(contour, t):
    """The command's XY at times t (the command table is exact between its rows)."""
    tt, x, y = contour.command_table(contour.duration)
    return np.interp(t, tt, x), np.interp(t, tt, y)


def _polyline_distance(points, contour_segments):
    """Distance of each exact curve point to the chain of chords (line segments)."""
    a = np.array([s.start for s in contour_segments])
    b = np.array([s.end for s in contour_segments])
    ab = b - a
    best = np.full(len(points), np.inf)
    for i in range(len(a)):
        lam = np.clip(((points - a[i]) @ ab[i]) / (ab[i] @ ab[i]), 0, 1)
        best = np.minimum(best, np.hypot(*(points - a[i] - lam[:, None] * ab[i]).T))
    return best


def test_g18_arc_moves_x_along_its_projection_at_the_projected_speed():
    # plane-arcs.ngc line 6: G18 G3 from X1 Z0 about the origin to X-1 through Z-1, F60
    # (1 in/s along the arc): x(t) = sin(90 deg + t / 1 in) for t in [0, pi] s, y = 0.
    contour = read_gcode(LINUXCNC / "plane-arcs.ngc")
    half = [s for s in contour.segments if s.end[1] == 0.0 and s.start[1] == 0.0]
    assert sum(s.motion_time for s in half) == pytest.approx(math.pi, rel=1e-12)
    t = np.linspace(0, math.pi, 3001)
    x, y = _command(contour, t)
    assert np.max(np.abs(x - np.sin(math.pi / 2 + t))) < TOL
    assert np.max(np.abs(y)) < 1e-12
    # the G19 quarter circle about Y0 Z1 from Y0 Z0 to Y1 Z1: y = sin(t) at 1 in/s, x stays
    t2 = np.linspace(0, math.pi / 2, 1001)
    x2, y2 = _command(contour, math.pi + t2)
    assert np.max(np.abs(y2 - np.sin(t2))) < TOL and np.max(np.abs(x2 + 1)) < 1e-12


def test_a_helix_and_a_sloped_line_move_xy_at_the_feeds_xy_share():
    contour = read_gcode(LINUXCNC / "plane-arcs.ngc")
    helix = contour.segments[-1]
    assert isinstance(helix, Arc) and helix.center == (-1.0, 0.0)
    # F60 = 1 in/s along the helix: pi in around, 0.5 in up
    assert helix.speed == pytest.approx(math.pi / math.hypot(math.pi, 0.5), rel=1e-12)
    line = parse_gcode("G20 F60\nG1 X0.3 Z0.4\nM2\n", "ramp.nc").segments[0]
    assert line.speed == pytest.approx(0.3 / 0.5)  # 0.5 in in 0.5 s, 0.3 in of it in X


def _bezier(control, u):
    n = len(control) - 1
    return sum(
        math.comb(n, k) * ((1 - u) ** (n - k) * u**k)[:, None] * np.array(control[k])
        for k in range(n + 1)
    )


def test_splines_are_chords_within_the_tolerance_of_the_exact_curves():
    contour = read_gcode(LINUXCNC / "splines.ngc")
    segs = contour.segments
    u = np.linspace(0, 1, 2001)
    pieces = {
        # the G5.2 NURBS quarter circle about the origin, and G6.2's about (2, 1)
        "nurbs": (np.column_stack([np.cos(u * math.pi / 2), np.sin(u * math.pi / 2)]), (1, 0)),
        "cubic": (_bezier([(0, 1), (0.5, 1), (1, 1.5), (1, 2)], u), (0, 1)),
        "quadratic": (_bezier([(1, 2), (1.5, 2.5), (2, 2)], u), (1, 2)),
        "g6": (np.column_stack([2 + np.sin(u * math.pi / 2), 1 + np.cos(u * math.pi / 2)]), (2, 2)),
    }
    ends = [(0, 1), (1, 2), (2, 2), (3, 1)]
    starts = [s.start for s in segs]
    for (name, (exact, start)), end in zip(pieces.items(), ends):
        first = starts.index(start)
        last = next(i for i, s in enumerate(segs) if s.end == end)
        chain = segs[first : last + 1]
        assert chain[0].start == start and chain[-1].end == end, name
        assert _polyline_distance(exact, chain).max() < TOL * 1.01, name
        if name in ("nurbs", "g6"):  # every chord's ends lie on the circle
            centre = (0, 0) if name == "nurbs" else (2, 1)
            radii = [math.dist(s.end, centre) for s in chain]
            assert max(abs(r - 1) for r in radii) < 1e-12, name
        assert all(s.speed == pytest.approx(0.5) for s in chain), name  # F30 on every chord


@pytest.mark.parametrize(
    "text, speed",
    [
        ("G20 G93\nG1 X0.5 F12\nM2\n", 0.5 / 5.0),  # inverse time: 1/12 min = 5 s
        ("G20 G95 S600\nG1 X0.5 F0.002\nM2\n", 0.002 * 600 / 60),  # in/rev x rev/min
        ("G20 S300\nG33 X0.5 Z-0.5 K0.05\nM2\n", 0.05 * 300 / 60 * 0.5 / math.hypot(0.5, 0.5)),
        ("G21 G96 D2000 S100 F600\nG1 X12.7\nG97 S200\nM2\n", 10 / 25.4),  # G96: no XY effect
    ],
)
def test_feed_modes_and_spindle_synchronized_moves(text, speed):
    assert parse_gcode(text, "feed.nc").segments[0].speed == pytest.approx(speed, rel=1e-12)


@pytest.mark.parametrize(
    "text, message",
    [
        ("G20 G93\nG1 X0.5 F12\nG1 X1\n", "line 3: word 'G1': inverse-time feed (G93): every"),
        ("G20 G96 S100\nG95 F0.01\nG1 X1\n", "with constant surface speed (G96)"),
        ("G20 S300\nG33 X0.5 Z-0.5\n", "line 2: word 'G33': G33 needs a K word"),
        ("G20 G0 X1\nG38.2 Y1 F5\n", "line 2: word 'G38.2': a probing move in X or Y ends where"),
        ("G18 G7\nG71 Q1 X1 Z1 D0.1\n", "line 2: word 'G71': G71 is a lathe cycle"),
        ("G20 F10\nG1 X1 #<_hal[plasmac.cut-feed-rate]>\n", "word '#<_hal[plasmac.cut-feed-rate]>"),
        ("G20\nG1 X1 F#<_hal[a.b]>\n", "reads HAL pin 'a.b', which the controller reads at run"),
        ("G20\nG1 X1 F#<_ini[TRAJ]MAX_VELOCITY>\n", "the INI setting [traj]max_velocity"),
        ("G20 F10\nG91 G0 @1\n", "G91 polar motion is indeterminate at the origin"),
        ("G20 F10\nG1 X1 @1\n", "cannot give X or Y words with polar coordinates"),
        ("G20 F10 G2\nG53 X1\n", "line 2: word 'G53': G53 needs G0 or G1"),
        ("G20 F10\nG5.2 X1 Y1\nX2 Y0 P1\nG5.3\n", "every NURBS control point needs a weight P"),
        (
            "G20 F10\nG5.2 X1 Y1 P1\nG1 X2\n",
            "the NURBS curve begun at line 2 (G5.2) is not finished",
        ),
        ("G20 F10\nG5.2 X1 Y1 P1\nM2\n", "line 2: word 'G5.2': the NURBS curve is not finished"),
        ("G20 F10\nG5 X1 Y1 P0 Q1\n", "G5 without I and J needs a G5 before it"),
        ("G20 F10\nG5.2 X1 P1\n", "word 'G5.2': give both X and Y of a control point"),
        ("G20 F10\nG6.2 P3 Y1 R1 K0\n", "word 'G6.2': give both X and Y of a control point"),
        ("G20 F10\no<nowhere> call\n", "no file nowhere.ngc in"),
        ("G20 F10\nO<g20sub> callsub\n", "unknown O-word keyword 'callsub'"),
    ],
)
def test_linuxcnc_features_refused_with_the_reason(text, message):
    with pytest.raises(hs.InputError, match=re.escape(message)):
        parse_gcode(text, "p.nc")


def test_hal_pins_take_the_values_given():
    text = "G21\nF#<_hal[plasmac.cut-feed-rate]>\nG0 X0 Y0\nM3 $0 S1\nG1 X25.4\nM5 $0\nM2\n"
    contour = parse_gcode(text, "plasma.ngc", hal={"plasmac.cut-feed-rate": 1524})
    assert contour.segments[0].speed == pytest.approx(1.0)  # 1524 mm/min = 1 in/s


def test_polar_coordinates_machine_coordinates_and_tool_offsets():
    # LinuxCNC: @ radius, ^ angle (deg) about the origin in G90; in G91 added to the
    # current point's; G53 machine coordinates for its line; G43.1 X shifts the contour.
    # G54 has X offset 1, so the program's origin is the machine's (1, 0).
    text = (
        "G20 G90 F60\nG10 L2 P1 X1\nG0 X0 Y0\nG1 @1 ^90\nG91 ^90\nG90\n"
        "G53 G1 X0 Y-1\nG43.1 X0.5\nG1 X0 Y0\nG49\nG1 X0 Y0\nM2\n"
    )
    ends = [s.end for s in parse_gcode(text, "polar.ngc").segments]
    want = [
        (1, 1),  # @1 ^90: (0, 1) in G54
        (0, 0),  # G91 ^90: the angle 90 -> 180 deg, (-1, 0) in G54
        (0, -1),  # G53: machine coordinates
        (1.5, 0),  # G43.1 X0.5: the program's origin moves by the tool offset
        (1, 0),  # G49: offset off
    ]
    assert ends == [pytest.approx(w, abs=1e-12) for w in want]


def test_system_parameters_read_the_controllers_state():
    text = "G20 G90 F10\nG0 X0.5 Y0.25\n#5599 = 1\nG1 X[#5420 + #<_y>]\nG1 Y[#<_imperial>]\nM2\n"
    ends = [s.end for s in parse_gcode(text, "sys.ngc").segments]
    assert ends == [(0.75, 0.25), (0.75, 1.0)]


def test_a_subroutine_from_its_own_file(tmp_path):
    program = LINUXCNC / "call-from-file.ngc"
    refusal = "line 5: word 'o<square>': no subroutine 'o<square> sub' in this file and no file"
    with pytest.raises(hs.InputError, match=re.escape(refusal)):
        read_gcode(program)
    contour = read_gcode(program, subroutine_path=[LINUXCNC / "lib"])
    assert [s.end for s in contour.segments] == [
        (0.5, 0.0), (0.5, 0.5), (0.0, 0.5), (0.0, 0.0),
        (0.25, 0.0), (0.25, 0.25), (0.0, 0.25), (0.0, 0.0),
    ]  # fmt: skip
    # an error in the subroutine's file names that file and its line
    (tmp_path / "bad.ngc").write_text("o<bad> sub\nG1 X1 Q2\no<bad> endsub\n")
    (tmp_path / "main.ngc").write_text("G20 F10\nG1 Y1\no<bad> call\nM2\n")
    with pytest.raises(
        hs.InputError, match=re.escape(f"{tmp_path / 'bad.ngc'}: line 2: word 'Q2'")
    ):
        read_gcode(tmp_path / "main.ngc")


def test_return_leaves_the_subroutine_whatever_its_label():
    # LinuxCNC's retval.ngc form: 'o1010 return' inside 'o1010 if' inside 'o1000 sub'
    text = (
        "G20 F10\no1000 sub\no1010 if [#1 GT 0]\no1010 return [2]\no1010 endif\n"
        "o1000 endsub [3]\no1000 call [1]\nG1 X#<_value>\no1000 call [-1]\nG1 Y#<_value>\nM2\n"
    )
    assert [s.end for s in parse_gcode(text, "ret.ngc").segments] == [(2.0, 0.0), (2.0, 3.0)]


def test_a_probe_along_z_holds_the_xy_command():
    # G38.2 Z-only (a surface probe): XY does not move, its result #5063 reads as the target
    text = "G20 G90 F10\nG0 X0 Y0 Z0.1\nG38.2 Z-0.2 F5\nG1 X[1 + #5063] Y#5070\nM2\n"
    with pytest.warns(Notice, match="probe moves along Z: the XY command holds"):
        contour = parse_gcode(text, "probe.ngc")
    assert [s.end for s in contour.segments] == [pytest.approx((0.8, 1.0))]


def test_an_arc_with_p_turns_goes_round_p_minus_one_more_times():
    # LinuxCNC: G2 ... P3 - two full circles, then the arc; a helix over all three turns
    text = "G20 F60\nG0 X1 Y0 Z0\nG3 X0 Y1 Z-0.5 I-1 J0 P3\nM2\n"
    segs = parse_gcode(text, "turns.ngc").segments
    assert [(s.start, s.end) for s in segs] == [((1, 0), (1, 0))] * 2 + [((1, 0), (0, 1))]
    around = 2 * math.pi * 2.25  # 2 1/4 turns of radius 1
    assert all(s.speed == pytest.approx(around / math.hypot(around, 0.5)) for s in segs)
    assert sum(s.length for s in segs) == pytest.approx(around)
    with pytest.raises(hs.InputError, match="P must be a whole number of turns"):
        parse_gcode("G20 F60\nG0 X1 Y0\nG3 X0 Y1 I-1 J0 P1.5\n", "turns.ngc")


def test_cutter_compensation_in_the_xz_plane_is_the_xy_one_turned():
    # LinuxCNC compensates in G18 in the (Z, X) coordinates as in G17 in (X, Y): the same
    # outline written in G17 (X for Z, Y for X) gives the tool-centre path whose Y(t) is
    # the G18 program's X(t); Y stays 0 (a move along Z alone holds the XY command).
    body = (
        "G{comp} D1\nG1 {a}0 {b}0\nG1 {a}1\nG2 R0.25 {b}-0.25 {a}1.25\nG1 {b}-0.5\nG40\n"
        "G0 {b}-0.8\nM2\n"
    )
    xz = "G20 G18 F30\nG0 X-0.2 Z-0.2\n" + body.format(comp=42, a="Z", b="X")
    xy = "G20 G17 F30\nG0 X-0.2 Y-0.2\n" + body.format(comp=42, a="X", b="Y")
    turned = parse_gcode(xz, "xz.ngc", tool_radius=0.05)
    flat = parse_gcode(xy, "xy.ngc", tool_radius=0.05)
    assert turned.duration == pytest.approx(flat.duration, rel=1e-6)
    t = np.linspace(0, flat.duration, 4001)
    x_turned, y_turned = _command(turned, t)
    _, y_flat = _command(flat, t)
    assert np.max(np.abs(x_turned - y_flat)) < 2 * TOL
    assert np.max(np.abs(y_turned)) < 1e-12
    # the compensated pass is offset: along Z at X = -r (right of travel in (Z, X))
    assert np.min(np.abs(x_turned + 0.05)) < 1e-12
    with pytest.raises(hs.InputError, match="cutter compensation in the YZ plane"):
        parse_gcode("G20 G19 F30\nG41 D1\nG1 Y1\n", "yz.ngc", tool_radius=0.05)
