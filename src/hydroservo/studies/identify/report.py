"""Plots and the Markdown report of an identification (``DIR/report.md``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hydroservo.io.files import write_text
from hydroservo.io.plots import Drawn, figure_and_axes, finish
from hydroservo.studies.identify.lag import Z_95
from hydroservo.studies.identify.measurement import SIGNAL_UNITS
from hydroservo.studies.identify.reading import summary_lines

__all__ = ["plot_curves", "write_report", "KINDS_OF_PLOT"]

KINDS_OF_PLOT = ("overlay", "residuals", "autocorrelation")
MAX_LAG_S = 0.05  # autocorrelation plotted up to this lag


def _autocorrelation(r: np.ndarray, lags: int) -> np.ndarray:
    r = r[np.isfinite(r)]
    r = r - r.mean()
    denominator = float(r @ r) or 1.0
    return np.array([float(r[k:] @ r[: r.size - k]) / denominator for k in range(lags + 1)])


def plot_curves(result, path=None, kind: str = "overlay", experiment: int = 0, ax=None) -> Drawn:
    """One experiment's plot: ``"overlay"`` (measured, simulated on the starting and on
    the identified machine), ``"residuals"`` (identified minus measured) or
    ``"autocorrelation"`` (of the residuals, with the white-noise 95 % band), a panel
    per signal.

    Parameters
    ----------
    result : IdentificationResult
    path : str or Path, optional
        Write the figure there (PNG, ...); else return it.
    kind : str
        One of ``KINDS_OF_PLOT``.
    experiment : int
        Which experiment (in ``--data`` order).
    ax : sequence of Axes, optional
        One per signal (default: a new Figure).

    Returns
    -------
    Drawn
    """
    from hydroservo.errors import InputError

    if kind not in KINDS_OF_PLOT:
        raise InputError(f"plot: kind must be one of {', '.join(KINDS_OF_PLOT)}, got {kind!r}")
    curve = result.curves[experiment]
    names = list(curve["signals"])
    own = ax is None
    fig, axes = figure_and_axes(
        ax, (len(names), 1), figsize=(8.0, 2.1 * len(names) + 0.6), sharex=True
    )
    artists = []
    t = curve["t"]
    for panel, name in zip(axes, names):
        s = curve["signals"][name]
        unit = SIGNAL_UNITS[name]
        if kind == "overlay":
            # positions as the following error (command minus position): the difference
            # the fit sees, which the positions themselves would hide
            command = curve["command"].get(name, 0.0)
            label = f"{name}c - {name}" if name in curve["command"] else name
            artists += panel.plot(
                t, command - s["measured"], color="0.55", lw=2.2, label="measured"
            )
            artists += panel.plot(
                t, command - s["start"], color="tab:red", lw=0.9, ls="--", label="starting machine"
            )
            artists += panel.plot(
                t, command - s["identified"], color="tab:blue", lw=0.9, label="identified machine"
            )
            panel.set_ylabel(f"{label} ({unit})")
        elif kind == "residuals":
            r = s["identified"] - s["measured"]
            artists += panel.plot(t, r, color="tab:blue", lw=0.6)
            panel.axhline(0.0, color="0.3", lw=0.6)
            panel.set_ylabel(f"{name} residual\n({unit})")
        else:
            r = s["identified"] - s["measured"]
            step = float(np.median(np.diff(t)))
            lags = max(1, min(int(MAX_LAG_S / step), r.size // 4))
            acf = _autocorrelation(r, lags)
            band = 1.96 / np.sqrt(max(np.isfinite(r).sum(), 1))
            artists += panel.plot(np.arange(lags + 1) * step * 1e3, acf, color="tab:blue", lw=0.9)
            artists.append(
                panel.axhspan(-band, band, color="tab:green", alpha=0.2, label="white-noise 95 %")
            )
            panel.set_ylabel(f"{name} residual\nautocorrelation")
        panel.grid(True, alpha=0.3)
    if kind != "residuals":
        axes[0].legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("lag (ms)" if kind == "autocorrelation" else "t (s)")
    titles = {
        "overlay": "measured and simulated",
        "residuals": "residuals (identified - measured)",
        "autocorrelation": "autocorrelation of the residuals",
    }
    axes[0].set_title(f"{curve['label']}: {titles[kind]}")
    return finish(fig, axes, artists, path, own=own)


def _row(cells) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def _resolution(entry) -> str:
    """A signal's resolution for the table: its step(s), or "-" if not quantised."""
    if not entry or not entry["step"]:
        return "-"
    if entry["significant_figures"] and entry["coarsest_step"] > entry["step"] * 1.001:
        return (
            f"{entry['significant_figures']} significant figures "
            f"({entry['step']:.3g} .. {entry['coarsest_step']:.3g})"
        )
    return f"{entry['step']:.3g}"


def _checks_section(result) -> list[str]:
    """Stability of the identified machine and the residual checks, as Markdown."""
    lines = ["", "## Stability of the identified machine", ""]
    stability = result.stability
    if not stability:
        lines.append("Not checked.")
    for entry in stability.get("designs", []):
        design = ", ".join(f"{k} = {v:g}" for k, v in entry["design"].items())
        verdict = "stable" if entry["stable"] else "**UNSTABLE**: " + "; ".join(entry["unstable"])
        lines.append(f"- with the design {design}: {verdict}")
    checks = result.residual_checks
    lines += ["", "## Residual checks", ""]
    if checks.get("whiteness"):
        lines += [_row(["experiment", "signal", "test", "result", "passed"]), _row(["---"] * 5)]
        for c in checks["whiteness"]:
            if c["test"] == "ljung-box":
                result = (
                    f"Q = {c['q']:.4g} over {c['lags']} lags, p = {c['p_value']:.3g}, "
                    f"lag-one {c['lag_one']:+.3f}"
                )
            else:
                result = f"{100 * c['beyond']:.3g} % beyond half the step {c['step']:.3g}"
            passed = "yes" if c["white"] else "**no**"
            lines.append(_row([c["experiment"], c["signal"], c["test"], result, passed]))
    cv = checks.get("cross_validation", {})
    if cv.get("applicable"):
        lines += [
            "",
            f"Cross-validation: fitted to the first {100 * (1 - cv['held_out_fraction']):.0f} % "
            f"of each experiment, chi-square per sample {cv['chi2_per_sample_fitted']:.4g}; "
            f"on the rest {cv['chi2_per_sample_held_out']:.4g} (ratio {cv['ratio']:.3g}, "
            f"limit {cv['limit']:.3g}: {'passed' if cv['passed'] else '**failed**'}).",
        ]
    elif cv:
        lines += ["", f"Cross-validation: not applicable ({cv.get('reason', '')})."]
    return lines


def _interval(pair) -> str:
    if pair is None:
        return "-"
    lo, hi = pair
    if not (np.isfinite(lo) and np.isfinite(hi)):
        return "none"
    return f"[{lo:.6g}, {hi:.6g}]"


def _parameter_table(result) -> list[str]:
    """The estimates with their intervals: the one kept (and how it was found), the
    Jacobian's beside it, and the bootstrap's if run."""
    boot = result.bootstrap
    head = ["parameter", "start", "estimate", "95 % interval", "interval from", "Jacobian"]
    if boot is not None:
        head.append(f"bootstrap ({boot['samples']} refits, {boot['method']})")
    lines = [_row(head), _row(["---"] * len(head))]
    for p in result.parameters:
        cells = [
            f"{p.name} ({p.unit})" if p.unit else p.name,
            f"{p.start:.6g}",
            f"{p.value:.6g}",
            _interval(p.ci95),
            p.interval,
            _interval(p.jacobian_ci95),
        ]
        if boot is not None:
            cells.append(_interval(p.bootstrap_ci95))
        lines.append(_row(cells))
    return lines


def _determined_section(result) -> list[str]:
    """Whether the data determine each value: its sensitivity, and why not."""
    entries = result.information.get("parameters", [])
    if not entries:
        return []
    lines = [
        "",
        "## What these data determine",
        "",
        _row(["parameter", "determined", "doubling it moves the signals by", "why not"]),
        _row(["---"] * 4),
    ]
    for e in entries:
        lines.append(
            _row(
                [
                    e["name"],
                    "yes" if e["determined"] else "**no**",
                    f"{e['sensitivity']:.3g} noise levels ({e['sensitivity_rms']:.2g} per sample)",
                    e["reason"] or "-",
                ]
            )
        )
    return lines


def _seconds(value) -> str:
    if value is None or not np.isfinite(value):
        return "-"
    return f"{value * 1e3:.4g} ms"


def _record_section(info: dict) -> list[str]:
    """What one experiment's record says directly: its information limit, its lag
    beside the identified machine's, and the residuals against the noise floor."""
    lines = []
    limit = info.get("information_limit")
    if limit:
        lines += ["", f"Information limit: {limit['statement']}."]
    lags = info.get("following_lag") or {}
    if lags:
        lines += [
            "",
            _row(["axis", "lag from the data", "identified machine's lag", "agree"]),
            _row(["---"] * 4),
        ]
        for axis, c in lags.items():
            data = c["data"]
            if "model" not in c:
                lines.append(_row([axis, f"- ({c.get('reason', '')})", "-", "-"]))
                continue
            shown = (
                f"{_seconds(data['lag_s'])} +- {_seconds(Z_95 * data['sd_s'])} "
                f"({data['samples']} steady samples)"
            )
            model = c["model"]
            lines.append(
                _row(
                    [
                        axis,
                        shown,
                        f"{_seconds(model['lag_s'])} +- {_seconds(Z_95 * model['sd_s'])}",
                        "yes" if c["agrees"] else f"**no** (z = {c['z']:.3g})",
                    ]
                )
            )
    return lines


def write_report(result, folder: Path) -> Path:
    """Write ``report.md`` and its plots (``<kind>-<n>.png`` per experiment)."""
    folder = Path(folder)
    lines = ["# Identification report", ""]
    for info in (i for i in result.experiments if "read" in i):  # what was read, first
        lines += ["    " + line for line in summary_lines(info["read"])] + [""]
    lines += [
        f"Machine started from: `{result.start_machine.name}`; identified machine: "
        f"`machine.toml`. Chi-square {result.chi2:.6g} over "
        f"{result.fit_info['samples']} samples ({result.s2:.4g} per degree of freedom); "
        f"fit took {result.fit_info['elapsed_s']:.3g} s, "
        f"{result.fit_info['cost_evaluations']} simulations.",
        "",
        "## Parameters",
        "",
        *_parameter_table(result),
    ]
    names = [p.name for p in result.parameters]
    lines += ["", "## Correlation", "", _row(["", *names]), _row(["---"] * (len(names) + 1))]
    for name, row in zip(names, result.correlation):
        lines.append(_row([name, *(f"{v:+.3f}" for v in row)]))
    lines += _determined_section(result)
    lines += ["", "## Warnings", ""]
    lines += [f"- notice: {n}" for n in result.notices]
    lines += [f"- {w}" for w in result.warnings] or ([] if result.notices else ["None."])
    lines += _checks_section(result)
    if result.validation is not None:
        v = result.validation
        lines += ["", "## Validation (held-out experiment)", "", f"`{v['source']}`", ""]
        lines += [_row(["NRMSE fit (%)", "before", "after"]), _row(["---"] * 3)]
        for what in ("following_error", "path_error"):
            if f"{what}_fit_pct_before" in v:
                lines.append(
                    _row(
                        [
                            what.replace("_", " "),
                            f"{v[f'{what}_fit_pct_before']:.2f}",
                            f"{v[f'{what}_fit_pct_after']:.2f}",
                        ]
                    )
                )
    for n, info in enumerate(result.experiments):
        lines += ["", f"## Experiment {n + 1}: {info['label']}", ""]
        lines += [
            _row(
                [
                    "signal",
                    "noise",
                    "resolution",
                    "rounding q/sqrt(12)",
                    "noise floor",
                    "residual RMS (x the floor)",
                    "unit",
                ]
            ),
            _row(["---"] * 7),
        ]
        floors = info.get("noise_floor", {})
        rounding = info.get("rounding_floor", {})
        ratios = info.get("residual_over_noise_floor", {})
        for name, rms in info["residual_rms"].items():
            floor = floors.get(name)
            ratio = ratios.get(name)
            lines.append(
                _row(
                    [
                        name,
                        f"{info['noise'][name]:.3g}",
                        _resolution(info.get("resolution", {}).get(name)),
                        f"{rounding[name]:.3g}" if rounding.get(name) else "-",
                        "-" if floor is None else f"{floor:.3g}",
                        f"{rms:.3g}"
                        + ("" if ratio is None or not np.isfinite(ratio) else f" ({ratio:.3g}x)"),
                        SIGNAL_UNITS[name],
                    ]
                )
            )
        lines += _record_section(info)
        for axis, start in info.get("start", {}).items():
            lines.append(f"\nStart of the {axis} axis: {start['how']}.")
        for note in info["notes"]:
            lines.append(f"\nNote: {note}")
        for kind in KINDS_OF_PLOT:
            image = f"{kind}-{n + 1}.png"
            plot_curves(result, folder / image, kind, n)
            lines += ["", f"![{kind}]({image})"]
    return write_text(folder / "report.md", "\n".join(lines) + "\n")
