"""Learning from measured runs: iterative learning control on a real machine
(``anticipate --method learning --measured RUN.csv --out DIR``).

Each call reads the trace of the run just made (``t_s, xc_in, yc_in, x_in, y_in``; mm
spellings too, :func:`~hydroservo.studies.identify.measurement.load_measurement`) and
writes the command of the next run; nothing but measured files passes between runs. The
previous command is ``DIR/command.csv`` (the command this learning wrote, exact) when it
agrees with the run's own ``xc, yc`` columns to ``SAME_COMMAND_IN``, else the run's
``xc, yc`` (what the machine was commanded, at the log's rate). DIR also keeps the
learning's record (``learning.json``: each run's largest measured |e_p|, the step and
where its command was read from) and the best run so far (``best-run.csv``, with its
command ``best-command.csv``).

The update, per axis::

    u_{k+1} = u_b + s Q L d_b

with ``b`` the best run so far (the last one, unless it was worse), ``d_b`` what is
learned from its measured path error vector ``e_b`` (nearest contour point minus slide
position, on the command's grid): by default the part the identified model does not
predict for that run's command, ``e_b - e_model(u_b)`` (``learn = "mismatch"``), else
``e_b`` itself (``"error"``); ``L = conj(T) / (|T|^2 + beta)`` the regularised inverse of
the identified machine's linearised closed loop ``T(jw)`` (``inverse``) and ``Q`` a
zero-phase low-pass at ``cutoff_hz``. Convergence: the error of the linear loop follows
``E_{k+1}(jw) = (1 - s Q L T_real)(jw) E_k(jw)``, which shrinks where
``|1 - s Q(w) L(jw) T_real(jw)| < 1``; :func:`convergence_band` gives the band where this
holds for the identified model and machines near it (the classic ILC condition; above
the band Q takes the update away, so the error there is left as it is).

Monotonic-convergence safeguard: the step ``s`` (1 at first) is the largest of 1, 1/2,
1/4, ... for which the identified model predicts no growth: the measured error plus the
change the model predicts from ``u_b`` to ``u_{k+1}`` (nonlinear simulation of both) has
a largest |e_p| no higher than the best run's, and the model's own largest |e_p| grows by
at most half the tolerance. A run that came out worse by more than
``tolerance_mils`` anyway is rejected: the next command starts from the best run again
with half the step.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from hydroservo.errors import InputError
from hydroservo.io import options
from hydroservo.motion.command import CommandTable
from hydroservo.scoring.path_error import path_errors
from hydroservo.simulation.run import Simulation
from hydroservo.studies.anticipate.base import Reference, axis_designs, flow_limited_speed
from hydroservo.studies.anticipate.inverse import apply_filter, closed_loop_response, inverse_filter

__all__ = [
    "BEST_RUN",
    "STATE_FILE",
    "MeasuredLearningSettings",
    "MeasuredStep",
    "convergence_band",
    "learn_from_run",
    "measured_path_error",
]

STATE_FILE = "learning.json"
BEST_RUN = "best-run.csv"
BEST_COMMAND = "best-command.csv"
COMMAND_FILE = "command.csv"
# in: a command file in DIR is the run's when it agrees with the run's xc, yc this well
SAME_COMMAND_IN = 1e-6
HORIZON_AFTER_END = 0.05  # s: as the simulated learning's (anticipate.HORIZON_AFTER_END)


@dataclass(frozen=True)
class MeasuredLearningSettings:
    """Settings of learning from measured runs.

    Attributes
    ----------
    beta : float
        Regularisation of the inverse L.
    cutoff_hz : float
        Cut-off of the zero-phase Q filter, Hz.
    min_step : float
        The safeguard gives up (writes the best run's command again) below this step.
    tolerance_mils : float
        A run worse than the best by more than this (mil) is rejected.
    speed_margin : float
        Share of each axis's flow-limited speed the command may ask for.
    learn : {"mismatch", "error"}
        What is learned: the part of the measured path error the identified model does
        not predict for the run's command (``e - e_model``: from the model's own best
        command, commissioning's, the runs remove what the model misses), or the whole
        measured error (``e``: from the plain command; the linear inverse cannot learn
        the reversal spikes, so this stalls near a 50 % cut of the largest |e_p|).
    """

    beta: float = 1e-3
    cutoff_hz: float = 30.0
    min_step: float = 1.0 / 16
    tolerance_mils: float = 0.01
    speed_margin: float = 0.9
    learn: str = "mismatch"

    def __post_init__(self):
        for name in ("beta", "cutoff_hz", "min_step", "tolerance_mils", "speed_margin"):
            options.positive(getattr(self, name), name)
        if self.learn not in ("mismatch", "error"):
            raise InputError(f"learn: 'mismatch' or 'error', got {self.learn!r}")


@dataclass(frozen=True)
class MeasuredStep:
    """One learning step: the next command and the record.

    Attributes
    ----------
    command : CommandTable
        The next run's command (s, in).
    run_max_mils : float
        The largest measured |e_p| of the run read, mil.
    best_max_mils : float
        The best run's so far (this one's, unless it was rejected), mil.
    predicted_max_mils : float
        The largest |e_p| the identified model predicts for the next run, mil.
    step : float
        The step s taken (0: none helped; the best run's command again).
    rejected : bool
        The run read was worse than the best by more than the tolerance.
    runs : list of dict
        The record of every run read so far (``learning.json``).
    """

    command: CommandTable
    run_max_mils: float
    best_max_mils: float
    predicted_max_mils: float
    step: float
    rejected: bool
    runs: list

    def to_dict(self) -> dict:
        """JSON-ready: everything but the command."""
        out = asdict(self)
        out.pop("command")
        return out


def measured_path_error(measurement, contour, horizon: float) -> tuple[np.ndarray, np.ndarray]:
    """A run's measured path error vector: the samples' times up to ``horizon`` (s) and
    (2, n) nearest contour point minus measured position, in."""
    t = measurement.t
    x, y = measurement.signals["x"], measurement.signals["y"]
    keep = (t <= horizon) & np.isfinite(x) & np.isfinite(y)
    t, x, y = t[keep], np.ascontiguousarray(x[keep]), np.ascontiguousarray(y[keep])
    n = t.size
    err, xd, yd, vxd, vyd, sd = np.empty((6, n))
    seg = np.empty(n, dtype=np.int64)
    path_errors(x, y, contour.geometry, err, xd, yd, vxd, vyd, seg, sd)
    return t, np.vstack([xd - x, yd - y])


def _on_grid(ref: Reference, t: np.ndarray, values: np.ndarray) -> np.ndarray:
    return np.vstack([np.interp(ref.t, t, v) for v in values])


def _command_of(measured, ref: Reference, folder, name: str) -> tuple[np.ndarray, str]:
    """The command a run was made with, on the grid: the file ``name`` in ``folder`` (the
    command this learning wrote, exact) when it agrees with the run's own ``xc, yc`` to
    ``SAME_COMMAND_IN``; else the run's ``xc, yc`` (sampled at the log's rate)."""
    from hydroservo.motion.command import load_command

    logged = np.vstack([measured.xc, measured.yc])
    path = None if folder is None else Path(folder) / name
    if path is not None and path.exists():
        table = load_command(path)
        ok = np.isfinite(logged).all(axis=0)
        at_rows = np.vstack([np.interp(measured.t[ok], table.t, v) for v in (table.xc, table.yc)])
        if at_rows.size and np.abs(at_rows - logged[:, ok]).max() <= SAME_COMMAND_IN:
            return _on_grid(ref, table.t, np.vstack([table.xc, table.yc])), str(path)
    return _on_grid(ref, measured.t, logged), "the run's xc, yc"


def _largest(e: np.ndarray) -> float:
    return float(np.hypot(e[0], e[1]).max())


def learn_from_run(
    run,
    design,
    machine="paper",
    contour="paper",
    folder: str | Path | None = None,
    settings: MeasuredLearningSettings | None = None,
) -> MeasuredStep:
    """Read a measured run and compute the next command (the module's description).

    Parameters
    ----------
    run : path or Measurement
        The run just made: its command (``xc, yc``) and measured slides (``x, y``).
    design : Design, name or path
        The servo it ran with.
    machine : Machine, name or path
        The identified machine: L, Q and the safeguard's predictions come from it.
    contour
        The contour the runs follow.
    folder : path, optional
        The learning's folder (``learning.json``, ``best-run.csv``): read, then written
        by :func:`write_step`; None: a first run with no record.
    settings : MeasuredLearningSettings, optional

    Returns
    -------
    MeasuredStep
    """
    from hydroservo.studies.identify.measurement import Measurement, load_measurement

    settings = settings or MeasuredLearningSettings()
    measured = run if isinstance(run, Measurement) else load_measurement(run)
    sim = Simulation(machine, contour, keep_trace=True)
    design = sim.axes.design(design)
    ref = Reference(sim, sim.duration + HORIZON_AFTER_END)
    runs, best = _record(folder)
    e_run = _on_grid(ref, *measured_path_error(measured, sim.contour, ref.horizon))
    u_run, source = _command_of(measured, ref, folder, COMMAND_FILE)
    run_max = 1e3 * _largest(e_run)
    rejected = best is not None and run_max > runs[best]["max_mils"] + settings.tolerance_mils
    if rejected:
        base = load_measurement(Path(folder) / BEST_RUN)
        e_base = _on_grid(ref, *measured_path_error(base, sim.contour, ref.horizon))
        u_base, _ = _command_of(base, ref, folder, BEST_COMMAND)
        step = runs[-1]["step"] / 2
    else:
        e_base, u_base = e_run, u_run
        step = 1.0 if not runs else min(1.0, 2 * max(runs[-1]["step"], settings.min_step))
    best_max = 1e3 * _largest(e_base)
    filters = [
        inverse_filter(a, servo, ref.fft_length, ref.dt, settings.beta, settings.cutoff_hz)
        for a, servo in zip(sim.machine.axes, axis_designs(design))
    ]
    speed_limit = settings.speed_margin * np.asarray(flow_limited_speed(sim))
    base_run = sim.run(design, ref.table(u_base), run_until=ref.horizon)
    model_base = ref.path_error_vector(base_run)
    learned = e_base - model_base if settings.learn == "mismatch" else e_base
    correction = np.vstack([apply_filter(learned[a], filters[a], ref.fft_length) for a in (0, 1)])
    chosen, predicted = 0.0, best_max
    while step >= settings.min_step:
        trial = u_base + step * correction
        if ref.within_speed(trial, speed_limit):
            ev = sim.run(design, ref.table(trial), run_until=ref.horizon)
            growth = 1e3 * (ev.max_abs_error - base_run.max_abs_error)
            if ev.completed and growth <= settings.tolerance_mils / 2:
                guess = 1e3 * _largest(e_base + ref.path_error_vector(ev) - model_base)
                if guess <= best_max:
                    chosen, predicted = step, guess
                    break
        step /= 2
    runs = [*runs, {"run": str(measured.source), "max_mils": run_max, "step": chosen}]
    runs[-1]["rejected"] = rejected
    runs[-1]["command_from"] = source
    return MeasuredStep(
        ref.table(u_base + chosen * correction),
        run_max,
        best_max,
        predicted,
        chosen,
        rejected,
        runs,
    )


def _record(folder) -> tuple[list, int | None]:
    """The runs read so far and the index of the best accepted one (None: none yet)."""
    if folder is None or not (Path(folder) / STATE_FILE).exists():
        return [], None
    runs = json.loads((Path(folder) / STATE_FILE).read_text())["runs"]
    accepted = [i for i, r in enumerate(runs) if not r.get("rejected")]
    if not accepted:
        return runs, None
    return runs, min(accepted, key=lambda i: runs[i]["max_mils"])


def write_step(step: MeasuredStep, run, folder: str | Path) -> list[Path]:
    """Write the next command (``command.csv``), the record (``learning.json``) and, when
    the run read is the best so far, its copy (``best-run.csv``) into ``folder``."""
    import shutil

    from hydroservo.io.files import write_text

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    written = [folder / COMMAND_FILE, folder / STATE_FILE]
    accepted = [r for r in step.runs if not r["rejected"]]
    if not step.rejected and step.runs[-1]["max_mils"] == min(r["max_mils"] for r in accepted):
        if (folder / COMMAND_FILE).exists():  # the command this best run was made with
            written.append(folder / BEST_COMMAND)
            shutil.copyfile(folder / COMMAND_FILE, written[-1])
        written.append(folder / BEST_RUN)
        shutil.copyfile(run, written[-1])
    step.command.write_csv(written[0])
    write_text(written[1], json.dumps(step.to_dict(), indent=2) + "\n")
    return written


def convergence_band(
    machine,
    design,
    settings: MeasuredLearningSettings | None = None,
    machines=(),
    f_max_hz: float = 200.0,
) -> dict:
    """Where the ILC condition ``|1 - Q L T| < 1`` holds, per axis.

    Parameters
    ----------
    machine : Machine
        The identified machine (L from it).
    design : Design
        The servo.
    settings : MeasuredLearningSettings, optional
    machines : sequence of Machine
        Machines the real one may be (T from each; default the identified one alone).
    f_max_hz : float
        Highest frequency looked at, Hz.

    Returns
    -------
    dict
        Per axis ``"x"``, ``"y"``: ``band_hz`` (the frequency up to which the condition
        holds for every machine given), ``worst`` (the largest ``|1 - Q L T|`` where it
        holds: near 1 where Q has taken the update away) and ``halving_hz`` (up to which
        each run at least halves the error of the linear loop, ``|1 - Q L T| <= 0.5``).
    """
    settings = settings or MeasuredLearningSettings()
    omega = 2 * np.pi * np.linspace(0.1, f_max_hz, 500)
    q = 1.0 / np.sqrt(1.0 + (omega / (2 * np.pi * settings.cutoff_hz)) ** 8)
    out = {}
    for k, (axis, servo) in enumerate(zip(machine.axes, axis_designs(design))):
        t_model = closed_loop_response(axis, servo, omega)
        inverse = np.conj(t_model) / (np.abs(t_model) ** 2 + settings.beta)
        worst = np.zeros(omega.size)
        for other in machines or (machine,):
            t_real = closed_loop_response(other.axes[k], servo, omega)
            worst = np.maximum(worst, np.abs(1 - q * inverse * t_real))
        out["xy"[k]] = {
            "band_hz": _up_to(omega, worst < 1.0),
            "worst": float(worst[worst < 1.0].max()) if (worst < 1.0).any() else float("nan"),
            "halving_hz": _up_to(omega, worst <= 0.5),
        }
    return out


def _up_to(omega: np.ndarray, holds: np.ndarray) -> float:
    """The frequency (Hz) up to which ``holds`` is true from the lowest one (0: not even
    there)."""
    fails = np.flatnonzero(~holds)
    top = fails[0] if fails.size else omega.size
    return float(omega[top - 1] / (2 * np.pi)) if top else 0.0
