"""The machine identified from a measured circular test alone: its plant's backlash and
Coulomb friction (both axes alike) and each axis's position-loop gain (its lag), fitted
to the circle's radial deviation by simulating the test (the predicted fix's machine,
:mod:`.fix`, where no other traces are given).

The fit is a least squares (``scipy.optimize.least_squares``) of the simulated minus the
measured radial deviation on the 0.1 deg polar-angle grid of each direction, in um, with
each run's centre offset (cos, sin theta) and the ellipses common to both directions
(cos, sin 2 theta: scale mismatch and squareness, mechanical) projected out: what is
left is what the servo does (the mean radius of its lag, the ellipse that flips with the
direction, the steps and spikes at the reversals).

What it cannot separate: a scale error common to both axes (s ppm on each) moves the
mean radius by s R, as the lag does (R (w tau)^2 / 2 on each axis): the fit takes it for
lag. Only the scale *mismatch* (their difference) is projected out with the ellipses.
"""

from __future__ import annotations

import math
from contextvars import ContextVar
from dataclasses import dataclass, replace

import numpy as np

from hydroservo.errors import InputError
from hydroservo.studies.circle.runs import GRID_STEP_DEG

__all__ = [
    "CircleFit",
    "LAG_KEYS",
    "fit_machine_to_circle",
    "simulate_test",
    "lag_key",
    "sampled_test",
]

# The controllers' position-loop gain, the key their lag follows (1/Kv at low frequency).
LAG_KEYS = {"cascade": "Kv", "p_ff": "Kv"}
# The fit's unknowns: name, where it lives, unit, bounds.
PLANT_KEYS = ("backlash", "friction_coulomb")
BOUNDS = {"backlash": (0.0, 1e-3), "friction_coulomb": (0.0, 1e5), "Kv": (1.0, 1e4)}
SCALES = {"backlash": 1e-6, "friction_coulomb": 10.0, "Kv": 1.0}
# Called after each simulated test (a :class:`hydroservo.progress.Reporter`, set by
# :func:`hydroservo.studies.accept.fix.predict_fix` while it runs): its progress.
SIMULATED: ContextVar = ContextVar("simulated_tests", default=None)


def unsupported(machine) -> str | None:
    """Why the predicted fix cannot simulate ``machine`` (None: it can): it simulates SI
    drive machines under a controller with one position-loop gain (``LAG_KEYS``)."""
    if not machine.drive:
        return (
            f"machine {machine.name}: a machine is identified from its circle only with SI "
            "drive axes (a machine file with plant = ...); the paper's servo is taken as given"
        )
    name = machine.x.controller_name
    if name not in LAG_KEYS:
        return (
            f"machine {machine.name}: controller {name} has no single position-loop gain; "
            f"the predicted fix needs one of {', '.join(LAG_KEYS)}"
        )
    return None


def lag_key(machine) -> str:
    """The controller key of an axis's lag (``LAG_KEYS``).

    Raises
    ------
    InputError
        The machine is one the fix cannot simulate (:func:`unsupported`).
    """
    reason = unsupported(machine)
    if reason is not None:
        raise InputError(reason)
    return LAG_KEYS[machine.x.controller_name]


def simulate_test(machine, design, radius_in: float, feed_in_per_min: float, directions):
    """The circular test of ``design`` on ``machine`` (figures without the fit: F, G, G_b,
    H), a :class:`~hydroservo.studies.circle.result.CircularTestResult`."""
    from hydroservo.studies.circle.result import simulate_circular_test

    test = simulate_circular_test(
        design,
        machine,
        radius_in,
        feed_in_per_min,
        directions,
        name="predicted",
        diagnosis=False,
    )
    notify = SIMULATED.get()
    if notify is not None:
        notify()
    return test


def with_values(machine, design, values: dict):
    """``machine`` and ``design`` with the fit's values: ``backlash`` (m) and
    ``friction_coulomb`` (N) on both plants, ``Kv_x``, ``Kv_y`` (1/s) on the axes."""
    plant = {k: float(values[k]) for k in PLANT_KEYS if k in values}
    if plant:
        machine = machine.model_copy(
            update={"x": machine.x.replace(**plant), "y": machine.y.replace(**plant)}
        )
    key = lag_key(machine)
    axes = {}
    for axis in "xy":
        if f"{key}_{axis}" in values:
            controller = getattr(design, axis)
            axes[axis] = replace(controller, **{key: float(values[f"{key}_{axis}"])})
    return machine, (replace(design, **axes) if axes else design)


def servo_projector(directions: tuple[str, ...]) -> np.ndarray:
    """The matrix that takes each run's centre offset and the common ellipses out of the
    stacked grids of the runs (an orthogonal projector onto their complement)."""
    angles = np.radians(np.arange(0.0, 360.0, GRID_STEP_DEG))
    count, n = len(directions), angles.size
    columns = []
    for i in range(count):
        for shape in (np.cos(angles), np.sin(angles)):
            col = np.zeros(count * n)
            col[i * n : (i + 1) * n] = shape
            columns.append(col)
    columns += [np.tile(np.cos(2 * angles), count), np.tile(np.sin(2 * angles), count)]
    q, _ = np.linalg.qr(np.column_stack(columns))
    return q


def grid_deviation(test, q: np.ndarray) -> np.ndarray:
    """The stacked radial deviation of a test's runs on the grid, um, less its projection
    on ``q`` (:func:`servo_projector`)."""
    dr = np.concatenate([run.on_grid(GRID_STEP_DEG)[1] for run in test.runs]) * 25.4e6 / 1e3
    return dr - q @ (q.T @ dr)


@dataclass(frozen=True)
class CircleFit:
    """The machine identified from a measured circle.

    Attributes
    ----------
    machine, design
        The identified machine (its plants' ``backlash`` and ``friction_coulomb``) and
        the design in use with the identified position-loop gains.
    values : dict
        The fitted values: ``backlash_m``, ``friction_coulomb_N``, ``<Kv>_x_per_s``,
        ``<Kv>_y_per_s``; ``start`` the same before the fit.
    rms_um : float
        The fit's residual rms (the servo part of the radial deviation), um.
    evaluations : int
        Simulated tests the fit took.
    method : str
    """

    machine: object
    design: object
    values: dict
    start: dict
    rms_um: float
    evaluations: int
    method: str

    def to_dict(self) -> dict:
        """JSON-ready: the values in the units their keys name."""
        return {
            "values": dict(self.values),
            "start": dict(self.start),
            "rms_um": self.rms_um,
            "evaluations": self.evaluations,
            "method": self.method,
        }


def _named(values: dict, key: str) -> dict:
    """The fit's values keyed with their units."""
    return {
        "backlash_m": values["backlash"],
        "friction_coulomb_N": values["friction_coulomb"],
        f"{key}_x_per_s": values[f"{key}_x"],
        f"{key}_y_per_s": values[f"{key}_y"],
    }


def start_values(measured, machine, design) -> dict:
    """The fit's start: the given machine and design, moved by what the measured
    diagnosis says (the lags split to the servo mismatch about their mean; the plant's
    backlash from the step less the screw's stretch under the friction, for a loop read
    at the motor)."""
    key = lag_key(machine)
    lags = [1.0 / getattr(c, key) for c in design.axes]
    values = {f"{key}_{a}": getattr(c, key) for a, c in zip("xy", design.axes)}
    mismatch_ms = measured.figures.get("servo_mismatch_ms", math.nan)
    if math.isfinite(mismatch_ms):
        mean = 0.5 * (lags[0] + lags[1])
        half = 0.5e-3 * mismatch_ms
        # a first-order lag tau shrinks the radius by R (w tau)^2 / 2 on its axis: the
        # mean radius change is -R w^2 (tau_x^2 + tau_y^2) / 4, tau_x - tau_y the mismatch
        omega = measured.feed_in_per_min / 60.0 / measured.radius_in
        shrink = -measured.figures.get("mean_radius_change", {}).get("in", math.nan)
        squares = 4 * shrink / (measured.radius_in * omega**2) - 2 * half**2
        if squares > 0:  # within a factor 4 of the given machine's (a start, not a fit)
            mean = min(max(math.sqrt(0.5 * squares), 0.25 * mean), 4.0 * mean)
        if mean - abs(half) > 0:
            values[f"{key}_x"], values[f"{key}_y"] = 1 / (mean + half), 1 / (mean - half)
    plant = machine.x.plant
    values["friction_coulomb"] = float(getattr(plant, "friction_coulomb", 0.0))
    values["backlash"] = float(getattr(plant, "backlash", 0.0))
    step = measured.figures.get("backlash", {})
    steps = [step.get(f"{a}_in", math.nan) for a in "xy"]
    reads = [getattr(c, "position_feedback", "table") for c in design.axes]
    if all(math.isfinite(s) for s in steps) and reads == ["motor", "motor"]:
        stretch = 2 * values["friction_coulomb"] / float(getattr(plant, "k_axial", math.inf))
        values["backlash"] = max(0.0254 * float(np.mean(steps)) - stretch, 0.0)
    return values


def fit_machine_to_circle(measured, machine, design, max_evaluations: int = 40) -> CircleFit:
    """Identify the machine's servo from a measured circular test (module docstring).

    Parameters
    ----------
    measured : CircularTestResult
        The measured test (one or both directions; its figures with the diagnosis).
    machine : Machine
        The machine to start from (SI drive axes), identified or designed.
    design : DriveDesign
        The controller in use.
    max_evaluations : int
        At most this many simulated tests.

    Returns
    -------
    CircleFit
    """
    from scipy.optimize import least_squares

    key = lag_key(machine)
    names = [*PLANT_KEYS, f"{key}_x", f"{key}_y"]
    bounds = [BOUNDS["Kv"] if n.startswith(key + "_") else BOUNDS[n] for n in names]
    scales = np.array([SCALES["Kv"] if n.startswith(key + "_") else SCALES[n] for n in names])
    plant = machine.x.plant
    fitted = [n for n in names if n not in PLANT_KEYS or hasattr(plant, n)]
    start = start_values(measured, machine, design)
    q = servo_projector(measured.directions)
    target = grid_deviation(measured, q)
    args = (measured.radius_in, measured.feed_in_per_min, measured.directions)
    count = [0]

    def residual(z):
        values = {**start, **{n: s * v for n, s, v in zip(names, scales, z)}}
        count[0] += 1
        try:
            test = simulate_test(*with_values(machine, design, values), *args)
        except InputError:  # values whose circle is not one (the slide going back)
            return np.full(target.size, 1e3)
        if len(test.runs) < len(measured.runs):
            return np.full(target.size, 1e3)
        return grid_deviation(test, q) - target

    index = [names.index(n) for n in fitted]
    lo = np.array([bounds[i][0] for i in index]) / scales[index]
    hi = np.array([bounds[i][1] for i in index]) / scales[index]
    z0 = np.clip(np.array([start[names[i]] for i in index]) / scales[index], lo, hi)

    def sub(z):
        full = np.array([start[n] for n in names]) / scales
        full[index] = z
        return residual(full)

    found = least_squares(
        sub,
        z0,
        bounds=(lo, hi),
        diff_step=1e-3,
        x_scale="jac",
        max_nfev=max_evaluations,
        xtol=1e-3,
        ftol=1e-4,
    )
    values = dict(start)
    for i, z in zip(index, found.x):
        values[names[i]] = float(z * scales[i])
    fit_machine, fit_design = with_values(machine, design, values)
    rms = float(np.sqrt(np.mean(found.fun**2)))
    return CircleFit(
        machine=fit_machine,
        design=fit_design,
        values=_named(values, key),
        start=_named(start, key),
        rms_um=rms,
        evaluations=count[0],
        method=(
            "least squares of the simulated minus the measured radial deviation (0.1 deg "
            "grid, each direction's centre offset and the ellipses common to both "
            "directions, mechanical, projected out) over the plants' backlash and Coulomb "
            f"friction and each axis's {key}, from the given machine's values moved by the "
            "diagnosis (servo mismatch, backlash step)"
        ),
    )


def sampled_test(test, step_deg: float = GRID_STEP_DEG, noise_in: float = 0.0, seed: int = 0):
    """A simulated test as an instrument would give it: each run sampled every
    ``step_deg`` of polar angle along its travel, with Gaussian radial noise of rms
    ``noise_in`` (in), and analysed as a measured test (its full diagnosis).

    Returns
    -------
    CircularTestResult
    """
    from dataclasses import replace as changed

    from hydroservo.studies.circle.analysis import analyse_runs
    from hydroservo.studies.circle.runs import CircleRun

    rng = np.random.default_rng(seed)
    runs = []
    for run in test.runs:
        angles, dr = run.on_grid(step_deg)
        travel = run.turn * angles
        noisy = dr[
            np.round(np.mod(travel, 2 * math.pi) / math.radians(step_deg)).astype(int) % angles.size
        ]
        noisy = noisy + rng.normal(0.0, noise_in, angles.size)
        runs.append(CircleRun.from_dr(run.direction, run.radius_in, travel, noisy))
    figures, _ = analyse_runs(runs, test.feed_in_per_min)
    return changed(test, runs=tuple(runs), figures=figures, source=f"sampled {test.source}")
