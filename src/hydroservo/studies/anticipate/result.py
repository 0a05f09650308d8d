"""The finished result of an anticipation: the command as written, scored before and after,
its time-step check and (optionally) its robustness on perturbed machines."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hydroservo.io.files import json_ready
from hydroservo.model.design import Design
from hydroservo.motion.command import CommandTable, load_command
from hydroservo.simulation.timestep import TimeStepCheck
from hydroservo.studies.machine_values import design_from_dict

__all__ = ["AnticipationResult", "COMMAND_FILE", "RESULT_FILE"]

COMMAND_FILE = "command.csv"
RESULT_FILE = "result.json"


@dataclass(frozen=True, eq=False)
class AnticipationResult:
    """Result of :func:`hydroservo.anticipate`.

    Every number is that of the command as :meth:`save` writes it (``command.csv``), so
    ``hydroservo evaluate --command command.csv`` gives the same index.

    Attributes
    ----------
    method : str
        The registered method that computed the command (one of
        ``hydroservo.studies.anticipate.METHODS``: ``learning``, ``feedforward``, ...).
    settings : dict
        The method's settings (its settings object as a dict).
    command : CommandTable
        The pre-compensated command (s, in) for the servo ``design``.
    design : Design
        The servo the command is for (joint feedforward retunes it).
    start_design : Design
        The design given: the servo without anticipation.
    without, with_ : dict
        Summaries (``Evaluation.to_dict()``: index, terms, t_f, max |e_p| in mils, peaks)
        of the start design on the contour's own command and of ``design`` on ``command``.
    details : dict
        Method-specific numbers, and the command's largest axis speeds through each axis's
        own ripple filter against the flow limit (``max_command_speed_in_per_s``,
        ``flow_limited_speed_in_per_s``, ``within_flow_limit``).
    dt_check : TimeStepCheck
        The command run at dt against dt/4.
    robustness : tuple of dict or None
        One row per perturbed machine (see :func:`hydroservo.studies.anticipate.robustness`), or
        None when not asked for.
    before, after : Evaluation or None
        The two runs with their traces (None in a result loaded from JSON).
    contour : Contour or None
        The contour the command follows (None in a result loaded from JSON).
    """

    method: str
    settings: dict
    command: CommandTable = field(repr=False)
    design: Design
    start_design: Design
    without: dict = field(repr=False)
    with_: dict = field(repr=False)
    details: dict = field(repr=False)
    dt_check: TimeStepCheck
    robustness: tuple | None = field(default=None, repr=False)
    before: Any = field(default=None, repr=False, compare=False)
    after: Any = field(default=None, repr=False, compare=False)
    contour: Any = field(default=None, repr=False, compare=False)

    def __eq__(self, other) -> bool:
        """Equal results: the same JSON (command included); the traces are not compared."""
        return isinstance(other, AnticipationResult) and self.to_dict() == other.to_dict()

    __hash__ = None

    @property
    def index_ratio(self) -> float | None:
        """Index without / with anticipation (None if either run did not complete)."""
        a, b = self.without["index"], self.with_["index"]
        return None if a is None or b is None or b == 0 else a / b

    @property
    def max_error_cut_percent(self) -> float | None:
        """How much the largest |e_p| fell, %."""
        a, b = self.without["max_abs_error_mils"], self.with_["max_abs_error_mils"]
        return None if a is None or b is None or a == 0 else 100 * (1 - b / a)

    def __repr__(self) -> str:
        def shown(v):
            return "-" if v is None else f"{v:.4g}"

        return (
            f"AnticipationResult(method={self.method!r}, index {shown(self.without['index'])}"
            f" -> {shown(self.with_['index'])}, max |e_p| "
            f"{shown(self.without['max_abs_error_mils'])} -> "
            f"{shown(self.with_['max_abs_error_mils'])} mils, dt check "
            f"{'passed' if self.dt_check.passed else 'FAILED'}"
            f"{'' if self.robustness is None else f', robustness on {len(self.robustness)}'})"
        )

    # --- robustness in words -------------------------------------------------------------

    def robustness_summary(self) -> dict[str, Any] | None:
        """Count how the command does on the perturbed machines.

        Returns
        -------
        dict or None
            ``machines`` (how many), ``beats`` (on how many the largest |e_p| is cut by at
            least ``MIN_CUT_PERCENT``), ``lowers_index`` and the ``worst`` row; None when
            the robustness was not computed.
        """
        if not self.robustness:
            return None
        rows = self.robustness
        return {
            "machines": len(rows),
            "beats": sum(bool(r["beats_no_anticipation"]) for r in rows),
            "lowers_index": sum(bool(r["lowers_index"]) for r in rows),
            "worst": min(rows, key=lambda r: r["max_error_cut_percent"]),
        }

    def robustness_markdown(self) -> str:
        """Write the robustness table as Markdown.

        Returns
        -------
        str
            The text of ``robustness.md``: the nominal, perturbed and sampled machines.
        """
        from hydroservo.studies.anticipate.robustness import robustness_markdown

        return robustness_markdown(
            list(self.robustness or ()),
            self.method,
            (self.without, self.with_),
            self.details.get("sampled_machines", ()),
        )

    # --- JSON ------------------------------------------------------------------------------

    def to_dict(self, command: bool = True) -> dict[str, Any]:
        """The result as JSON-ready data (``result.json``).

        Parameters
        ----------
        command : bool
            Include the command table, as ``{"t_s", "xc_in", "yc_in"}`` (s, in).

        Returns
        -------
        dict
            Method, settings, designs, the ``without`` and ``with`` summaries, their ratio
            and cut, details, ``dt_check`` and ``robustness``.
        """
        data = {
            "method": self.method,
            "settings": dict(self.settings),
            "design": self.design.as_dict(),
            "start_design": self.start_design.as_dict(),
            "without": self.without,
            "with": self.with_,
            "index_ratio": self.index_ratio,
            "max_error_cut_percent": self.max_error_cut_percent,
            "details": self.details,
            "dt_check": self.dt_check.to_dict(),
            "robustness": None if self.robustness is None else list(self.robustness),
        }
        if command:
            data["command"] = {
                "t_s": self.command.t.tolist(),
                "xc_in": self.command.xc.tolist(),
                "yc_in": self.command.yc.tolist(),
            }
        return json_ready(data)

    @classmethod
    def from_dict(
        cls, data: dict[str, Any], command: CommandTable | None = None
    ) -> AnticipationResult:
        """Rebuild a result from :meth:`to_dict`'s data.

        Parameters
        ----------
        data : dict
            What :meth:`to_dict` returned (or ``result.json`` read back).
        command : CommandTable, optional
            The command, when ``data`` holds none (``to_dict(command=False)``).

        Returns
        -------
        AnticipationResult
            Without the traces, so it does not :meth:`plot`.
        """
        if command is None:
            table = data["command"]
            command = CommandTable(
                np.asarray(table["t_s"]), np.asarray(table["xc_in"]), np.asarray(table["yc_in"])
            )
        rows = data.get("robustness")
        return cls(
            data["method"],
            dict(data["settings"]),
            command,
            design_from_dict(data["design"]),
            design_from_dict(data["start_design"]),
            data["without"],
            data["with"],
            data["details"],
            TimeStepCheck.from_dict(data["dt_check"]),
            None if rows is None else tuple(rows),
        )

    @classmethod
    def load(cls, folder: str | Path) -> AnticipationResult:
        """Read a result :meth:`save` wrote.

        Parameters
        ----------
        folder : str or Path
            The folder holding ``result.json`` and ``command.csv``.

        Returns
        -------
        AnticipationResult
            Without the traces, so it does not :meth:`plot`.
        """
        folder = Path(folder)
        data = json.loads((folder / RESULT_FILE).read_text())
        return cls.from_dict(data, load_command(folder / COMMAND_FILE))

    # --- plots and files -------------------------------------------------------------------

    def plot(self, path: str | Path | None = None, *, ax=None, magnification: float | None = None):
        """Plot the path error against time and the magnified path, without and with
        anticipation (see :func:`hydroservo.io.plots.plot_evaluations`).

        Parameters
        ----------
        path : str or Path, optional
            Write the figure there (format by suffix).
        ax : pair of matplotlib Axes, optional
            Draw on these; default a new figure.
        magnification : float, optional
            How many times the error is magnified on the path (default: automatic).

        Returns
        -------
        Drawn
            The figure, its axes and the artists of the data.
        """
        if self.before is None or self.after is None:
            raise ValueError(
                "this result has no traces to draw (loaded from JSON): run "
                "hydroservo.evaluate on its command to draw it"
            )
        from hydroservo.io.plots import plot_evaluations

        return plot_evaluations(
            [self.before, self.after],
            ax=ax,
            path=path,
            magnification=magnification,
            labels=[
                f"without anticipation, I={self.before.index:.4g}",
                f"with {self.method}, I={self.after.index:.4g}",
            ],
            title=f"Anticipation ({self.method})",
        )

    def plot_command(self, path: str | Path | None = None, *, ax=None):
        """Plot the command change against the command it replaces (the contour's own, or
        the planned one on a machine with motion limits), per axis, in mils.

        Parameters
        ----------
        path : str or Path, optional
            Write the figure there (format by suffix).
        ax : matplotlib Axes, optional
            Draw on it; default a new figure.

        Returns
        -------
        Drawn
            The figure, its axes and the artists of the data.
        """
        if self.contour is None:
            raise ValueError("this result has no contour to draw against (loaded from JSON)")
        from hydroservo.io.plots import plot_command_change
        from hydroservo.motion.command import CommandTable

        before = self.before
        if before is not None and before.segment_times is not None and len(before.trace):
            # planned: the command before anticipation is the one the first run followed
            tr = before.trace
            return plot_command_change(
                self.command,
                self.contour,
                path,
                ax=ax,
                t_end=min(float(before.segment_times[-1]) + 0.05, float(tr.t[-1])),
                reference=CommandTable(tr.t, tr.xc, tr.yc),
                corner_times=before.segment_times,
            )
        return plot_command_change(
            self.command, self.contour, path, ax=ax, t_end=self.contour.duration + 0.05
        )

    def save(self, folder: str | Path) -> list[Path]:
        """Write command.csv, result.json, path-error.png and command-change.png (when the
        traces are at hand), robustness.md (when computed) and design.toml (when the method
        retuned the servo) into ``folder`` (created).

        Parameters
        ----------
        folder : str or Path
            The folder to write into (created; every file or none).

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

        written = [folder / COMMAND_FILE, folder / RESULT_FILE]
        self.command.write_csv(written[0])
        write_text(written[1], json.dumps(self.to_dict(command=False), indent=2) + "\n")
        if self.before is not None and self.after is not None:
            written.append(folder / "path-error.png")
            self.plot(path=written[-1])
        if self.contour is not None:
            written.append(folder / "command-change.png")
            self.plot_command(path=written[-1])
        if self.robustness is not None:
            written.append(folder / "robustness.md")
            write_text(written[-1], self.robustness_markdown())
        if self.design != self.start_design:
            from hydroservo.model.design import write_design

            written.append(folder / "design.toml")
            gain = self.details.get("Kff")
            write_design(
                self.design,
                written[-1],
                f"{self.method}-joint",
                f"retuned with Kff = {gain:.4g}"
                if isinstance(gain, float) and math.isfinite(gain)
                else "retuned",
            )
        return written
