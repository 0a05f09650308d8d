"""Figures of commissioning and learning from measured runs (docs/guides/commission.md)."""

from __future__ import annotations

import tempfile


def convergence() -> dict[str, float]:
    """The ILC condition |1 - Q L T| < 1 of ``anticipate --measured``'s update for design B:
    the band where it holds and where each run at least halves the error (Hz), with L
    from the paper's machine and T from it (``own``) or from ten machines drawn 20 % off it
    (``drawn``, seed 1)."""
    from hydroservo.model.design import as_design
    from hydroservo.model.machine import load_machine
    from hydroservo.studies.anticipate.measured import convergence_band
    from hydroservo.studies.commission import drawn_machines

    paper, design = load_machine("paper"), as_design("B")
    own = convergence_band(paper, design)["x"]
    drawn = convergence_band(paper, design, machines=drawn_machines(10, seed=1))["x"]
    return {
        "own.band_hz": own["band_hz"],
        "own.halving_hz": own["halving_hz"],
        "drawn.band_hz": drawn["band_hz"],
        "drawn.halving_hz": drawn["halving_hz"],
    }


def plain_learning() -> dict[str, float]:
    """Learning the whole measured error (``learn="error"``) from the plain command, 10
    measured runs on the first drawn machine (seed 23), L and Q from the truth itself: the
    best cut of the largest |e_p| over the runs (%)."""
    from hydroservo.studies import commission as cm
    from hydroservo.studies.anticipate.measured import MeasuredLearningSettings

    truth = cm.drawn_machines(1, seed=23)[0]
    with tempfile.TemporaryDirectory() as folder:
        rows = cm.measured_learning(
            truth, "B", truth, folder, runs=10, settings=MeasuredLearningSettings(learn="error")
        )
    return {"best_cut_pct": max(r["cut_percent"] for r in rows)}


def sensitivity() -> dict[str, float]:
    """How much identification error the command tolerates: the optimal command of the
    first drawn machine (``examples/drawn-machine.toml``, started from the learned
    command), run on that machine with one of TF, thetaD, JL, B changed by 1 % and by 5 %
    either way; the lowest cut of the largest |e_p| (%) per key and size, and the cut on
    the machine itself."""
    from pathlib import Path

    from hydroservo.model.machine import load_machine
    from hydroservo.studies.anticipate import anticipate
    from hydroservo.studies.commission import DRAWN_KEYS, score_on

    machine = load_machine(Path(__file__).resolve().parents[2] / "examples/drawn-machine.toml")
    command = anticipate("B", "optimal", machine=machine, start="learning").command
    out = {"own_cut_pct": score_on(machine, "B", command)["cut_percent"]}
    for key in DRAWN_KEYS:
        for size in (1, 5):
            cuts = [
                score_on(machine.replace(**{key: getattr(machine.x, key) * f}), "B", command)[
                    "cut_percent"
                ]
                for f in (1 - size / 100, 1 + size / 100)
            ]
            out[f"{key}.{size}pct"] = min(cuts)
    return out
