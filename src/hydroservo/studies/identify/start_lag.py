"""Before a default fit: the record's own following lag beside the starting machine's.

A record shows its following lag directly (:func:`.lag.following_lag`: the following
error over the command's velocity where the axis moves steadily). The starting machine
simulated on the same command has a lag of its own, set mostly by its controller's
position-loop gain (a cascade's steady lag is about ``1/Kv``), which no plant value of
the default fit can change much. Where the two disagree clearly (:func:`lags_disagree`:
the machine's lag outside the data's 95 % interval and more than ``LAG_FACTOR`` from it),
the default fit could not follow the record: the controller's position-loop gain (its
class's ``POSITION_GAIN``) is fitted too, and a notice says so.
"""

from __future__ import annotations

import math

from hydroservo.model.axes import CONTROLLERS
from hydroservo.model.machine import Machine
from hydroservo.studies.identify.lag import Z_95, experiment_lags

__all__ = ["LAG_FACTOR", "lags_disagree", "position_gain", "start_lag_notice"]

# the machine's lag and the data's disagree clearly beyond this ratio (either way), the
# machine's lag outside the data's 95 % interval besides
LAG_FACTOR = 1.5


def lags_disagree(data_lag_s: float, data_sd_s: float, model_lag_s: float) -> bool:
    """Whether a machine's lag disagrees clearly with the data's: outside the data's 95 %
    interval (``data_lag_s +- Z_95 data_sd_s``) and more than ``LAG_FACTOR`` from it
    (both positive; else, or if any is not finite, not clearly: False).

    Parameters
    ----------
    data_lag_s, data_sd_s : float
        The data's lag and its standard deviation, s.
    model_lag_s : float
        The machine's lag on the same command, s.

    Returns
    -------
    bool
    """
    values = (data_lag_s, data_sd_s, model_lag_s)
    if not all(math.isfinite(v) for v in values) or data_lag_s <= 0 or model_lag_s <= 0:
        return False
    outside = abs(model_lag_s - data_lag_s) > Z_95 * data_sd_s
    return outside and abs(math.log(model_lag_s / data_lag_s)) > math.log(LAG_FACTOR)


def position_gain(machine: Machine) -> str | None:
    """The starting machine's position-loop gain that identify can fit (a drive
    controller's ``POSITION_GAIN``, e.g. the cascade's ``Kv``; None on the paper's
    machine, whose loop is the design's, and on a controller without one such gain)."""
    if not machine.drive:
        return None
    return CONTROLLERS[machine.x.controller_name][0].POSITION_GAIN


def start_lag_notice(problem) -> tuple[str | None, bool, list[dict]]:
    """The record's lag against the starting machine's, each measured axis of each
    experiment of a fit (the start simulated once).

    Parameters
    ----------
    problem : Fit
        The default fit, before it runs.

    Returns
    -------
    notice : str or None
        One line naming the axes that disagree clearly (:func:`lags_disagree`) and what
        follows; None where none does.
    add : bool
        Whether to fit the machine's position-loop gain (:func:`position_gain`) too.
    lags : list of dict
        Per axis compared: ``experiment``, ``axis``, the data's ``data_lag_s`` and
        ``data_sd_s``, the starting machine's ``machine_lag_s``, ``disagree``.
    """
    simulated = problem.simulated(problem.start)
    found, lags = [], []
    for n, (sim, _status) in enumerate(simulated):
        label = problem.experiments[n].label
        for axis, lag in experiment_lags(problem, n, sim, {}, None).items():
            if "model" not in lag:
                continue
            data, model = lag["data"], lag["model"]["lag_s"]
            disagree = lags_disagree(data["lag_s"], data["sd_s"], model)
            lags.append(
                {
                    "experiment": label,
                    "axis": axis,
                    "data_lag_s": data["lag_s"],
                    "data_sd_s": data["sd_s"],
                    "machine_lag_s": model,
                    "disagree": disagree,
                }
            )
            if disagree:
                found.append(
                    f"{label} {axis}: the data lag {1e3 * data['lag_s']:.3g} +- "
                    f"{1e3 * Z_95 * data['sd_s']:.2g} ms (95 %), the machine {1e3 * model:.3g} ms"
                )
    if not found:
        return None, False, lags
    gain = position_gain(problem.machine)
    shown = "; ".join(found)
    if gain is None:
        return (
            f"{shown}: the starting machine's controller has no position-loop gain identify "
            f"fits (check the design, --design, or the machine); give --fit to choose",
            False,
            lags,
        )
    return f"{shown}: {gain} fitted too; give --fit to choose", True, lags
