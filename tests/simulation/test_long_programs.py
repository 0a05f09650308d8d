"""Long programs: a run of more steps than a chunk is simulated and scored chunk by chunk
(memory bounded, time linear in length) and gives the results of the run in one piece."""

from __future__ import annotations

import math

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.errors import InputError
from hydroservo.motion.contour import Contour
from hydroservo.motion.gcode.interpreter import read_gcode
from hydroservo.motion.segments import Arc, Line

FIELDS = ("t", "x", "y", "xc", "yc", "path_error", "xd", "yd", "vxd", "vyd", "seg")


def _same(a, b, rel=1e-12):
    assert a.completed == b.completed and a.reason == b.reason and a.events == b.events
    assert a.index == pytest.approx(b.index, rel=rel, abs=0)
    for k in a.terms:
        assert a.terms[k] == pytest.approx(b.terms[k], rel=rel, abs=1e-300)
    assert a.t_f == pytest.approx(b.t_f, rel=rel)
    assert np.allclose(a.peaks(), b.peaks(), rtol=rel, atol=0, equal_nan=True)
    assert a.max_abs_error == pytest.approx(b.max_abs_error, rel=rel)
    goals_a, goals_b = a.goal_metrics(), b.goal_metrics()
    assert all(goals_a[k] == pytest.approx(goals_b[k], rel=rel, abs=1e-300) for k in goals_a)


@pytest.mark.parametrize("design", ["A", "B"])
def test_chunked_run_equals_the_run_in_one_piece_on_the_paper_contour(design):
    whole = hs.Simulation().run(design)
    chunked = hs.Simulation(keep_trace=True, chunk_steps=97)
    assert chunked.streamed
    ev = chunked.run(design)
    _same(whole, ev)
    assert ev.index == pytest.approx(1.370288 if design == "A" else 0.071459, abs=5e-7)
    assert len(ev.trace) == len(whole.trace)
    for name in FIELDS:
        assert np.allclose(
            getattr(ev.trace, name), getattr(whole.trace, name), rtol=1e-12, atol=1e-15
        )
    # pytest.approx takes flat sequences only (9.2 refuses nested ones): compare as an array
    assert np.asarray(ev.peak_spans()) == pytest.approx(np.asarray(whole.peak_spans()))


def test_chunked_run_with_rapids_settles_and_an_oscillation_equals_the_whole_run():
    # Rapids commanded as a velocity step throw design B into a limit cycle at the end of
    # a settle: found chunk by chunk too (tests/test_numbers.py has the case).
    contour = read_gcode("tests/data/contours/two-passes.nc", rapid_accel=0.0)
    whole = hs.Simulation(contour=contour).run("B")
    ev = hs.Simulation(contour=contour, chunk_steps=61).run("B")
    assert whole.oscillating and ev.oscillating
    _same(whole, ev)


def _zigzag(n: int, step: float = 0.01, speed: float = 0.5) -> Contour:
    dx, dy = step * math.cos(math.pi / 6), step * math.sin(math.pi / 6)
    segments, x, y = [], 0.0, 0.0
    for i in range(n):
        end = (x + dx, y + (dy if i % 2 == 0 else -dy))
        segments.append(Line((x, y), end, speed))
        x, y = end
    return Contour(segments, name=f"zigzag{n}")


def _arcs(n: int, r: float = 0.01, speed: float = 0.67) -> Contour:
    segments, x = [], 0.0
    for i in range(n):
        segments.append(
            Arc((x, 0.0), (x + 2 * r, 0.0), speed, (x + r, 0.0), "cw" if i % 2 == 0 else "ccw")
        )
        x += 2 * r
    return Contour(segments, name=f"arcs{n}")


@pytest.mark.parametrize("contour", [_zigzag(120), _arcs(50)], ids=["zigzag", "arcs"])
def test_multi_chunk_program_equals_the_whole_run(contour):
    whole = hs.Simulation(contour=contour).run("A")
    sim = hs.Simulation(contour=contour, chunk_steps=500)
    assert sim.streamed and sim._n_max > 10 * 500
    ev = sim.run("A")
    _same(whole, ev)
    assert len(whole.peaks()) > 50 if contour.name.startswith("zigzag") else True


def test_a_long_run_without_its_trace_still_has_its_scores():
    contour = _zigzag(200)
    ev = hs.Simulation(contour=contour, chunk_steps=1000).run("A")
    assert len(ev.trace) == 0 and "0 samples" in repr(ev)
    assert ev.completed and math.isfinite(ev.index) and ev.index > 0
    assert ev.max_abs_error > 0 and len(ev.peaks()) == len(contour.peak_windows)
    assert all(math.isfinite(t) and math.isfinite(e) for t, e in ev.peaks())
    data = ev.to_dict()
    assert data["completed"] and data["max_abs_error_mils"] == pytest.approx(ev.max_abs_error * 1e3)
    assert set(ev.goal_metrics()) == {"overshoot", "undershoot", "velocity_error", "flat"}
    with pytest.raises(InputError, match="keep_trace=True"):
        ev.peak_spans()


def test_a_run_longer_than_a_chunk_is_streamed_by_default_and_keeps_no_trace():
    from hydroservo.simulation.prepared import CHUNK_STEPS

    short = hs.Simulation()
    assert not short.streamed and short.keep_trace
    sim = hs.Simulation(contour=_arcs(4000))  # 188 s of motion
    assert sim._n_max > CHUNK_STEPS and sim.streamed and not sim.keep_trace
    assert not hasattr(sim, "_grid_command")  # no command for the whole run


def test_chunk_steps_is_checked():
    with pytest.raises(InputError, match="chunk_steps"):
        hs.Simulation(chunk_steps=1)


def test_cli_trace_of_a_long_program_keeps_its_samples(cli, tmp_path):
    program = tmp_path / "long.nc"
    program.write_text("G20 G90\nG1 X10 F20\nM2\n")  # 30 s of motion: streamed
    out = tmp_path / "trace.csv"
    run = cli("evaluate", "--design", "A", "--contour", program, "--trace", out, "--json")
    assert run.returncode == 0, run
    lines = out.read_text().splitlines()
    assert lines[0] == "t_s,x_in,y_in,xc_in,yc_in,e_p_in" and len(lines) > 150_000


def test_chunked_run_on_a_given_command_table_equals_the_whole_run():
    from hydroservo.motion.command import CommandTable

    contour = _zigzag(120)
    sim = hs.Simulation(contour=contour)
    t, x, y = contour.command_table(sim.time_limit)
    command = CommandTable(t, 0.999 * x, y)  # a table the servos follow instead
    _same(sim.run("A", command), hs.Simulation(contour=contour, chunk_steps=300).run("A", command))
