"""The paper's study end to end (``hydroservo reproduce``): start, hill climbing, Table 1.

The paper-like start (design A, or a design calibrated to Table 1's initial column) is
optimized with the paper's hill climbing under the stability constraint; the six peaks
of start and optimum are compared with each other and with the paper's own Table 1
(docs/model.md section 8). :func:`reproduce` returns a :class:`StudyResult` whose
``save(folder)`` writes the report, its figures and data.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hydroservo.io import options
from hydroservo.io.files import json_ready
from hydroservo.io.runfolder import RunFolder, source_label
from hydroservo.model.design import COMPENSATION_KEYS, DESIGN_KEYS, Design, as_design
from hydroservo.progress import ProgressCallback
from hydroservo.simulation.evaluation import Evaluation
from hydroservo.simulation.margins import margins
from hydroservo.simulation.run import Simulation
from hydroservo.simulation.timestep import DEFAULT_DT
from hydroservo.studies.calibrate import CalibrationResult, load_peak_table
from hydroservo.studies.optimize import OptimizationResult, optimize

__all__ = ["HISTORIES", "StudyResult", "peak_reduction", "reproduce", "study_folder"]

HISTORIES = ("history.jsonl", "calibrate.jsonl", "calibrate.jsonl.polish")
CALIBRATED = "calibrated"


def peak_reduction(start: Evaluation, optimum: Evaluation) -> list[float]:
    """Percent reduction of |peak| from start to optimum, per peak."""
    return [
        100.0 * (abs(e0) - abs(e1)) / abs(e0) if e0 else math.nan
        for (_, e0), (_, e1) in zip(start.peaks(), optimum.peaks())
    ]


def _design_summary(ev: Evaluation, machine) -> dict[str, Any]:
    rigid = margins(ev.design, machine)[0]
    spring = margins(ev.design, machine, spring=True)[0]
    return json_ready(
        {
            "design": ev.design.as_dict(),
            "index": ev.index,
            "terms": ev.terms,
            "t_f_s": ev.t_f,
            "peaks": [{"t_s": t, "error_mils": e * 1e3} for t, e in ev.peaks()],
            "margins": {"rigid": rigid.to_dict(), "spring": spring.to_dict()},
        }
    )


@dataclass(frozen=True)
class StudyResult:
    """Result of :func:`reproduce`: start and optimum compared with the paper's Table 1.

    Attributes
    ----------
    start_name : str
        The start as given (a design name or path, or ``"calibrated"``).
    start, optimum : dict
        Summaries (design, index, terms, ``t_f_s``, peaks ``t_s``/``error_mils``, rigid
        and spring margins); ``optimum`` is None when no design qualified.
    optimization : OptimizationResult
        The optimizer's result (without its history).
    calibration : CalibrationResult or None
        The fit to Table 1 when the start was ``"calibrated"``.
    paper : dict
        The paper's Table 1: ``initial`` and ``optimized`` peaks ``[t s, mils]`` and its
        ``reduction_percent``.
    reduction_percent : list of float or None
        |peak| reduction from start to optimum, per peak.
    index_reduction_factor : float or None
        Start index / optimum index.
    meets_paper_reductions : bool or None
        Whether every peak's reduction is at least the paper's (None without an optimum
        or on a contour whose peaks are not the paper's six).
    evaluations : tuple of Evaluation
        The start's and the optimum's runs, with their traces (empty in a result loaded
        from JSON).
    machine : Machine or None
        The machine of the study, for the Bode plots.
    """

    start_name: str
    start: dict
    optimum: dict | None
    optimization: OptimizationResult
    calibration: CalibrationResult | None
    paper: dict
    reduction_percent: list | None
    index_reduction_factor: float | None
    meets_paper_reductions: bool | None
    evaluations: tuple = field(default=(), repr=False, compare=False)
    machine: Any = field(default=None, repr=False, compare=False)

    @property
    def method(self) -> str:
        """The optimizer's method."""
        return self.optimization.method

    @property
    def success(self) -> bool:
        """Whether an optimum met the stability requirement and the time-step check."""
        return self.optimum is not None

    def __repr__(self) -> str:
        if self.optimum is None:
            return f"StudyResult(start={self.start_name!r}, method={self.method!r}, success=False)"
        return (
            f"StudyResult(start={self.start_name!r}, method={self.method!r}, "
            f"index {self.start['index']:.5g} -> {self.optimum['index']:.5g}, "
            f"meets_paper_reductions={self.meets_paper_reductions})"
        )

    def to_dict(self) -> dict[str, Any]:
        """The result as JSON-ready data.

        Returns
        -------
        dict
            What ``result.json`` holds: the start and the optimum, the optimizer's and the
            calibration's results, the paper's Table 1 and the reductions;
            :meth:`from_dict` loads it back.
        """
        return json_ready(
            {
                "start_name": self.start_name,
                "method": self.method,
                "start": self.start,
                "optimum": self.optimum,
                "optimizer": self.optimization.to_dict(),
                "calibration": None if self.calibration is None else self.calibration.to_dict(),
                "paper": self.paper,
                "reduction_percent": self.reduction_percent,
                "index_reduction_factor": self.index_reduction_factor,
                "meets_paper_reductions": self.meets_paper_reductions,
            }
        )

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> StudyResult:
        """Rebuild a result from :meth:`to_dict`'s data.

        Parameters
        ----------
        data : dict
            What :meth:`to_dict` returned (or ``result.json`` read back).

        Returns
        -------
        StudyResult
            The same result, without the runs (:meth:`plot` simulates them again).
        """
        cal = data.get("calibration")
        return cls(
            data["start_name"],
            data["start"],
            data.get("optimum"),
            OptimizationResult.from_dict(data["optimizer"]),
            None if cal is None else CalibrationResult.from_dict(cal),
            data["paper"],
            data.get("reduction_percent"),
            data.get("index_reduction_factor"),
            data.get("meets_paper_reductions"),
        )

    def report(self) -> str:
        """Write the study's report.

        Returns
        -------
        str
            The Markdown of ``report.md``: the Table-1 comparison, the figures and the
            margins of both designs.
        """
        from hydroservo.studies.report import study_report

        return study_report(self)

    def plot(self, path: str | Path | None = None, *, ax=None):
        """Path error of start and optimum with the paper's initial peaks (cf. Fig. 9).

        Needs the runs: a result loaded with :meth:`from_dict` simulates them again (on
        the paper's set-up).

        Parameters
        ----------
        path : path, optional
            Save the figure there.
        ax : pair of Axes, optional
            e_p(t) on the first, the magnified path on the second (default: a new Figure).

        Returns
        -------
        hydroservo.io.plots.Drawn
        """
        from hydroservo.io.plots import plot_evaluations

        runs = self._runs()
        labels = [f"start ({self.start_name}), I={runs[0].index:.4g}"]
        if len(runs) > 1:
            labels.append(f"optimum ({self.method}), I={runs[1].index:.4g}")
        return plot_evaluations(
            list(runs),
            labels=labels,
            path=path,
            ax=ax,
            reference_peaks=[tuple(p) for p in self.paper["initial"]],
            reference_label="paper Table 1, initial",
            title="Path error, start and optimum (cf. the paper's Fig. 9)",
        )

    def _runs(self) -> tuple:
        if self.evaluations:
            return self.evaluations
        sim = Simulation()
        designs = [self.start] + ([self.optimum] if self.optimum else [])
        keys = DESIGN_KEYS + COMPENSATION_KEYS  # the compensations a design may carry
        return tuple(
            sim.run(Design(**{k: v for k, v in s["design"].items() if k in keys})) for s in designs
        )

    def save(self, folder: str | Path) -> list[Path]:
        """Write ``result.json``, ``report.md``, ``best.toml`` and the figures
        (``fig9-path-error.png``, ``bode-start.png``, ``bode-optimum.png`` and the two
        overlaid, ``bode-start-optimum.png``) into ``folder``.

        Parameters
        ----------
        folder : str or Path
            The folder to write into (created).

        Returns
        -------
        list of Path
            The files written.
        """
        from hydroservo.io.files import outputs

        with outputs():  # all of them, or none
            return self._save(Path(folder))

    def _save(self, folder: Path) -> list[Path]:
        from hydroservo.io.files import write_text
        from hydroservo.model.design import write_design

        written = []
        if self.calibration is not None:
            write_design(
                self.calibration.design,
                folder / "start.toml",
                "calibrated",
                f"Fitted to Table 1 (initial): RMS {self.calibration.fit.rms_mils:.3f} mil",
            )
            written.append(folder / "start.toml")
        if self.optimum is not None:
            from hydroservo.model.machine import load_machine
            from hydroservo.model.stability.bode import bode_plot

            write_design(
                self.optimization.design,
                folder / "best.toml",
                "optimum",
                f"{self.method} from {self.start_name}: I = {self.optimum['index']:.6g}",
            )
            self.plot(path=folder / "fig9-path-error.png")
            machine = self.machine if self.machine is not None else load_machine("paper")
            start = Design(**self.start["design"])
            bode_plot(start, machine, folder / "bode-start.png")
            bode_plot(self.optimization.design, machine, folder / "bode-optimum.png")
            bode_plot(
                {"start": start, "optimum": self.optimization.design},
                machine,
                folder / "bode-start-optimum.png",
                spring=False,
            )
            written += [
                folder / n
                for n in (
                    "best.toml",
                    "fig9-path-error.png",
                    "bode-start.png",
                    "bode-optimum.png",
                    "bode-start-optimum.png",
                )
            ]
        write_text(folder / "result.json", json.dumps(self.to_dict(), indent=2, allow_nan=False))
        write_text(folder / "report.md", self.report())
        return [*written, folder / "result.json", folder / "report.md"]


def study_folder(
    out: str | Path,
    design: str = "A",
    method: str = "hill-climb",
    max_evals: int = 2000,
    seed: int | None = 0,
    simulation: Simulation | None = None,
    labels: dict | None = None,
    option: str = "--out",
) -> RunFolder:
    """The run folder of a study, its settings checked (nothing is written).

    Parameters
    ----------
    out : str or Path
        The folder.
    design, method, max_evals, seed
        As for :func:`reproduce`; the fingerprint holds the start (``"calibrated"`` or the
        design's values), the method, the seed and the set-up's contents (machine,
        contour, index, dt). The budget may change on resume: the replayed optimizer then
        ends as an uninterrupted run with the new budget would.
    simulation : Simulation, optional
        The set-up (default: the paper's).
    labels : dict, optional
        ``machine``, ``contour``, ``index`` as given (names or files), stored in run.json.
    option : str
        The option that named the folder, for messages.

    Returns
    -------
    RunFolder
        Call ``check(resume, history=HISTORIES)`` before anything runs.
    """
    from hydroservo.studies.optimize import METHODS, MIN_EVALS

    options.choice(method, "method", METHODS, "method")
    options.count(max_evals, "max_evals", MIN_EVALS, options.MAX_EVALS)
    options.seed(seed, "seed")
    sim = simulation or Simulation()
    labels = labels or {}
    begin = design if design == CALIBRATED else as_design(design).as_dict()
    return RunFolder(
        out,
        "reproduce",
        {
            "design": begin,
            "method": method,
            "max_evals": max_evals,
            "seed": seed,
            "machine": labels.get("machine"),
            "contour": labels.get("contour"),
            "index": labels.get("index"),
            "dt": sim.dt,
        },
        {"machine": sim.machine, "contour": sim.contour, "index": sim.index},
        free=("max_evals",),
        option=option,
    )


def reproduce(
    design: str | Design = "A",
    *,
    out: str | Path | None = None,
    method: str = "hill-climb",
    max_evals: int = 2000,
    seed: int | None = 0,
    machine="paper",
    contour="paper",
    index=None,
    dt: float = DEFAULT_DT,
    resume: bool = False,
    progress: ProgressCallback | None = None,
) -> StudyResult:
    """Run the paper's study; with ``out``, in that run folder, writing the report there.

    Parameters
    ----------
    design : str or Design
        The start: ``"A"`` (or any design, name or path), or ``"calibrated"``: fit the
        design to Table 1's initial peaks first (:func:`hydroservo.calibrate`).
    out : path, optional
        Run folder: run.json, the histories (``history.jsonl``, ``calibrate.jsonl``...),
        then everything :meth:`StudyResult.save` writes (report.md, figures, best.toml,
        result.json).
    method, max_evals, seed
        The optimizer (default: the paper's hill climbing, deterministic: the seed then
        matters only to the calibration's CMA-ES).
    machine, contour, index, dt
        The set-up (as for :func:`hydroservo.evaluate`); the paper's Table 1 columns
        compare only on the paper's contour.
    resume : bool
        Continue a stopped study in ``out`` (same settings) without repeating evaluations.
    progress : callable, optional
        :class:`hydroservo.progress.Progress` events: stages ``"calibrate"`` and
        ``"polish"`` (a calibrated start), then ``"optimize"``.

    Returns
    -------
    StudyResult

    Raises
    ------
    InputError
        Before anything is written: a bad start, method, budget or seed, a folder that
        cannot be written, a folder of another run, or a resume with other settings.
    """
    sim = Simulation(machine, contour, index, dt)
    name = design if isinstance(design, str) else "design"
    if isinstance(design, (str, Path)) and str(design) == CALIBRATED:
        label = CALIBRATED
    else:
        label = as_design(design)
    folder = None
    if out is not None:
        folder = study_folder(
            out,
            CALIBRATED if label == CALIBRATED else label,
            method,
            max_evals,
            seed,
            sim,
            {
                "machine": source_label(machine),
                "contour": source_label(contour),
                "index": source_label(index),
            },
        )
        folder.check(resume, history=HISTORIES, refuse_existing=True)
        folder.create()
    else:
        study_folder(
            ".", CALIBRATED if label == CALIBRATED else label, method, max_evals, seed, sim
        )  # the same option checks
    try:
        calibration = None
        if label == CALIBRATED:
            from hydroservo.studies.calibrate import calibrate

            calibration = calibrate(
                "table1-initial",
                "A",
                simulation=sim,
                seed=seed,
                history_path=None if folder is None else folder.file("calibrate.jsonl"),
                resume=resume,
                progress=progress,
            )
            start_design = calibration.design
        else:
            start_design = label
        result = optimize(
            start_design,
            method,
            simulation=sim,
            max_evals=max_evals,
            seed=seed,
            history_path=None if folder is None else folder.file("history.jsonl"),
            progress=progress,
            resume=resume,
        )
        ev0 = sim.run(start_design)
        paper_initial = load_peak_table("table1-initial")
        paper_optimized = load_peak_table("table1-optimized")
        paper = {
            "initial": [list(p) for p in paper_initial.peaks],
            "optimized": [list(p) for p in paper_optimized.peaks],
            "reduction_percent": list(paper_optimized.reduction_percent or []),
        }
        optimum = reduction = factor = meets = None
        runs: tuple = (ev0,)
        if result.success:
            ev1 = sim.run(result.design)
            runs = (ev0, ev1)
            optimum = _design_summary(ev1, sim.machine)
            reduction = peak_reduction(ev0, ev1)
            factor = ev0.index / ev1.index
            if len(reduction) == len(paper["reduction_percent"]):  # the paper's six peaks
                meets = all(r >= p for r, p in zip(reduction, paper["reduction_percent"]))
        slim = OptimizationResult({**result, "history": []})
        study = StudyResult(
            str(name),
            _design_summary(ev0, sim.machine),
            optimum,
            slim,
            calibration,
            paper,
            reduction,
            factor,
            meets,
            runs,
            sim.machine,
        )
        if folder is not None:
            study.save(folder.path)
            folder.finish()
    finally:
        if folder is not None:
            folder.release()  # a run that did not finish: the folder stays marked
    return study
