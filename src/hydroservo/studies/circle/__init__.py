"""The circular test (ISO 230-4): simulate a design's ballbar plot, analyse a measured one.

``simulate_circular_test(design, machine, radius_in, feed_in_per_min)`` runs the circle
in each direction (:mod:`.command`), ``measured_circular_test(paths, ...)`` reads the runs
of a measured test (:mod:`.data`); both give a :class:`CircularTestResult` with the
figures (:mod:`.figures`: F, G, G_b, H, mean radius change), the step and the spike at
each axis reversal (:mod:`.reversals`), the diagnostics (:mod:`.diagnostics`: backlash,
squareness, scale mismatch, cyclic error, servo mismatch) and what the data resolve
(:mod:`.resolution`). :func:`.faults.fault_analysis` adds lateral play and straightness,
the 95 % intervals, the ranked contributions and their cross-talk (an acceptance report's
diagnosis). docs/model.md section 10 has the equations.
"""

from hydroservo.motion.circle_command import circle_contour, parse_circle_spec
from hydroservo.studies.circle.result import (
    CircularTestResult,
    measured_circular_test,
    simulate_circular_test,
)
from hydroservo.studies.circle.runs import CircleRun

__all__ = [
    "CircleRun",
    "CircularTestResult",
    "circle_contour",
    "measured_circular_test",
    "parse_circle_spec",
    "simulate_circular_test",
]
