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
``std_percent`` (sigma = ln(1 + std_percent/100)). The keys are the machine's values: the
paper's servo's (``JL``, ``TF``, ...) or an SI drive plant's (``mass``, ``k_axial``,
``friction_coulomb``, ``J_motor``, ... in SI units, see
:mod:`hydroservo.studies.machine_values`); a key the machine's plant does not have is
refused when the file is applied to it. The same draw applies to both axes
unless ``independent_axes = true`` is given at the top. All samples are drawn from one seed
before anything runs, so the results do not depend on how the runs are spread out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, model_validator

from hydroservo.errors import InputError
from hydroservo.io import files
from hydroservo.model.machine import MACHINE_KEYS, AxisMachine, Machine
from hydroservo.studies.machine_values import (
    ALL_KEYS,
    PLANT_KEYS,
    axis_value,
    check_keys,
    valid_range,
)

__all__ = ["Distribution", "Uncertainty", "load_uncertainty", "sample_machines"]

# Strict numbers: a boolean or a string is refused (see ``files.Positive``).
Finite = files.Real
NonNegative = files.NonNegative
MAX_REDRAWS = 1000
# The keys each distribution reads (any other key is refused, not silently ignored).
DISTRIBUTION_KEYS = {
    "normal": {"mean", "std", "std_percent", "lower", "upper"},
    "uniform": {"lower", "upper", "percent"},
    "lognormal": {"median", "sigma", "std_percent", "lower", "upper"},
}


class Distribution(BaseModel):
    """The distribution of one machine parameter."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    distribution: Literal["normal", "uniform", "lognormal"]
    mean: Finite | None = None
    std: NonNegative | None = None
    std_percent: NonNegative | None = None
    median: files.Positive | None = None
    sigma: NonNegative | None = None
    percent: NonNegative | None = None
    lower: Finite | None = None
    upper: Finite | None = None

    @model_validator(mode="after")
    def _consistent(self):
        given = {
            k
            for k in type(self).model_fields
            if k != "distribution" and getattr(self, k) is not None
        }
        unused = sorted(given - DISTRIBUTION_KEYS[self.distribution])
        if unused:
            raise ValueError(
                f"key '{unused[0]}' does not apply to a {self.distribution} "
                f"distribution (its keys: "
                f"{', '.join(sorted(DISTRIBUTION_KEYS[self.distribution]))})"
            )
        if self.lower is not None and self.upper is not None and self.lower > self.upper:
            raise ValueError(f"lower bound {self.lower} is above upper bound {self.upper}")
        if (
            self.distribution == "uniform"
            and self.percent is None
            and (self.lower is None or self.upper is None)
        ):
            raise ValueError("a uniform distribution needs lower and upper (or percent)")
        spreads = [k for k in ("std", "std_percent", "sigma") if k in given]
        if self.distribution in ("normal", "lognormal") and not spreads:
            raise ValueError(
                f"a {self.distribution} distribution needs std or std_percent"
                + (" or sigma" if self.distribution == "lognormal" else "")
            )
        if len(spreads) > 1:
            raise ValueError(f"give one of {' and '.join(spreads)}, not both")
        return self

    def draw(
        self,
        nominal: float,
        rng: np.random.Generator,
        n: int,
        valid: tuple[float, bool] = (-math.inf, True),
        where: str = "uncertainty",
    ) -> np.ndarray:
        """n finite draws within the bounds and the valid range, each drawn again until so.

        Parameters
        ----------
        nominal : float
            The machine's value (the default mean, median or centre).
        rng : numpy.random.Generator
        n : int
        valid : (float, bool)
            The lowest valid value and whether it is allowed itself (the machine file's
            rule for the key, e.g. JL > 0, TF >= 0): a draw outside is drawn again, as one
            outside ``lower``/``upper``.
        where : str
            The file and parameter, named in the error.

        Raises
        ------
        InputError
            If the bounds and the valid range exclude (almost) every draw.
        """
        low, inclusive = valid
        if self.upper is not None and (self.upper < low or (self.upper == low and not inclusive)):
            raise InputError(
                f"{where}: upper bound {self.upper} leaves no valid value (must be "
                f"{'>=' if inclusive else '>'} {low:g})"
            )
        out = np.empty(n)
        todo = np.arange(n)
        for _ in range(MAX_REDRAWS):
            with np.errstate(over="ignore", invalid="ignore"):
                values = self._raw(nominal, rng, todo.size)
            ok = np.isfinite(values) & ((values >= low) if inclusive else (values > low))
            if self.lower is not None:
                ok &= values >= self.lower
            if self.upper is not None:
                ok &= values <= self.upper
            out[todo[ok]] = values[ok]
            todo = todo[~ok]
            if todo.size == 0:
                return out
        raise InputError(
            f"{where}: the distribution gives (almost) no valid value: after "
            f"{MAX_REDRAWS} redraws {todo.size} of {n} draws are still outside "
            f"the bounds or the valid range (must be {'>=' if inclusive else '>'} "
            f"{low:g}) for a nominal {nominal:g}"
        )

    def _raw(self, nominal: float, rng: np.random.Generator, n: int) -> np.ndarray:
        if self.distribution == "normal":
            mean = nominal if self.mean is None else self.mean
            std = self.std if self.std is not None else abs(mean) * self.std_percent / 100
            return rng.normal(mean, std, n)
        if self.distribution == "uniform":
            if self.percent is not None and (self.lower is None or self.upper is None):
                return rng.uniform(
                    nominal * (1 - self.percent / 100), nominal * (1 + self.percent / 100), n
                )
            return rng.uniform(self.lower, self.upper, n)
        median = nominal if self.median is None else self.median
        sigma = self.sigma if self.sigma is not None else math.log1p(self.std_percent / 100)
        return median * np.exp(rng.normal(0.0, sigma, n))


@dataclass(frozen=True)
class Uncertainty:
    """Distributions of machine parameters: how the machines a design will run on
    differ from the nominal one (an uncertainty file, :func:`load_uncertainty`).

    ``source`` (the file, named in errors) is a plain attribute, not a field: it is not
    part of the uncertainty's content.

    Parameters
    ----------
    parameters : dict
        ``{machine key: Distribution}``: normal, uniform or lognormal, in the key's own
        units or relative to the nominal value, with optional bounds.
    independent_axes : bool
        Draw x and y separately (default: one draw for both axes).
    name : str
        A short name (the file's stem).
    """

    parameters: dict[str, Distribution]
    independent_axes: bool = False
    name: str = "uncertainty"
    source: ClassVar[str] = "uncertainty"

    def sample(self, machine: Machine, n: int, seed: int) -> list[dict[str, dict[str, float]]]:
        """Draw machines.

        Every draw is valid for a machine file (e.g. JL > 0, TF >= 0): draws outside the
        valid range are drawn again, like draws outside the bounds.

        Parameters
        ----------
        machine : Machine
            The nominal machine (relative distributions are about its values).
        n : int
            How many machines.
        seed : int
            The random generator's seed: the same seed draws the same machines.

        Returns
        -------
        list of dict
            n parameter sets, ``[{"x": {key: value}, "y": {...}}, ...]``.

        Raises
        ------
        InputError
            A key the machine's plant does not have (one line naming the file).
        """
        from hydroservo.io import options

        check_keys(machine, self.parameters, self.source)

        options.count(n, "samples", 1, options.MAX_SAMPLES * 32)  # spread picks of 32
        options.seed(seed, "seed")
        rng = np.random.default_rng(seed)
        columns: dict[str, dict[str, np.ndarray]] = {"x": {}, "y": {}}
        for key, dist in self.parameters.items():
            for axis in ("x", "y"):
                if axis == "y" and not self.independent_axes:
                    columns["y"][key] = columns["x"][key]
                    continue
                columns[axis][key] = dist.draw(
                    axis_value(getattr(machine, axis), key),
                    rng,
                    n,
                    valid_range(key, machine),
                    f"{self.source} [{key}]",
                )
        return [
            {axis: {k: float(v[i]) for k, v in columns[axis].items()} for axis in ("x", "y")}
            for i in range(n)
        ]


def load_uncertainty(path: str | Path) -> Uncertainty:
    """Read an uncertainty file.

    Parameters
    ----------
    path : str or Path
        A TOML file (see ``examples/uncertainty-10pct.toml``), or a shipped name
        (``"10pct"``, ``"perturbations"``).

    Returns
    -------
    Uncertainty
        The distributions, checked.

    Raises
    ------
    InputError
        For a bad file or distribution, naming the file and the parameter.
    """
    path = files.resolve(path, "uncertainties") if not Path(path).is_file() else Path(path)
    data = files.read_toml(path)
    independent = data.pop("independent_axes", False)
    for key in ("name", "description"):
        value = data.pop(key, "")
        if not isinstance(value, str):
            raise InputError(f"{path}: key '{key}': must be a string, got {value!r}")
    if not isinstance(independent, bool):
        raise InputError(f"{path}: key 'independent_axes': must be true or false")
    parameters = {}
    for key, table in data.items():
        if key not in ALL_KEYS:
            plants = "; ".join(f"{name}: {', '.join(keys)}" for name, keys in PLANT_KEYS.items())
            raise InputError(
                f"{path}: unknown parameter '{key}' (machine keys: {', '.join(MACHINE_KEYS)}; "
                f"SI plants' keys, {plants})"
            )
        if not isinstance(table, dict):
            raise InputError(f"{path}: '{key}' must be a table with a distribution")
        dist = files.validate(Distribution, table, f"{path} [{key}]")
        low, inclusive = valid_range(key)
        if dist.upper is not None and (dist.upper < low or (dist.upper == low and not inclusive)):
            raise InputError(
                f"{path} [{key}]: key 'upper': {dist.upper} leaves no valid "
                f"value ({key} must be {'>=' if inclusive else '>'} {low:g})"
            )
        parameters[key] = dist
    if not parameters:
        raise InputError(f"{path}: no uncertain parameters")
    result = Uncertainty(parameters, independent, path.stem)
    object.__setattr__(result, "source", str(path))
    return result


def sample_machines(machine: Machine, values: list[dict]) -> list[Machine]:
    """Machines with the sampled values in place, each validated as a machine file is.

    Raises
    ------
    InputError
        If a sampled value is not valid for a machine (naming the sample and the key).
    """
    if machine.drive:
        return [_sampled_drive(machine, i, v) for i, v in enumerate(values)]
    out = []
    for i, v in enumerate(values):
        axes = {
            axis: files.validate(
                AxisMachine,
                {**getattr(machine, axis).model_dump(), **v[axis]},
                f"sampled machine {i + 1} [{axis} axis]",
            )
            for axis in ("x", "y")
        }
        out.append(machine.model_copy(update=axes))  # all else kept (geometric errors)
    return out


def _sampled_drive(machine: Machine, i: int, values: dict) -> Machine:
    """An SI drive machine with sample ``i``'s plant values in place (checked)."""
    axes = {}
    for axis in ("x", "y"):
        try:
            axes[axis] = getattr(machine, axis).replace(**values[axis])
        except InputError as exc:
            raise InputError(f"sampled machine {i + 1} [{axis} axis]: {exc}") from None
    return machine.model_copy(update=axes)
