"""The dialects programs come in (issue 20): Fanuc custom macro B control flow (IF GOTO,
IF THEN, GOTO, WHILE DO END with N sequence numbers), block-skip levels switched by an
option, program-number spellings; and what a program runs outside its contour's timing,
named in a notice (nothing a CNC executes vanishes silently)."""

import json
import math
import re
import warnings
from pathlib import Path

import pytest

import hydroservo as hs
from hydroservo.errors import Notice
from hydroservo.motion.gcode.interpreter import parse_gcode, read_gcode

FANUC = Path(__file__).parents[1] / "data" / "gcode" / "fanuc"  # written here, see README there


def _ends(contour):
    return [pytest.approx(s.end, abs=1e-12) for s in contour.segments]


def _squares(*sides):
    """The ends of square passes from the origin: right, up, left, down, for each side."""
    return [p for s in sides for p in ((s, 0.0), (s, s), (0.0, s), (0.0, 0.0))]


# square-passes.nc (O7997A), worked out from its text: WHILE [#1 LE 3] DO1 cuts squares of
# side 0.6 * #1 / 3; IF [#139 EQ 1] GOTO20 is not taken (#139 = 0): N16 to (-.1, -.1);
# /2 N17 (X.7) and /N18 (Y.7) run unless their switch is on; N21-N24 step X -.05 three
# times (IF [#3 LT 3] GOTO21 back); #4 = 40 (IF THEN), GOTO#4 jumps over N30 to N40.
PASSES = _squares(0.2, 0.4, 0.6)
SQUARE_PASSES = {
    (): [*PASSES, (-0.1, -0.1), (0.7, -0.1), (0.7, 0.7), (0.65, 0.7), (0.6, 0.7), (0.55, 0.7)],
    (2,): [*PASSES, (-0.1, -0.1), (-0.1, 0.7), (-0.15, 0.7), (-0.2, 0.7), (-0.25, 0.7)],
    (1,): [*PASSES, (-0.1, -0.1), (0.7, -0.1), (0.65, -0.1), (0.6, -0.1), (0.55, -0.1)],
    (1, 2): [*PASSES, (-0.1, -0.1), (-0.15, -0.1), (-0.2, -0.1), (-0.25, -0.1)],
}


@pytest.mark.parametrize("switches", list(SQUARE_PASSES), ids=str)
def test_a_fanuc_macro_program_reads_into_its_contour_with_each_block_skip(switches):
    contour = read_gcode(FANUC / "square-passes.nc", block_skip=switches)
    assert _ends(contour) == [*SQUARE_PASSES[switches], (-0.5, 0.5)]
    assert all(not s.rapid and s.speed == pytest.approx(20 / 60) for s in contour.segments[:12])


def test_a_conditional_goto_forward_skips_to_its_sequence_number():
    text = (FANUC / "square-passes.nc").read_text().replace("#139=0", "#139=1")
    contour = parse_gcode(text, "flag.nc")
    # N15 IF [#139 EQ 1] GOTO20: N16-N18 are not run; N21-N24 from (0, 0)
    assert _ends(contour) == [*PASSES, (-0.05, 0.0), (-0.1, 0.0), (-0.15, 0.0), (-0.5, 0.5)]


def test_nested_while_loops_three_deep():
    # grid-of-squares.nc: DO1 over 2 rows, DO2 over 2 columns (a rapid to each corner at a
    # pitch of .25 in), DO3 over the four sides of a .1 in square (G91 at COS/SIN of 90 #3)
    contour = hs.load_contour(FANUC / "grid-of-squares.nc")
    expected = []
    for row in range(2):
        for column in range(2):
            x, y = 0.25 * column, 0.25 * row
            if expected:
                expected.append(("rapid", (x, y)))
            sides = [(x + 0.1, y), (x + 0.1, y + 0.1), (x, y + 0.1), (x, y)]
            expected += [("feed", p) for p in sides]
    got = [("rapid" if s.rapid else "feed", s.end) for s in contour.segments]
    assert [k for k, _ in got] == [k for k, _ in expected]
    assert [p for _, p in got] == [pytest.approx(p, abs=1e-12) for _, p in expected]


def test_goto_searches_its_own_program_forward_then_from_the_start():
    program = (
        "%\n:0100(MAIN, FANUC ISO PROGRAM NUMBER)\nG20 G90 F30\nG0 X0 Y0\n"
        "M98 P200\nN10 G1 X1 Y1\nGOTO10\nN10 G1 X2 Y1\nM30\n"
        "O0200(SUBPROGRAM)\nN5 #1=#1+1\nG91 G1 X0.1\nG90\nIF[#1LT3]GOTO5\nGOTO10\n"
        "G1 X9(NEVER)\nN10 M99\n%\n"
    )
    contour = parse_gcode(program, "goto.nc")
    # the subprogram steps X three times (GOTO5 back), GOTO10 finds its own N10 (M99),
    # not the main program's; the main program's GOTO10 finds the N10 after it first
    assert _ends(contour) == [(0.1, 0.0), (0.2, 0.0), (0.3, 0.0), (1.0, 1.0), (2.0, 1.0)]


def test_a_computed_goto_and_if_then():
    program = (
        "G20 G90 F30\nG0 X0 Y0\n#1=2\nIF[#1EQ2]THEN#5=30\nIF[#1EQ3]THEN#5=20\n"
        "GOTO[#5-10]\nN10 G1 X1\nN20 G1 X2\nN30 G1 Y1\nM30\n"
    )
    assert _ends(parse_gcode(program, "computed.nc")) == [(2.0, 0.0), (2.0, 1.0)]  # GOTO 20
    assert _ends(parse_gcode(program.replace("#1=2", "#1=3"), "computed.nc")) == [
        (1.0, 0.0),  # #5 = 20: GOTO 10
        (2.0, 0.0),
        (2.0, 1.0),
    ]


def test_macro_arguments_not_given_are_vacant():
    # rectangle-macro.nc: G65 P9010 X.4 Y.2 F20, then X.2 F30 with no Y: #25 EQ #0, so
    # IF THEN sets #25 = #24, a square
    path = FANUC / "rectangle-macro.nc"
    contour = hs.load_contour(path)
    assert _ends(contour) == [*_rectangle(0.4, 0.2), *_rectangle(0.2, 0.2)]
    assert [s.speed for s in contour.segments] == pytest.approx([20 / 60] * 4 + [30 / 60] * 4)
    # no F either: IF [#9 NE #0] GOTO10 is not taken, #9 = 10.
    text = path.read_text().replace("X0.2 F30.", "X0.2")
    assert parse_gcode(text, "m.nc").segments[-1].speed == pytest.approx(10 / 60)
    # no X: the macro raises its alarm, #3000 = 1; the control stops there
    with pytest.raises(hs.InputError) as alarm:
        parse_gcode(text.replace("X0.2", "Y0.3"), "m.nc")
    assert str(alarm.value) == (
        "m.nc: line 10: word '#3000': the program raises macro alarm 1 (#3000 = 1): a "
        "Fanuc control stops here"
    )


def _rectangle(width, height):
    return [(width, 0.0), (width, height), (0.0, height), (0.0, 0.0)]


def test_a_vacant_value_leaves_its_address_out_of_a_macros_block():
    # in a G65 macro an address whose value is vacant is left out (G1 X#24 Y#25 with no Y
    # argument moves X alone); elsewhere a parameter never set reads 0 (LinuxCNC), #0 is
    # left out anywhere, and #1 = #0 unsets #1
    program = (
        "G20 G90 F30\nG0 X0 Y0.5\nG65 P9100 X1\nG1 X2 Y#7\nG1 X3 Y#0\n#7=1\n#7=#0\n"
        "IF[#7EQ#0]GOTO10\nG1 X9\nN10 G1 X4\nM30\nO9100\nG1 X#24 Y#25\nM99\n"
    )
    assert _ends(parse_gcode(program, "v.nc")) == [(1.0, 0.5), (2.0, 0.0), (3.0, 0.0), (4.0, 0.0)]
    with pytest.raises(hs.InputError, match=r"line 3: word '#0=1': #0 is the vacant value"):
        parse_gcode("G20 F30\nG1 X1\n#0=1\n", "v.nc")


def test_a_macro_saves_and_restores_the_modes_through_fanuc_system_variables():
    # #4003 the distance mode (G90: 90), #5001 the current X in work coordinates, #4109 F
    program = (
        "%\nO1000\nG20 G90 F30.\nG54\nG0 X0 Y0\nG1 X1\nG65 P9020 X0.5\nG1 Y1\nM30\n"
        "O9020\n#33=#4003\n#32=#5001\n#30=#4109\nG91 G1 X#24 F[#30*2]\nG#33\n"
        "IF[[#5001-#32]NE#24]THEN#3000=2\nIF[#4014NE54]THEN#3000=3\nM99\n%\n"
    )
    contour = parse_gcode(program, "modes.nc")
    assert _ends(contour) == [(1.0, 0.0), (1.5, 0.0), (1.5, 1.0)]  # Y1: absolute again
    assert [s.speed for s in contour.segments] == pytest.approx([0.5, 1.0, 1.0])
    with pytest.raises(hs.InputError, match=r"word 'G#4001': #4001 \(the group 01 motion"):
        parse_gcode("G20 F30\nG1 X1\nIF[1]GOTO5\nN5 G81 X2 Z-1 R1\nG#4001\n", "m.nc")


def test_m99_p_returns_to_the_callers_sequence_number():
    program = (
        "%\nO0001\nG20 G90 F30\nG0 X0 Y0\nM98 P200\nG1 X5(SKIPPED: M99 P20)\nN20 G1 Y1\n"
        "#1=0\nN30 #1=#1+1\nG1 X[1+#1]\nIF[#1GE2]GOTO40\nM99 P30(IN THE MAIN PROGRAM: A JUMP)\n"
        "N40 M30\nO0200\nG1 X1\nM99 P20\n%\n"
    )
    assert _ends(parse_gcode(program, "m99.nc")) == [(1.0, 0.0), (1.0, 1.0), (2.0, 1.0), (3.0, 1.0)]
    with pytest.raises(hs.InputError, match=r"line 16: word 'P21': M99 P 21: no block N21"):
        parse_gcode(program.replace("M99 P20", "M99 P21"), "m99.nc")


@pytest.mark.parametrize(
    "body, message",
    [
        ("GOTO 20\n", "line 3: word 'GOTO 20': GOTO 20: no block N20 in this program"),
        ("IF[1EQ1]GOTO7\nN7 G1 X2\nO200\nN8 M99\n", None),  # runs: N7 is in the program
        ("GOTO 8\nM30\nO200\nN8 M99\n", "word 'GOTO 8': GOTO 8: no block N8 in this program"),
        ("GOTO [1.5]\n", "word 'GOTO [1.5]': GOTO 1.5: a sequence number is a whole number"),
        (
            "GOTO 10\nWHILE[1]DO1\nN10 G1 X2\nEND1\n",
            "line 3: word 'GOTO 10': GOTO 10 enters the loop DO1 of line 4",
        ),
        (
            "WHILE[1]DO1\nWHILE[1]DO2\nEND1\nEND2\n",
            "line 5: word 'END1': END1 closes the DO1 of line 3 across the DO2 of line 4",
        ),
        (
            "WHILE[1]DO1\nWHILE[1]DO1\nEND1\nEND1\n",
            "line 4: word 'WHILE[1]DO1': DO1 inside the loop DO1 of line 3",
        ),
        ("WHILE[1]DO4\nEND4\n", "line 3: word 'WHILE[1]DO4': a loop's number"),
        ("END2\n", "line 3: word 'END2': END2 without its DO2"),
        ("DO1\nG1 X2\n", "line 3: word 'DO1': DO1 has no END1 in its program"),
        ("DO1\nG1 X2\nO200\nEND1\n", "line 3: word 'DO1': DO1 has no END1 in its program"),
        ("WHILE[1]\n", "line 3: word 'WHILE[1]': WHILE [condition] needs DO"),
        ("IF #1 EQ 1 GOTO 10\n", "line 3: word 'IF #1 EQ 1 GOTO 10': IF needs a [condition]"),
        ("IF[1]G1 X2\n", "line 3: word 'IF[1]G1 X2': IF [condition] needs GOTO n or THEN"),
        ("IF[1]THEN G1 X2\n", "IF [condition] THEN takes an assignment"),
        ("IF[1]THEN#1=1 X2\n", "line 3: word 'IF[1]THEN#1=1 X2': THEN takes one assignment"),
        ("IF[1/0]GOTO3\n", "line 3: word 'IF[1/0]GOTO3': division by zero"),
        ("GOTO10 X1\n", "line 3: word 'GOTO10 X1': cannot read 'X1' after the statement"),
    ],
)
def test_fanuc_statements_are_refused_where_the_control_stops(body, message):
    program = "G20 F30\nG1 X1\n" + body
    if message is None:
        parse_gcode(program, "macro.nc")
        return
    with pytest.raises(hs.InputError) as refused:
        parse_gcode(program, "macro.nc")
    assert str(refused.value).startswith("macro.nc: line ")
    assert message in str(refused.value)


@pytest.mark.parametrize(
    "number", ["O7997A", "O7997A(TITLE)", ":1234", "O0001", "O1001", "OPART_7"]
)
def test_program_number_spellings_that_controls_accept(number):
    contour = parse_gcode(f"%\n{number}\nG20 G90 F30\nG0 X0 Y0\nG1 X1\nM30\n%\n", "p.nc")
    assert _ends(contour) == [(1.0, 0.0)]


def test_a_subprogram_numbered_o0200_is_called_by_m98_p200():
    program = "%\nO0001\nG20 G90 F30\nG0 X0 Y0\nM98 P200 L2\nM30\nO0200\nG91 G1 X0.5\nM99\n%\n"
    assert _ends(parse_gcode(program, "p.nc")) == [(0.5, 0.0), (1.0, 0.0)]


@pytest.mark.parametrize("switches", [(0,), (10,), ("a",), (1.5,), (True,)])
def test_block_skip_switches_are_1_to_9(switches):
    with pytest.raises(hs.InputError, match=r"block_skip: the block-skip switches are numbered"):
        parse_gcode("G20 F30\nG1 X1\n", block_skip=switches)


def test_the_block_skip_option_reaches_every_command_that_reads_a_program(cli, tmp_path):
    program = tmp_path / "skip.nc"
    program.write_text("G20 G90 F30\nG0 X0 Y0\nG1 X0.2\n/2 G1 Y0.2\nG1 X0\nM2\n")
    without = tmp_path / "without.nc"  # the program as switch 2 leaves it
    without.write_text("G20 G90 F30\nG0 X0 Y0\nG1 X0.2\nG1 X0\nM2\n")
    out = tmp_path / "t.csv"

    def cycle_time(path, *before):
        plan = ("plan", path, "--accel", "20", "--jerk", "500", "--out", out, "--json")
        result = cli(*before, *plan)
        assert result.returncode == 0, result.stderr
        return json.loads(result.stdout)["cycle_time_s"]

    assert cycle_time(program, "--block-skip", "2") == cycle_time(without)
    # a command that reads its --contour in the library (evaluate's Simulation): a line
    # the switch skips is not read
    bad_line = tmp_path / "bad-line.nc"
    bad_line.write_text("G20 G90 F30\nG0 X0 Y0\nG1 X1\n/1 G1 X2 Q7\nG1 Y1\nM2\n")
    evaluate = ("evaluate", "--design", "A", "--contour", bad_line)
    refused = cli(*evaluate)
    assert refused.returncode == 2 and "line 4: word 'Q7'" in refused.stderr
    assert cli("--block-skip", "1", *evaluate).returncode == 0
    bad = cli("--block-skip", "0", *evaluate)
    assert bad.returncode == 2 and bad.stderr.startswith("error: --block-skip: ")


# --- outside the timing: named in a notice -------------------------------------------------
def _read(text: str, name: str = "t.nc"):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        contour = parse_gcode(text, name)
    return contour, [str(w.message) for w in caught if issubclass(w.category, Notice)]


RAPID_HOLE = 1 / 2 + 2 / 5 + 0.2  # 1 in at 2 in/s with 5 in/s^2: past the 0.8 in ramp; settle
DRILL = 0.6 / (5 / 60) + 0.6 / 2  # R0.1 to Z-0.5 at F5, back at the rapid speed


def test_a_drilling_cycle_after_the_last_feed_move_is_named_with_its_seconds():
    program = "G20 G17 G90 F24\nG0 X0 Y0\nG1 X1\nG81 X2 Y0 Z-0.5 R0.1 F5\nX3\nG80\nG0 Z1\nM30\n"
    contour, notices = _read(program)
    assert contour.duration == pytest.approx(1 / 0.4)  # the contour is the one feed move
    # two holes; then Z from the cycles' retract to R (G98: the higher of Z0 and R0.1) to 1
    seconds = 2 * (RAPID_HOLE + DRILL) + 2 * math.sqrt(0.9 / 5)
    message = (
        "t.nc: after the last XY feed move (line 3) the program runs canned cycle G81 "
        f"(lines 4-5), moves along Z (line 7): {seconds:.4g} s not in the contour or its timing"
    )
    assert notices == [message] and contour.notices == (message,)


def test_the_notice_reaches_evaluate_and_plan_output_and_their_json(cli, tmp_path):
    path = tmp_path / "drill.nc"
    path.write_text("G20 G17 G90 F24\nG0 X0 Y0\nG1 X1\nG81 X2 Y0 Z-0.5 R0.1 F5\nM30\n")
    message = (
        f"{path}: after the last XY feed move (line 3) the program runs canned cycle G81 "
        f"(line 4): {RAPID_HOLE + DRILL:.4g} s not in the contour or its timing"
    )
    evaluated = cli("evaluate", "--design", "A", "--contour", path, "--json")
    assert evaluated.returncode == 0, evaluated.stderr
    assert json.loads(evaluated.stdout)["notices"] == [message]
    assert evaluated.stderr == f"notice: {message}\n"
    plan = ("plan", path, "--accel", "20", "--jerk", "500", "--out", tmp_path / "t.csv")
    planned = cli(*plan, "--json")
    assert planned.returncode == 0 and message in json.loads(planned.stdout)["notices"]
    printed = cli(*plan)
    assert printed.returncode == 0 and f"notice: {message}\n" in printed.stderr


def test_canned_cycles_dwells_and_z_moves_between_feed_moves_are_timed():
    base = "G20 G90 F30\nG0 X0 Y0\nG1 X1\n{}G1 Y1\nM2\n"  # two 1 in moves at 0.5 in/s
    assert parse_gcode(base.format(""), "t.nc").duration == pytest.approx(4.0)
    extra = {
        "G1 Z-0.1 F6\nF30\n": 0.1 / 0.1,  # a Z feed move holds for its time
        "G0 Z0.5\n": 2 * math.sqrt(0.5 / 5),  # a Z rapid: within its ramp (0.8 in)
        "G81 Z-0.5 R0.1 F5\nG80\nF30\n": DRILL,  # a cycle where the tool is
        "G4 P2\n": 2.0,
        "G33.1 Z-0.25 K0.05 S600\n": 2 * 0.25 / (0.05 * 10),  # a rigid tap, down and back
    }
    for block, seconds in extra.items():
        contour, notices = _read(base.format(block))
        assert contour.duration == pytest.approx(4.0 + seconds), block
        assert notices == [], block


def test_a_dwell_right_after_the_last_feed_move_is_timed():
    contour, notices = _read("G20 G90 F30\nG0 X0 Y0\nG1 X1\nG4 P1.5\nM2\n")
    assert contour.duration == pytest.approx(2.0 + 1.5) and notices == []


def test_drilling_before_the_first_feed_move_is_named_positioning_is_not():
    program = (
        "G20 G90 F30\nG0 X0 Y0 Z0.5\nG81 X0.5 Z-0.5 R0.1 F5\nG80\nG0 X0 Y0\nG0 Z0.1\n"
        "G1 Z-0.1 F10\nF30\nG1 X1\nM2\n"
    )
    contour, notices = _read(program)
    hole = 2 * math.sqrt(0.5 / 5) + 0.2  # 0.5 in: within the rapid's ramp; settle
    assert notices == [
        "t.nc: before the first XY feed move (line 9) the program runs canned cycle G81 "
        f"(line 3): {hole + DRILL:.4g} s not in the contour or its timing (the rapids and Z "
        "moves there, which position the tool, are left out too)"
    ]
    assert contour.duration == pytest.approx(2.0)


def test_only_positioning_before_the_first_feed_move_needs_no_notice():
    _, notices = _read("G20 G90\nG0 X0 Y0\nG0 Z0.1\nG1 Z-0.1 F5\nG1 X1 F30\nM2\n")
    assert notices == []


def test_a_program_stop_for_the_operator_is_named():
    _, notices = _read("G20 G90 F30\nG0 X0 Y0\nG1 X1\nM0\nG1 Y1\nM60\nG1 X0\nM1\nM2\n")
    assert notices == [
        "t.nc: lines 4, 6: M0/M60 stop the program until the operator goes on; the wait is "
        "not in the timing"
    ]


def test_o_word_blocks_refuse_a_second_else_and_text_after_a_bare_keyword():
    head = "G20 F30\nG1 X1\no1 if [1]\nG1 X2\no1 else\nG1 X3\n"
    cases = {
        head + "o1 else\nG1 X4\no1 endif\n": (
            "line 7: word 'o1': 'o1 else' after the 'o1 else' of line 5: an if has one else"
        ),
        head + "o1 elseif [1]\nG1 X4\no1 endif\n": (
            "line 7: word 'o1': 'o1 elseif' after the 'o1 else' of line 5"
        ),
        "G20 F30\nG1 X1\no1 if [1]\no1 else G1 X3\no1 endif\n": (
            "line 4: word 'o1': 'o1 else' takes nothing after it, got 'G1 X3'"
        ),
        "G20 F30\no2 while [0]\no2 endwhile [1]\n": (
            "line 3: word 'o2': 'o2 endwhile' takes nothing after it, got '[1]'"
        ),
    }
    for program, message in cases.items():
        with pytest.raises(hs.InputError, match=re.escape(message)):
            parse_gcode(program, "flow.nc")
