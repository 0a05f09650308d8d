"""Every reported figure is converged in the time step: results at dt and dt/4 agree."""

import pytest

import hydroservo as hs


@pytest.mark.parametrize("name", ["A", "B"])
def test_index_at_dt_and_dt_over_4(name):
    coarse = hs.evaluate(name)
    fine = hs.evaluate(name, dt=hs.DEFAULT_DT / 4)
    assert fine.index == pytest.approx(coarse.index, rel=0.005)
    for term in ("f1", "f2", "f3"):
        assert fine.terms[term] == pytest.approx(coarse.terms[term], rel=0.005)
    assert fine.t_f == pytest.approx(coarse.t_f, abs=1e-4)
    for (t1, e1), (t2, e2) in zip(coarse.peaks(), fine.peaks()):
        assert abs(e1 - e2) * 1e3 < 0.002 and abs(t1 - t2) < 0.0005


def test_friction_events_are_located():
    """With stick/slip switched only at step ends the index would drift at first order in
    dt (docs/model.md section 6); located events make a 16x step change move I by far less."""
    coarse = hs.evaluate("A", dt=4e-4)
    fine = hs.evaluate("A", dt=2.5e-5)
    assert coarse.events == fine.events > 0
    assert coarse.index == pytest.approx(fine.index, rel=1e-4)
