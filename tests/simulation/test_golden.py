"""Designs A and B reproduce MODEL.md's reference results at the default time step."""

import numpy as np
import pytest

import hydroservo as hs


def plateau(ev, k_time, value_mils, tol_mils=1e-4):
    """Time span around k_time over which e_p stays within tol of the value (a held peak)."""
    held = np.abs(ev.trace.path_error * 1e3 - value_mils) <= tol_mils
    k = int(np.argmin(np.abs(ev.trace.t - k_time)))
    lo = hi = k
    while lo > 0 and held[lo - 1]:
        lo -= 1
    while hi < len(held) - 1 and held[hi + 1]:
        hi += 1
    return ev.trace.t[lo], ev.trace.t[hi]


@pytest.mark.parametrize("name", ["A", "B"])
def test_index_terms_and_t_f(name, reference):
    ref = reference[name]
    ev = hs.evaluate(name)
    assert ev.completed
    assert ev.index == pytest.approx(ref["index"], rel=0.01)
    for term, value in ref["terms"].items():
        assert ev.terms[term] == pytest.approx(value, rel=0.01), term
    assert abs(ev.t_f - ref["t_f"]) <= 0.0005


@pytest.mark.parametrize("name", ["A", "B"])
def test_six_peaks(name, reference):
    ev = hs.evaluate(name)
    peaks = [(t, e * 1e3) for t, e in ev.peaks()]  # mils, as the reference
    assert len(peaks) == 6
    for (t, e), (t_ref, e_ref) in zip(peaks, reference[name]["peaks"]):
        assert abs(e - e_ref) <= 0.01, (t, e, t_ref, e_ref)
        if abs(t - t_ref) > 0.001:
            # A peak value held over an interval (an axis stuck by friction) has no single
            # time: the reference's time must then lie where the value is held.
            lo, hi = plateau(ev, t, e)
            assert hi - lo > 0.005 and lo - 0.001 <= t_ref <= hi + 0.001, (t, t_ref, lo, hi)


def test_design_a_starts_on_the_extension_of_segment_1_2(reference):
    """MODEL.md 1: design A starts (and stays along 1-2) about +0.05 mil off the path."""
    ev = hs.evaluate("A")
    early = ev.trace.path_error[ev.trace.t < 0.09] * 1e3
    assert early[0] == pytest.approx(0.05, abs=0.015)
    assert np.ptp(early) < 1e-6
