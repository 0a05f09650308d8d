"""Design B with the controller's compensations (docs/model.md section 12) against command
anticipation: the README's comparison table, measured.

Run: python benchmarks/bench_compensation.py [--evals N] [--skip-anticipation]

Each compensation's gains are tuned by the optimizer (``optimize(..., compensations=...)``,
CMA-ES, seed 0, objective the largest |e_p|) with design B's five values held fixed, on the
nominal paper machine and contour; feedforward, backlash and quadrant compensation leave
the loops alone (no margin constraint: design B itself has a 44.8 deg phase margin), the
cross-coupled rows must keep B's margins (gain margin >= 6 dB, phase margin >= 44.7 deg).
Every row is then scored on the nominal machine and on the ten perturbed machines of the
robustness report (``anticipate.robustness.PERTURBATIONS``: worst of the ten). The
optimal-commands and learning rows are ``anticipate(B, method)``'s commands.

Two more tables: cross-coupled control (fixed gains, margins checked) on the mismatched
machine (tests/data, y lagging 20 % more than x), and the circular test's reversal
spikes (R 1 in, F 40 in/min) with backlash and quadrant compensation.
"""

from __future__ import annotations

import argparse
import math
import time
import warnings
from pathlib import Path

import hydroservo as hs
from hydroservo.anticipate.robustness import PERTURBATIONS
from hydroservo.circle.figures import reversal_spikes
from hydroservo.circle.result import simulate_circular_test
from hydroservo.errors import Notice
from hydroservo.optimize import optimize
from hydroservo.stability import StabilityRequirement, margins

MISMATCHED = Path(__file__).resolve().parents[1] / "tests" / "data" / "mismatched_axes.toml"
SAME_MARGINS = StabilityRequirement(gain_margin_db=6.0, phase_margin_deg=44.7)
# The quadrant pulse tuned on the circular test (Nelder-Mead on the largest spike, both
# directions, F 40 in/min): at its height limit, so the gain only has to reach it.
QUADRANT = {
    "quadrant_gain_s": 1.0,
    "quadrant_tau_s": 0.006,
    "quadrant_hold_s": 0.11,
    "quadrant_max_in_per_s": 0.036,
}
METHOD = "cma-es"  # the objective (largest |e_p|) has kinks: a local simplex stalls


def largest_error_mils(ev) -> float:
    """The optimizer's objective: the largest |e_p|, mils."""
    return ev.max_abs_error * 1e3


def tuned(start, options, machine, stability, evals):
    """Design ``start`` with the compensations ``options`` tuned, its five values fixed."""
    # held within 1 ppm (CMA-ES needs a lower bound below the upper)
    fixed = {k: (v * (1 - 1e-6), v * (1 + 1e-6)) for k, v in start.as_dict().items()}
    result = optimize(
        start,
        METHOD,
        machine=machine,
        bounds=fixed,
        compensations=options,
        objective=largest_error_mils,
        stability=stability,
        max_evals=evals,
    )
    if not result.success:
        print(f"  (tuning {', '.join(options)}: {result.message})")
        return None
    return result.design


def scored(sim, design, command=None):
    """(index, largest |e_p| in mils) on the nominal machine and the worst perturbed one."""
    nominal = sim.run(design, command)
    worst_index = worst_error = 0.0
    for key, factor in PERTURBATIONS:
        ev = sim.with_machine(sim.machine.scaled(key, factor)).run(design, command)
        worst_index = max(worst_index, ev.index)
        worst_error = max(worst_error, ev.max_abs_error * 1e3)
    return nominal.index, nominal.max_abs_error * 1e3, worst_index, worst_error


def spike_mils(design, feed_in_per_min: float = 40.0, dt: float | None = None) -> float:
    test = simulate_circular_test(design, "paper", feed_in_per_min=feed_in_per_min, dt=dt)
    return max(abs(s["height_in"]) * 1e3 for run in test.runs for s in reversal_spikes(run))


def worst_margins(design, machine) -> str:
    loops = [loop for axis in margins(design, machine) for loop in (axis.velocity, axis.position)]
    gm = min(loop.gain_margin_db for loop in loops)
    pm = min(loop.phase_margin_deg for loop in loops)
    return f"{gm:.1f} dB / {pm:.1f} deg"


def keys_shown(design) -> str:
    """The compensations that act (a pulse's width without its height, a ramp without a
    backlash, are left out)."""
    inert = {
        **dict.fromkeys(
            ("quadrant_tau_s", "quadrant_hold_s", "quadrant_max_in_per_s"),
            design.quadrant_gain_s == 0,
        ),
        "backlash_ramp_s": not design.backlash_in,
    }
    shown = {k: v for k, v in design.compensations.items() if not inert.get(k, False)}
    return ", ".join(f"{k} {v:.3g}" for k, v in shown.items()) or "-"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--evals", type=int, default=400, help="Budget of each tuning.")
    parser.add_argument("--skip-anticipation", action="store_true")
    args = parser.parse_args()
    warnings.simplefilter("ignore", Notice)
    B = hs.load_design("B")
    sim = hs.Simulation()
    began = time.perf_counter()
    off = StabilityRequirement(enabled=False)
    rows = [("none", B, None)]
    if not args.skip_anticipation:
        for method in ("optimal", "learning"):
            result = hs.anticipate(B, method)
            rows.append((f"{method} commands (`anticipate --method {method}`)", B, result.command))
    candidates = [
        ("FF1/FF2", ("ff",), off),
        ("backlash + quadrant compensation", ("backlash", "quadrant"), off),
        ("cross-coupled control", ("ccc",), SAME_MARGINS),
        ("all four compensations", ("ff", "backlash", "quadrant", "ccc"), SAME_MARGINS),
    ]
    for label, options, stability in candidates:
        design = tuned(B, options, "paper", stability, args.evals)
        rows.append((label, design, None))
    print(
        "| design B with | keys (tuned) | I | max abs e_p (mil) | perturbed: worst I | "
        "worst max abs e_p (mil) |"
    )
    print("|---|---|---|---|---|---|")
    for label, design, command in rows:
        if design is None:
            print(f"| {label} | tuning found no design within the margins | - | - | - | - |")
            continue
        i, e, wi, we = scored(sim, design, command)
        print(f"| {label} | {keys_shown(design)} | {i:.4g} | {e:.3f} | {wi:.4g} | {we:.3f} |")

    print("\nMismatched axes (y lags 20 % more), design B: independent against cross-coupled")
    print("(margins: the worst gain and phase margin of both axes' velocity and position loops)")
    mism = hs.Simulation(MISMATCHED)
    machine = hs.load_machine(MISMATCHED)
    plain = mism.run(B)
    print(
        f"  independent: I {plain.index:.4g}, max abs e_p {plain.max_abs_error * 1e3:.3f} mil, "
        f"margins {worst_margins(B, machine)}"
    )
    for keys in (
        {"ccc_gain": 0.1},
        {"ccc_gain": 0.3},
        {"ccc_gain": 0.5},
        {"ccc_gain": 0.3, "ccc_integral_per_s": 5.0},
        {"FF1": 0.5},
        {"FF1": 0.5, "ccc_gain": 0.5},
    ):
        design = hs.Design(**{**B.as_dict(), **keys})
        ev = mism.run(design)
        cut = 100 * (1 - ev.max_abs_error / plain.max_abs_error)
        print(
            f"  {keys_shown(design)}: I {ev.index:.4g}, max abs e_p "
            f"{ev.max_abs_error * 1e3:.3f} mil ({cut:.0f} % cut), margins "
            f"{worst_margins(design, machine)}"
        )

    lost = 2 * hs.load_machine().x.thetaD * hs.load_machine().x.KG
    cases = (
        (
            "backlash 0.9 x lost motion, ramp 0.12 s",
            {"backlash_in": 0.9 * lost, "backlash_ramp_s": 0.12},
        ),
        (
            "quadrant, Siemens' pulse: G 0.08 s, tau 0.2 s",
            {"quadrant_gain_s": 0.08, "quadrant_tau_s": 0.2},
        ),
        ("quadrant, held at its limit: G 1 s, max 0.036 in/s, hold 0.11 s, tau 6 ms", QUADRANT),
    )
    for feed in (40.0, 20.0, 80.0):
        print(f"\nCircular test R 1 in, F {feed:g} in/min, largest reversal spike (mil):")
        base = spike_mils(B, feed)
        print(f"  none: {base:.3f}")
        for label, keys in cases:
            design = hs.Design(**{**B.as_dict(), **keys})
            s = spike_mils(design, feed)
            fine = f", dt/4 {spike_mils(design, feed, sim.dt / 4):.3f}" if feed == 40.0 else ""
            print(f"  {label}: {s:.3f} ({100 * (1 - s / base):.0f} % cut{fine})")
    ev = sim.run(hs.Design(**{**B.as_dict(), **QUADRANT}))
    print(
        f"\nPaper contour with the held quadrant pulse: I {ev.index:.4g}, "
        f"max abs e_p {ev.max_abs_error * 1e3:.3f} mil"
    )
    print(f"\n{time.perf_counter() - began:.0f} s")
    assert math.isfinite(ev.index)


if __name__ == "__main__":
    main()
