"""Monte Carlo over uncertain machines: index and peak statistics, goals, and which
parameters matter (a variance-based ranking from the samples).

Results are appended to ``samples.jsonl`` as they arrive; ``resume=True`` (``--resume``)
continues a stopped run in its folder with the same settings, evaluating only the
samples that are missing. A sample whose simulation diverges or never finishes is counted
(``diverged``) and kept, not dropped.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hydroservo.errors import InputError, WorkersLost
from hydroservo.io import files, limits, options
from hydroservo.io.files import json_ready
from hydroservo.io.runfolder import MARKER, JsonLines, RunFolder
from hydroservo.model.design import Design
from hydroservo.progress import ProgressCallback, Reporter
from hydroservo.simulation.batch import BatchRunner, probe_scheduler
from hydroservo.simulation.run import Simulation
from hydroservo.simulation.timestep import DEFAULT_DT, TimeStepCheck
from hydroservo.studies.machine_values import design_from_dict
from hydroservo.studies.uncertainty import Uncertainty, load_uncertainty, sample_machines

__all__ = [
    "SAMPLES_FILE",
    "SUMMARY_FILE",
    "MonteCarloResult",
    "montecarlo",
    "run_folder",
    "statistics",
    "variance_ranking",
]

BINS = 10


def _stats(values: np.ndarray) -> dict[str, float | None]:
    if values.size == 0:
        return dict.fromkeys(("mean", "std", "p10", "p50", "p90", "p99", "min", "max"))
    return {
        "mean": float(values.mean()),
        "std": float(values.std(ddof=1)) if values.size > 1 else 0.0,
        "p10": float(np.percentile(values, 10)),
        "p50": float(np.percentile(values, 50)),
        "p90": float(np.percentile(values, 90)),
        "p99": float(np.percentile(values, 99)),
        "min": float(values.min()),
        "max": float(values.max()),
    }


def scored(result: dict) -> bool:
    """Whether a sample's result enters the statistics: it completed the contour and not
    in a sustained oscillation (one that oscillates is counted like one that diverged)."""
    return bool(result["completed"]) and not result.get("oscillating", False)


def statistics(results: list[dict], goals=None) -> dict[str, Any]:
    """Index, max-error and peak statistics over the completed samples; diverged counted
    (``diverged``: diverged, incomplete or oscillating; ``oscillating``: of those, the
    ones that completed in a sustained oscillation)."""
    done = [r for r in results if scored(r)]
    index = np.array([r["index"] for r in done])
    summary: dict[str, Any] = {
        "samples": len(results),
        "completed": len(done),
        "diverged": len(results) - len(done),
        "oscillating": sum(bool(r.get("oscillating")) for r in results),
    }
    summary["index"] = {**_stats(index), "diverged": len(results) - len(done)}
    summary["max_abs_error_mils"] = _stats(np.array([r["max_abs_error_mils"] for r in done]))
    n_peaks = len(done[0]["peaks_mils"]) if done else 0
    summary["peaks_mils"] = []
    for k in range(n_peaks):
        values = np.array([r["peaks_mils"][k] for r in done if r["peaks_mils"][k] is not None])
        worst = values[np.argmax(np.abs(values))] if values.size else None
        # statistics of the peak's magnitude; "worst" keeps its sign
        summary["peaks_mils"].append(
            {**_stats(np.abs(values)), "worst": None if worst is None else float(worst)}
        )
    if goals is not None and done:
        keys = ("overshoot", "undershoot", "velocity_error", "flat")
        summary["goals"] = {
            "all": sum(goals.met(r["goals"]) for r in done) / len(results),
            **{
                k: sum(r["goals"][k] <= getattr(goals, k) for r in done) / len(results)
                for k in keys
            },
        }
    return summary


def variance_ranking(samples: list[dict], results: list[dict]) -> list[dict[str, Any]]:
    """First-order variance shares of the index per uncertain parameter (binned estimate of
    Var(E[I | p]) / Var(I) over the completed samples), largest first."""
    done = [(s, r) for s, r in zip(samples, results) if scored(r)]
    if len(done) < 2 * BINS:
        return []
    y = np.log(np.array([r["index"] for _, r in done]))
    total = y.var()
    ranking = []
    for key in done[0][0]["x"]:
        x = np.array([s["x"][key] for s, _ in done])
        edges = np.quantile(x, np.linspace(0, 1, BINS + 1))
        which = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, BINS - 1)
        means = np.array([y[which == b].mean() for b in range(BINS) if np.any(which == b)])
        counts = np.array([np.sum(which == b) for b in range(BINS) if np.any(which == b)])
        share = (
            float(np.sum(counts * (means - y.mean()) ** 2) / len(y) / total) if total > 0 else 0.0
        )
        ranking.append(
            {
                "parameter": key,
                "variance_share": share,
                "correlation": float(np.corrcoef(x, y)[0, 1]) if np.ptp(x) > 0 else 0.0,
            }
        )
    return sorted(ranking, key=lambda r: -r["variance_share"])


SAMPLES_FILE = "samples.jsonl"
BYTES_PER_SAMPLE = 10_000.0  # a sampled machine's draw, Machine and result (8 kB measured)
SUMMARY_FILE = "summary.json"
RESULT_FILE = "result.json"


@dataclass(frozen=True)
class MonteCarloResult:
    """Result of :func:`montecarlo`: the statistics and every sample.

    Attributes
    ----------
    design : Design
        The design every machine ran.
    uncertainty : str
        The uncertainty's name.
    seed : int
        The seed the machines were drawn from.
    setup : dict
        ``machine``, ``contour``, ``index`` (names) and ``dt`` (s).
    statistics : dict
        See :func:`statistics`, with ``variance_ranking``: index and max |e_p| / peak
        statistics (mils) over the scored samples, counts of diverged and oscillating
        samples, the share meeting each goal.
    draws : list of dict
        The drawn machine values of each sample (``{"x": {...}, "y": {...}}``).
    results : list of dict
        One summary per sample (``hydroservo.simulation.batch.summarize``: index, completed,
        oscillating, reason, t_f in s, max |e_p| and peaks in mils, terms, goals).
    dt_check : TimeStepCheck or None
        A time step other than the default, checked against dt/4 on the nominal machine.
    """

    design: Design
    uncertainty: str
    seed: int
    setup: dict
    statistics: dict = field(repr=False)
    draws: list = field(repr=False)
    results: list = field(repr=False)
    dt_check: TimeStepCheck | None = None

    @property
    def samples(self) -> int:
        """Number of sampled machines."""
        return len(self.results)

    def index_values(self) -> np.ndarray:
        """Collect the index of the samples that were scored.

        Returns
        -------
        ndarray
            The index of every scored sample (completed, not oscillating), in order.
        """
        return np.array([r["index"] for r in self.results if scored(r)], dtype=float)

    def __repr__(self) -> str:
        index = self.statistics["index"]
        shown = "-" if index["mean"] is None else f"{index['mean']:.4g}"
        p90 = "-" if index["p90"] is None else f"{index['p90']:.4g}"
        return (
            f"MonteCarloResult({self.samples} samples of {self.uncertainty!r}, seed "
            f"{self.seed}: index mean {shown}, p90 {p90}, diverged "
            f"{self.statistics['diverged']})"
        )

    def to_dict(self, samples: bool = True) -> dict[str, Any]:
        """The result as JSON-ready data (``result.json``).

        Parameters
        ----------
        samples : bool
            Include the draws and the per-sample results.

        Returns
        -------
        dict
            The settings, ``statistics`` and ``dt_check`` (and the samples).
        """
        data = {
            "design": self.design.as_dict(),
            "uncertainty": self.uncertainty,
            "seed": self.seed,
            "setup": dict(self.setup),
            "statistics": self.statistics,
            "dt_check": None if self.dt_check is None else self.dt_check.to_dict(),
        }
        if samples:
            data["draws"] = self.draws
            data["results"] = self.results
        return json_ready(data)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> MonteCarloResult:
        """Rebuild a result from :meth:`to_dict`'s data.

        Parameters
        ----------
        data : dict
            What :meth:`to_dict` returned with its samples (``result.json`` read back).

        Returns
        -------
        MonteCarloResult
            The same result.
        """
        check = data.get("dt_check")
        return cls(
            design_from_dict(data["design"]),
            data["uncertainty"],
            int(data["seed"]),
            dict(data["setup"]),
            data["statistics"],
            list(data["draws"]),
            list(data["results"]),
            None if check is None else TimeStepCheck.from_dict(check),
        )

    def plot(self, path: str | Path | None = None, *, ax=None):
        """Histogram of the index and the spread of each peak (or of max |e_p|).

        Parameters
        ----------
        path : str or Path, optional
            Write the figure there.
        ax : pair of Axes, optional
            Default: a new figure.

        Returns
        -------
        hydroservo.io.plots.Drawn
        """
        from hydroservo.io.plots import figure_and_axes, finish
        from hydroservo.io.units import current_report_units

        shown = current_report_units()  # mils, or um in a mm report
        per_mil = shown.small / 1e3
        fig, (ax_index, ax_peaks) = figure_and_axes(ax, (1, 2), (11, 4))
        done = [r for r in self.results if scored(r)]
        artists = []
        if done:
            artists += list(ax_index.hist([r["index"] for r in done], bins=40, color="tab:blue")[2])
            peaks = (
                np.array(
                    [[abs(p) if p is not None else np.nan for p in r["peaks_mils"]] for r in done]
                )
                * per_mil
            )
            if peaks.size and peaks.shape[1]:
                box = ax_peaks.boxplot([col[np.isfinite(col)] for col in peaks.T])
                artists += box["boxes"]
                ax_peaks.set_xticks(
                    range(1, peaks.shape[1] + 1), [str(k + 1) for k in range(peaks.shape[1])]
                )
                ax_peaks.set_xlabel("peak")
                ax_peaks.set_ylabel(f"|e_p| ({shown.small_label})")
            else:
                artists += list(
                    ax_peaks.hist(
                        [r["max_abs_error_mils"] * per_mil for r in done],
                        bins=40,
                        color="tab:orange",
                    )[2]
                )
                ax_peaks.set_xlabel(f"max |e_p| ({shown.small_label})")
        ax_index.set_xlabel("index I")
        ax_index.set_ylabel("samples")
        ax_index.set_title(
            f"{len(done)} completed, {len(self.results) - len(done)} diverged or oscillating"
        )
        return finish(fig, (ax_index, ax_peaks), artists, path, own=ax is None)

    def save(self, folder: str | Path) -> list[Path]:
        """Write summary.json (the statistics, and dt_check), result.json (everything) and
        histograms.png (when a sample was scored) into ``folder``.

        Parameters
        ----------
        folder : str or Path
            The folder to write into (created).

        Returns
        -------
        list of Path
            The files written.
        """
        folder = Path(folder)
        summary = dict(self.statistics)
        if self.dt_check is not None:
            summary["dt_check"] = self.dt_check.to_dict()
        written = [folder / SUMMARY_FILE, folder / RESULT_FILE]
        with files.outputs():  # all of them, or none
            files.write_text(written[0], json.dumps(json_ready(summary), indent=2))
            files.write_text(written[1], json.dumps(self.to_dict(), indent=2))
            if any(scored(r) for r in self.results):
                written.append(folder / "histograms.png")
                self.plot(path=written[-1])
        return written

    @classmethod
    def load(cls, folder: str | Path) -> MonteCarloResult:
        """Read a result :meth:`save` wrote.

        Parameters
        ----------
        folder : str or Path
            The folder holding ``result.json``.

        Returns
        -------
        MonteCarloResult
            The result, with its samples.
        """
        return cls.from_dict(json.loads((Path(folder) / RESULT_FILE).read_text()))


def run_folder(
    out: str | Path,
    design: Design,
    uncertainty: Uncertainty,
    samples: int,
    seed: int,
    simulation: Simulation,
    option: str = "--out",
) -> RunFolder:
    """The run folder of a Monte Carlo run: its settings and their fingerprint.

    Parameters
    ----------
    out : str or Path
        The folder.
    design, uncertainty, samples, seed, simulation
        As for :func:`montecarlo`; the fingerprint hashes the design's values, the
        uncertainty's distributions, the machine, contour and index as loaded, dt,
        samples and seed.
    option : str
        The option that named the folder, for messages.

    Returns
    -------
    RunFolder
    """
    settings = {
        "design": design.as_dict(),
        "uncertainty": uncertainty.name,
        "samples": samples,
        "seed": seed,
        "machine": simulation.machine.name,
        "contour": simulation.contour.name,
        "index": simulation.index.name,
        "dt": simulation.dt,
    }
    content = {
        "uncertainty": uncertainty,
        "machine": simulation.machine,
        "contour": simulation.contour,
        "index": simulation.index,
    }
    return RunFolder(out, "montecarlo", settings, content, option=option)


def check_folder(folder: RunFolder, resume: bool) -> bool:
    """Refuse a folder this run cannot take (before anything is drawn or written); True
    when the run resumes a stored one."""
    stored = folder.check(resume=resume, history=(SAMPLES_FILE,))
    if stored is not None and not resume:
        unfinished = f" (it did not finish: {MARKER})" if folder.claim.stale else ""
        raise InputError(
            f"{folder.option} {folder.path}: holds a run already{unfinished}; use --resume "
            "to continue it, or another folder"
        )
    return stored is not None


def montecarlo(
    design,
    uncertainty,
    samples: int = 1000,
    seed: int = 0,
    simulation: Simulation | None = None,
    out: str | Path | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    *,
    resume: bool = False,
    progress: ProgressCallback | None = None,
    machine="paper",
    contour="paper",
    index=None,
    dt: float = DEFAULT_DT,
) -> MonteCarloResult:
    """Evaluate a design on ``samples`` machines drawn from ``uncertainty`` with ``seed``.

    Everything is checked before anything is written: the options, the draws, the
    scheduler (a ``tcp://`` one must accept a connection) and ``out`` (a folder that holds
    a run is refused unless ``resume``, and a resume with other settings is refused).

    Parameters
    ----------
    design : Design, mapping, name or path
        The design run on every sampled machine: its five parameters ``K1, T1, T2, K3,
        Lm`` (a Design, a dict of them, a shipped design's name such as ``"A"``, or a
        design file), as for :func:`hydroservo.evaluate`.
    uncertainty : Uncertainty, name or path
        How the machines differ from the nominal one: a distribution per machine
        parameter, in the parameter's own units or relative to its nominal value
        (:class:`hydroservo.Uncertainty`; a shipped name or an uncertainty TOML file,
        :func:`hydroservo.load_uncertainty`).
    samples : int
        Number of sampled machines (>= 1).
    seed : int
        Seed of the draws (0 to 2**32 - 2).
    simulation : Simulation, optional
        The nominal set-up (its machine is the one perturbed); default
        ``Simulation(machine, contour, index, dt)``.
    out : path, optional
        Run folder: run.json, samples.jsonl (as results arrive), then summary.json,
        result.json and histograms.png.
    workers, scheduler : optional
        See :class:`hydroservo.simulation.batch.BatchRunner`.
    resume : bool
        Continue the stopped run in ``out`` (same settings): only missing samples run.
    progress : callable, optional
        Receives a :class:`hydroservo.progress.Progress` once everything is checked
        (``done`` the samples already in ``out``) and after every sample (``item`` its
        summary), stage ``"samples"``, ``total`` the samples.
    machine, contour, index, dt
        As for :func:`hydroservo.evaluate`, when no ``simulation`` is given.

    Returns
    -------
    MonteCarloResult
        With ``dt_check`` when the time step is not the default.

    Raises
    ------
    InputError
        Bad options, a folder that holds a run (without ``resume``), a resume with other
        settings or without a stored run.
    WorkersLost
        The workers were lost; finished samples are kept in ``out``.
    """
    if not isinstance(uncertainty, Uncertainty):
        uncertainty = load_uncertainty(uncertainty)
    options.count(samples, "samples", 1, options.MAX_SAMPLES)
    options.seed(seed, "seed")
    options.workers(workers, "workers")
    options.scheduler(scheduler, "scheduler")
    options.workers_or_scheduler(workers, scheduler)
    simulation = simulation or Simulation(machine, contour, index, dt)
    design = simulation.axes.design(design)  # the paper's Design, or an SI drive's
    folder = None
    if out is not None:
        folder = run_folder(out, design, uncertainty, samples, seed, simulation)
        resume = check_folder(folder, resume)
    elif resume:
        raise InputError("resume: needs the run folder (out)")
    # every sampled machine is drawn and built before the first runs: sized first
    limits.check_samples(
        samples, BYTES_PER_SAMPLE, f"{samples} sampled machines", "fewer --samples"
    )
    values = uncertainty.sample(simulation.machine, samples, seed)
    machines = sample_machines(simulation.machine, values)
    options.scheduler_reachable(scheduler, "scheduler")
    if scheduler not in (None, "local"):
        probe_scheduler(scheduler)  # a Dask scheduler answers, before anything is written
    results: list[dict | None] = [None] * samples
    try:
        handle = None
        if folder is not None:
            folder.create()
            handle = JsonLines(folder.file(SAMPLES_FILE)).open(resume)
            _restore(handle.records, values, results)
        todo = [i for i in range(samples) if results[i] is None]
        report = Reporter(progress, total=samples, stage="samples", done=samples - len(todo))
        report(advance=0)  # checked: the run starts (or resumes) here

        def arrived(j: int, summary: dict) -> None:
            i = todo[j]
            results[i] = summary
            if handle is not None:
                handle.append({"i": i, "machine": values[i], "result": summary})
            report(summary, best=summary["index"] if scored(summary) else None)

        try:
            if todo:
                with BatchRunner(simulation, workers, scheduler) as run:
                    run([(design, machines[i]) for i in todo], arrived)
        except WorkersLost as exc:
            raise _lost(exc, results, folder) from None
        finally:
            if handle is not None:
                handle.close()
        stats = statistics(results, simulation.index.goals)
        stats["variance_ranking"] = variance_ranking(values, results)
        dt_check = None
        if simulation.dt != DEFAULT_DT:  # the design on the nominal machine, at dt/4
            from hydroservo.simulation.timestep import check_time_step

            dt_check = check_time_step(design, simulation)
        setup = {
            "machine": simulation.machine.name,
            "contour": simulation.contour.name,
            "index": simulation.index.name,
            "dt": simulation.dt,
        }
        result = MonteCarloResult(
            design, uncertainty.name, seed, setup, json_ready(stats), values, results, dt_check
        )
        if out is not None:
            result.save(out)
            folder.finish()
    finally:
        if folder is not None:
            folder.release()  # a run that did not finish: the folder stays marked
    return result


def _restore(records, values: list, results: list) -> None:
    """Fill ``results`` with the stored samples (``records`` of samples.jsonl) drawn as
    ``values`` are; a line cut off when the run was killed is dropped."""
    samples = len(results)
    for row in records:
        i = row.get("i")
        if (
            isinstance(i, int)
            and 0 <= i < samples
            and row.get("machine") == values[i]
            and isinstance(row.get("result"), dict)
        ):
            results[i] = row["result"]


def _lost(exc: WorkersLost, results: list, folder: RunFolder | None) -> WorkersLost:
    """The workers-lost error, saying how many samples finished and where they are kept."""
    finished = sum(r is not None for r in results)
    samples = len(results)
    kept = (
        f"are kept in {folder.file(SAMPLES_FILE)}; run again with --resume to finish"
        if folder is not None
        else "were not kept (no --out)"
    )
    return WorkersLost(
        f"{exc}; {finished} of {samples} samples finished and {kept}", finished, samples
    )
