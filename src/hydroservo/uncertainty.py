"""Uncertain machines: a distribution per machine parameter, sampled reproducibly.

An uncertainty file (TOML) has one table per machine key::

    [JL]
    distribution = "normal"      # normal, uniform or lognormal
    std_percent = 10             # or std (absolute); mean defaults to the machine's value
    lower = 0.01                 # optional bounds: draws outside are drawn again

    [thetaD]
    distribution = "uniform"
    lower = 0.09
    upper = 0.14

A lognormal takes ``median`` (default: the machine's value) and ``sigma`` (of the log) or
``std_percent`` (sigma = ln(1 + std_percent/100)). The same draw applies to both axes
unless ``independent_axes = true`` is given at the top. All samples are drawn from one seed
before anything runs, so the results do not depend on how the runs are spread out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from . import files
from .errors import InputError
from .machine import MACHINE_KEYS, Machine

__all__ = ["Distribution", "Uncertainty", "load_uncertainty", "sample_machines"]

Finite = Annotated[float, Field(allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
MAX_REDRAWS = 1000


class Distribution(BaseModel):
    """The distribution of one machine parameter."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    distribution: Literal["normal", "uniform", "lognormal"]
    mean: Finite | None = None
    std: NonNegative | None = None
    std_percent: NonNegative | None = None
    median: Annotated[float, Field(gt=0, allow_inf_nan=False)] | None = None
    sigma: NonNegative | None = None
    percent: NonNegative | None = None
    lower: Finite | None = None
    upper: Finite | None = None

    @model_validator(mode="after")
    def _consistent(self):
        if self.lower is not None and self.upper is not None and self.lower > self.upper:
            raise ValueError(f"lower bound {self.lower} is above upper bound {self.upper}")
        if self.distribution == "uniform" and self.percent is None and (
                self.lower is None or self.upper is None):
            raise ValueError("a uniform distribution needs lower and upper (or percent)")
        if self.distribution in ("normal", "lognormal") and self.std is None and \
                self.std_percent is None and self.sigma is None:
            raise ValueError(f"a {self.distribution} distribution needs std or std_percent"
                             + (" or sigma" if self.distribution == "lognormal" else ""))
        return self

    def draw(self, nominal: float, rng: np.random.Generator, n: int) -> np.ndarray:
        """n draws (with redraws outside the bounds)."""
        out = np.empty(n)
        todo = np.arange(n)
        for _ in range(MAX_REDRAWS):
            values = self._raw(nominal, rng, todo.size)
            ok = np.ones(todo.size, dtype=bool)
            if self.lower is not None:
                ok &= values >= self.lower
            if self.upper is not None:
                ok &= values <= self.upper
            out[todo[ok]] = values[ok]
            todo = todo[~ok]
            if todo.size == 0:
                return out
        raise InputError("uncertainty: the bounds leave (almost) nothing of the distribution")

    def _raw(self, nominal: float, rng: np.random.Generator, n: int) -> np.ndarray:
        if self.distribution == "normal":
            mean = nominal if self.mean is None else self.mean
            std = self.std if self.std is not None else abs(mean) * self.std_percent / 100
            return rng.normal(mean, std, n)
        if self.distribution == "uniform":
            if self.percent is not None and (self.lower is None or self.upper is None):
                return rng.uniform(nominal * (1 - self.percent / 100),
                                   nominal * (1 + self.percent / 100), n)
            return rng.uniform(self.lower, self.upper, n)
        median = nominal if self.median is None else self.median
        sigma = self.sigma if self.sigma is not None else math.log1p(self.std_percent / 100)
        return median * np.exp(rng.normal(0.0, sigma, n))


@dataclass(frozen=True)
class Uncertainty:
    """Distributions of machine parameters."""

    parameters: dict[str, Distribution]
    independent_axes: bool = False
    name: str = "uncertainty"

    def sample(self, machine: Machine, n: int, seed: int) -> list[dict[str, dict[str, float]]]:
        """n sampled parameter sets: ``[{"x": {key: value}, "y": {...}}, ...]``."""
        rng = np.random.default_rng(seed)
        columns: dict[str, dict[str, np.ndarray]] = {"x": {}, "y": {}}
        for key, dist in self.parameters.items():
            for axis in ("x", "y"):
                if axis == "y" and not self.independent_axes:
                    columns["y"][key] = columns["x"][key]
                    continue
                columns[axis][key] = dist.draw(getattr(getattr(machine, axis), key), rng, n)
        return [{axis: {k: float(v[i]) for k, v in columns[axis].items()} for axis in ("x", "y")}
                for i in range(n)]


def load_uncertainty(path: str | Path) -> Uncertainty:
    """Read an uncertainty file; errors name the file and the parameter."""
    path = files.resolve(path, "uncertainties") if not Path(path).is_file() else Path(path)
    data = files.read_toml(path)
    independent = data.pop("independent_axes", False)
    data.pop("name", None)
    data.pop("description", None)
    if not isinstance(independent, bool):
        raise InputError(f"{path}: key 'independent_axes': must be true or false")
    parameters = {}
    for key, table in data.items():
        if key not in MACHINE_KEYS:
            raise InputError(f"{path}: unknown parameter '{key}' (machine keys: {', '.join(MACHINE_KEYS)})")
        if not isinstance(table, dict):
            raise InputError(f"{path}: '{key}' must be a table with a distribution")
        parameters[key] = files.validate(Distribution, table, f"{path} [{key}]")
    if not parameters:
        raise InputError(f"{path}: no uncertain parameters")
    return Uncertainty(parameters, independent, path.stem)


def sample_machines(machine: Machine, values: list[dict]) -> list[Machine]:
    """Machines with the sampled values in place (validated: a draw must stay physical)."""
    out = []
    for v in values:
        out.append(Machine(name=machine.name, description=machine.description,
                           x=machine.x.model_copy(update=v["x"]),
                           y=machine.y.model_copy(update=v["y"])))
    return out
