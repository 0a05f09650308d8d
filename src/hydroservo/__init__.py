"""hydroservo: simulate, score and optimize a two-axis hydraulic contouring servo.

The system of "An Application of Parameter Optimization to Hydraulic Servo Design": two
hydraulic servos with flow and pressure limits, compressibility, leakage, backlash, shaft
spring and Coulomb friction follow a test contour; the path error is scored by the
paper's performance index.

>>> import hydroservo as hs
>>> ev = hs.evaluate({"K1": 5.882, "T1": 0.2499, "T2": 0.02863, "K3": 457.3, "Lm": 0.002301})
>>> ev.index, ev.terms, ev.t_f, ev.peaks()            # doctest: +SKIP
"""

from .command import CommandTable, load_command
from .contour import Contour, PeakWindow, Segment, load_contour
from .design import DESIGN_KEYS, Design, load_design
from . import files
from .errors import InputError
from .evaluate import DEFAULT_DT, Evaluation, Simulation, evaluate
from .index import IndexWeights, load_index
from .machine import AxisMachine, Machine, load_machine
from .optimize import OptimizationResult, optimize
from .stability import StabilityRequirement, margins

__all__ = ["evaluate", "Simulation", "Evaluation", "Design", "load_design", "DESIGN_KEYS",
           "Machine", "AxisMachine", "load_machine", "Contour", "Segment", "PeakWindow",
           "load_contour", "IndexWeights", "load_index", "InputError", "DEFAULT_DT", "optimize",
           "OptimizationResult", "StabilityRequirement", "margins", "CommandTable", "load_command",
           "files"]
__version__ = "0.1.0"
