"""Design B with the controller's compensations (docs/model.md section 12) against command
anticipation: the README's comparison table, measured.

Run: python benchmarks/bench_compensation.py [--evals N] [--skip-anticipation]

The table is ``hydroservo.studies.comparison.compare`` (``hydroservo compare``): each
compensation's gains tuned by CMA-ES (seed 0, objective the largest |e_p|) with design B's
five values held, on the nominal paper machine and contour; feedforward, backlash and
quadrant compensation leave the loops alone, the cross-coupled rows must keep B's own
margins (6 dB, 44.7 deg). Every row is scored on the nominal machine and on the ten
perturbed machines of the robustness report (worst of the ten); the optimal-commands and
learning rows are ``anticipate(B, method)``'s commands.

Then: cross-coupled control on the mismatched machine (tests/data, y lagging 20 % more
than x), at fixed gains and with B's five values retuned there within B's margins,
independent axes against cross-coupled; and the circular test's reversal spikes (R 1 in,
F 20, 40 and 80 in/min) with backlash and quadrant compensation.
"""

from __future__ import annotations

import argparse
import math
import time
import warnings
from pathlib import Path

import hydroservo as hs
from hydroservo.errors import Notice
from hydroservo.simulation.margins import margins
from hydroservo.studies.circle.figures import reversal_spikes
from hydroservo.studies.circle.result import simulate_circular_test
from hydroservo.studies.comparison import acting_keys, compare, same_margins, tuned

MISMATCHED = Path(__file__).resolve().parents[1] / "tests" / "data" / "mismatched_axes.toml"
# The quadrant pulse tuned on the circular test (Nelder-Mead on the largest spike, both
# directions, F 40 in/min): at its height limit, so the gain only has to reach it.
QUADRANT = {
    "quadrant_gain_s": 1.0,
    "quadrant_tau_s": 0.006,
    "quadrant_hold_s": 0.11,
    "quadrant_max_in_per_s": 0.036,
}


def spike_mils(design, feed_in_per_min: float = 40.0, dt: float | None = None) -> float:
    test = simulate_circular_test(design, "paper", feed_in_per_min=feed_in_per_min, dt=dt)
    return max(abs(s["height_in"]) * 1e3 for run in test.runs for s in reversal_spikes(run))


def worst_margins(design, machine) -> str:
    loops = [loop for axis in margins(design, machine) for loop in (axis.velocity, axis.position)]
    gm = min(loop.gain_margin_db for loop in loops)
    pm = min(loop.phase_margin_deg for loop in loops)
    return f"{gm:.1f} dB / {pm:.1f} deg"


def keys_shown(design) -> str:
    return ", ".join(f"{k} {v:.3g}" for k, v in acting_keys(design).items()) or "-"


def scored_on(sim, design, plain, machine, label) -> None:
    """Print a design's index, largest |e_p| (and its cut from ``plain``) and margins."""
    ev = sim.run(design)
    cut = 100 * (1 - ev.max_abs_error / plain.max_abs_error)
    print(
        f"  {label}: I {ev.index:.4g}, max abs e_p {ev.max_abs_error * 1e3:.3f} mil "
        f"({cut:.0f} % cut), margins {worst_margins(design, machine)}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--evals", type=int, default=400, help="Budget of each tuning.")
    parser.add_argument("--skip-anticipation", action="store_true")
    args = parser.parse_args()
    warnings.simplefilter("ignore", Notice)
    B = hs.load_design("B")
    sim = hs.Simulation()
    began = time.perf_counter()
    table = compare(B, evals=args.evals, anticipation=not args.skip_anticipation, name="B")
    print(table.markdown())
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
        scored_on(mism, design, plain, machine, keys_shown(design))
    print("  five values retuned on this machine for the largest |e_p|, within B's margins:")
    for label, options in (("independent axes", ()), ("cross-coupled", ("ccc",))):
        kept = same_margins(B, machine)
        design = tuned(B, options, MISMATCHED, "paper", kept, args.evals, hold=False)
        if design is None:
            print(f"    {label}: no design within the margins")
            continue
        scored_on(mism, design, plain, machine, f"  {label} ({keys_shown(design)})")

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
