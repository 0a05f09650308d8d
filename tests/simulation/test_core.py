"""The core: the kernel's parameter table, the frozen Evaluation and its Trace, units in
files, machine files that start from another machine, and the run statuses."""

from __future__ import annotations

import csv
import dataclasses
import math

import numpy as np
import pytest

import hydroservo as hs
from hydroservo.errors import InputError
from hydroservo.model import kernel
from hydroservo.model.design import COMPENSATION_KEYS, DESIGN_KEYS
from hydroservo.model.machine import MACHINE_KEYS, MOTION_KEYS, AxisMachine
from hydroservo.simulation.evaluation import Evaluation
from hydroservo.simulation.trace import Trace

# -- kernel parameter table ---------------------------------------------------------------


def test_every_design_and_machine_field_has_one_kernel_index():
    # the planner's motion limits (machine.MOTION_KEYS) are not kernel parameters
    fields = set(hs.Design.model_fields) | (set(AxisMachine.model_fields) - set(MOTION_KEYS))
    assert set(kernel.PARAMETER_NAMES) == fields
    assert len(kernel.PARAMETER_NAMES) == len(set(kernel.PARAMETER_NAMES)) == kernel.NPAR
    assert set(DESIGN_KEYS) == set(kernel.DESIGN_PARAMETERS)
    assert set(MACHINE_KEYS) | {"multiplier"} == set(kernel.MACHINE_PARAMETERS)
    constants = [
        kernel.K1,
        kernel.T1,
        kernel.T2,
        kernel.K3,
        kernel.LM,
        kernel.SQ,
        kernel.SH,
        kernel.K4,
        kernel.K5,
        kernel.KG,
        kernel.KH,
        kernel.KQ,
        kernel.KS,
        kernel.BULK,
        kernel.VOL,
        kernel.JM,
        kernel.JL,
        kernel.DM,
        kernel.ALPHA,
        kernel.ALPHAB,
        kernel.THETAD,
        kernel.TF,
        kernel.TRF,
        kernel.TV,
        kernel.MULT,
        kernel.FF1,
        kernel.FF2,
        kernel.BACKLASH,
        kernel.BACKLASH_RAMP,
        kernel.QGAIN,
        kernel.QTAU,
        kernel.QHOLD,
        kernel.QMAX,
        kernel.CCC,
        kernel.CCC_I,
    ]
    assert sorted(constants) == list(range(kernel.NPAR))  # unique and contiguous


def test_parameter_rows_are_filled_by_name_per_axis():
    machine = hs.load_machine().model_copy(
        update={"y": hs.load_machine().y.replace(TF=31.0, multiplier="pressure")}
    )
    design = hs.load_design("B")
    rows = kernel.parameter_rows(design, machine)
    assert rows.shape == (2, kernel.NPAR)
    for a, axis in enumerate(machine.axes):
        for name, i in zip(kernel.PARAMETER_NAMES, range(kernel.NPAR)):
            source = design if name in DESIGN_KEYS + COMPENSATION_KEYS else axis
            value = getattr(source, name)
            expected = {"pressure": 1.0, "fixed": 0.0}.get(value, value)
            assert rows[a, i] == expected, name
    assert rows[1, kernel.TF] == 31.0 and rows[0, kernel.TF] == 20.0
    assert rows[1, kernel.MULT] == 1.0 and rows[0, kernel.MULT] == 0.0
    assert rows[0, kernel.LM] == design.Lm and rows[1, kernel.BULK] == machine.y.B


def test_kernel_output_rows_are_named():
    ev = hs.evaluate("A")
    assert kernel.OUTPUT_NAMES == ("t", "x", "y", "vx", "vy", "xc", "yc")
    assert np.allclose(np.diff(ev.trace.t), ev.dt)
    # xc at the start is the contour's start point, the tool starts on it in steady state
    assert ev.trace.xc[0] == pytest.approx(ev.contour.segments[0].start[0])


# -- Evaluation and Trace -----------------------------------------------------------------


def test_evaluation_is_frozen_and_its_trace_read_only():
    ev = hs.evaluate("A")
    with pytest.raises(dataclasses.FrozenInstanceError):
        ev.index = 0.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        ev.trace = None
    with pytest.raises(dataclasses.FrozenInstanceError):
        ev.trace.t = np.zeros(3)
    with pytest.raises(ValueError, match="read-only"):
        ev.trace.path_error[0] = 1.0
    assert "\n" not in repr(ev) and len(repr(ev)) < 200 and "index=1.37029" in repr(ev)


def test_units_are_inches_and_seconds_and_said_in_json(tmp_path):
    ev = hs.evaluate("A")
    peaks = ev.peaks()
    assert max(abs(e) for _, e in peaks) == pytest.approx(ev.max_abs_error, rel=1e-12)
    assert 0.001 < ev.max_abs_error < 0.01  # in (2.4 mils)
    data = ev.to_dict()
    assert data["max_abs_error_mils"] == pytest.approx(ev.max_abs_error * 1e3)
    assert [p["error_mils"] for p in data["peaks"]] == pytest.approx([e * 1e3 for _, e in peaks])
    assert [p["t_s"] for p in data["peaks"]] == pytest.approx([t for t, _ in peaks])
    assert data["t_f_s"] == ev.t_f and data["dt_s"] == ev.dt


def test_trace_csv_header_carries_units(tmp_path):
    ev = hs.evaluate("A")
    path = tmp_path / "trace.csv"
    ev.write_trace(path)
    with open(path) as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["t_s", "x_in", "y_in", "xc_in", "yc_in", "e_p_in"]
    assert len(rows) == len(ev.trace) + 1
    data = np.array(rows[1:], dtype=float)
    assert np.allclose(data[:, 0], ev.trace.t) and np.allclose(
        data[:, 5], ev.trace.path_error, atol=1e-15
    )
    folder = ev.save(tmp_path / "run")
    assert (folder / "trace.csv").read_text() == path.read_text()
    assert '"index": 1.37' in (folder / "evaluation.json").read_text()


def test_command_table_written_with_units_and_read_with_either_header(tmp_path):
    table = hs.evaluate("A").trace
    from hydroservo.motion.command import CommandTable, load_command

    cmd = CommandTable(table.t[:50], table.xc[:50], table.yc[:50])
    path = tmp_path / "c.csv"
    cmd.write_csv(path)
    assert path.read_text().splitlines()[0] == "t_s,xc_in,yc_in"
    again = load_command(path)
    old = tmp_path / "old.csv"
    old.write_text(path.read_text().replace("t_s,xc_in,yc_in", "t,xc,yc", 1))
    older = load_command(old)
    assert np.array_equal(again.xc, older.xc) and np.allclose(again.t, cmd.t)


# -- synthetic traces: goal_metrics and peak spans ----------------------------------------


def _synthetic(t, e, vx=None, vy=None, xd=None, t_f=None, windows=((0.0, 0.056),)):
    n = len(t)
    zero = np.zeros(n)
    contour = hs.load_contour("paper")
    trace = Trace(
        t=np.array(t),
        x=zero,
        y=zero,
        xc=zero,
        yc=zero,
        path_error=np.array(e),
        vx=zero if vx is None else np.array(vx),
        vy=zero if vy is None else np.array(vy),
        xd=zero if xd is None else np.array(xd),
        yd=zero,
        vxd=zero,
        vyd=zero,
        seg=np.zeros(n, dtype=np.int64),
        path_position=zero,
    )
    return Evaluation(
        design=hs.load_design("A"),
        index=1.0,
        terms={},
        t_f=t_f or t[-1],
        completed=True,
        reason="completed",
        trace=trace,
        events=0,
        dt=0.01,
        contour=contour,
        f4_window="x",
        f4_windows=np.array(windows),
    )


def test_goal_metrics_against_values_worked_by_hand():
    # The paper's contour: segment 0 (t < 0.1 s) has its overshoot side at -1, segment 2
    # (0.2 .. 0.6 s) at +1. The last sample lies after t_f and must not count.
    ev = _synthetic(
        t=[0.01, 0.02, 0.03, 0.35, 0.40, 0.45, 0.50],
        e=[0.001, -0.002, 0.0005, 0.003, -0.0004, 0.0, 0.05],
        vx=[0.03, 0.0, 0.0, 0.0, 0.01, 0.0, 9.0],
        vy=[0.04, 0.0, 0.0, 0.0, 0.0, 0.0, 9.0],
        xd=[-0.14, -0.13, -0.12, 0.1, 0.03, 0.05, 0.03],
        t_f=0.45,
    )
    goals = ev.goal_metrics()
    # signed by side: -0.001, +0.002, -0.0005, +0.003, -0.0004, 0
    assert goals["overshoot"] == pytest.approx(0.003)
    assert goals["undershoot"] == pytest.approx(0.001)
    assert goals["velocity_error"] == pytest.approx(0.05)  # hypot(0.03, 0.04)
    assert goals["flat"] == pytest.approx(0.0004)  # xd in [0, 0.056]: 0.03, 0.05


def test_peak_span_of_an_axis_held_by_friction_is_the_stuck_interval():
    ev = hs.evaluate("A")
    tr = ev.trace
    t_peak, _ = ev.peaks()[4]  # the small peak of the slow segment
    lo, hi = ev.peak_spans()[4]
    stuck = tr.vx == 0.0  # a stuck load has wL = 0 exactly
    k = int(np.argmin(np.abs(tr.t - t_peak)))
    assert stuck[k]
    a = b = k
    while a > 0 and stuck[a - 1]:
        a -= 1
    while stuck[b + 1]:
        b += 1
    assert tr.t[b] - tr.t[a] > 0.05  # a long stick, not a sample
    # held from the first stuck sample to the last (the sample after the breakaway has
    # moved by less than the hold tolerance)
    assert lo == pytest.approx(tr.t[a], abs=1e-12)
    assert tr.t[b] <= hi <= tr.t[b] + ev.dt + 1e-12
    ordinary = [
        (lo_, hi_) for (t, _), (lo_, hi_) in zip(ev.peaks(), ev.peak_spans()) if hi_ == lo_ == t
    ]
    assert len(ordinary) >= 3


def test_peak_span_of_a_plateau_in_a_synthetic_trace():
    from hydroservo.scoring.peaks import held_span

    t = np.arange(11) * 0.01
    e = np.array([0, 1, 2, 3, 3, 3, 3, 2, 1, 0, 0], dtype=float) * 1e-3
    assert held_span(t, e, 0.04, 3e-3, 1.0) == pytest.approx((0.03, 0.06))
    assert held_span(t, e, 0.04, 3e-3, 0.05) == pytest.approx((0.03, 0.05))  # cut at t_end
    assert held_span(t, e, 0.015, 1.5e-3, 1.0) == (0.015, 0.015)  # not held
    assert all(math.isnan(v) for v in held_span(t, e, math.nan, math.nan, 1.0))


# -- statuses -----------------------------------------------------------------------------


def test_friction_chatter_ends_the_run_flagged():
    # A load of almost no inertia sticks and slips many times within one step.
    machine = hs.load_machine().replace(JL=1e-6)
    ev = hs.evaluate("A", machine=machine)
    assert ev.reason == kernel.STATUS[kernel.CHATTER]
    assert not ev.completed and ev.index == math.inf and math.isnan(ev.t_f)
    assert ev.trace.t[-1] < 0.1  # stopped at once, not at the time limit
    data = ev.to_dict()
    assert data["index"] is None and data["completed"] is False


# -- machine files starting from another --------------------------------------------------


def test_machine_file_may_start_from_a_shipped_or_another_files_machine(tmp_path):
    paper = hs.load_machine()
    (tmp_path / "heavy.toml").write_text('base = "paper"\nJL = 0.03\n[y]\nTF = 30.0\n')
    sub = tmp_path / "sub"
    sub.mkdir()
    (sub / "stiff.toml").write_text('base = "../heavy.toml"\nname = "stiff"\n[x]\nKS = 1000.0\n')
    heavy = hs.load_machine(tmp_path / "heavy.toml")
    assert heavy.x == paper.x.replace(JL=0.03) and heavy.y == paper.y.replace(JL=0.03, TF=30.0)
    assert heavy.name == "heavy"
    stiff = hs.load_machine(sub / "stiff.toml")
    assert stiff.name == "stiff"
    assert stiff.x == heavy.x.replace(KS=1000.0) and stiff.y == heavy.y


@pytest.mark.parametrize(
    "files, message",
    [
        (
            {"a.toml": 'base = "b.toml"\n', "b.toml": 'base = "a.toml"\n'},
            "b.toml: key 'base': machine files start from each other in a circle "
            "(a.toml -> b.toml -> a.toml)",
        ),
        ({"a.toml": 'base = "a.toml"\n'}, "key 'base': machine files start from each other"),
        ({"a.toml": 'base = "nowhere"\n'}, "key 'base': no machine file"),
        ({"a.toml": "base = 3\n"}, "key 'base': must be a machine name or a path, got 3"),
        ({"a.toml": 'base = "paper"\nJL = -1.0\n'}, "a.toml [x axis]: key 'JL'"),
    ],
)
def test_machine_base_refusals_are_one_line(tmp_path, files, message):
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    with pytest.raises(InputError) as info:
        hs.load_machine(tmp_path / "a.toml")
    text = str(info.value)
    assert message in text and "\n" not in text, text
