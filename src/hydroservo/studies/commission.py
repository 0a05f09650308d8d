"""Commissioning: the loop from measurement to command on one machine.

``experiment`` -> measure -> ``identify`` -> ``anticipate --method optimal`` on the
identified machine, as one workflow (``hydroservo commission``; docs/guides/commission.md).

1. The tool proposes the experiments (:func:`proposed_experiments`): the reversal test
   (Coulomb friction TF and backlash thetaD at every reversal; the lag and the settling
   between them show JL and B), 1.9 s of motion, logged at 1 kHz.
2. They are measured: on the shop floor by running the G-code and logging
   ``t_s, xc_in, yc_in, x_in, y_in``; here, as the stand-in for the shop floor, by
   simulating a "real" machine given as a machine file and adding Gaussian noise
   (:func:`measure`).
3. ``identify`` fits the default keys (TF, thetaD, JL, B) from the paper's machine.
4. The optimal command for the design is computed on the identified machine, with each
   of ``COMMISSION_SETTINGS`` in turn (starts, weights of the largest |e_p|,
   finite-difference steps) until one cuts the identified machine's largest |e_p| by
   ``GOOD_CUT_PERCENT``, the best kept: the Levenberg-Marquardt search ends in a local
   minimum that depends on the machine, its start and its step, and the identified
   machine's cut predicts the real one's to about 0.1 points
   when the fit is good (docs/guides/commission.md).

When the "real" machine is known (the simulated stand-in) the command is also scored on
it, against the plain command on the same machine: the cut the acceptance judges.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hydroservo.io import options
from hydroservo.model.design import Design
from hydroservo.model.machine import Machine, load_machine
from hydroservo.motion.command import CommandTable
from hydroservo.simulation.run import Simulation

__all__ = [
    "COMMISSION_SETTINGS",
    "DRAWN_KEYS",
    "LOG_RATE_HZ",
    "MEASURED_COLUMNS",
    "NOISE_IN",
    "CommissionResult",
    "commission",
    "drawn_machines",
    "measure",
    "measured_learning",
    "proposed_experiments",
    "save",
    "score_on",
    "write_experiments",
    "write_run",
]

DRAWN_KEYS = ("TF", "thetaD", "JL", "B")  # the acceptance's machines: each of these off
DRAWN_SPREAD = 0.2  # by a uniform draw within +-20 %
NOISE_IN = 2e-6  # in: the measurement noise of the acceptance (Gaussian, on x and y)
LOG_RATE_HZ = 1000.0  # the rate the measurements are logged at
MEASURED_COLUMNS = ("t_s", "xc_in", "yc_in", "x_in", "y_in")
# The experiments the tool proposes: (kind, make_motion options).
# A chirp (2-40 Hz, 2 s) beside it made the fit worse, not better: its residuals stayed
# 200 times the noise and the estimates went 2-15 % off (docs/guides/commission.md).
PROPOSED = (("reversal", {"amplitude": 0.02, "feed": 12.0, "cycles": 1}),)
# The optimal command's settings for commissioning (OptimalSettings' fields), tried in turn
# until one cuts the identified machine's largest |e_p| by GOOD_CUT_PERCENT (the best kept):
# the Levenberg-Marquardt search ends in a local minimum that depends on the machine and
# its start, and on the finite-difference step (delta_in, default 2e-6 in) as much: on a
# drawn machine two identified machines less than 1e-7 apart (relative) ended at 88.2 and
# 77.8 % from the same start; delta_in 1e-6 and 4e-6 reach other minima
# (docs/guides/commission.md)
COMMISSION_SETTINGS = (
    {"start": "learning"},
    {"start": "learning", "max_weight": 0.5},
    {"start": "reference"},
    {"start": "learning", "max_weight": 2.0},
    {"start": "learning", "delta_in": 1e-6},
    {"start": "learning", "delta_in": 4e-6},
    {"start": "learning", "max_weight": 0.25},
)
GOOD_CUT_PERCENT = 90.0


def drawn_machines(
    count: int, seed: int = 0, machine: Machine | str | Path = "paper"
) -> list[Machine]:
    """Machines as the acceptance draws them: ``machine`` with each of ``DRAWN_KEYS``
    scaled by its own uniform draw within +-``DRAWN_SPREAD`` (both axes alike).

    Parameters
    ----------
    count : int
        How many.
    seed : int
        Seed of the draws (machine k is the k-th draw of one generator).
    machine : Machine, name or path
        The nominal machine (default the paper's).

    Returns
    -------
    list of Machine
        Named ``drawn-SEED-K``; their descriptions give the factors.
    """
    base = machine if isinstance(machine, Machine) else load_machine(machine)
    rng = np.random.default_rng(options.seed(seed, "seed"))
    out = []
    for k in range(count):
        factors = rng.uniform(1 - DRAWN_SPREAD, 1 + DRAWN_SPREAD, len(DRAWN_KEYS))
        values = {key: getattr(base.x, key) * f for key, f in zip(DRAWN_KEYS, factors)}
        words = ", ".join(f"{key} x{f:.4f}" for key, f in zip(DRAWN_KEYS, factors))
        out.append(
            base.replace(**values).model_copy(
                update={"name": f"drawn-{seed}-{k}", "description": f"{base.name} with {words}"}
            )
        )
    return out


def proposed_experiments(machine: Machine | str | Path | None = None) -> list:
    """The test motions commissioning measures (``PROPOSED``): ExperimentMotions of
    :func:`hydroservo.studies.identify.experiments.make_motion`."""
    from hydroservo.studies.identify.experiments import make_motion

    return [make_motion(kind, machine=machine, **given) for kind, given in PROPOSED]


def measure(
    truth: Machine,
    design,
    command: CommandTable,
    contour=None,
    *,
    noise: float = NOISE_IN,
    rate_hz: float = LOG_RATE_HZ,
    seed: int = 0,
    until: float | None = None,
    source: str = "simulated run",
):
    """The stand-in for the shop floor: run ``command`` on the "real" machine ``truth``,
    log it at ``rate_hz`` with Gaussian noise of ``noise`` in on x and y.

    Parameters
    ----------
    truth : Machine
        The machine that plays the real one.
    design : Design, name or path
        The servo it runs with.
    command : CommandTable
        What it is commanded (an experiment's, or a part's).
    contour : Contour, name or path, optional
        The contour the run is scored against (default the paper's).
    noise, rate_hz : float
        The measurement: noise (in, standard deviation) and logging rate (Hz).
    seed : int
        Seed of the noise.
    until : float, optional
        Log to this time (s); default the whole run.
    source : str
        The measurement's name (identify labels its experiment by it).

    Returns
    -------
    (Measurement, Evaluation)
        The logged run as ``identify`` and ``anticipate --measured`` read it, and the
        simulated run itself (with its trace and exact largest |e_p|).
    """
    from hydroservo.studies.identify.measurement import Measurement

    sim = Simulation(truth, "paper" if contour is None else contour, keep_trace=True)
    ev = sim.run(design, command, run_until=until)
    trace = ev.trace
    step = max(1, round(1.0 / (rate_hz * sim.dt)))
    keep = slice(None, None, step)
    t = trace.t[keep]
    rng = np.random.default_rng(options.seed(seed, "seed"))
    signals = {
        "x": trace.x[keep] + rng.normal(0.0, noise, t.size),
        "y": trace.y[keep] + rng.normal(0.0, noise, t.size),
    }
    m = Measurement(source, t, trace.xc[keep], trace.yc[keep], signals, np.arange(t.size))
    return m, ev


def write_run(measurement, path: str | Path) -> Path:
    """Write a measurement as the CSV ``t_s, xc_in, yc_in, x_in, y_in`` (s, in) that
    ``identify --data`` and ``anticipate --measured`` read."""
    from hydroservo.io.files import write_text

    m = measurement
    rows = np.column_stack([m.t, m.xc, m.yc, m.signals["x"], m.signals["y"]])
    lines = [",".join(MEASURED_COLUMNS)]
    lines += [",".join(f"{v:.12g}" for v in row) for row in rows]
    path = Path(path)
    write_text(path, "\n".join(lines) + "\n")
    return path


@dataclass(frozen=True)
class CommissionResult:
    """What :func:`commission` found.

    Attributes
    ----------
    identification : IdentificationResult
        The fit (its ``machine`` is the identified machine).
    anticipation : AnticipationResult
        The optimal command on the identified machine, scored on it.
    experiments : tuple of dict
        Each experiment's kind, duration (s) and samples.
    on_truth : dict or None
        With a known "real" machine: its largest |e_p| (mil) with the plain command and
        with the command, and the cut (%); and the identified keys' errors (%).
    measurements : tuple of Measurement
        The measured experiments the fit used.
    """

    identification: Any
    anticipation: Any
    experiments: tuple
    on_truth: dict | None = field(default=None)
    measurements: tuple = field(default=(), repr=False)

    @property
    def cut_percent(self) -> float | None:
        """The cut of the largest |e_p| on the real machine (None if it is unknown)."""
        return None if self.on_truth is None else self.on_truth["cut_percent"]

    def to_dict(self) -> dict:
        """JSON-ready: the experiments, the identified values, the command's scores."""
        from hydroservo.io.files import json_ready

        a = self.anticipation
        return json_ready(
            {
                "experiments": list(self.experiments),
                "identified": {p.name: p.value for p in self.identification.parameters},
                "on_identified_machine": {
                    "without": a.without["max_abs_error_mils"],
                    "with": a.with_["max_abs_error_mils"],
                    "cut_percent": a.max_error_cut_percent,
                },
                "on_truth": self.on_truth,
            }
        )


def commission(
    design: Design | str | Path,
    truth: Machine | str | Path | None = None,
    data=None,
    *,
    machine: Machine | str | Path = "paper",
    contour="paper",
    noise: float = NOISE_IN,
    seed: int = 0,
    settings: dict | None = None,
    progress=None,
) -> CommissionResult:
    """Measure, identify, and compute the optimal command on the identified machine.

    Parameters
    ----------
    design : Design, name or path
        The servo (the experiments run with it and the command is for it).
    truth : Machine, name or path, optional
        The "real" machine, simulated as the stand-in for the shop floor: the proposed
        experiments are run on it and measured (``noise``, ``seed``), and the command is
        scored on it at the end.
    data : sequence of paths or Measurements, optional
        Measured experiments instead (files ``t_s, xc_in, yc_in, x_in, y_in``); one of
        ``truth`` and ``data``.
    machine : Machine, name or path
        The machine the fit starts from (its other values stay).
    contour
        The contour the command is for (default the paper's).
    noise : float
        The stand-in's measurement noise, in.
    seed : int
        Seed of the stand-in's noise.
    settings : dict, optional
        The optimal command's settings (default: each of ``COMMISSION_SETTINGS`` in
        turn until one cuts the identified machine's largest |e_p| by
        ``GOOD_CUT_PERCENT``, the best of those tried kept).
    progress : callable, optional
        Passed to :func:`hydroservo.studies.anticipate.anticipate`.

    Returns
    -------
    CommissionResult
    """
    from hydroservo.errors import InputError
    from hydroservo.studies.anticipate import anticipate
    from hydroservo.studies.identify import identify

    if (truth is None) == (data is None):
        raise InputError("commission: give the real machine (truth) or measured data, not both")
    real = None
    if truth is not None:
        real = truth if isinstance(truth, Machine) else load_machine(truth)
        data = []
        for k, motion in enumerate(proposed_experiments()):
            m, _ = measure(
                real,
                design,
                motion.command,
                motion.contour,
                noise=noise,
                seed=seed + k,
                source=f"{motion.kind}.csv",
            )
            data.append(m)
    from hydroservo.studies.identify.measurement import Measurement, load_measurement

    data = [d if isinstance(d, Measurement) else load_measurement(d) for d in data]
    found = identify(data, design=design, machine=machine)
    command = None
    for chosen in COMMISSION_SETTINGS if settings is None else (settings,):
        tried = anticipate(
            design, "optimal", machine=found.machine, contour=contour, progress=progress, **chosen
        )
        if command is None or _largest(tried) < _largest(command):
            command = tried
        if command.max_error_cut_percent >= GOOD_CUT_PERCENT:
            break
    experiments = tuple(
        {"source": m.source, "duration_s": m.duration, "samples": int(m.t.size)} for m in data
    )
    on_truth = None
    if real is not None:
        on_truth = score_on(real, design, command.command, contour)
        on_truth["identified_error_percent"] = {
            key: 100 * (getattr(found.machine.x, key) / getattr(real.x, key) - 1)
            for key in DRAWN_KEYS
        }
    return CommissionResult(found, command, experiments, on_truth, tuple(data))


def write_experiments(folder: str | Path) -> list[Path]:
    """Write the proposed experiments into ``folder``: each kind's G-code
    (``KIND.nc``) and command table (``KIND-command.csv``), to run and log on the machine."""
    from hydroservo.io.files import write_text

    folder = Path(folder)
    written = []
    for motion in proposed_experiments():
        written += [folder / f"{motion.kind}.nc", folder / f"{motion.kind}-command.csv"]
        write_text(written[-2], motion.gcode)
        motion.command.write_csv(written[-1])
    return written


def save(result: CommissionResult, folder: str | Path) -> list[Path]:
    """Write a commissioning into ``folder``: the measured runs (``KIND.csv``, when
    simulated), ``identify/`` (the fit, ``identify/machine.toml``), ``command/`` (the
    optimal command, ``command/command.csv``) and ``commission.json``."""
    import json

    from hydroservo.io.files import write_text

    folder = Path(folder)
    written = []
    for m in result.measurements:
        if m.source.endswith(".csv") and not Path(m.source).exists():  # simulated here
            written.append(write_run(m, folder / m.source))
    written.append(result.identification.save(folder / "identify"))
    written += result.anticipation.save(folder / "command")
    written.append(folder / "commission.json")
    write_text(written[-1], json.dumps(result.to_dict(), indent=2) + "\n")
    return written


def _largest(result) -> float:
    """An anticipation's largest |e_p| with its command (inf if its run did not end)."""
    value = result.with_["max_abs_error_mils"]
    return math.inf if value is None else value


def score_on(machine: Machine, design, command: CommandTable, contour="paper") -> dict:
    """A command's largest |e_p| (mil) on a machine against the plain command's, and the
    cut, %."""
    sim = Simulation(machine, contour)
    plain, with_ = sim.run(design), sim.run(design, command)
    a, b = plain.max_abs_error, with_.max_abs_error
    return {
        "plain_max_mils": 1e3 * a,
        "max_mils": 1e3 * b,
        "cut_percent": 100 * (1 - b / a) if a > 0 and math.isfinite(b) else math.nan,
    }


def measured_learning(
    truth: Machine,
    design,
    identified: Machine,
    folder: str | Path,
    *,
    runs: int = 10,
    start: CommandTable | None = None,
    contour="paper",
    noise: float = NOISE_IN,
    seed: int = 0,
    settings=None,
) -> list[dict]:
    """Iterative learning on the stand-in machine through measured files only: each run
    of the command on ``truth`` is logged (:func:`measure`), written to
    ``folder/run-K.csv``, read back and handed to
    :func:`hydroservo.studies.anticipate.measured.learn_from_run` (L, Q and the safeguard
    from ``identified``), whose ``command.csv`` the next run reads.

    Parameters
    ----------
    truth, identified : Machine
        The "real" machine and the identified one.
    design : Design, name or path
    folder : path
        Where the runs and the learning's record go.
    runs : int
        Runs made (the first with ``start``, default the plain command).
    start : CommandTable, optional
        The first run's command (default the contour's own).
    contour, noise, seed, settings
        The contour; the measurement's noise (in) and seed; the learning's settings.

    Returns
    -------
    list of dict
        Per run: its exact largest |e_p| on ``truth`` (``max_mils``, from the
        simulation), the measured one, the cut against the plain command (%) and the step
        the learning took after it.
    """
    from hydroservo.motion.command import load_command
    from hydroservo.studies.anticipate import HORIZON_AFTER_END
    from hydroservo.studies.anticipate.measured import learn_from_run, write_step

    folder = Path(folder)
    sim = Simulation(truth, contour)
    plain = sim.run(design).max_abs_error
    command = start if start is not None else CommandTable(*sim.command_table())
    folder.mkdir(parents=True, exist_ok=True)
    command.write_csv(folder / "command.csv")  # the first run's, as a user puts it there
    command = load_command(folder / "command.csv")
    out = []
    for k in range(runs):
        m, _ = measure(
            truth,
            design,
            command,
            contour,
            noise=noise,
            seed=seed + k,
            until=sim.duration + HORIZON_AFTER_END,
        )
        scored = sim.run(design, command)
        path = write_run(m, folder / f"run-{k + 1}.csv")
        step = learn_from_run(path, design, identified, contour, folder, settings)
        write_step(step, path, folder)
        command = load_command(folder / "command.csv")
        out.append(
            {
                "run": k + 1,
                "max_mils": 1e3 * scored.max_abs_error,
                "measured_max_mils": step.run_max_mils,
                "cut_percent": 100 * (1 - scored.max_abs_error / plain),
                "step": step.step,
                "rejected": step.rejected,
            }
        )
    return out
