"""The G-code language (issue 11): program numbers, dwells, offsets, canned cycles, full
circles, # parameters and expressions, O-word control flow and M98 subprograms.

Each program in tests/data/gcode/language/ (written for this project) is read into its
contour and compared with the segments worked out by hand from the program's text."""

from __future__ import annotations

import math
import re
import warnings
from pathlib import Path

import pytest

import hydroservo as hs
from hydroservo.contour import Arc
from hydroservo.errors import Notice
from hydroservo.gcode import RAPID_SETTLE_TIME, Interpreter, parse_gcode, read_gcode
from hydroservo.gcode_expr import ExprError, Parameters, Reader

PROGRAMS = Path(__file__).parent / "data" / "gcode" / "language"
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
        ("G20 F30\nG1 X1\nM99\n", "line 3: word 'M99': M99 outside an M98 subprogram"),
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


def test_an_endless_loop_is_refused_at_the_line_bound():
    program = "G20 F30\nG1 X1\no1 while [1]\no1 endwhile\n"
    message = r"flow\.nc: line [34]: the program ran more than 1,000 lines \(an endless loop\?\)"
    with pytest.raises(hs.InputError, match=message):
        Interpreter("flow.nc", max_lines=1000).run(program)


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
