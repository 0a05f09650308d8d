"""Fit the five design parameters so the error peaks match a peak table (e.g. Table 1).

The paper gives its starting design only through its error peaks (Table 1, "initial"),
so a paper-like start is found by fitting. The fit is multimodal (docs/model.md section 6:
Nelder-Mead from starts a factor 2 away ends at 0.37-0.65 mil), so the default method is
CMA-ES, polished by Nelder-Mead.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from hydroservo.errors import InputError, SearchFailed
from hydroservo.io import files, units
from hydroservo.io.files import json_ready
from hydroservo.io.runfolder import source_label
from hydroservo.model.design import COMPENSATION_KEYS, DESIGN_KEYS, Design, as_design
from hydroservo.progress import ProgressCallback
from hydroservo.simulation.evaluation import Evaluation
from hydroservo.simulation.run import Simulation
from hydroservo.simulation.timestep import DEFAULT_DT

__all__ = [
    "CalibrationResult",
    "PeakFit",
    "PeakTable",
    "calibrate",
    "evaluation_budget",
    "load_peak_table",
    "peak_fit",
    "peak_mismatch",
]

SEARCH_EVALS = 3000  # default budget of the global search
POLISH_EVALS = 600  # and of the Nelder-Mead polish after it
CALIBRATE_EVALS = SEARCH_EVALS + POLISH_EVALS  # default budget: search plus polish
TIME_TOLERANCE = 0.005  # s: peak-time misses below this cost nothing
TIME_WEIGHT = 100.0  # mil of objective per second of time miss beyond the tolerance


@dataclass(frozen=True)
class PeakTable:
    """Target error peaks: ``peaks[i] = (t s, e_p mils)``.

    ``source`` (the file, named in errors) is a plain attribute, not a field: it is not
    part of the table's content.
    """

    name: str
    peaks: tuple[tuple[float, float], ...]
    reduction_percent: tuple[float, ...] | None = None
    source: ClassVar[str] = ""


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def load_peak_table(name_or_path: str | Path = "table1-initial") -> PeakTable:
    """Load a peak table by shipped name (``table1-initial``, ``table1-optimized``) or path.

    The file has ``peaks = [[t, mils], ...]`` (t in s, >= 0; finite numbers, booleans and
    strings refused; or the errors in another unit: ``peaks_um``, ``peaks_mm``,
    ``peaks_in``) and optionally ``reduction_percent`` (one number per peak), ``name``
    and ``description`` (strings).

    Raises
    ------
    InputError
        One line naming the file and the key (and the entry) that is wrong.
    """
    path = files.resolve(name_or_path, "peaks")
    data = files.read_toml(path)
    # the errors in mils, or in the unit a spelling names (peaks_um, hydroservo.io.units)
    spelled, factor = units.one_spelling(data, "peaks", "mils", str(path))
    if spelled not in (None, "peaks"):
        data["peaks"] = data.pop(spelled)
    unknown = set(data) - {"name", "description", "peaks", "reduction_percent"}
    if unknown:
        raise InputError(f"{path}: unknown key '{sorted(unknown)[0]}'")
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise InputError(f"{path}: key '{key}': must be a string, got {data[key]!r}")
    if "peaks" not in data:
        raise InputError(f"{path}: missing key 'peaks' (a list of [t, mils] pairs)")
    raw = data["peaks"]
    if not isinstance(raw, list) or not raw:
        raise InputError(
            f"{path}: key 'peaks': must be a non-empty list of [t, mils] pairs, got {raw!r}"
        )
    for i, pair in enumerate(raw, 1):
        if not (isinstance(pair, list) and len(pair) == 2 and all(map(_is_number, pair))):
            raise InputError(
                f"{path}: key 'peaks': entry {i} must be a pair of finite "
                f"numbers [t, mils], got {pair!r}"
            )
        if pair[0] < 0:
            raise InputError(f"{path}: key 'peaks': entry {i}: time {pair[0]!r} s is negative")
    reduction = data.get("reduction_percent")
    if reduction is not None:
        if not (isinstance(reduction, list) and all(map(_is_number, reduction))):
            raise InputError(
                f"{path}: key 'reduction_percent': must be a list of finite "
                f"numbers, got {reduction!r}"
            )
        if len(reduction) != len(raw):
            raise InputError(
                f"{path}: key 'reduction_percent': {len(reduction)} values for {len(raw)} peaks"
            )
    table = PeakTable(
        data.get("name", path.stem),
        tuple((float(t), float(e) if factor == 1.0 else float(e) * factor) for t, e in raw),
        tuple(float(r) for r in reduction) if reduction else None,
    )
    object.__setattr__(table, "source", str(path))
    return table


@dataclass(frozen=True)
class PeakFit:
    """How well an evaluation's peaks match a table."""

    rms_mils: float
    max_time_miss: float  # s, 0 where the target time lies in a held peak's span
    errors_mils: tuple[float, ...]
    time_misses: tuple[float, ...]

    def to_dict(self) -> dict:
        """JSON-ready data (:meth:`from_dict` loads it back)."""
        return json_ready(
            {
                "rms_mils": self.rms_mils,
                "max_time_miss_s": self.max_time_miss,
                "errors_mils": list(self.errors_mils),
                "time_misses_s": list(self.time_misses),
            }
        )

    @classmethod
    def from_dict(cls, data: dict) -> PeakFit:
        """The fit :meth:`to_dict` describes."""
        num = lambda v: math.inf if v is None else float(v)  # noqa: E731
        return cls(
            num(data["rms_mils"]),
            num(data["max_time_miss_s"]),
            tuple(map(num, data["errors_mils"])),
            tuple(map(num, data["time_misses_s"])),
        )


def peak_fit(ev: Evaluation, table: PeakTable) -> PeakFit:
    """Compare the evaluation's peaks with the table."""
    peaks = ev.peaks()
    if len(peaks) != len(table.peaks):
        raise InputError(
            f"{table.source or 'peak table ' + table.name}: {len(table.peaks)} "
            f"peaks, the contour defines {len(peaks)}"
        )
    spans = ev.peak_spans()
    errors, misses = [], []
    for (t, e), (lo, hi), (t_ref, e_ref) in zip(peaks, spans, table.peaks):
        errors.append(e * 1e3 - e_ref if math.isfinite(e) else math.inf)
        misses.append(
            0.0
            if lo <= t_ref <= hi
            else min(abs(t_ref - lo), abs(t_ref - hi))
            if math.isfinite(t)
            else math.inf
        )
    rms = math.sqrt(float(np.mean(np.square(errors))))
    return PeakFit(rms, max(misses), tuple(errors), tuple(misses))


def peak_mismatch(table: PeakTable) -> Callable[[Evaluation], float]:
    """Objective: RMS peak difference (mils) plus a penalty on time misses over 5 ms."""

    def objective(ev: Evaluation) -> float:
        fit = peak_fit(ev, table)
        excess = np.maximum(np.asarray(fit.time_misses) - TIME_TOLERANCE, 0.0)
        return fit.rms_mils + TIME_WEIGHT * math.sqrt(float(np.mean(excess**2)))

    return objective


def evaluation_budget(
    method: str = "cma-es", max_evals: int = SEARCH_EVALS, polish_evals: int = POLISH_EVALS
) -> int:
    """Evaluations a calibration may take at most: the search's budget plus the
    Nelder-Mead polish's (none after a Nelder-Mead search)."""
    return max_evals + (polish_evals if polish_evals and method != "nelder-mead" else 0)


CALIBRATED_FILE = "calibrated.toml"
RESULT_FILE = "result.json"
HISTORIES = ("history.jsonl", "history.jsonl.polish")


@dataclass(frozen=True)
class CalibrationResult:
    """Result of :func:`calibrate`: the fitted design and how well its peaks match.

    Attributes
    ----------
    design : Design
        The fitted design.
    fit : PeakFit
        RMS peak difference (mils) and the largest peak-time miss (s).
    peaks : tuple of (float, float)
        The fitted design's peaks, ``(t s, e_p mils)``.
    target : tuple of (float, float)
        The table's peaks, ``(t s, e_p mils)``.
    target_name : str
        The table's name.
    index : float
        The fitted design's index.
    nfev : int
        Evaluations of the search and the polish together.
    method : str
        The global search's method (``cma-es`` by default), polished by Nelder-Mead.
    seed : int or None
        The search's seed (it changes only a stochastic method's run, CMA-ES's).
    message : str
        Why the search (and the polish) stopped.
    """

    design: Design
    fit: PeakFit
    peaks: tuple[tuple[float, float], ...]
    target: tuple[tuple[float, float], ...]
    target_name: str
    index: float
    nfev: int
    method: str
    seed: int | None
    message: str = ""

    def __repr__(self) -> str:
        shown = ", ".join(f"{k}={v:.4g}" for k, v in self.design.as_dict().items())
        return (
            f"CalibrationResult(rms_mils={self.fit.rms_mils:.4g}, "
            f"max_time_miss_s={self.fit.max_time_miss:.4g}, nfev={self.nfev}, "
            f"design=[{shown}])"
        )

    def to_dict(self) -> dict[str, Any]:
        """The result as JSON-ready data.

        Returns
        -------
        dict
            What the CLI's ``--json`` prints and ``result.json`` holds (errors in mils,
            times in s); :meth:`from_dict` loads it back.
        """
        return json_ready(
            {
                "design": self.design.as_dict(),
                "fit": self.fit.to_dict(),
                "index": self.index,
                "nfev": self.nfev,
                "method": self.method,
                "seed": self.seed,
                "message": self.message,
                "target_name": self.target_name,
                "peaks": [{"t_s": t, "error_mils": e} for t, e in self.peaks],
                "target": [{"t_s": t, "error_mils": e} for t, e in self.target],
            }
        )

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CalibrationResult:
        """Rebuild a result from :meth:`to_dict`'s data.

        Parameters
        ----------
        data : dict
            What :meth:`to_dict` returned (or ``result.json`` read back).

        Returns
        -------
        CalibrationResult
            The same result.
        """
        num = lambda v: math.inf if v is None else float(v)  # noqa: E731
        pairs = lambda rows: tuple((num(r["t_s"]), num(r["error_mils"])) for r in rows)  # noqa: E731
        return cls(
            Design(
                **{
                    k: float(v)
                    for k, v in data["design"].items()
                    if k in DESIGN_KEYS + COMPENSATION_KEYS
                }
            ),
            PeakFit.from_dict(data["fit"]),
            pairs(data["peaks"]),
            pairs(data["target"]),
            data.get("target_name", ""),
            num(data["index"]),
            int(data["nfev"]),
            data.get("method", ""),
            data.get("seed"),
            data.get("message", ""),
        )

    def save(self, folder: str | Path) -> list[Path]:
        """Write ``calibrated.toml`` (the fitted design) and ``result.json``.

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
        from hydroservo.model.design import write_design

        folder = Path(folder)
        with outputs():
            write_design(
                self.design,
                folder / CALIBRATED_FILE,
                "calibrated",
                f"Fitted to {self.target_name}: RMS {self.fit.rms_mils:.3f} mil",
            )
            write_text(folder / RESULT_FILE, json.dumps(self.to_dict(), indent=2, allow_nan=False))
        return [folder / CALIBRATED_FILE, folder / RESULT_FILE]

    def plot(self, path: str | Path | None = None, *, ax=None):
        """The fitted peaks against the target's, |e_p| (mils) at their times.

        Parameters
        ----------
        path : path, optional
            Save the figure there (PNG, SVG, PDF by suffix).
        ax : matplotlib Axes, optional
            Draw here; otherwise on a new Figure (without pyplot).

        Returns
        -------
        hydroservo.io.plots.Drawn
            The figure, its axes and the two point sets.
        """
        from hydroservo.io.plots import figure_and_axes, finish

        shown = units.current_report_units()  # mils, or um in a mm report
        per_mil = shown.small / 1e3
        own = ax is None
        fig, (ax,) = figure_and_axes(ax, (1, 1), (7, 4))
        artists = [
            ax.scatter(
                [t for t, _ in self.target],
                [e * per_mil for _, e in self.target],
                marker="o",
                facecolors="none",
                edgecolors="C0",
                label=f"target ({self.target_name})",
            ),
            ax.scatter(
                [t for t, _ in self.peaks],
                [e * per_mil for _, e in self.peaks],
                marker="x",
                color="C1",
                label=f"fit (RMS {self.fit.rms_mils * per_mil:.3f} {shown.small_unit})",
            ),
        ]
        ax.set_xlabel("t (s)")
        ax.set_ylabel(f"path error peak ({shown.small_label})")
        ax.legend()
        return finish(fig, [ax], artists, path, own=own)


def calibrate_folder(
    out: str | Path,
    table: PeakTable,
    target_label,
    start: Design,
    method: str,
    max_evals: int,
    seed: int | None,
    stability,
    simulation: Simulation,
    labels: dict | None = None,
    option: str = "--out",
):
    """The run folder of a calibration, its settings and fingerprint (nothing written)."""
    from hydroservo.io.runfolder import RunFolder

    labels = labels or {}
    settings = {
        "target": target_label,
        "design": start.as_dict(),
        "method": method,
        "max_evals": max_evals,
        "seed": seed,
        "no_stability": not stability.enabled,
        "machine": labels.get("machine"),
        "contour": labels.get("contour"),
        "index": labels.get("index"),
        "dt": simulation.dt,
    }
    content = {
        "target": table,
        "machine": simulation.machine,
        "contour": simulation.contour,
        "index": simulation.index,
    }
    return RunFolder(out, "calibrate", settings, content, option=option)


def calibrate(
    target: PeakTable | str | Path = "table1-initial",
    start="A",
    *,
    method: str = "cma-es",
    max_evals: int = SEARCH_EVALS,
    polish_evals: int = POLISH_EVALS,
    seed: int | None = 0,
    machine="paper",
    contour="paper",
    index=None,
    dt: float = DEFAULT_DT,
    simulation: Simulation | None = None,
    out: str | Path | None = None,
    resume: bool = False,
    history_path: str | Path | None = None,
    progress: ProgressCallback | None = None,
    bounds=None,
    stability=None,
) -> CalibrationResult:
    """Fit the design so its error peaks match a peak table (Table 1 by default).

    A global search (``method``, default CMA-ES) is polished by Nelder-Mead (its own
    progress stage, ``"polish"``); at most ``evaluation_budget(method, max_evals,
    polish_evals)`` evaluations, all counted in ``nfev``.

    Parameters
    ----------
    target : PeakTable, str or Path
        The table (shipped name ``table1-initial``, ``table1-optimized`` or a file).
    start : Design, mapping, str or Path
        Start design of the search.
    method, max_evals, polish_evals, seed
        The global search and its budget, the polish's budget (0: no polish); the seed
        matters only to a stochastic method.
    machine, contour, index, dt, simulation
        The set-up (as for :func:`hydroservo.optimize`).
    out : path, optional
        Run folder: run.json, ``history.jsonl`` (search), ``history.jsonl.polish``, then
        ``calibrated.toml`` and ``result.json``.
    resume : bool
        Continue the stopped fit in ``out`` (same settings).
    history_path : path, optional
        Bare histories (``history_path`` and ``history_path.polish``) without a run folder,
        for a caller that owns the folder (``reproduce``).
    progress : callable, optional
        Receives :class:`hydroservo.progress.Progress` events: stage ``"calibrate"``
        then ``"polish"``.
    bounds : mapping, optional
        Bounds of the design parameters (see :func:`hydroservo.optimize`).
    stability : StabilityRequirement, optional
        Default 6 dB and 45 deg: the paper's start came from a classical design, and
        without the margins the closest fit is a limit cycle (RMS 0.14 mil from design A,
        position loop unstable). ``StabilityRequirement(enabled=False)`` fits without.

    Returns
    -------
    CalibrationResult

    Raises
    ------
    InputError
        A table that does not fit the contour's peaks, bad options, a run folder of
        another run, before anything is written.
    SearchFailed
        No evaluated design met the stability requirement (and the time-step check): the
        search found nothing to report (the command line exits with status 1).
    """
    from hydroservo.io import options
    from hydroservo.studies.optimize import METHODS, MIN_EVALS, StabilityRequirement

    options.choice(method, "method", METHODS, "method")
    options.count(max_evals, "max_evals", MIN_EVALS, options.MAX_EVALS)
    options.seed(seed, "seed")
    stability = StabilityRequirement() if stability is None else stability
    table = target if isinstance(target, PeakTable) else load_peak_table(target)
    start = as_design(start)
    sim = (
        simulation
        if simulation is not None
        else Simulation(machine, contour, index, dt, keep_trace=True)  # peak spans
    )
    # a table that does not fit the contour's peaks is refused before any history is written
    peak_fit(sim.run(start), table)
    folder = None
    if out is not None:
        folder = calibrate_folder(
            out,
            table,
            table.source or table.name if isinstance(target, PeakTable) else source_label(target),
            start,
            method,
            max_evals,
            seed,
            stability,
            sim,
            {
                "machine": source_label(machine),
                "contour": source_label(contour),
                "index": source_label(index),
            },
        )
        folder.check(resume, history=HISTORIES, refuse_existing=True)
        folder.create()
        history_path = folder.file("history.jsonl")
    try:
        best, nfev, message = _search_and_polish(
            table,
            start,
            sim,
            method,
            max_evals,
            polish_evals,
            seed,
            stability,
            bounds,
            progress,
            history_path,
            resume,
        )
        ev = sim.run(best)
        calibration = CalibrationResult(
            best,
            peak_fit(ev, table),
            tuple((t, e * 1e3) for t, e in ev.peaks()),
            table.peaks,
            table.name,
            float(ev.index),
            nfev,
            method,
            seed,
            message,
        )
        if out is not None:
            calibration.save(out)
            folder.finish()
    finally:
        if folder is not None:
            folder.release()  # a run that did not finish: the folder stays marked
    return calibration


def _search_and_polish(
    table: PeakTable,
    start: Design,
    sim: Simulation,
    method: str,
    max_evals: int,
    polish_evals: int,
    seed: int | None,
    stability,
    bounds,
    progress: ProgressCallback | None,
    history_path: str | Path | None,
    resume: bool,
) -> tuple[Design, int, str]:
    """The global search, then (unless it was Nelder-Mead) its polish: the best design,
    the evaluations of both and why they stopped; ``SearchFailed`` when none met the
    stability requirement and the time-step check."""
    from hydroservo.studies.optimize import optimize

    objective = peak_mismatch(table)
    common = dict(
        simulation=sim,
        seed=seed,
        objective=objective,
        stability=stability,
        bounds=bounds,
        progress=progress,
    )
    result = optimize(
        start,
        method,
        max_evals=max_evals,
        history_path=history_path,
        resume=resume,
        stage="calibrate",
        **common,
    )
    nfev, best, fun, message = result.nfev, result.design, result.fun, result.message
    if polish_evals and method != "nelder-mead":
        polish_path = None if history_path is None else Path(str(history_path) + ".polish")
        polished = optimize(
            best or start,
            "nelder-mead",
            max_evals=polish_evals,
            history_path=polish_path,
            resume=resume,
            stage="polish",
            **common,
        )
        nfev += polished.nfev
        message += f"; polish: {polished.message}"
        if polished.success and polished.fun < fun:
            best, fun = polished.design, polished.fun
    if best is None:
        raise SearchFailed(
            f"calibrate: none of the {nfev} evaluated designs met the "
            f"stability requirement and the time-step check; nothing fitted "
            f"(the start is not a fit)"
        )
    return best, nfev, message
