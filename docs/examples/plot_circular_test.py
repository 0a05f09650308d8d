"""
The circular test of a worn machine
===================================

The circular test (ISO 230-4) runs a circle both ways and reads the radial deviation as
a magnified polar plot. Here design A runs it on ``examples/worn.toml``: the paper's
machine after wear, with more friction and slides 40 µrad out of square. The diagnosis
finds the squareness and the scale mismatch in the simulated ballbar trace.
"""

from pathlib import Path

from hydroservo.studies.circle import simulate_circular_test

# the clone's examples/worn.toml, from the clone's root or from docs/examples/ (where the
# docs build runs this script)
worn = next(p for p in (Path("examples"), Path("../../examples")) if p.is_dir()) / "worn.toml"

test = simulate_circular_test("A", worn, radius_in=1.0, feed_in_per_min=40.0)
print(test)

# %%
# The figures of ISO 230-4 (in inches; ``G_b`` is the circular deviation of both
# directions) and the diagnosis's estimates:

um = 25400.0  # µm per inch
print(f"G_b = {test.figures['G_b'] * um:.1f} µm")
print(f"squareness {test.figures['squareness']['urad']:.1f} µrad")
print(f"scale mismatch {test.figures['scale_mismatch']['ppm']:.1f} ppm")

# %%
# The plot ballbar software opens with: both directions magnified around the nominal
# circle, the least-squares circles, the reversal spikes labelled, and the deviation
# against angle.

drawn = test.plot()
