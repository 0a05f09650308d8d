"""One call from a design to its score: :func:`evaluate` (a :class:`Simulation` set up,
cached for shipped names, and run), and :func:`evaluate_checked`, which also checks a time
step other than the default against dt/4."""

from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache
from pathlib import Path

from hydroservo.io import limits
from hydroservo.model.design import Design
from hydroservo.model.machine import Machine
from hydroservo.motion.command import CommandTable, load_command
from hydroservo.motion.contour import Contour
from hydroservo.motion.loaders import load_contour
from hydroservo.scoring.index import AUTO, IndexWeights
from hydroservo.simulation.evaluation import Evaluation
from hydroservo.simulation.prepared import LEAD_OUT_TIME
from hydroservo.simulation.run import Simulation
from hydroservo.simulation.timestep import DEFAULT_DT, TimeStepCheck, check_time_step

__all__ = ["evaluate", "evaluate_checked", "DEFAULT_DT"]


@lru_cache(maxsize=8)
def _default_simulation(
    machine: str, contour: str, index: str, dt: float, time_limit: float | None, max_time: float
) -> Simulation:
    return Simulation(machine, contour, index, dt, time_limit, max_time)


def evaluate(
    design: Design | Mapping[str, float] | str | Path,
    *,
    machine: Machine | str | Path = "paper",
    contour: Contour | str | Path = "paper",
    index: IndexWeights | str | Path | None = None,
    dt: float = DEFAULT_DT,
    time_limit: float | None = None,
    command: CommandTable | str | Path | None = None,
    max_time: float | None = None,
    keep_trace: bool | None = None,
    states: bool = False,
) -> Evaluation:
    """Simulate a design on a contour and score it with the performance index.

    Parameters
    ----------
    design : Design, mapping, str or None
        The five parameters ``K1, T1, T2, K3, Lm`` (a dict, a Design, or a design file); on
        a machine of SI drive axes its controllers' values (a mapping, a design file, a
        ``DriveDesign``; None: the machine's own start values).
    machine, contour, index : object, name or path, optional
        Defaults: the paper's machine (Sec. V) and test contour (Fig. 2); the index that
        fits the contour (None or ``"auto"``: the paper's weights on the paper's contour,
        ``reversals`` on any other; see :class:`Simulation`).
    dt : float, optional
        Time step, s.
    time_limit : float, optional
        Longest simulated time, s.
    command : CommandTable or path, optional
        A timed command table (CSV path or object) the servos follow instead of the
        contour's own command; the path error and index still refer to the contour.
    max_time : float, optional
        Refuse a run of more simulated time than this, s (default: the limit in force,
        4 h; see :mod:`hydroservo.io.limits`).
    keep_trace : bool, optional
        Keep every sample of a long run (see :class:`Simulation`; a short run always
        keeps them).
    states : bool, optional
        Keep the servo states in the trace (``Trace.states``; see :meth:`Simulation.run`).

    Returns
    -------
    Evaluation

    Examples
    --------
    >>> import hydroservo as hs
    >>> ev = hs.evaluate("A")
    >>> round(ev.index, 2)
    1.37
    """
    if command is not None and not isinstance(command, CommandTable):
        command = load_command(command)
    if command is not None and time_limit is None:
        # a command that ends after the run would (a planned one, slower than programmed)
        # is followed to its end and the lead-out after it
        programmed = contour if isinstance(contour, Contour) else load_contour(contour)
        if command.t[-1] > programmed.duration + LEAD_OUT_TIME:
            time_limit = float(command.t[-1]) + LEAD_OUT_TIME
    names = (machine, contour, AUTO if index is None else index)
    if keep_trace is None and all(isinstance(v, (str, Path)) for v in names):
        limit = limits.current_max_time() if max_time is None else max_time
        sim = _default_simulation(*(str(v) for v in names), float(dt), time_limit, limit)
    else:
        sim = Simulation(machine, contour, index, dt, time_limit, max_time, keep_trace)
    return sim.run(design, command, states=states)


def evaluate_checked(
    design,
    *,
    machine="paper",
    contour="paper",
    index=None,
    dt: float | None = None,
    command=None,
    trace: str | Path | None = None,
    keep_trace: bool | None = None,
    states: bool = False,
) -> tuple[Evaluation, TimeStepCheck | None]:
    """Evaluate a design and, for a time step other than the default, check it against dt/4.

    Parameters
    ----------
    design, machine, contour, index, command
        As for :func:`hydroservo.evaluate` (``command`` a table or a CSV path).
    dt : float, optional
        Time step, s; None: the converged default (not checked).
    trace : path, optional
        Write the run's samples there (:meth:`Evaluation.write_trace`).
    keep_trace : bool, optional
        Keep the samples of a long run (:class:`hydroservo.Simulation`); implied by
        ``trace``.
    states : bool
        Keep the servo states in the trace (:meth:`hydroservo.Simulation.run`).

    Returns
    -------
    Evaluation, TimeStepCheck or None
    """
    if command is not None and not isinstance(command, CommandTable):
        command = load_command(command)
    step = DEFAULT_DT if dt is None else dt
    if trace is not None:
        keep_trace = True
    ev = evaluate(
        design,
        machine=machine,
        contour=contour,
        index=index,
        dt=step,
        command=command,
        keep_trace=keep_trace,
        states=states,
    )
    if trace is not None:
        ev.write_trace(trace)
    if dt is None or dt == DEFAULT_DT:
        return ev, None
    sim = Simulation(machine, contour, index, step)
    return ev, check_time_step(ev.design, sim, command=command, coarse=ev)
