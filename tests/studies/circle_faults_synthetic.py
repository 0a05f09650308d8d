"""Synthetic circular tests with known faults, generated physically (issue 24's acceptance).

Independent of the analysis in ``hydroservo.studies.circle``: the command goes round a
circle of radius R about the origin at the feed F, sampled every ``step_deg`` of its angle
(time t); each slide's position is computed as a function of time, and the ballbar reads
the distance of the tool from the centre (plus Gaussian noise). The faults, each of its
own physics:

- ``lag_ms``: x follows the command ``lag_ms`` later than y (servo mismatch, tau_x - tau_y);
- ``backlash_um`` (x, y): the slide is b/2 behind its direction of motion (a step of b at
  each of its reversals);
- ``spike_um``: stick-slip: after each reversal the slide lags along its axis, against its
  new direction, by a transient of that peak (rising over 0.5 deg, decaying over 3 deg of
  travel);
- ``lateral_um`` (x, y): the slide shifts across its own motion by half its play, to one
  side or the other with its direction of motion (x's in y, y's in x);
- ``cyclic_um`` (x, y) at ``pitch_mm``: each axis's scale reads its position with an error
  a sin(2 pi x / pitch + phase);
- ``squareness_urad``: the y axis leans by it (x moves by e y);
- ``scale_ppm``: x's scale is long by it (y's right);
- ``straightness_um`` (x, y): x's path bows in y by S (1 - (x/R)^2), y's in x likewise
  (peak to valley S over the test's diameter).
"""

from __future__ import annotations

import math

import numpy as np

from hydroservo.studies.circle import CircleRun

MM_PER_IN = 25.4
UM_PER_IN = 25400.0
RADIUS_MM, FEED_MM_PER_MIN = 50.0, 1000.0

# the faults of issue 24, in the generator's units
ISSUE_FAULTS = dict(
    backlash_um=(5.0, 5.0),
    spike_um=4.0,
    lateral_um=(3.0, 3.0),
    cyclic_um=(2.0, 2.0),
    lag_ms=0.3,
    squareness_urad=20.0,
    scale_ppm=200.0,
    straightness_um=(3.0, 3.0),
)


def _transient(since_deg: np.ndarray, rise_deg: float = 0.5, decay_deg: float = 3.0):
    """(1 - e^(-u/rise)) e^(-u/decay), scaled to a peak of 1 (u the travel since the
    reversal, deg)."""
    u = np.maximum(since_deg, 0.0)
    g = (1.0 - np.exp(-u / rise_deg)) * np.exp(-u / decay_deg)
    peak_at = rise_deg * math.log1p(decay_deg / rise_deg)
    return g / ((1.0 - math.exp(-peak_at / rise_deg)) * math.exp(-peak_at / decay_deg))


def positions(direction: str, faults: dict, radius_mm=RADIUS_MM, feed=FEED_MM_PER_MIN, step=0.1):
    """Time (s), command angle (rad) and the tool's x, y (mm) of one run, faults applied."""
    d = 1.0 if direction == "ccw" else -1.0
    omega = feed / 60.0 / radius_mm  # rad/s
    count = round(360.0 / step)
    t = np.arange(count) * math.radians(step) / omega
    lag_s = 1e-3 * faults.get("lag_ms", 0.0)
    ex = np.zeros(count)
    ey = np.zeros(count)
    x_phase = d * omega * (t - lag_s)  # x follows its command later
    x = radius_mm * np.cos(x_phase)
    y = radius_mm * np.sin(d * omega * t)
    vx, vy = -d * np.sin(x_phase), d * np.cos(d * omega * t)  # signs of the slides' motion
    phase_deg = np.degrees(d * omega * t)
    for axis, (v, slide) in enumerate(((vx, x), (vy, y))):
        e = np.zeros(count)
        b = faults.get("backlash_um", (0.0, 0.0))[axis] * 1e-3
        e -= 0.5 * b * np.sign(v)
        if faults.get("spike_um"):
            since = np.mod(d * (phase_deg - 90.0 * axis), 180.0)
            e -= faults["spike_um"] * 1e-3 * np.sign(v) * _transient(since)
        amp = faults.get("cyclic_um", (0.0, 0.0))[axis] * 1e-3
        if amp:
            pitch = faults.get("pitch_mm", 5.0)
            e += amp * np.sin(2 * math.pi * slide / pitch + 0.7 + 1.1 * axis)
        play = faults.get("lateral_um", (0.0, 0.0))[axis] * 1e-3
        bow = faults.get("straightness_um", (0.0, 0.0))[axis] * 1e-3
        across = 0.5 * play * np.sign(v) + bow * (1.0 - (slide / radius_mm) ** 2)
        if axis == 0:
            ex += e
            ey += across
        else:
            ey += e
            ex += across
    ex += 1e-6 * faults.get("scale_ppm", 0.0) * x
    ex += 1e-6 * faults.get("squareness_urad", 0.0) * y
    return t, d * omega * t, x + ex, y + ey


def synthetic_runs(faults: dict, noise_um: float = 0.05, seed: int = 0, directions=("ccw", "cw")):
    """The runs of a synthetic test (R 50 mm, F1000 mm/min, 0.1 deg samples): the polar
    angle of the tool and the ballbar's reading |(x, y)| - R with Gaussian noise."""
    rng = np.random.default_rng(seed)
    runs = []
    for direction in directions:
        t, _, x, y = positions(direction, faults)
        dr_mm = np.hypot(x, y) - RADIUS_MM + rng.normal(0.0, noise_um * 1e-3, t.size)
        theta = np.unwrap(np.arctan2(y, x))
        runs.append(
            CircleRun.from_dr(
                direction, RADIUS_MM / MM_PER_IN, theta, dr_mm / MM_PER_IN, t, label="synthetic"
            )
        )
    return runs


def radial_size_um(faults: dict, directions=("ccw", "cw")) -> float:
    """The peak to valley (um) of a fault's radial effect, noise-free, less the mean
    radius and the centre (a least-squares circle per run): the largest over the runs."""
    sizes = []
    for direction in directions:
        _, _, x, y = positions(direction, faults)
        theta = np.arctan2(y, x)
        dr = np.hypot(x, y) - RADIUS_MM
        basis = np.column_stack([np.ones_like(theta), np.cos(theta), np.sin(theta)])
        coef, *_ = np.linalg.lstsq(basis, dr, rcond=None)
        sizes.append(1e3 * np.ptp(dr - basis @ coef))
    return float(max(sizes))
