"""Figures of the controller's compensations (README "Compensations in the controller",
docs/model.md section 12), as ``benchmarks/bench_compensation.py`` measures them."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import hydroservo as hs
from hydroservo.errors import Notice

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "benchmarks"))
from bench_compensation import MISMATCHED, QUADRANT, spike_mils  # noqa: E402


def _with(keys: dict) -> hs.Design:
    return hs.Design(**{**hs.load_design("B").as_dict(), **keys})


def _worst_margins(design, machine) -> tuple[float, float]:
    from hydroservo.simulation.margins import margins

    loops = [loop for axis in margins(design, machine) for loop in (axis.velocity, axis.position)]
    return min(x.gain_margin_db for x in loops), min(x.phase_margin_deg for x in loops)


def _held_cut(held, key: str, factor: float) -> float:
    """The spike cut (%) of the held quadrant pulse on the paper machine with one value
    scaled (``Machine.scaled``), against design B on that machine."""
    from hydroservo.studies.circle.figures import reversal_spikes
    from hydroservo.studies.circle.result import simulate_circular_test

    machine = hs.load_machine().scaled(key, factor)

    def largest(design):
        test = simulate_circular_test(design, machine, feed_in_per_min=40.0)
        return max(abs(s["height_in"]) for run in test.runs for s in reversal_spikes(run))

    return 100 * (1 - largest(held) / largest(hs.load_design("B")))


def ccc_limit() -> dict[str, float]:
    """Design B's position loop on the paper machine (gain margin dB, phase margin deg),
    its steady lag at 24 in/min (mil), and the largest cross-coupling gain Kc that keeps
    6 dB and 45 deg on it (bisection)."""
    from hydroservo.simulation.margins import margins

    def position(design):
        loops = [axis.position for axis in margins(design, hs.load_machine())]
        return min(x.gain_margin_db for x in loops), min(x.phase_margin_deg for x in loops)

    gm, pm = position(hs.load_design("B"))
    low, high = 0.0, 2.0
    for _ in range(40):
        kc = 0.5 * (low + high)
        g, p = position(_with({"ccc_gain": kc}))
        low, high = (kc, high) if g >= 6.0 and p >= 45.0 else (low, kc)
    lag = hs.margins("B").following_error_in("x") * 1e3
    return {"gm_db": gm, "pm_deg": pm, "kc_max": low, "lag_mils": lag}


def spikes() -> dict[str, float]:
    """The circular test's largest reversal spike (R 1 in; mil) of design B: none, with
    backlash compensation, Siemens' decaying quadrant pulse and the pulse held at its
    limit; the cut (%) at F 20, 40, 80 in/min; dt/4; the held pulse on perturbed machines
    and on the paper contour (index, largest |e_p|)."""
    lost = 2 * hs.load_machine().x.thetaD * hs.load_machine().x.KG
    cases = {
        "backlash": {"backlash_in": 0.9 * lost, "backlash_ramp_s": 0.12},
        "siemens": {"quadrant_gain_s": 0.08, "quadrant_tau_s": 0.2},
        "held": QUADRANT,
    }
    out: dict[str, float] = {"lost_mils": lost * 1e3}
    base = spike_mils(hs.load_design("B"))
    out["none_mils"] = base
    for name, keys in cases.items():
        s = spike_mils(_with(keys))
        out[f"{name}_mils"] = s
        out[f"{name}_cut_pct"] = 100 * (1 - s / base)
    held = _with(QUADRANT)
    for key, factor in (("JL", 1.1), ("B", 0.9)):
        out[f"held_cut_{key}_{factor:g}_pct"] = _held_cut(held, key, factor)
    fine = spike_mils(held, dt=hs.Simulation().dt / 4)
    out["held_dt4_pct"] = 100 * abs(fine - out["held_mils"]) / fine
    out["held_dip_um"] = out["held_mils"] * 25.4
    for feed in (20.0, 80.0):
        s0 = spike_mils(hs.load_design("B"), feed)
        out[f"held_cut_F{feed:g}_pct"] = 100 * (1 - spike_mils(held, feed) / s0)
    for key, factor in (("thetaD", 0.8), ("thetaD", 1.2), ("TF", 0.9), ("TF", 1.1)):
        out[f"held_cut_{key}_{factor:g}_pct"] = _held_cut(held, key, factor)
    ev = hs.Simulation().run(held)
    out["held_paper_index"] = ev.index
    out["held_paper_max_mils"] = ev.max_abs_error * 1e3
    return out


def ff_row() -> dict[str, float]:
    """``hydroservo evaluate --design B --set FF1=0.43047 --set FF2=0.12601``: index and
    largest |e_p| (mil)."""
    ev = hs.evaluate(_with({"FF1": 0.43047, "FF2": 0.12601}))
    return {"index": ev.index, "max_mils": ev.max_abs_error * 1e3}


def mismatched() -> dict[str, float]:
    """Cross-coupling and feedforward at fixed gains: on the paper machine (Kc 0.3), on the
    mismatched machine (y lagging 20 % more; Kc 0.5, FF1 0.5, both, Kc 2): index, largest
    |e_p| (mil) and the worst margins (dB, deg)."""
    out: dict[str, float] = {}
    paper = hs.Simulation()
    ev = paper.run(_with({"ccc_gain": 0.3}))
    out["paper.kc03_index"], out["paper.kc03_max_mils"] = ev.index, ev.max_abs_error * 1e3
    machine = hs.load_machine(MISMATCHED)
    sim = hs.Simulation(MISMATCHED)
    B = hs.load_design("B")
    plain = sim.run(B)
    out["plain_index"], out["plain_max_mils"] = plain.index, plain.max_abs_error * 1e3
    out["plain_gm_db"], out["plain_pm_deg"] = _worst_margins(B, machine)
    out["half_plain_max_mils"] = out["plain_max_mils"] / 2
    for name, keys in (
        ("kc05", {"ccc_gain": 0.5}),
        ("ff05", {"FF1": 0.5}),
        ("ff05_kc05", {"FF1": 0.5, "ccc_gain": 0.5}),
        ("kc2", {"ccc_gain": 2.0}),
    ):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Notice)
            design = _with(keys)
            ev = sim.run(design)
        out[f"{name}_index"], out[f"{name}_max_mils"] = ev.index, ev.max_abs_error * 1e3
        out[f"{name}_cut_pct"] = 100 * (1 - ev.max_abs_error / plain.max_abs_error)
        out[f"{name}_gm_db"], out[f"{name}_pm_deg"] = _worst_margins(design, machine)
    return out


def retuned() -> dict[str, float]:
    """B's five values retuned on the mismatched machine for the largest |e_p| within B's
    margins (CMA-ES, 400 evaluations each): independent axes and cross-coupled (mil)."""
    from hydroservo.studies.comparison import same_margins, tuned

    machine = hs.load_machine(MISMATCHED)
    B = hs.load_design("B")
    sim = hs.Simulation(MISMATCHED)
    out = {}
    for name, options in (("independent", ()), ("coupled", ("ccc",))):
        design = tuned(B, options, MISMATCHED, "paper", same_margins(B, machine), 400, hold=False)
        out[f"{name}_mils"] = sim.run(design).max_abs_error * 1e3
    return out


def section_12() -> dict[str, float]:
    """docs/model.md section 12's checks of each compensation on design B: feedforward
    (largest |e_p| mil and index at dt and dt/4), backlash compensation on the circular
    test crossed in one step and ramped (mil, dt/4 %), and the quadrant pulse's dt/4
    agreement on the paper contour (%)."""
    sim = hs.Simulation()
    fine = sim.with_dt(sim.dt / 4)
    out: dict[str, float] = {}
    ff = _with({"FF1": 0.5, "FF2": 1.0})
    coarse_ev, fine_ev = sim.run(ff), fine.run(ff)
    out["ff05_2.max_mils"], out["ff05_2.max_dt4_mils"] = (
        coarse_ev.max_abs_error * 1e3,
        fine_ev.max_abs_error * 1e3,
    )
    out["ff05_2.index"], out["ff05_2.index_dt4"] = coarse_ev.index, fine_ev.index
    out["ff05_2.dt4_pct"] = 100 * abs(coarse_ev.max_abs_error / fine_ev.max_abs_error - 1)
    out["ff1.max_mils"] = sim.run(_with({"FF1": 1.0})).max_abs_error * 1e3
    out["ff05.max_mils"] = sim.run(_with({"FF1": 0.5})).max_abs_error * 1e3
    lost = 2 * hs.load_machine().x.thetaD * hs.load_machine().x.KG
    out["backlash.one_step_mils"] = spike_mils(_with({"backlash_in": lost}))
    ramped = _with({"backlash_in": 0.9 * lost, "backlash_ramp_s": 0.12})
    s, s4 = spike_mils(ramped), spike_mils(ramped, dt=sim.dt / 4)
    out["backlash.ramped_dt4_pct"] = 100 * abs(s / s4 - 1)
    pulse = _with({"quadrant_gain_s": 0.05, "quadrant_tau_s": 0.01})
    out["quadrant.dt4_pct"] = 100 * abs(sim.run(pulse).index / fine.run(pulse).index - 1)
    return out
