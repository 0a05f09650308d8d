"""``accept``: a machine's acceptance from its measured circular tests (ISO 230-4): the
figures and diagnoses judged against a tolerance file, the ranked fault contributions, the
trends against earlier reports, and the verdict.

:func:`accept` reads the runs (grouped into tests by radius and feed, one or two
directions each), analyses each test (:mod:`hydroservo.studies.circle`, the faults through
:mod:`.faults_adapter`), judges them (:mod:`.verdict`) and returns an :class:`Acceptance`,
which writes ``accept.json`` (``to_dict``), ``report.html`` (:mod:`.report_html`) and
``report.pdf`` (:mod:`.report_pdf`). Internally lengths are inches; a report is in the
units it is made in (keys ``_um`` and ``_mm`` in mm, ``_mils`` and ``_in`` in inches).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hydroservo.errors import InputError
from hydroservo.io.files import json_ready
from hydroservo.io.units import REPORTS, ReportUnits
from hydroservo.studies.accept import verdict as judging

__all__ = ["Acceptance", "AcceptedTest", "accept"]


@dataclass(frozen=True, eq=False)
class AcceptedTest:
    """One circular test (one radius and feed, one or two directions), judged.

    Attributes
    ----------
    name : str
        ``R50mm_F1000mm_per_min`` (in the report's units).
    result : CircularTestResult
    figures : dict
        name -> ``{"value_in", "limit_in", "pass"}`` (:func:`.verdict.judged_figures`).
    diagnosis : dict
        name -> value, unit, ci95, per_axis, method, cannot_separate, separating_test,
        limit, pass (:mod:`.faults_adapter`, :func:`.verdict.judged_diagnosis`).
    contributions : dict
        name -> percent, peak_to_valley_in, delta_G_in (G_b less G_b without it),
        cross_talk (the faults it cross-talks with, if any), largest first.
    fault_source : str
        Which analysis gave the diagnosis.
    feed_row_in_per_min : float or None
        The feed of the tolerance row it was judged by (None: the row for any feed).
    fix : PredictedFix or None
        The predicted fix (:mod:`.fix`, :mod:`.fix_report`); None: not asked for, or not
        possible (``fix_note`` says why).
    fix_note : str or None
        The machine the fix is based on, or why there is none.
    """

    name: str
    result: Any
    figures: dict
    diagnosis: dict
    contributions: dict
    fault_source: str
    feed_row_in_per_min: float | None = None
    fix: Any = None
    fix_note: str | None = None

    def label(self, units: ReportUnits) -> str:
        """``R 50 mm, F 1000 mm/min``."""
        r = self.result
        return (
            f"R {r.radius_in * units.length:.6g} {units.length_label}, F "
            f"{r.feed_in_per_min * units.length:.6g} {units.length_label}/min"
        )


@dataclass(frozen=True, eq=False)
class Acceptance:
    """The acceptance of a machine from its circular tests.

    Attributes
    ----------
    tests : tuple of AcceptedTest
    conditions : TestConditions or None
    tolerances : Tolerances or None
    machine_class : str or None
        The tolerance class judged by.
    units : str
        ``"mm"`` or ``"in"``: the units of the report.
    verdict : dict
        :func:`.verdict.verdict`.
    history : list of dict
        Earlier reports of the machine and the change in each figure (:mod:`.history`).
    fixes : dict
        Per test name, its predicted fix in the report's units
        (:func:`.fix_report.fix_data`: the machine or why none, G_b measured, simulated
        and predicted, and a row per setting: ``fault``, ``kind`` servo or mechanical,
        ``setting``, ``value``, ``unit``, G_b before and after, ``note``); empty when
        not asked for. The reports show them in their "Predicted fix" section, and
        accept.json under ``fixes``.
    machine_file : str or None
        The machine file given (identified or designed), named in the conditions.
    """

    tests: tuple
    conditions: Any
    tolerances: Any
    machine_class: str | None
    units: str
    verdict: dict
    history: list = field(default_factory=list)
    fixes: dict = field(default_factory=dict)
    machine_file: str | None = None

    @property
    def report_units(self) -> ReportUnits:
        return REPORTS[self.units]

    def __repr__(self) -> str:
        return f"Acceptance({self.verdict['result']}: {len(self.tests)} test(s), {self.units})"

    def summary(self) -> list[str]:
        """The ten-second summary: the verdict, what failed, the largest faults, what to
        do first."""
        from hydroservo.studies.accept.summary import summary_lines

        return summary_lines(self)

    def to_dict(self) -> dict[str, Any]:
        """accept.json: ``figures``, ``diagnosis``, ``contributions`` (each keyed by test,
        then by name), ``verdict``, ``conditions``, ``tests``, ``history``, ``fixes``,
        ``summary``; every value's key names its unit."""
        from hydroservo.studies.accept.report_data import report_data

        return json_ready(report_data(self))

    def write(self, folder: str | Path) -> list[Path]:
        """Write ``accept.json``, ``report.html`` and ``report.pdf`` into ``folder``
        (each through a temporary name, put in place with the others: see
        :func:`hydroservo.io.files.outputs`); returns the paths."""
        import json

        from hydroservo.io.files import outputs, write_text
        from hydroservo.studies.accept.report_html import html_report
        from hydroservo.studies.accept.report_pdf import write_pdf

        folder = Path(folder)
        with outputs():
            paths = [
                write_text(folder / "accept.json", json.dumps(self.to_dict(), indent=2) + "\n"),
                write_text(folder / "report.html", html_report(self)),
                write_pdf(self, folder / "report.pdf"),
            ]
        return paths


def _nominal(path: Path, radius_in, feed_in, units: str, columns) -> tuple[float, float]:
    """R and F of one file: given, else found from its data."""
    from hydroservo.studies.circle.data import nominal_from_data

    if radius_in is not None and feed_in is not None:
        return radius_in, feed_in
    found_r, found_f = nominal_from_data(path, units, columns, radius_in)
    radius = radius_in if radius_in is not None else found_r
    feed = feed_in if feed_in is not None else found_f
    if radius is None:
        raise InputError(
            f"--data {path}: a ballbar's deviations do not give the radius: give --radius "
            "(or radius_* in --conditions)"
        )
    if feed is None:
        raise InputError(
            f"--data {path}: no times to find the feed from: give --feed (or feed_* in "
            "--conditions)"
        )
    return radius, feed


def _grouped(paths, radius_in, feed_in, units, columns) -> dict[tuple, list[Path]]:
    """The files by test: (R, F) -> paths, in the order given."""
    groups: dict[tuple, list[Path]] = {}
    for path in map(Path, paths):
        if not path.is_file():
            raise InputError(f"--data {path}: no such file")
        radius, feed = _nominal(path, radius_in, feed_in, units, columns)
        key = (round(radius, 9), round(feed, 6))
        groups.setdefault(key, []).append(path)
    return groups


def _with_fix(test: AcceptedTest, machine_file, units: str, progress) -> AcceptedTest:
    """The test with its predicted fix (:func:`.fix_report.predicted_fix`)."""
    from dataclasses import replace

    from hydroservo.studies.accept.fix_report import predicted_fix

    def staged(event):
        progress(replace(event, stage=f"predicted fix: {test.name}"))

    found, note = predicted_fix(test, machine_file, units, staged if progress else None)
    return replace(test, fix=found, fix_note=note)


def _test_name(radius_in: float, feed_in: float, units: ReportUnits) -> str:
    r, f = radius_in * units.length, feed_in * units.length
    return f"R{r:.6g}{units.length_label}_F{f:.6g}{units.length_label}_per_min"


def accept(
    paths: Sequence[str | Path],
    *,
    radius_in: float | None = None,
    feed_in_per_min: float | None = None,
    units: str = "mm",
    conditions=None,
    tolerances=None,
    columns=None,
    pitch_in: tuple[float | None, float | None] = (None, None),
    history: str | Path | None = None,
    machine_file: str | None = None,
    fix: bool = True,
    progress=None,
) -> Acceptance:
    """Judge a machine by its measured circular tests.

    Parameters
    ----------
    paths : sequence of path
        The runs (``circle --data`` files): one or two directions per radius and feed;
        several radii or feeds are several tests.
    radius_in, feed_in_per_min : float, optional
        R (in) and F (in/min) of every run; else the conditions', else found from each
        file's data (:func:`~hydroservo.studies.circle.data.nominal_from_data`).
    units : {"mm", "in"}
        Of unlabelled columns, and of the report.
    conditions : TestConditions, optional
    tolerances : Tolerances, optional
    columns : ColumnMap, optional
    pitch_in : (float or None, float or None)
        Lead-screw pitches (in) for the cyclic error, if known.
    history : path, optional
        A folder of earlier accept.json of this machine (needs ``conditions``).
    machine_file : str, optional
        The machine file (identified or designed) named in the report, and the one the
        predicted fix is based on (default: the shipped ``ballscrew`` drive machine,
        :mod:`.fix_report`).
    fix : bool
        Predict the fix of each test (:func:`.fix.predict_fix`: about 35 s a test, most
        of it identifying the machine from the measured circle); False: leave it out.
    progress : callable, optional
        Receives a :class:`hydroservo.progress.Progress` after each simulated test of
        the predicted fix (stage ``predicted fix: <test>``).

    Returns
    -------
    Acceptance
    """
    from hydroservo.studies.accept.faults_adapter import faults_of
    from hydroservo.studies.circle import measured_circular_test

    shown = REPORTS[units]
    if history is not None and conditions is None:
        raise InputError(
            "--history: trends compare reports of one machine: give --conditions (its machine)"
        )
    if conditions is not None:
        radius_in = radius_in if radius_in is not None else conditions.radius_in
        feed_in_per_min = (
            feed_in_per_min if feed_in_per_min is not None else conditions.feed_in_per_min
        )
    machine_class = None if conditions is None else conditions.machine_class
    if tolerances is not None:
        asked = None if conditions is None else f"{conditions.path}: key 'machine_class'"
        machine_class = tolerances.chosen(machine_class, asked or "--conditions")[0]
    tests = []
    groups = _grouped(paths, radius_in, feed_in_per_min, units, columns)
    for (radius, feed), group in groups.items():
        result = measured_circular_test(group, radius, feed, units, pitch_in, columns)
        row = diag_limits = None
        if tolerances is not None:
            _, row, diag_limits = tolerances.limits(machine_class, feed)
        diagnosis, contributions, source = faults_of(result, pitch_in)
        test = AcceptedTest(
            name=_test_name(radius, feed, shown),
            result=result,
            figures=judging.judged_figures(result, row),
            diagnosis=judging.judged_diagnosis(diagnosis, diag_limits),
            contributions=contributions,
            fault_source=source,
            feed_row_in_per_min=None if row is None else row.feed_in_per_min,
        )
        tests.append(_with_fix(test, machine_file, units, progress) if fix else test)
    fixes = {}
    if fix:
        from hydroservo.studies.accept.fix_report import fix_data

        fixes = {t.name: fix_data(t, shown) for t in tests}
    judged = judging.verdict(
        [{"name": t.name, "figures": t.figures, "diagnosis": t.diagnosis} for t in tests]
    )
    found = Acceptance(
        tuple(tests),
        conditions,
        tolerances,
        machine_class,
        units,
        judged,
        fixes=fixes,
        machine_file=machine_file,
    )
    if history is not None:
        from dataclasses import replace

        from hydroservo.studies.accept.history import trends

        found = replace(found, history=trends(found, history))
    return found
