"""A Markdown report of the paper's study (``reproduce``): tables and figures."""

from __future__ import annotations

import math
from pathlib import Path

from hydroservo.model.design import DESIGN_KEYS

__all__ = ["study_report", "write_report"]


def _f(value, spec=".4g") -> str:
    return (
        "–"
        if value is None or (isinstance(value, float) and not math.isfinite(value))
        else format(value, spec)
    )


def _margin_rows(name: str, m: dict) -> list[str]:
    rows = []
    for variant in ("rigid", "spring"):
        for loop in ("velocity", "position"):
            d = m[variant][loop]
            rows.append(
                f"| {name} | {loop} | {variant} shaft | {_f(d['gain_margin_db'], '.2f')} | "
                f"{_f(d['phase_margin_deg'], '.2f')} | {_f(d['gain_crossover'], '.1f')} | "
                f"{_f(d['phase_crossover'], '.1f')} | "
                f"{'yes' if d['closed_loop_stable'] else 'NO'} |"
            )
    return rows


def write_report(study, path: str | Path) -> None:
    """Write ``report.md`` for a :class:`hydroservo.studies.reproduce.StudyResult`."""
    from hydroservo.io.files import write_text

    write_text(path, study_report(study))


def study_report(study) -> str:
    """The Markdown report of a :class:`hydroservo.studies.reproduce.StudyResult` (its tables cite
    docs/model.md)."""
    summary = study.to_dict()
    start_name = study.start_name
    s0, s1 = summary["start"], summary["optimum"]
    opt = summary["optimizer"]
    lines = [
        "# hydroservo: the paper's study reproduced",
        "",
        f"Start: design **{start_name}**; optimizer: **{summary['method']}** "
        f"({opt['nfev']} evaluations, {opt['seconds']:.1f} s). Stability constraint: gain "
        "margin >= 6 dB and phase margin >= 45 deg on the velocity and position loops "
        "(rigid shaft, docs/model.md section 7).",
        "",
        f"Optimizer: {opt['message']}.",
        "",
    ]
    cal = summary.get("calibration")
    if cal is not None:
        lines += [
            f"The start was fitted to Table 1 (initial): RMS peak difference "
            f"{_f(cal['fit']['rms_mils'], '.3f')} mil after {cal['nfev']} evaluations.",
            "",
        ]
    if s1 is None:
        lines += ["**No design met the stability requirement and the time-step check.**", ""]
        return "\n".join(lines)
    lines += [
        "## Designs",
        "",
        "| | " + " | ".join(DESIGN_KEYS) + " | I | t_f (s) |",
        "|---" * (len(DESIGN_KEYS) + 3) + "|",
    ]
    for label, s in (("start", s0), ("optimum", s1)):
        lines.append(
            f"| {label} | "
            + " | ".join(_f(s["design"][k]) for k in DESIGN_KEYS)
            + f" | {_f(s['index'], '.5g')} | {_f(s['t_f_s'], '.4f')} |"
        )
    lines += [
        "",
        f"Index reduced {summary['index_reduction_factor']:.1f}x. Terms of the index:",
        "",
        "| | f1 | f2 | f3 | f4 |",
        "|---|---|---|---|---|",
    ]
    for label, s in (("start", s0), ("optimum", s1)):
        terms = " | ".join(_f(s["terms"][k], ".4g") for k in ("f1", "f2", "f3", "f4"))
        lines.append(f"| {label} | {terms} |")
    paper = summary["paper"]
    lines += [
        "",
        "## Table 1: the six error peaks",
        "",
        "| # | start t (s) | start e_p (mils) | optimum t (s) | optimum e_p (mils) "
        "| reduction % "
        "| paper initial (t, mils) | paper optimized (t, mils) | paper reduction % |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    compared = summary["meets_paper_reductions"] is not None  # the paper's six peaks
    for i, (p0, p1, red) in enumerate(zip(s0["peaks"], s1["peaks"], summary["reduction_percent"])):
        if compared:
            pi, po = paper["initial"][i], paper["optimized"][i]
            theirs = (
                f"{pi[0]:.3f}, {pi[1]:+.3f} | {po[0]:.3f}, {po[1]:+.3f} | "
                f"{paper['reduction_percent'][i]:.1f}"
            )
        else:
            theirs = "– | – | –"
        lines.append(
            f"| {i + 1} | {_f(p0['t_s'], '.4f')} | {_f(p0['error_mils'], '+.3f')} | "
            f"{_f(p1['t_s'], '.4f')} | {_f(p1['error_mils'], '+.3f')} | "
            f"**{_f(red, '.1f')}** | {theirs} |"
        )
    meets = summary["meets_paper_reductions"]
    verdict = (
        "The contour's peaks are not the paper's six: the paper's columns do not compare."
        if meets is None
        else f"Every peak's reduction {'meets' if meets else 'does NOT meet'} the paper's "
        "reduction for it."
    )
    lines += [
        "",
        verdict,
        "",
        "A peak whose value is held (an axis stuck by Coulomb friction, e.g. peak 5 of "
        "design A while x waits at corner 5) is reported at the first time it is reached.",
        "",
        "![path error](fig9-path-error.png)",
        "",
        "## Stability margins",
        "",
        "| design | loop | model | gain margin (dB) | phase margin (deg) "
        "| gain crossover (rad/s) "
        "| phase crossover (rad/s) | closed loop stable |",
        "|---|---|---|---|---|---|---|---|",
    ]
    lines += _margin_rows("start", s0["margins"]) + _margin_rows("optimum", s1["margins"])
    dtc = opt["dt_check"]
    lines += [
        "",
        "The constraint uses the rigid-shaft loops; the shaft-spring rows are for comparison.",
        "",
        f"Time-step check of the optimum: I = {_f(dtc.get('value'), '.6g')} at dt = "
        f"{dtc.get('dt')} s and {_f(dtc.get('value_dt_over_4'), '.6g')} at dt/4 "
        f"(relative difference {_f(dtc.get('relative_difference'), '.1e')}).",
        "",
        "Open loops of the start and the optimum overlaid, their gain and phase margins "
        "marked (rigid shaft):",
        "",
        "![Bode plot: start and optimum](bode-start-optimum.png)",
        "",
        "Bode plots with the shaft-spring variant: [start](bode-start.png), "
        "[optimum](bode-optimum.png).",
        "",
        "Files: `history.jsonl` (every evaluation), `best.toml` (the optimum, loadable by "
        "every command), `result.json` (this report's numbers).",
        "",
    ]
    return "\n".join(lines)
