"""Normalised sensitivities of the index and of each peak to every machine and design
parameter at a design, (dQ/Q) / (dp/p) by central differences of +-1 %, and a tornado plot.
Parameters whose value is 0 or inf (nothing to scale) get sensitivity 0. On a machine of SI
drive axes the parameters are its plant's values (SI) and its controllers' (but their
sampling periods), :mod:`hydroservo.studies.machine_values`."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hydroservo.io import options
from hydroservo.io.files import json_ready
from hydroservo.io.units import REPORTS, current_report_units
from hydroservo.model.design import Design
from hydroservo.progress import ProgressCallback, Reporter
from hydroservo.simulation.run import Simulation
from hydroservo.simulation.timestep import DEFAULT_DT, TimeStepCheck, check_time_step
from hydroservo.studies.machine_values import (
    axis_value,
    design_from_dict,
    design_keys,
    design_value,
    scaled_design,
    value_keys,
)

__all__ = ["SensitivityResult", "sensitivity", "STEP"]

STEP = 0.01
RESULT_FILE = "sensitivity.json"


def _quantities(ev) -> np.ndarray:
    peaks = [abs(e) * 1e3 for _, e in ev.peaks()]
    return np.array([ev.index if ev.completed else np.nan, ev.max_abs_error * 1e3, *peaks])


@dataclass(frozen=True)
class SensitivityResult:
    """Normalised sensitivities (dQ/Q) / (dp/p) at a design.

    Attributes
    ----------
    design : Design or DriveDesign
        (of a result read from JSON on SI drive axes: the controller's values, a mapping)
    setup : dict
        ``machine``, ``contour``, ``index`` (names) and ``dt`` (s).
    step : float
        Relative step of the central differences (0.01: +-1 %).
    quantities : tuple of str
        ``index``, ``max_abs_error_mils`` and ``peak_K_mils`` (each peak's magnitude).
    base : tuple of float
        The quantities at the design (the index; mils for the others).
    rows : tuple of dict
        ``{"parameter", "kind" ("design" or "machine"), "values"}``: one sensitivity per
        quantity (None where a run did not complete), sorted by the index's magnitude.
    dt_check : TimeStepCheck or None
        A time step other than the default, checked against dt/4 at the design.
    """

    design: Design
    setup: dict
    step: float
    quantities: tuple
    base: tuple
    rows: tuple = field(repr=False)
    dt_check: TimeStepCheck | None = None

    def of(self, parameter: str, quantity: str = "index") -> float | None:
        """Look one sensitivity up.

        Parameters
        ----------
        parameter : str
            A design or machine key (``"TF"``, ``"K1"``).
        quantity : str
            One of :attr:`quantities` (``"index"``, ``"max_abs_error_mils"``,
            ``"peak_3_mils"``).

        Returns
        -------
        float or None
            (dQ/Q) / (dp/p) of the quantity to the parameter; None where a run did not
            complete.
        """
        k = self.quantities.index(quantity)
        return next(r["values"][k] for r in self.rows if r["parameter"] == parameter)

    def __repr__(self) -> str:
        top = ", ".join(
            f"{r['parameter']} {r['values'][0]:+.2f}"
            for r in self.rows[:3]
            if r["values"][0] is not None
        )
        return f"SensitivityResult({len(self.rows)} parameters, largest on the index: {top})"

    def to_dict(self) -> dict[str, Any]:
        """The result as JSON-ready data (``sensitivity.json``).

        Returns
        -------
        dict
            Design, setup, step, quantities, base values, rows and ``dt_check``; the
            quantities' names and base values in the report units in force (in mm
            ``max_abs_error_mm``, ``peak_K_mm``; the sensitivities have no unit).
        """
        shown = current_report_units()
        keyed = [shown.keyed(q) for q in self.quantities]
        return json_ready(
            {
                "design": self.design.as_dict(),
                "setup": dict(self.setup),
                "step": self.step,
                "quantities": [name for name, _ in keyed],
                "base": [value * factor for value, (_, factor) in zip(self.base, keyed)],
                "rows": [dict(r) for r in self.rows],
                "dt_check": None if self.dt_check is None else self.dt_check.to_dict(),
            }
        )

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> SensitivityResult:
        """Rebuild a result from :meth:`to_dict`'s data.

        Parameters
        ----------
        data : dict
            What :meth:`to_dict` returned (or ``sensitivity.json`` read back).

        Returns
        -------
        SensitivityResult
            The same result (a mm report's quantities back in mils).
        """
        names, base = [], []
        for name, value in zip(data["quantities"], data["base"]):
            inch = name.removesuffix("_mm") + "_mils" if name.endswith("_mm") else name
            names.append(inch)
            base.append(value / REPORTS["mm"].keyed(inch)[1] if inch != name else value)
        return cls(
            design_from_dict(data["design"]),
            dict(data["setup"]),
            float(data["step"]),
            tuple(names),
            tuple(base),
            tuple(dict(r) for r in data["rows"]),
            None if data.get("dt_check") is None else TimeStepCheck.from_dict(data["dt_check"]),
        )

    def plot(self, path: str | Path | None = None, *, ax=None, top: int = 15, title: str = ""):
        """Tornado plot: horizontal bars of the index's sensitivities, largest at the top
        (orange: design parameters, blue: machine parameters).

        Parameters
        ----------
        path : str or Path, optional
            Write the figure there (format by suffix).
        ax : matplotlib Axes, optional
            Draw on it; default a new figure.
        top : int
            How many parameters to show, the largest.
        title : str
            The plot's title.

        Returns
        -------
        hydroservo.io.plots.Drawn
            The figure, its axes and the bars.
        """
        from hydroservo.io.plots import figure_and_axes, finish

        rows = [r for r in self.rows if r["values"][0]][:top][::-1]
        fig, (axes,) = figure_and_axes(ax, (1, 1), (7, 0.35 * len(rows) + 1.5))
        colors = ["tab:orange" if r["kind"] == "design" else "tab:blue" for r in rows]
        bars = axes.barh(
            [r["parameter"] for r in rows], [r["values"][0] for r in rows], color=colors
        )
        axes.axvline(0, color="k", lw=0.8)
        axes.set_xlabel("(dI/I) / (dp/p)   (orange: design, blue: machine)")
        axes.set_title(title or "Normalised sensitivity of the index")
        axes.grid(axis="x", alpha=0.3)
        return finish(fig, (axes,), list(bars.patches), path, own=ax is None)

    def save(self, folder: str | Path) -> list[Path]:
        """Write sensitivity.json and tornado.png.

        Parameters
        ----------
        folder : str or Path
            The folder to write into (created; both files or none).

        Returns
        -------
        list of Path
            The files written.
        """
        from hydroservo.io.files import outputs, write_text

        folder = Path(folder)
        written = [folder / RESULT_FILE, folder / "tornado.png"]
        with outputs():  # both, or none
            write_text(written[0], json.dumps(self.to_dict(), indent=2) + "\n")
            self.plot(path=written[1])
        return written

    @classmethod
    def load(cls, folder: str | Path) -> SensitivityResult:
        """Read a result :meth:`save` wrote.

        Parameters
        ----------
        folder : str or Path
            The folder holding ``sensitivity.json``.

        Returns
        -------
        SensitivityResult
            The result.
        """
        return cls.from_dict(json.loads((Path(folder) / RESULT_FILE).read_text()))


def sensitivity(
    design,
    *,
    machine="paper",
    contour="paper",
    index=None,
    dt: float = DEFAULT_DT,
    simulation: Simulation | None = None,
    step: float = STEP,
    progress: ProgressCallback | None = None,
) -> SensitivityResult:
    """Normalised sensitivities of the index, max |e_p| and each peak's magnitude to every
    design and machine parameter, by central differences of +-``step``.

    Parameters
    ----------
    design : Design, mapping, name or path
        On a machine of SI drive axes its controllers' values (None: the machine's own).
    machine, contour, index, dt
        As for :func:`hydroservo.evaluate` (unless ``simulation`` is given).
    simulation : Simulation, optional
        The set-up; its machine's x-axis values are the machine parameters scaled (on
        both axes).
    step : float
        Relative step, 0 < step < 1.
    progress : callable, optional
        Receives a :class:`hydroservo.progress.Progress` after every simulation (stage
        ``"sensitivity"``, ``item`` the parameter).

    Returns
    -------
    SensitivityResult
        With ``dt_check`` when the time step is not the default.
    """
    options.positive(step, "step")
    if step >= 1:
        from hydroservo.errors import InputError

        raise InputError(f"step: must be below 1 (a relative step), got {step}")
    simulation = simulation or Simulation(machine, contour, index, dt)
    design = simulation.axes.design(design)  # the paper's Design, or an SI drive's
    machine_ = simulation.machine
    design_part = design_keys(design)
    keys = design_part + value_keys(machine_)
    report = Reporter(progress, total=1 + 2 * len(keys), stage="sensitivity")
    base = _quantities(simulation.run(design))
    report()
    names = ["index", "max_abs_error_mils"] + [f"peak_{k + 1}_mils" for k in range(base.size - 2)]
    rows = []
    for key in keys:
        is_design = key in design_part
        value = design_value(design, key) if is_design else axis_value(machine_.x, key)
        kind = "design" if is_design else "machine"
        if value == 0 or not np.isfinite(value):
            rows.append({"parameter": key, "kind": kind, "values": [0.0] * base.size})
            report(key, advance=2)
            continue
        out = []
        for factor in (1 + step, 1 - step):
            if is_design:
                ev = simulation.run(scaled_design(design, key, factor))
            else:
                ev = simulation.with_machine(machine_.scaled(key, factor)).run(design)
            out.append(_quantities(ev))
            report(key)
        s = (out[0] - out[1]) / (2 * step) / base
        rows.append(
            {
                "parameter": key,
                "kind": kind,
                "values": [json_ready(float(v)) for v in s],
            }
        )
    rows.sort(key=lambda r: -abs(r["values"][0] or 0.0))
    setup = {
        "machine": machine_.name,
        "contour": simulation.contour.name,
        "index": simulation.index.name,
        "dt": simulation.dt,
    }
    dt_check = check_time_step(design, simulation) if simulation.dt != DEFAULT_DT else None
    return SensitivityResult(
        design,
        setup,
        float(step),
        tuple(names),
        tuple(float(v) for v in base),
        tuple(rows),
        dt_check,
    )
