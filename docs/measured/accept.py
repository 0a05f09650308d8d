"""Figures of the acceptance report (docs/guides/accept.md): the guide's command on the
example ballbar files of the worn machine, with its predicted fix."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
UM = 25.4e3  # um per in


def worn_report() -> dict[str, float]:
    """``hydroservo accept`` of examples/ballbar-ccw.csv and ballbar-cw.csv with the
    example conditions and tolerances, ``--machine examples/worn.toml``: the reversal
    spikes (um), their limit (um) and share (%), G_b measured, simulated on the worn
    machine and predicted after the fix (um)."""
    from hydroservo.io.units import report_units
    from hydroservo.studies.accept import accept, load_conditions, load_tolerances

    with report_units("mm"):
        found = accept(
            [EXAMPLES / "ballbar-ccw.csv", EXAMPLES / "ballbar-cw.csv"],
            conditions=load_conditions(EXAMPLES / "accept-conditions.toml"),
            tolerances=load_tolerances(EXAMPLES / "accept-tolerances.toml"),
            machine_file=str(EXAMPLES / "worn.toml"),
        )
    (test,) = found.tests
    spikes = test.diagnosis["reversal_spikes"]
    return {
        "spikes_um": spikes["value"] * UM,
        "spikes_limit_um": spikes["limit"] * UM,
        "spikes_percent": test.contributions["reversal_spikes"]["percent"],
        "G_b_um": test.result.figures["G_b"] * UM,
        "predicted_G_b_um": test.fix.after.figures["G_b"] * UM,
        "simulated_G_b_um": test.fix.before.figures["G_b"] * UM,
    }
