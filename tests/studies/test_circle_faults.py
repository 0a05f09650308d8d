"""Issue 24's fidelity of the diagnosis: synthetic tests with known faults (generated
physically, tests/studies/circle_faults_synthetic.py: R 50 mm, F1000 mm/min, 0.1 deg
samples, 0.05 um noise, ccw and cw), each fault alone and all together, come back within
5 % or the floor; the contributions add to 100 % in the order of the faults' sizes; the
cross-talk is flagged where it is over 10 % of the largest."""

import json
import math

import numpy as np
import pytest
from circle_faults_synthetic import (
    ISSUE_FAULTS,
    MM_PER_IN,
    UM_PER_IN,
    radial_size_um,
    synthetic_runs,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hydroservo.studies.circle.faults import CROSS_TALK, FAULTS, fault_analysis

FEED = 1000.0 / MM_PER_IN  # in/min
FLOORS = {"in": 0.2, "urad": 1.0, "ppm": 5.0, "ms": 0.02}  # lengths in um
PITCH_IN = 5.0 / MM_PER_IN

# each diagnosis -> the generator's fault and the value per axis (or alone) it stands for
TRUTH = {
    "backlash": ("backlash_um", ("x", "y")),
    "reversal_spikes": ("spike_um", None),
    "lateral_play": ("lateral_um", ("x", "y")),
    "cyclic_error": ("cyclic_um", ("x", "y")),
    "servo_mismatch": ("lag_ms", None),
    "squareness": ("squareness_urad", None),
    "scale_mismatch": ("scale_ppm", None),
    "straightness": ("straightness_um", ("x", "y")),
}


def shown(value, unit):
    """A diagnosis value in the units the floors are in (lengths um)."""
    return value * UM_PER_IN if unit == "in" else value


def expected(name, faults):
    """The injected value(s) of a diagnosis: per axis where it has two."""
    key, axes = TRUTH[name]
    given_ = faults.get(key, (0.0, 0.0) if axes else 0.0)
    if name == "reversal_spikes":
        return {"x": given_, "y": given_}
    return dict(zip(axes, given_)) if axes else {None: given_}


def check_diagnosis(analysis, faults):
    problems = []
    for name in FAULTS:
        entry = analysis.diagnosis[name]
        unit = entry["unit"]
        for axis, truth in expected(name, faults).items():
            found = entry["per_axis"][axis]["value"] if axis else entry["value"]
            found = shown(found, unit)
            allowed = max(0.05 * abs(truth), FLOORS[unit])
            if not abs(found - truth) <= allowed:
                problems.append((name, axis, found, truth, allowed))
    assert not problems, problems


@pytest.fixture(scope="module")
def combined():
    return fault_analysis(synthetic_runs(ISSUE_FAULTS), FEED)


@pytest.mark.parametrize("fault", sorted(ISSUE_FAULTS))
def test_each_fault_alone_comes_back(fault):
    faults = {fault: ISSUE_FAULTS[fault]}
    analysis = fault_analysis(synthetic_runs(faults, seed=3), FEED)
    check_diagnosis(analysis, faults)
    # and it is the largest contribution by far
    ranked = list(analysis.contributions)
    name = next(n for n, (key, _) in TRUTH.items() if key == fault)
    assert ranked[0] == name
    assert analysis.contributions[name]["percent"] > 90.0


def test_all_faults_together_come_back(combined):
    check_diagnosis(combined, ISSUE_FAULTS)
    pitch = combined.diagnosis["cyclic_error"]["per_axis"]
    assert pitch["x"]["pitch_in"] == pytest.approx(PITCH_IN, rel=0.01)
    assert pitch["y"]["pitch_in"] == pytest.approx(PITCH_IN, rel=0.01)


def test_a_pure_backlash_is_backlash_with_no_spike():
    analysis = fault_analysis(synthetic_runs({"backlash_um": (5.0, 5.0)}), FEED)
    backlash = analysis.diagnosis["backlash"]["per_axis"]
    assert shown(backlash["x"]["value"], "in") == pytest.approx(5.0, abs=0.05)
    assert shown(backlash["y"]["value"], "in") == pytest.approx(5.0, abs=0.05)
    assert analysis.diagnosis["reversal_spikes"]["value"] == 0.0
    assert analysis.contributions["reversal_spikes"]["percent"] == 0.0
    # removing the backlash from the data takes G_b down to the noise
    assert shown(analysis.contributions["backlash"]["delta_G_in"], "in") > 4.5


def test_contributions_add_to_100_in_the_order_of_the_faults_sizes(combined):
    shares = {n: c["percent"] for n, c in combined.contributions.items()}
    assert sum(shares.values()) == pytest.approx(100.0, abs=1e-9)
    assert list(shares) == sorted(shares, key=lambda n: -shares[n])
    # the faults' sizes: each one's radial peak to valley, generated alone without noise
    sizes = {n: radial_size_um({TRUTH[n][0]: ISSUE_FAULTS[TRUTH[n][0]]}) for n in FAULTS}
    total = sum(sizes.values())
    for name in FAULTS:
        assert shares[name] == pytest.approx(100 * sizes[name] / total, abs=0.5), name
    for a in FAULTS:
        for b in FAULTS:
            if sizes[a] > 1.05 * sizes[b]:  # sizes within 5 % are a tie
                assert shares[a] > shares[b], (a, b, sizes, shares)
    for name, found in combined.contributions.items():
        assert shown(found["peak_to_valley_in"], "in") == pytest.approx(sizes[name], rel=0.05)


def test_every_diagnosis_says_what_it_cannot_separate(combined):
    for name, entry in combined.diagnosis.items():
        low, high = entry["ci95"]
        assert low < entry["value"] < high, name
        assert entry["cannot_separate"] and entry["method"], name
    assert "second feed" in combined.diagnosis["scale_mismatch"]["separating_test"]
    assert "second feed" in combined.diagnosis["servo_mismatch"]["separating_test"]
    one = fault_analysis(synthetic_runs({"lag_ms": 0.3}, directions=("ccw",)), FEED)
    assert math.isnan(one.diagnosis["servo_mismatch"]["value"])
    assert "second direction" in one.diagnosis["squareness"]["separating_test"]
    assert "servo mismatch" in one.diagnosis["squareness"]["cannot_separate"]


@pytest.mark.slow  # over a second of the fast suite
def test_the_intervals_cover_the_truth_and_grow_with_the_noise():
    faults = {"backlash_um": (5.0, 5.0), "squareness_urad": 20.0, "lateral_um": (3.0, 3.0)}
    pitch = (PITCH_IN, PITCH_IN)  # known: the scan's tiny bias is not the noise's
    inside, count, widths = 0, 0, {}
    for seed in range(5):
        for noise in (0.05, 0.2):
            analysis = fault_analysis(synthetic_runs(faults, noise, seed), FEED, pitch)
            for name in ("backlash", "lateral_play", "squareness", "scale_mismatch"):
                entry = analysis.diagnosis[name]
                for axis, truth in expected(name, faults).items():
                    found = entry["per_axis"][axis] if axis else entry
                    low, high = (shown(v, entry["unit"]) for v in found["ci95"])
                    inside += low <= truth <= high
                    count += 1
                    widths.setdefault((name, axis, noise), []).append(high - low)
    assert inside >= 0.85 * count, (inside, count)
    for name, axis, noise in widths:
        if noise == 0.2:
            ratio = np.mean(widths[name, axis, 0.2]) / np.mean(widths[name, axis, 0.05])
            assert 3.0 < ratio < 5.0, (name, axis, ratio)


def taken_share(shape_of_j, shapes_of_i, largest_um):
    """What a least-squares fit of the shapes of i takes of j's radial effect (um, on a
    0.1 deg circle, less the mean and the centre), its peak to valley over the largest."""
    theta = np.radians(np.arange(0.0, 360.0, 0.1))
    basis = np.column_stack([np.ones_like(theta), np.cos(theta), np.sin(theta)])
    clean = lambda v: v - basis @ np.linalg.lstsq(basis, v, rcond=None)[0]  # noqa: E731
    x = np.column_stack([clean(f(theta)) for f in shapes_of_i])
    target = clean(shape_of_j(theta))
    return np.ptp(x @ np.linalg.lstsq(x, target, rcond=None)[0]) / largest_um


def shares(analysis):
    return {(p["fault"], p["takes_from"]): p for p in analysis.cross_talk}


def test_cross_talk_over_a_tenth_of_the_largest_is_flagged(combined):
    # one direction: lateral play's leading term is the scale mismatch's ellipse
    runs = synthetic_runs({"lateral_um": (3.0, 3.0)}, directions=("ccw",))
    analysis = fault_analysis(runs, FEED)
    lateral = lambda t: -1.5 * (np.abs(np.sin(t)) - np.abs(np.cos(t)))  # noqa: E731
    expected_ = taken_share(lateral, [lambda t: np.cos(2 * t)], 3.0)
    found = shares(analysis)["scale_mismatch", "lateral_play"]
    assert found["share"] == pytest.approx(expected_, rel=0.05) and found["flagged"]
    for pair in analysis.cross_talk + combined.cross_talk:
        assert pair["flagged"] == (pair["share"] > CROSS_TALK)
    # both directions tell them apart
    both = fault_analysis(synthetic_runs({"lateral_um": (3.0, 3.0)}), FEED)
    assert shares(both)["scale_mismatch", "lateral_play"]["share"] < 0.02
    # all together: one axis's backlash has the servo mismatch's sin(2 theta) in it
    amplitude = 0.5 * 50e3 * (1000 / 60 / 50) * 0.3e-3  # R w dtau / 2, um
    expected_ = taken_share(
        lambda t: amplitude * np.sin(2 * t),
        [lambda t: np.sign(np.sin(t)) * np.cos(t), lambda t: np.sign(np.cos(t)) * np.sin(t)],
        radial_size_um({"scale_ppm": 200.0}),
    )
    found = shares(combined)["backlash", "servo_mismatch"]
    assert found["share"] == pytest.approx(expected_, rel=0.05) and found["flagged"]
    assert not shares(combined)["squareness", "scale_mismatch"]["flagged"]


def test_to_dict_and_plot(combined, tmp_path):
    data = json.loads(json.dumps(combined.to_dict()))
    assert set(data["diagnosis"]) == set(FAULTS)
    backlash = data["diagnosis"]["backlash"]
    assert backlash["x_in"] * UM_PER_IN == pytest.approx(5.0, abs=0.25)
    assert len(backlash["ci95_in"]) == 2 and backlash["unit"] == "in"
    assert "value_urad" in data["diagnosis"]["squareness"]
    assert "value_ms" in data["diagnosis"]["servo_mismatch"]
    assert data["diagnosis"]["cyclic_error"]["x_pitch_in"] == pytest.approx(PITCH_IN, rel=0.01)
    assert sum(c["percent"] for c in data["contributions"].values()) == pytest.approx(100.0)
    assert data["cross_talk_threshold"] == CROSS_TALK
    path = tmp_path / "faults.png"
    combined.plot(path)
    assert path.stat().st_size > 10_000
    assert "scale_mismatch" in repr(combined)


SCALES = st.fixed_dictionaries(
    {
        "backlash_um": st.floats(0.0, 8.0),
        "lateral_um": st.floats(0.0, 8.0),
        "scale_ppm": st.floats(0.0, 300.0),
        "squareness_urad": st.floats(0.0, 100.0),
        "straightness_um": st.floats(0.0, 8.0),
    }
)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sizes=SCALES, seed=st.integers(0, 2**16))
def test_contributions_sum_and_order_for_any_faults(sizes, seed):
    faults = {
        k: ((v, v) if k in ("backlash_um", "lateral_um", "straightness_um") else v)
        for k, v in sizes.items()
    }
    analysis = fault_analysis(synthetic_runs(faults, seed=seed), FEED, (PITCH_IN, PITCH_IN))
    shares = {n: c["percent"] for n, c in analysis.contributions.items()}
    assert sum(shares.values()) == pytest.approx(100.0, abs=1e-9)
    sizes_um = {
        n: radial_size_um({TRUTH[n][0]: faults[TRUTH[n][0]]})
        for n in FAULTS
        if TRUTH[n][0] in faults
    }
    # the noise's share: a fitted peak to valley of about 0.05 um each
    for a in sizes_um:
        for b in sizes_um:
            if sizes_um[a] > 1.10 * sizes_um[b] + 0.1:
                assert shares[a] > shares[b], (a, b, sizes_um, shares)


def test_coarse_and_one_direction_data_are_analysed_with_what_they_cannot_tell(tmp_path):
    from ballbar_files import ballbar_run, write_angle_dr

    from hydroservo.studies.circle import measured_circular_test

    paths = []
    for direction in ("ccw", "cw"):  # a ballbar every 18 deg: too few near each reversal
        angle, _, _, dr = ballbar_run(direction, 1.0, 18.0, (5.0, 5.0), sweep_deg=342.0)
        paths.append(write_angle_dr(tmp_path / f"sparse-{direction}.csv", angle, dr, 0.001))
    test = measured_circular_test(paths, 1.0, 40.0)
    data = json.loads(json.dumps(fault_analysis(test.runs, 40.0).to_dict(), allow_nan=False))
    # the steps interpolated on the 0.1 deg grid are ramps: near, and far less sure
    backlash = data["diagnosis"]["backlash"]
    assert backlash["x_in"] * UM_PER_IN == pytest.approx(5.0, abs=0.6)
    low, high = backlash["x_ci95_in"]
    assert (high - low) / 2 * UM_PER_IN > 0.2  # 0.017 um on the 0.1 deg test
    assert data["diagnosis"]["reversal_spikes"]["value_in"] is None  # no reversal fit
    assert data["diagnosis"]["cyclic_error"]["value_in"] is None  # no pitch looked for
    assert sum(c["percent"] for c in data["contributions"].values()) == pytest.approx(100.0)
    one = fault_analysis(test.runs[:1], 40.0).to_dict()
    assert one["directions"] == ["ccw"] and one["diagnosis"]["servo_mismatch"]["value_ms"] is None
