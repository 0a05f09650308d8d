"""G-code programs, contour files with rapids, any contour, per-axis machines."""

import ast
import json
import math
import os
import re
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import hydroservo as hs
from hydroservo.motion import loaders
from hydroservo.motion.gcode.interpreter import Interpreter, parse_gcode
from hydroservo.motion.segments import Arc, Line
from hydroservo.scoring.path_error import REACH_MIN, nearest_point

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
SAMPLES = Path(__file__).parents[1] / "data" / "gcode"  # programs written here, see README there
# LinuxCNC's nc_files samples (GPL-2.0) are not shipped with the project: a developer's
# checkout has them beside it, in the project's shared folder (its gcode/README.md says
# where they came from), or HYDROSERVO_LINUXCNC_SAMPLES names their folder. A user's clone
# has none: the tests that read them skip, and the project's own programs of the same
# features (tests/data/gcode) are tested in every clone.
LINUXCNC_SAMPLES = Path(
    os.environ.get("HYDROSERVO_LINUXCNC_SAMPLES") or ROOT.parent.joinpath("shared", "gcode")
)
needs_linuxcnc_samples = pytest.mark.skipif(
    not all((LINUXCNC_SAMPLES / name).is_file() for name in ("comp.ngc", "square_spiral.ngc")),
    reason=f"LinuxCNC's GPL samples comp.ngc and square_spiral.ngc are not shipped with the "
    f"project and are not in {LINUXCNC_SAMPLES} (set HYDROSERVO_LINUXCNC_SAMPLES to their folder)",
)


def test_paper_contour_as_gcode_matches_the_builtin_one(cli):
    result = cli(
        "evaluate",
        "--design",
        str(hs.io.files.resolve("A", "designs")),
        "--contour",
        str(EXAMPLES / "paper.nc"),
        "--index",
        "paper",
        "--json",
    )
    assert result.returncode == 0, result.stderr
    builtin = hs.evaluate("A").index
    assert json.loads(result.stdout)["index"] == pytest.approx(builtin, rel=1e-3)
    for name in ("paper-mm.nc", "paper-incremental.nc"):
        assert hs.evaluate("A", contour=EXAMPLES / name).index == pytest.approx(builtin, rel=1e-3)


def test_gcode_contour_has_table_2_sides():
    g = hs.load_contour(EXAMPLES / "paper.nc")
    assert g.overshoot_sides.tolist() == hs.load_contour("paper").overshoot_sides.tolist()


NEEDS_RADIUS = "give --tool-radius R (in) or --tool-table FILE with a line "
REFUSALS = {
    # (program, --tool-radius or None): the refusal after the path
    (SAMPLES / "pocket-compensation.ngc", None): (
        "line 11: word 'g41': cutter compensation needs the radius of tool 2 (word 'd2'): "
        + NEEDS_RADIUS
        + "'T2 D<diameter>'"
    ),
    # with the radius its two XY passes read (see the test below); its G18 arc is refused:
    # its R is too small for its end points in the XZ plane
    (SAMPLES / "pocket-compensation.ngc", 0.05): (
        "line 20: word 'r.3': arc radius does not fit its end points (radius 0.3 in, chord "
        "1.04403 in)"
    ),
    (SAMPLES / "slot-both-sides.ngc", None): (
        "line 11: word 'g42': cutter compensation needs the radius of tool 1 (word 'd1'): "
        + NEEDS_RADIUS
        + "'T1 D<diameter>'"
    ),
    (SAMPLES / "spiral-of-rapids.ngc", None): (
        "line 3: word 'Z-.1': the only feed moves are along Z; nothing in the XY plane to "
        "contour (lines 4-11 are rapid moves G0)"
    ),
}
# LinuxCNC's nc_files samples (GPL-2.0), read where they lie, not copied (see above).
LINUXCNC_REFUSALS = {
    (LINUXCNC_SAMPLES / "comp.ngc", None): (
        "line 10: word 'g42': cutter compensation needs the radius of tool 1 (word 'd1'): "
        + NEEDS_RADIUS
        + "'T1 D<diameter>'"
    ),
    (LINUXCNC_SAMPLES / "square_spiral.ngc", None): (
        "line 4: word 'Z-.19': the only feed moves are along Z; nothing in the XY plane to "
        "contour (lines 5-26 are rapid moves G0)"
    ),
}


def _case_id(case):
    return f"{case[0].name}-r{case[1]}" if case[1] else case[0].name


@pytest.mark.parametrize("case", list(REFUSALS), ids=_case_id)
def test_real_programs_are_refused_at_their_line_and_word(case, cli):
    _refused_at_its_line_and_word(case, REFUSALS[case], cli)


@needs_linuxcnc_samples
@pytest.mark.parametrize("case", list(LINUXCNC_REFUSALS), ids=_case_id)
def test_linuxcnc_samples_are_refused_at_their_line_and_word(case, cli):
    _refused_at_its_line_and_word(case, LINUXCNC_REFUSALS[case], cli)


def _refused_at_its_line_and_word(case, refusal, cli):
    path, radius = case
    with pytest.raises(hs.InputError) as refused:
        hs.load_contour(path, tool_radius=radius)
    assert str(refused.value) == f"{path}: {refusal}"
    extra = () if radius is None else ("--tool-radius", str(radius))
    result = cli("evaluate", "--design", "A", "--contour", path, *extra)
    assert (result.returncode, result.stdout) == (2, "")
    assert result.stderr == f"error: {path}: {refusal}\n"


def test_the_first_pass_of_a_program_reads_as_its_drawing():
    # pocket-compensation.ngc up to its first G41: right 0.3 in, up 0.7 in, a G3 R.3 quarter
    # circle to (-.1, .7) (centre (-.1, .4) to the left of the chord), left to x = -.6; F24.
    text = (SAMPLES / "pocket-compensation.ngc").read_text().splitlines()
    contour = parse_gcode("\n".join(text[:9]), "first-pass.ngc")
    assert [type(s) for s in contour.segments] == [Line, Line, Arc, Line]
    assert [s.end for s in contour.segments] == [(0.2, -0.3), (0.2, 0.4), (-0.1, 0.7), (-0.6, 0.7)]
    arc = contour.segments[2]
    assert arc.direction == "ccw" and arc.center == pytest.approx((-0.1, 0.4), abs=1e-15)
    assert arc.sweep == pytest.approx(math.pi / 2)
    assert all(s.speed == 0.4 and not s.rapid for s in contour.segments)  # 24 in/min
    assert contour.segments[0].start == (-0.1, -0.3)  # from where the g0 left the tool


def _ends(contour):
    return [(type(s).__name__, pytest.approx(s.end, abs=1e-12)) for s in contour.segments]


def test_the_compensated_pass_is_the_tool_centre_path():
    # pocket-compensation.ngc with --tool-radius 0.05, up to its G18 part: the first pass as
    # written, a rapid back, then the G41 pass offset to its left by r = 0.05 in.
    text = (SAMPLES / "pocket-compensation.ngc").read_text().splitlines()
    contour = parse_gcode("\n".join(text[:16]), "pocket.ngc", tool_radius=0.05)
    segs = contour.segments
    assert [s.end for s in segs[:4]] == [(0.2, -0.3), (0.2, 0.4), (-0.1, 0.7), (-0.6, 0.7)]
    assert segs[4].rapid and segs[4].end == (-0.1, -0.3)
    comp = segs[5:]
    # entry (G41 block): from the uncompensated start straight to the line's end moved up
    # by r, (0.2, -0.25), trimmed where it meets the next offset line x = 0.15 (inside corner)
    y_trim = -0.3 + 0.05 * 0.25 / 0.3  # the entry line's height at x = 0.15
    assert _ends(contour)[5:] == [
        ("Line", (0.15, y_trim)),
        ("Line", (0.15, 0.4)),  # x = 0.2 - r: the tool inside the pocket edge
        ("Arc", (-0.1, 0.65)),  # the G3 R.3 arc, tool inside it: radius 0.3 - r
        ("Line", (-0.6, 0.65)),  # y = 0.7 - r, to the program's end (no move after G40)
    ]
    assert comp[0].start == (-0.1, -0.3)
    assert comp[2].center == pytest.approx((-0.1, 0.4)) and comp[2].radius == pytest.approx(0.25)
    assert all(s.speed == 0.4 and not s.rapid for s in comp)


@needs_linuxcnc_samples
def test_linuxcnc_comp_sample_passes_on_each_side():
    # comp.ngc's XY part (lines 1-22): the pass as written, then G42 D1 and G41 D1 passes of
    # the same outline with a tool of diameter 0.1 in (its tool table) on either side.
    lines = (LINUXCNC_SAMPLES / "comp.ngc").read_text().splitlines()[:22]
    contour = parse_gcode("\n".join(lines), "comp.ngc", tool_table={1: 0.1})
    r, c = 0.05, 0.05 / math.sqrt(2)
    assert _ends(contour) == [
        ("Line", (0.0, 0.0)),
        ("Line", (0.0, 1.0)),
        ("Arc", (-0.25, 1.25)),
        ("Line", (-0.5, 1.25)),
        ("Line", (-0.2, -0.2)),  # rapid back
        # G42: the entry (-.2,-.2) -> (0,0) ends moved right by r; the turn up is an outside
        # corner under G42: an arc of radius r about (0, 0); the G3 arc grows by r
        ("Line", (c, -c)),
        ("Arc", (r, 0.0)),
        ("Line", (r, 1.0)),
        ("Arc", (-0.25, 1.25 + r)),
        ("Line", (-0.5, 1.25 + r)),
        # G40 then the rapid to (.2, -.2): the exit move, from the offset point
        ("Line", (0.2, -0.2)),
        # G41 from (.2, -.2): the mirror image, then to the program's end
        ("Line", (-c, -c)),
        ("Arc", (-r, 0.0)),
        ("Line", (-r, 1.0)),
        ("Arc", (-0.25, 1.25 - r)),
        ("Line", (-0.5, 1.25 - r)),
    ]
    segs = contour.segments
    assert segs[10].rapid and segs[10].start == pytest.approx((-0.5, 1.25 + r))
    assert segs[6].direction == "ccw" and segs[6].center == (0.0, 0.0)  # G42 corner: ccw
    assert segs[12].direction == "cw" and segs[12].center == (0.0, 0.0)  # G41 corner: cw


def test_the_slot_program_passes_on_each_side():
    # slot-both-sides.ngc's XY part (lines 1-23): up from (0, -.4) to the origin, along X to
    # (.6, 0), a G2 R.3 quarter circle about (.6, -.3) to (.9, -.3), down to (.9, -.5); then
    # the same with G42 D1 and G41 D1, tool 1 of diameter 0.1 in (r = .05).
    lines = (SAMPLES / "slot-both-sides.ngc").read_text().splitlines()[:23]
    contour = parse_gcode("\n".join(lines), "slot.ngc", tool_table={1: 0.1})
    r = 0.05
    # G42's entry: from (0, -.4) towards its end moved right by r, (r, 0), trimmed where it
    # meets the next offset line y = -r (the turn from up to along X is an inside corner on
    # the right): at t = (.4 - r) / .4 of the way
    x_trim = r * (0.4 - r) / 0.4
    assert _ends(contour) == [
        ("Line", (0.0, 0.0)),
        ("Line", (0.6, 0.0)),
        ("Arc", (0.9, -0.3)),
        ("Line", (0.9, -0.5)),
        ("Line", (0.0, -0.4)),  # rapid back
        ("Line", (x_trim, -r)),
        ("Line", (0.6, -r)),  # y = -r: the tool on the right of +X
        ("Arc", (0.9 - r, -0.3)),  # inside the G2 arc: radius .3 - r
        ("Line", (0.9 - r, -0.5)),
        ("Line", (0.0, -0.4)),  # G40, then the rapid: the exit move from the offset point
        # G41: the entry ends moved left, (-r, 0); the turn is an outside corner on the
        # left: an arc of radius r about the origin; outside the G2 arc: radius .3 + r
        ("Line", (-r, 0.0)),
        ("Arc", (0.0, r)),
        ("Line", (0.6, r)),
        ("Arc", (0.9 + r, -0.3)),
        ("Line", (0.9 + r, -0.5)),
    ]
    segs = contour.segments
    assert segs[4].rapid and segs[9].rapid and segs[9].start == pytest.approx((0.9 - r, -0.5))
    assert segs[11].direction == "cw" and segs[11].center == (0.0, 0.0)
    assert segs[7].radius == pytest.approx(0.3 - r) and segs[13].radius == pytest.approx(0.3 + r)
    assert all(s.speed == 0.5 for s in segs if not s.rapid)  # f30 on its own line


def test_the_slot_program_runs_with_a_tool_radius_its_xz_part_as_its_projection():
    # slot-both-sides.ngc's G18 part (line 24 on): the same slot in the XZ plane, its G42
    # and G41 passes compensated in the (Z, X) plane, run as their projection on X (Y0).
    r = 0.05
    segs = hs.load_contour(SAMPLES / "slot-both-sides.ngc", tool_radius=r).segments
    xz = next(i for i, s in enumerate(segs) if s.rapid and s.end == (0.0, 0.0))
    assert segs[xz].start == pytest.approx((0.9 + r, -0.5))  # the G41 pass's exit
    part = segs[xz + 1 :]
    assert all(s.start[1] == s.end[1] == 0.0 for s in part)
    passes = [i for i, s in enumerate(part) if s.rapid]
    assert len(passes) == 2  # as written, G42, G41
    g42, g41 = part[passes[0] + 1 : passes[1]], part[passes[1] + 1 :]
    # the entry along +Z at X0: G42 puts the tool at X -r (right of +Z in the (Z, X)
    # plane); G41 at +r, trimmed where it meets z = -r (an inside corner): x = r * .35/.4
    assert g42[0].end[0] == pytest.approx(-r) and g41[0].end[0] == pytest.approx(r * 0.875)
    # the last move, along -Z at X.9: the tool at X .9 + r (G42) and .9 - r (G41)
    assert g42[-1].end[0] == pytest.approx(0.9 + r) and g41[-1].end[0] == pytest.approx(0.9 - r)


@pytest.mark.parametrize(
    "text, message",
    [
        # a slot 0.1 in wide for a tool 0.2 in across: the pass across it has no room
        (
            "G20 F30\nG0 X0 Y0\nG41 G1 X1 Y0\nG1 Y0.1\nG1 X0\nG40 G1 X-1\n",
            "p.nc: line 5: word 'G1': cutter compensation: gouge: the tool (radius 0.1 in) "
            "does not fit in the inside corner at the start of this segment",
        ),
        (
            "G20 F30\nG0 X0 Y0\nG41 G1 X1 Y0\nG1 Y1\nG40 G2 X0 Y0 R1\n",
            "p.nc: line 5: word 'G2': the move after G40 (cutter compensation off) must be a "
            "straight line (G0/G1)",
        ),
        ("G20 F30\nG41\nG42 G1 X1\n", "line 3: word 'G42': cutter compensation is already on"),
        ("G20 F30\nG41\nG81 X1 R1 Z0\n", "line 3: word 'G81': canned cycles with cutter comp"),
        ("G20 F30\nG41\nG28\n", "line 3: word 'G28': G28 with cutter compensation on"),
        ("G20 F30\nG41 D1.5\n", "line 2: word 'D1.5': D must be a tool number"),
        ("G20 F30\nG41.1\n", "line 2: word 'G41.1': G41.1 needs a D word: the tool diameter"),
        ("G20 F30\nG1 X1 D1\n", "line 2: word 'D1': unknown word 'D1' here"),
    ],
)
def test_compensation_refusals_name_the_line_and_word(text, message):
    with pytest.raises(hs.InputError, match=re.escape(message)):
        parse_gcode(text, "p.nc", tool_radius=0.1)


def test_a_missing_tool_radius_says_how_to_give_it():
    with pytest.raises(hs.InputError) as refused:
        parse_gcode("G20 F30\nG0 X0 Y0\nG42 G1 X1\nG1 Y1\n", "p.nc")
    assert str(refused.value) == (
        "p.nc: line 3: word 'G42': cutter compensation needs the radius of the tool: give "
        "--tool-radius R (in) or --tool-table FILE"
    )
    # a table without that tool: the same, naming the table line to add
    with pytest.raises(hs.InputError, match=re.escape("tool 3 (word 'D3')")):
        parse_gcode("G20 F30\nG41 D3 G1 X1\nG1 Y1\n", "p.nc", tool_table={1: 0.25})


def test_radius_zero_d0_and_diameter_words():
    program = "G20 F30\nG0 X0 Y0\n{} G1 X1 Y0\nG1 Y1\nG40 G1 X0\n"
    plain = parse_gcode(program.format(""), "p.nc").segments
    assert parse_gcode(program.format("G41 D0"), "p.nc", tool_radius=0.1).segments == plain
    assert parse_gcode(program.format("G42"), "p.nc", tool_radius=0.0).segments == plain
    # G41.1 D: the diameter in program units (5.08 mm = 0.2 in: r = 0.1 in); the table
    # entry for a D tool number wins over --tool-radius
    mm = "G21 F300\nG0 X0 Y0\nG41.1 D5.08 G1 X25.4 Y0\nG1 Y25.4\nG40 G1 X0\n"
    by_table = program.format("G41 D2")
    for contour in (
        parse_gcode(mm, "p.nc"),
        parse_gcode(by_table, "p.nc", tool_radius=0.3, tool_table={2: 0.2}),
    ):
        assert _ends(contour) == [("Line", (0.9, 0.09)), ("Line", (0.9, 1.0)), ("Line", (0, 1))]


def test_tool_table_reads_linuxcnc_lines(tmp_path, cli):
    from hydroservo.motion.tool_table import parse_tool_table, read_tool_table

    text = "T1 P1 D0.25 Z+1.0 ;quarter-inch end mill\n\n;spare\nT2 P2 D.1\nt3 p3\n"
    assert parse_tool_table(text) == {1: 0.25, 2: 0.1, 3: 0.0}
    table = tmp_path / "tool.tbl"
    table.write_text(text)
    assert read_tool_table(table) == {1: 0.25, 2: 0.1, 3: 0.0}
    for bad, message in [
        ("P1 D0.25\n", "t.tbl: line 1: a tool line needs a T word"),
        ("T1 D0.25\nT1 D0.5\n", "t.tbl: line 2: word 'T1': tool 1 given twice"),
        ("T1 D-0.25\n", "t.tbl: line 1: word 'D-0.25': the diameter must be >= 0"),
        ("T1 D0.25 K3\n", "t.tbl: line 1: word 'K3': cannot read it as a tool word"),
        ("T1.5 D0.25\n", "t.tbl: line 1: word 'T1.5': the tool number must be"),
    ]:
        with pytest.raises(hs.InputError, match=re.escape(message)):
            parse_tool_table(bad, "t.tbl")
    # the CLI: --tool-table for D words; the options apply to G-code programs only
    program = tmp_path / "p.nc"
    program.write_text("G20 F30\nG0 X0 Y0\nG41 D1 G1 X1 Y0\nG1 Y1\nG40 G1 X0\nM2\n")
    result = cli("evaluate", "--design", "A", "--contour", program, "--tool-table", table, "--json")
    assert result.returncode == 0, result.stderr
    result = cli("evaluate", "--design", "A", "--tool-radius", "0.1")
    assert (result.returncode, result.stderr) == (
        2,
        "error: --tool-radius: applies to G-code programs only, not to paper\n",
    )


@pytest.mark.parametrize(
    "command",
    ["evaluate", "anticipate", "calibrate", "reproduce", "sensitivity", "optimize", "plan"],
)
def test_every_contour_command_takes_the_tool_options(command, cli, tmp_path):
    # checked before anything runs: the options apply to a G-code --contour only
    out = tmp_path / ("out.csv" if command == "plan" else "out")
    extra = () if command == "evaluate" else ("--out", out)
    first = ("paper",) if command == "plan" else ("--design", "B")
    result = cli(command, *first, "--tool-radius", "0.1", *extra)
    assert (result.returncode, result.stderr) == (
        2,
        "error: --tool-radius: applies to G-code programs only, not to paper\n",
    )
    assert not out.exists()


@pytest.mark.parametrize(
    "text, message",
    [
        ("G20\nG1 X1 F10 Q5\n", "line 2: word 'Q5': unknown word"),
        ("G20\nG1 X1\n", "line 2: word 'G1': feed move without a feed rate"),
        ("G20\nG1 X0 Y0 F10\nG2 X1 Y0 I0.2 J0\n", "line 3: word 'I0.2': arc radius does not fit"),
        ("G20\nG1 X0 Y0 F10\nG2 X1 Y0 R0.2\n", "line 3: word 'R0.2': arc radius does not fit"),
        ("G20 G0 X1\nG38.2 X2 F5\n", "line 2: word 'G38.2': a probing move in X or Y ends"),
        ("G20 G19 F5\nG41 D1\n", "line 2: word 'G41': cutter compensation in the YZ plane"),
        ("G20\nG1 X1 F10\nG42 D1\n", "line 3: word 'G42': cutter compensation needs the radius"),
        ("G20\nG1 X#<nope> F10\n", "line 2: word 'X#<nope>': parameter #<nope> is not defined"),
        ("G20\nG1 X[1+] F10\n", "line 2: word 'X[1+]': malformed"),
        ("G20\nG0 X1\n", "no feed moves"),
    ],
)
def test_bad_programs_name_the_line_and_word(text, message):
    with pytest.raises(hs.InputError, match=re.escape(message)):
        parse_gcode(text, "prog.nc")


def test_a_new_code_is_a_handler_and_a_table_entry():
    # How a code gets in: a G4-like code (G39, unsupported) taking a P word, on a subclass.
    program = "G20 G1 X0.1 F24\nG39 P0.5\nG1 Y0.1\n"
    with pytest.raises(hs.InputError, match="line 2: word 'G39': unknown or unsupported"):
        parse_gcode(program, "p.nc")
    seen = []

    class Dwelling(Interpreter):
        G_CODES: ClassVar = {
            **Interpreter.G_CODES,
            39: lambda interp, block, word: seen.append(
                (block.number, block.value("P"), interp.state.position)
            ),
        }
        CODE_WORDS: ClassVar = {**Interpreter.CODE_WORDS, 39: "P"}

    contour = Dwelling("p.nc").run(program)
    assert seen == [(2, 0.5, (0.1, 0.0))]
    assert [s.end for s in contour.segments] == [(0.1, 0.0), (0.1, 0.1)]
    refusal = "line 2: word 'P0.5': unknown word 'P0.5' here"  # P only with G39 (or G4, G64)
    with pytest.raises(hs.InputError, match=re.escape(refusal)):
        Dwelling("p.nc").run(program.replace("G39 P0.5", "G1 P0.5"))


def test_bad_program_through_the_cli(tmp_path, cli):
    path = tmp_path / "bad.nc"
    path.write_text("G20 G90\nN10 G1 X0.1 F24\nN20 G1 X0.2 Y0.1 E3\n")
    result = cli("evaluate", "--design", "A", "--contour", str(path))
    assert result.returncode == 2
    assert "line 3: word 'E3'" in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_dialect_lowercase_no_spaces_comments_numbers_expressions():
    a = parse_gcode(
        "%\nn1 g20 g90 (units)\ng0x0y0\nf24 ; feed\ng1x[0.1*2]y0\nG01 X0.2 Y0.1\nm30\n%\n"
    )
    assert [s.end for s in a.segments] == [(0.2, 0.0), (0.2, 0.1)]
    assert a.segments[0].speed == pytest.approx(0.4)


def test_r_arcs_take_the_short_or_long_way():
    short = parse_gcode("G20 G0 X0 Y0\nG2 X0.2 Y0 R0.1 F24\n").segments[0]
    long = parse_gcode("G20 G0 X0 Y0\nG2 X0.1 Y0.1 R-0.1 F24\n").segments[0]
    assert short.sweep == pytest.approx(math.pi) and long.sweep == pytest.approx(1.5 * math.pi)


def test_rapid_between_passes_is_not_counted():
    two = parse_gcode("G20 G0 X0 Y0\nG1 X0.2 F24\nG0 X0.2 Y0.1\nG1 X0 F24\n")
    assert [s.rapid for s in two.segments] == [False, True, False]
    ev = hs.evaluate("B", contour=two)
    assert ev.completed
    t0, t1 = two.times[1], two.times[2]
    on_rapid = (ev.trace.t >= t0) & (ev.trace.t < t1)
    assert np.all(ev.trace.path_error[on_rapid] == 0.0)
    assert ev.max_abs_error < 0.01


def test_slot_error_does_not_jump_to_the_other_pass():
    ev = hs.evaluate("B", contour=EXAMPLES / "slot.nc")
    assert ev.completed and ev.max_abs_error < 0.002  # the passes are 0.1 in apart


@pytest.mark.parametrize("name", ["rounded-rectangle", "circle", "slot", "star"])
def test_examples_run(name):
    ev = hs.evaluate("B", contour=EXAMPLES / f"{name}.nc", index="reversals")
    assert ev.completed and math.isfinite(ev.index)


@pytest.mark.slow
def test_optimize_and_anticipate_run_on_a_gcode_example(tmp_path, cli):
    contour = str(EXAMPLES / "rounded-rectangle.nc")
    opt = cli(
        "optimize",
        "--design",
        "A",
        "--contour",
        contour,
        "--index",
        "reversals",
        "--max-evals",
        "40",
        "--out",
        str(tmp_path / "o"),
        "--json",
    )
    assert opt.returncode == 0, opt.stderr
    assert json.loads(opt.stdout)["success"]
    ant = cli(
        "anticipate",
        "--design",
        "B",
        "--contour",
        contour,
        "--no-robust",
        "--out",
        str(tmp_path / "a"),
        "--json",
    )
    assert ant.returncode == 0, ant.stderr
    data = json.loads(ant.stdout)
    assert data["with"]["index"] < data["without"]["index"]


def test_reversal_windows_reproduce_the_paper_x_window():
    assert hs.evaluate("A", index="reversals").terms["f4"] == pytest.approx(
        hs.evaluate("A").terms["f4"], rel=1e-4
    )


def test_per_axis_machine(tmp_path):
    text = hs.io.files.resolve("paper", "machines").read_text()
    path = tmp_path / "m.toml"
    path.write_text(text + "\n[y]\nJL = 0.03\nTF = 30.0\n")
    machine = hs.load_machine(path)
    assert machine.x.JL == 0.0183 and machine.y.JL == 0.03 and machine.y.TF == 30.0
    paper = hs.evaluate("A")
    both = hs.evaluate("A", machine=machine)
    assert both.index != paper.index
    assert np.allclose(both.trace.x[:400], paper.trace.x[:400])  # x axis unchanged
    assert not np.allclose(both.trace.y[:400], paper.trace.y[:400])
    same = tmp_path / "same.toml"
    same.write_text(text + "\n[y]\nJL = 0.0183\n")
    assert hs.evaluate("A", machine=same).index == paper.index


# --- random contours of lines and arcs -------------------------------------------------


@st.composite
def contours(draw):
    n = draw(st.integers(1, 6))
    heading = draw(st.floats(-math.pi, math.pi))
    point = (0.0, 0.0)
    segments = []
    for i in range(n):
        if i > 0:
            heading += draw(st.floats(-2.0, 2.0))
        feed = draw(st.floats(10.0, 60.0)) / 60.0
        if draw(st.booleans()):
            length = draw(st.floats(0.05, 0.3))
            end = (point[0] + length * math.cos(heading), point[1] + length * math.sin(heading))
            segments.append(Line(point, end, feed))
        else:
            radius = draw(st.floats(0.05, 0.3))
            sweep = draw(st.floats(0.3, 2.5))
            orient = draw(st.sampled_from([1.0, -1.0]))
            # centre to the left (ccw) or right (cw) of the heading
            cx = point[0] - orient * radius * math.sin(heading)
            cy = point[1] + orient * radius * math.cos(heading)
            a0 = math.atan2(point[1] - cy, point[0] - cx)
            a1 = a0 + orient * sweep
            end = (cx + radius * math.cos(a1), cy + radius * math.sin(a1))
            segments.append(Arc(point, end, feed, (cx, cy), "ccw" if orient > 0 else "cw"))
            heading += orient * sweep
        point = segments[-1].end
    return hs.Contour(tuple(segments), name="random")


@settings(max_examples=150, deadline=None)
@given(contours(), st.data())
@pytest.mark.slow
def test_offset_along_the_normal_of_any_contour(contour, data):
    i = data.draw(st.integers(0, len(contour.segments) - 1))
    seg = contour.segments[i]
    frac = data.draw(st.floats(0.1, 0.9))
    d = data.draw(st.floats(-0.001, 0.001).filter(lambda v: abs(v) > 1e-7))
    bx, by = (float(v) for v in seg.point_at(np.array(frac * seg.length)))
    if isinstance(seg, Line):
        tx, ty = seg.tangent(False)
    else:
        cx, cy = seg.center
        rx, ry = (bx - cx) / seg.radius, (by - cy) / seg.radius
        tx, ty = -seg.orient * ry, seg.orient * rx
    err, *_ = nearest_point(bx - d * ty, by + d * tx, contour.geometry, i, REACH_MIN)
    assert abs(err) == pytest.approx(abs(d), abs=1e-12)
    assert math.copysign(1, err) == math.copysign(1, d)


@settings(max_examples=100, deadline=None)
@given(contours())
def test_command_speed_equals_the_feed_on_every_segment(contour):
    ct, cx, cy = contour.command_table(contour.duration + 0.1)
    for seg, t0, t1 in zip(contour.segments, contour.times[:-1], contour.times[1:]):
        ta, tb = t0 + 0.3 * (t1 - t0), t0 + 0.3 * (t1 - t0) + 1e-4
        xa, ya, xb, yb = (np.interp(t, ct, c) for t in (ta, tb) for c in (cx, cy))
        assert math.hypot(xb - xa, yb - ya) / 1e-4 == pytest.approx(seg.speed, rel=1e-6)


def test_contours_without_peak_windows_get_one_per_corner():
    # the paper's contour with a longer last line: not the paper's (which has its Table-1
    # windows), the same corners 2, 5, 6; point 3 is tangent
    text = (EXAMPLES / "paper.nc").read_text().replace("G1 X0.092025", "G1 X0.102025")
    paper = parse_gcode(text, "longer.nc")
    assert not paper.is_paper
    assert [w.start for w in paper.peak_windows] == pytest.approx(list(paper.times[[1, 3, 4]]))
    star = hs.evaluate("B", contour=EXAMPLES / "star.nc")
    peaks = star.peaks()
    assert len(peaks) == 9
    assert max(abs(e) for _, e in peaks) == pytest.approx(star.max_abs_error, rel=1e-6)
    assert hs.load_contour(EXAMPLES / "rounded-rectangle.nc").peak_windows == ()


def test_rapid_profile_starts_and_ends_at_rest():
    seg = Line((0.0, 0.0), (0.1, 0.0), 2.0, rapid=True, accel=5.0)
    tau = np.linspace(0.0, seg.motion_time, 401)
    s = seg.distance_at(tau)
    v = np.diff(s) / np.diff(tau)
    assert s[0] == 0.0 and s[-1] == pytest.approx(0.1)
    assert v.max() <= 2.0 + 1e-9 and abs(v[0]) < 0.02 and abs(v[-1]) < 0.02
    assert np.max(np.abs(np.diff(v) / np.diff(tau)[1:])) <= 5.0 * 1.01


def test_scaling_a_per_axis_machine_keeps_each_axis_value(tmp_path):
    text = hs.io.files.resolve("paper", "machines").read_text()
    path = tmp_path / "m.toml"
    path.write_text(text + "\n[y]\nJL = 0.03\n")
    scaled = hs.load_machine(path).scaled("JL", 1.1)
    x_jl, y_jl = scaled.x.JL, scaled.y.JL  # (ruff takes .JL for a constant)
    assert x_jl == pytest.approx(0.0183 * 1.1) and y_jl == pytest.approx(0.03 * 1.1)


@settings(max_examples=100, deadline=None)
@given(contours(), st.data())
def test_tangent_at_is_the_direction_of_travel(contour, data):
    seg = contour.segments[data.draw(st.integers(0, len(contour.segments) - 1))]
    s = data.draw(st.floats(0.0, 1.0)) * seg.length
    h = 1e-6 * seg.length
    (xa, xb), (ya, yb) = seg.point_at(np.array([max(s - h, 0.0), min(s + h, seg.length)]))
    tx, ty = seg.tangent_at(np.array(s))
    chord = math.hypot(xb - xa, yb - ya)
    assert math.hypot(tx, ty) == pytest.approx(1.0, abs=1e-12)
    assert (xb - xa) / chord == pytest.approx(float(tx), abs=1e-5)  # one-sided at the ends
    assert (yb - ya) / chord == pytest.approx(float(ty), abs=1e-5)
    assert seg.tangent(False) == pytest.approx(tuple(map(float, seg.tangent_at(np.array(0.0)))))
    assert seg.tangent(True) == pytest.approx(
        tuple(map(float, seg.tangent_at(np.array(seg.length)))), abs=1e-9
    )


def test_segment_is_the_base_not_a_kind():
    with pytest.raises(TypeError, match="build a Line"):
        hs.Segment("line", (0.0, 0.0), (1.0, 0.0), 1.0)
    with pytest.raises(ValueError, match="'cw' or 'ccw'"):
        Arc((1.0, 0.0), (0.0, 1.0), 1.0, (0.0, 0.0), "left")
    # an arc whose end is its start is a full circle
    assert Arc((1.0, 0.0), (1.0, 0.0), 1.0, (0.0, 0.0), "cw").length == pytest.approx(2 * math.pi)


# --- loaders by suffix -----------------------------------------------------------------


def test_the_suffix_picks_the_reader_in_any_case(tmp_path):
    program = (EXAMPLES / "paper.nc").read_text()
    for suffix in (".NC", ".ngc", ".Gcode", ".tap", ".cnc", ".g"):
        path = tmp_path / f"paper{suffix}"
        path.write_text(program)
        assert hs.load_contour(path).is_paper, suffix
    toml = tmp_path / "paper.TOML"
    toml.write_text(hs.io.files.resolve("paper", "contours").read_text())
    assert hs.load_contour(toml).is_paper
    # no suffix a reader claims: a contour file (or a shipped name), read as TOML
    other = tmp_path / "paper.contour"
    other.write_text(program)
    with pytest.raises(hs.InputError, match=r"paper\.contour"):
        hs.load_contour(other)
    assert hs.load_contour("paper").is_paper


def test_a_new_reader_registers_by_suffix(tmp_path, monkeypatch):
    monkeypatch.setattr(loaders, "CONTOUR_READERS", dict(loaders.CONTOUR_READERS))
    seen = []

    def read_points(path):
        seen.append(path)
        (x0, y0), (x1, y1) = (map(float, row.split(",")) for row in Path(path).read_text().split())
        return hs.Contour((Line((x0, y0), (x1, y1), 0.4),), name=Path(path).stem)

    loaders.register_contour_reader([".PTS"], read_points)
    path = tmp_path / "ramp.pts"
    path.write_text("0,0\n0.3,0.4\n")
    contour = hs.load_contour(path)
    assert seen == [path] and contour.segments[0].length == pytest.approx(0.5)
    with pytest.raises(ValueError, match="already has a reader"):
        loaders.register_contour_reader([".nc"], read_points)
    with pytest.raises(ValueError, match="starts with a dot"):
        loaders.register_contour_reader(["pts"], read_points)


def test_the_contour_module_knows_no_reader_but_its_own():
    # readers import the contour model, never each other; the loaders know them all
    def imports(module):
        tree = ast.parse(Path(module.__file__).read_text())
        return {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}

    def reaches(module, names):
        return {m for m in imports(module) for n in names if m == n or m.startswith(n + ".")}

    gcode, loaders = "hydroservo.motion.gcode", "hydroservo.motion.loaders"
    for model in (hs.motion.contour, hs.motion.segments):
        assert not reaches(model, [gcode, loaders])
    assert not reaches(hs.motion.gcode.interpreter, [loaders])


def test_hal_and_subroutine_path_options_before_the_command(tmp_path, cli):
    plasma = tmp_path / "plasma.ngc"
    plasma.write_text("G20 G90\nF#<_hal[plasmac.cut-feed-rate]>\nG0 X0 Y0\nG1 X0.2\nG1 Y0.2\nM2\n")
    out = tmp_path / "cmd.csv"
    plan = ("plan", str(plasma), "--accel", "20", "--jerk", "500", "--out", str(out))
    refused = cli(*plan)
    assert refused.returncode == 2 and not out.exists()
    assert "HAL pin 'plasmac.cut-feed-rate'" in refused.stderr
    assert "--hal plasmac.cut-feed-rate=VALUE" in refused.stderr
    ran = cli("--hal", "plasmac.cut-feed-rate=30", *plan)
    assert ran.returncode == 0, ran.stderr
    assert "largest velocity: x 0.5, y 0.5 in/s" in ran.stdout  # F30 = 0.5 in/s
    assert cli(*plan).returncode == 2  # the value does not stay for the next command
    bad = cli("--hal", "plasmac.cut-feed-rate", *plan)
    assert bad.returncode == 2 and "--hal 'plasmac.cut-feed-rate': expected KEY=VALUE" in bad.stderr
    program = Path(__file__).parents[1] / "data" / "gcode" / "linuxcnc" / "call-from-file.ngc"
    call = ("plan", str(program), "--accel", "20", "--jerk", "500", "--out", str(out))
    assert "--subroutine-path DIR" in cli(*call).stderr
    lib = program.parent / "lib"
    assert cli("--subroutine-path", str(lib), *call).returncode == 0


@needs_linuxcnc_samples
def test_comp_ngc_runs_with_a_tool_radius_its_xz_part_as_its_projection():
    # LinuxCNC's comp.ngc: the XY passes, then (line 25 on) the XZ part, its G42 and G41
    # worked out in the (Z, X) plane as LinuxCNC does, as its projection: X alone moves, at
    # Y0; the last move ends at X-.5.
    segs = hs.load_contour(LINUXCNC_SAMPLES / "comp.ngc", tool_radius=0.05).segments
    xz = next(i for i, s in enumerate(segs) if math.dist(s.end, (-0.2, 0.0)) < 1e-12)
    assert segs[xz].rapid and segs[xz].start[1] == pytest.approx(1.25 - 0.05)  # G41 exit
    assert all(s.start[1] == s.end[1] == 0.0 for s in segs[xz + 1 :])
    xs = [s.end[0] for s in segs[xz + 1 :]]
    # the G42 and G41 passes along Z at X0 are offset to X -r and +r (zero XY motion: the
    # command holds there while Z moves)
    assert any(abs(x + 0.05) < 1e-12 for x in xs) and any(abs(x - 0.05) < 1e-12 for x in xs)
    assert segs[-1].end == pytest.approx((-0.5, 0.0))
