"""hydroservo: simulate, score and optimize a two-axis hydraulic contouring servo.

The system of "An Application of Parameter Optimization to Hydraulic Servo Design": two
hydraulic servos with flow and pressure limits, compressibility, leakage, backlash, shaft
spring and Coulomb friction follow a test contour; the path error is scored by the
paper's performance index (docs/model.md).

>>> import hydroservo as hs
>>> ev = hs.evaluate({"K1": 5.882, "T1": 0.2499, "T2": 0.02863, "K3": 457.3, "Lm": 0.002301})
>>> ev.index, ev.terms, ev.t_f, ev.peaks()            # doctest: +SKIP

Every public name is imported on first use (PEP 562), so ``import hydroservo`` and the
``hydroservo`` command's error paths do not pay for numba, python-control, scipy or
matplotlib until something needs them.
"""

from __future__ import annotations

import importlib
from importlib import metadata

# Public name -> module (relative to this package) that defines it.
_EXPORTS: dict[str, str] = {
    # simulation and scoring
    "evaluate": ".simulation.evaluate",
    "Simulation": ".simulation.run",
    "Evaluation": ".simulation.evaluation",
    "DEFAULT_DT": ".simulation.timestep",
    # inputs
    "Design": ".model.design",
    "load_design": ".model.design",
    "DESIGN_KEYS": ".model.design",
    "Machine": ".model.machine",
    "AxisMachine": ".model.machine",
    "load_machine": ".model.machine",
    "Contour": ".motion.contour",
    "Segment": ".motion.segments",
    "PeakWindow": ".motion.contour",
    "load_contour": ".motion.loaders",
    "IndexWeights": ".scoring.index",
    "load_index": ".scoring.index",
    "CommandTable": ".motion.command",
    "load_command": ".motion.command",
    "Uncertainty": ".studies.uncertainty",
    "load_uncertainty": ".studies.uncertainty",
    "write_uncertainty": ".studies.uncertainty",
    # analyses and tuning
    "margins": ".simulation.margins",
    "MarginsResult": ".model.stability.result",
    "StabilityRequirement": ".model.stability.margins",
    "OperatingPoint": ".model.stability.operating",
    "optimize": ".studies.optimize",
    "OptimizationResult": ".studies.optimize",
    "ParameterSpace": ".studies.optimize",
    "anticipate": ".studies.anticipate",
    "AnticipationResult": ".studies.anticipate",
    "montecarlo": ".studies.montecarlo",
    "MonteCarloResult": ".studies.montecarlo",
    "sensitivity": ".studies.sensitivity",
    "SensitivityResult": ".studies.sensitivity",
    "calibrate": ".studies.calibrate",
    "CalibrationResult": ".studies.calibrate",
    "reproduce": ".studies.reproduce",
    "StudyResult": ".studies.reproduce",
    # motion planning
    "plan": ".motion.planner",
    "MotionLimits": ".motion.planner",
    "PlannedCommand": ".motion.planner",
    # progress and errors
    "Progress": ".progress",
    "ProgressCallback": ".progress",
    "InputError": ".errors",
    "SearchFailed": ".errors",
    "WorkersLost": ".errors",
    "Notice": ".errors",
}

# Submodules that are part of the public API as modules.
_SUBMODULES = ()

__all__ = [*_EXPORTS, *_SUBMODULES]

try:
    __version__ = metadata.version(__name__)
except metadata.PackageNotFoundError:  # run from a source tree that is not installed
    __version__ = "0+unknown"


def __getattr__(name: str):
    """Import a public name (or a layer's package, ``hs.motion``) on first use."""
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name], __name__), name)
    else:
        try:
            value = importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":
                raise
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
