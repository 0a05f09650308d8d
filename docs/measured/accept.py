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


def slack_fix() -> dict[str, float]:
    """The predicted fix's acceptance (docs/guides/accept.md "How close the prediction
    is"): examples/ballscrew-slack.toml measured by simulation (R 50 mm, F 1000 mm/min,
    both directions, 0.1 deg samples, 0.05 um noise), the fix predicted from a start off
    the truth (the shipped screw read at the motor, 5 um, 300 N), its settings applied to
    the true machine. Lengths um, friction N, Kv 1/s, G_b um, the gap %."""
    import hydroservo as hs
    from hydroservo.model import axes
    from hydroservo.studies.accept import circle_fit
    from hydroservo.studies.accept.fix import apply_settings, predict_fix

    truth = hs.load_machine(EXAMPLES / "ballscrew-slack.toml")
    used = axes.drive_design(truth)
    simulated = circle_fit.simulate_test(truth, used, 50 / 25.4, 1000 / 25.4, ("ccw", "cw"))
    measured = circle_fit.sampled_test(simulated, 0.1, 0.05 / UM, 1)
    start = hs.load_machine("ballscrew").replace(backlash=5e-6, friction_coulomb=300.0)
    found = predict_fix(measured, start, axes.drive_design(start, {"position_feedback": "motor"}))
    applied = circle_fit.simulate_test(
        truth,
        apply_settings(used, found.settings),
        measured.radius_in,
        measured.feed_in_per_min,
        measured.directions,
    )
    fit = found.identified
    out = {
        "start.backlash_um": fit.start["backlash_m"] * 1e6,
        "start.friction_N": fit.start["friction_coulomb_N"],
        "start.Kv_x": fit.start["Kv_x_per_s"],
        "start.Kv_y": fit.start["Kv_y_per_s"],
        "fit.backlash_um": fit.values["backlash_m"] * 1e6,
        "fit.friction_N": fit.values["friction_coulomb_N"],
        "fit.Kv_x": fit.values["Kv_x_per_s"],
        "fit.Kv_y": fit.values["Kv_y_per_s"],
        "fit.evaluations": fit.evaluations,
        "fit.rms_um": fit.rms_um,
        "G_b_measured_um": measured.figures["G_b"] * UM,
        "G_b_predicted_um": found.after.figures["G_b"] * UM,
        "G_b_true_um": applied.figures["G_b"] * UM,
    }
    out["gap_percent"] = 100 * abs(out["G_b_true_um"] / out["G_b_predicted_um"] - 1)
    for step in found:
        out[f"{step.name}.before_um"] = step.before.figures["G_b"] * UM
        out[f"{step.name}.after_um"] = step.after.figures["G_b"] * UM
    servo = found.to_dict()["servo"]
    mismatch, backlash, spikes = (
        servo[n] for n in ("servo_mismatch", "backlash", "reversal_spikes")
    )
    out.update(
        {
            "servo_mismatch.Kv": found.settings["y.Kv"],
            "servo_mismatch.identified_ms": mismatch["servo_mismatch_identified_ms"],
            "servo_mismatch.measured_ms": mismatch["servo_mismatch_measured_ms"],
            "servo_mismatch.predicted_ms": mismatch["servo_mismatch_predicted_ms"],
            "backlash.setting_um": found.settings["backlash_m"] * 1e6,
            "backlash.joint0_mm": backlash["linuxcnc"]["JOINT_0_BACKLASH_in"] * 25.4,
            "backlash.joint1_mm": backlash["linuxcnc"]["JOINT_1_BACKLASH_in"] * 25.4,
            "backlash.step_x_um": backlash["step_measured_x_in"] * UM,
            "backlash.step_y_um": backlash["step_measured_y_in"] * UM,
            "backlash.step_after_x_um": backlash["step_predicted_x_in"] * UM,
            "backlash.step_after_y_um": backlash["step_predicted_y_in"] * UM,
            "backlash.step_um": 0.5
            * (backlash["step_measured_x_in"] + backlash["step_measured_y_in"])
            * UM,
            "backlash.step_after_um": 0.5
            * (backlash["step_predicted_x_in"] + backlash["step_predicted_y_in"])
            * UM,
            "reversal_spikes.limit_mm_per_s": found.settings["quadrant_max_m_per_s"] * 1e3,
            "reversal_spikes.before_spike_um": spikes["spike_before_in"] * UM,
            "reversal_spikes.after_spike_um": spikes["spike_predicted_in"] * UM,
        }
    )
    return out
