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
unless ``independent_axes = true`` is given at the top; a table of one axis's own
(``[TF.x]``, ``[TF.y]``: what ``identify --per-axis`` fits) draws that axis's value alone
(the other axis keeps its value unless it has its own table). All samples are drawn from
one seed before anything runs, so the results do not depend on how the runs are spread
out.

An optional ``[correlation]`` table correlates the parameters (by pairs, or a matrix with
its names: :mod:`hydroservo.studies.correlation`); the draws are then made through a
Gaussian copula: correlated standard normal scores (Cholesky), each mapped through its
parameter's marginal, bounds and valid range included (:meth:`Distribution.from_scores`).
A file without one draws as before, each parameter on its own (:meth:`Distribution.draw`).
``identify --out`` writes such a file (``uncertainty.toml``) for the fitted parameters;
:func:`write_uncertainty` writes any.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, model_validator
from scipy.special import ndtr, ndtri

from hydroservo.errors import InputError
from hydroservo.io import files
from hydroservo.model.machine import MACHINE_KEYS, AxisMachine, Machine
from hydroservo.studies.correlation import Correlation, normal_scores, read_correlation
from hydroservo.studies.machine_values import (
    ALL_KEYS,
    PLANT_KEYS,
    axis_value,
    check_keys,
    valid_range,
)

__all__ = [
    "Distribution",
    "Uncertainty",
    "load_uncertainty",
    "sample_machines",
    "write_uncertainty",
]

# Strict numbers: a boolean or a string is refused (see ``files.Positive``).
Finite = files.Real
NonNegative = files.NonNegative
MAX_REDRAWS = 1000
# a copula draw's marginal is cut to its bounds and valid range only when more than this
# fraction of it lies outside (else a draw beyond, as rare, is put on the bound)
NEGLIGIBLE_TAIL = 1e-12
AXES = ("x", "y")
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
            return rng.uniform(*self._uniform_ends(nominal), n)
        centre, scale = self._log_centre_scale(nominal)
        return centre * np.exp(rng.normal(0.0, scale, n))

    def _log_centre_scale(self, nominal: float) -> tuple[float, float]:
        """A lognormal's median and sigma (of the log)."""
        median = nominal if self.median is None else self.median
        sigma = self.sigma if self.sigma is not None else math.log1p(self.std_percent / 100)
        return median, sigma

    def from_scores(
        self,
        z: np.ndarray,
        nominal: float,
        valid: tuple[float, bool] = (-math.inf, True),
        where: str = "uncertainty",
    ) -> np.ndarray:
        """Values from standard normal scores (a Gaussian copula's marginal).

        Each score is mapped through this distribution cut to its bounds and the valid
        range (the inverse of the cut distribution at ``Phi(z)``), so the values have
        exactly the marginal :meth:`draw` gives, whatever correlation the scores carry.
        A normal (or lognormal) the bounds do not cut is ``mean + std z`` (``median
        exp(sigma z)``): with correlated scores, the multivariate (log)normal.

        Parameters
        ----------
        z : ndarray
            Standard normal scores.
        nominal : float
            The machine's value (the default mean, median or centre).
        valid : (float, bool)
            The lowest valid value and whether it is allowed itself (as for :meth:`draw`).
        where : str
            The file and parameter, named in the error.

        Raises
        ------
        InputError
            If the bounds and the valid range leave (almost) none of the distribution:
            less than ``1 / MAX_REDRAWS`` of it, what :meth:`draw` would not find either.
        """
        low, inclusive = valid
        lo = low if self.lower is None else max(low, self.lower)
        hi = math.inf if self.upper is None else self.upper
        if self.distribution == "uniform":
            a, b = sorted(self._uniform_ends(nominal))  # a negative nominal's percent
            a, b = max(a, lo), min(b, hi)
            if b < a or (b == a and a == low and not inclusive):
                raise self._no_valid_value(where, low, inclusive, nominal)
            values = a + (b - a) * ndtr(z)
        else:
            if self.distribution == "normal":
                centre = nominal if self.mean is None else self.mean
                scale = self.std if self.std is not None else abs(centre) * self.std_percent / 100
                values = _cut_normal(z, centre, scale, lo, hi)
            else:  # a normal of the logarithm
                median, sigma = self._log_centre_scale(nominal)
                with np.errstate(divide="ignore"):
                    ends = np.log(np.array([max(lo, 0.0), hi]))
                values = _cut_normal(z, math.log(median), sigma, *ends)
                values = None if values is None else np.exp(values)
            if values is None:
                raise self._no_valid_value(where, low, inclusive, nominal)
        values = np.clip(values, lo, hi)
        if not inclusive:
            values = np.where(values <= low, np.nextafter(low, math.inf), values)
        return values

    def _uniform_ends(self, nominal: float) -> tuple[float, float]:
        if self.percent is not None and (self.lower is None or self.upper is None):
            return nominal * (1 - self.percent / 100), nominal * (1 + self.percent / 100)
        return self.lower, self.upper

    @staticmethod
    def _no_valid_value(where: str, low: float, inclusive: bool, nominal: float) -> InputError:
        return InputError(
            f"{where}: the distribution gives (almost) no valid value: less than "
            f"1/{MAX_REDRAWS} of it lies within the bounds and the valid range (must be "
            f"{'>=' if inclusive else '>'} {low:g}) for a nominal {nominal:g}"
        )


def _cut_normal(z: np.ndarray, centre: float, scale: float, lo: float, hi: float):
    """A normal's values at standard normal scores ``z``, the normal cut to [lo, hi]
    (the cut distribution's inverse at ``Phi(z)``; ``centre + scale z`` when the cut
    leaves out no more than ``NEGLIGIBLE_TAIL`` either side); None if less than
    ``1 / MAX_REDRAWS`` of it is left."""
    if scale == 0:
        return np.full(z.shape, centre) if lo <= centre <= hi else None
    p_low = float(ndtr((lo - centre) / scale))
    p_high = float(ndtr((hi - centre) / scale))
    if p_high - p_low < 1.0 / MAX_REDRAWS:
        return None
    if p_low <= NEGLIGIBLE_TAIL and 1.0 - p_high <= NEGLIGIBLE_TAIL:
        return centre + scale * z
    return centre + scale * ndtri(p_low + (p_high - p_low) * ndtr(z))


@dataclass(frozen=True)
class Uncertainty:
    """Distributions of machine parameters: how the machines a design will run on
    differ from the nominal one (an uncertainty file, :func:`load_uncertainty`).

    ``source`` (the file, named in errors) is a plain attribute, not a field: it is not
    part of the uncertainty's content.

    Parameters
    ----------
    parameters : dict
        ``{name: Distribution}``: normal, uniform or lognormal, in the key's own units or
        relative to the nominal value, with optional bounds. A name is a machine key
        (``TF``: both axes) or one axis's (``TF.x``).
    independent_axes : bool
        Draw x and y separately (default: one draw for both axes).
    name : str
        A short name (the file's stem).
    correlation : Correlation, optional
        The parameters' correlation (:mod:`hydroservo.studies.correlation`); None: each
        drawn on its own.
    """

    parameters: dict[str, Distribution]
    independent_axes: bool = False
    name: str = "uncertainty"
    correlation: Correlation | None = None
    source: ClassVar[str] = "uncertainty"

    def __post_init__(self):
        _check_axes(self.parameters, self.independent_axes, self.source)
        if self.correlation is not None:  # one built in code is checked as a file's
            read_correlation(self.correlation.to_dict(), list(self.parameters), self.source)

    def variables(self) -> list[tuple[str, str, tuple[str, ...]]]:
        """What is drawn, in drawing order.

        Returns
        -------
        list of (str, str, tuple of str)
            ``(name, key, axes)`` per drawn value: ``("TF", "TF", ("x", "y"))`` for one
            draw both axes take, ``("TF.x", "TF", ("x",))`` for one axis's own; a key of
            both axes twice, once per axis, with ``independent_axes``.
        """
        out = []
        for name in self.parameters:
            key, axis = split_name(name)
            if axis:
                out.append((name, key, (axis,)))
            elif self.independent_axes:
                out += [(name, key, ("x",)), (name, key, ("y",))]
            else:
                out.append((name, key, AXES))
        return out

    def model_dump(self) -> dict:
        """The content a run folder fingerprints (``io.runfolder.plain``).

        Returns
        -------
        dict
            ``parameters``, ``independent_axes``, ``name`` and, only when there is one,
            ``correlation``: a file without correlations has the fingerprint it had before
            they existed.
        """
        out = {
            "parameters": self.parameters,
            "independent_axes": self.independent_axes,
            "name": self.name,
        }
        if self.correlation is not None:
            out["correlation"] = self.correlation.to_dict()
        return out

    def sample(self, machine: Machine, n: int, seed: int) -> list[dict[str, dict[str, float]]]:
        """Draw machines.

        Every draw is valid for a machine file (e.g. JL > 0, TF >= 0): without a
        correlation, draws outside the valid range are drawn again, like draws outside the
        bounds; with one, each parameter's marginal is cut to them (the same marginal,
        :meth:`Distribution.from_scores`) and the correlated normal scores of
        :func:`~hydroservo.studies.correlation.normal_scores` are mapped through it.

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
            n parameter sets, ``[{"x": {key: value}, "y": {...}}, ...]`` (a key of one
            axis's own only in that axis's set).

        Raises
        ------
        InputError
            A key the machine's plant does not have (one line naming the file).
        """
        from hydroservo.io import options

        variables = self.variables()
        check_keys(machine, dict.fromkeys(key for _n, key, _a in variables), self.source)

        options.count(n, "samples", 1, options.MAX_SAMPLES * 32)  # spread picks of 32
        options.seed(seed, "seed")
        rng = np.random.default_rng(seed)
        scores = None
        if self.correlation is not None:
            scores = normal_scores(self._variables_correlation(variables), rng, n)
        columns: dict[str, dict[str, np.ndarray]] = {"x": {}, "y": {}}
        for i, (name, key, axes) in enumerate(variables):
            dist = self.parameters[name]
            nominal = axis_value(getattr(machine, axes[0]), key)
            valid, where = valid_range(key, machine), f"{self.source} [{name}]"
            if scores is None:
                column = dist.draw(nominal, rng, n, valid, where)
            else:
                column = dist.from_scores(scores[:, i], nominal, valid, where)
            for axis in axes:
                columns[axis][key] = column
        return [
            {axis: {k: float(v[i]) for k, v in columns[axis].items()} for axis in AXES}
            for i in range(n)
        ]

    def _variables_correlation(self, variables) -> np.ndarray:
        """The drawn values' correlation: the file's, within one axis with
        ``independent_axes`` (x's draws uncorrelated with y's)."""
        matrix = self.correlation.of([name for name, _k, _a in variables])
        if self.independent_axes:
            axes = [a for _n, _k, a in variables]
            apart = np.array([[a != b for b in axes] for a in axes])
            matrix[apart] = 0.0
        return matrix

    def to_toml(self, comment: str = "", description: str = "") -> str:
        """The uncertainty file's text (what :func:`load_uncertainty` reads back the same).

        Parameters
        ----------
        comment : str
            Lines written as TOML comments at the top.
        description : str
            The file's ``description``.

        Returns
        -------
        str
            TOML: the top-level keys, a table per parameter (``[TF.x]`` for one axis's),
            then ``[correlation]`` in its matrix form, a row a line.
        """
        import tomli_w

        data: dict = {}
        if description:
            data["description"] = description
        if self.independent_axes:
            data["independent_axes"] = True
        for name, dist in self.parameters.items():
            key, axis = split_name(name)
            table = dist.model_dump(exclude_none=True)
            if axis:
                data.setdefault(key, {})[axis] = table
            else:
                data[key] = table
        head = "".join(f"# {line}".rstrip() + "\n" for line in comment.splitlines())
        text = head + tomli_w.dumps(data)
        if self.correlation is not None:  # a row a line, not a number a line
            text += "\n" + self.correlation.to_toml()
        return text


def _check_axes(parameters, independent: bool, where: str) -> None:
    """Refuse one axis's own tables with ``independent_axes`` (one line naming ``where``)."""
    if independent and any(axis for _k, axis in map(split_name, parameters)):
        raise InputError(
            f"{where}: key 'independent_axes': give one axis's tables ([TF.x]) or "
            f"independent_axes = true, not both"
        )


def split_name(name: str) -> tuple[str, str]:
    """``"TF.x"`` -> ``("TF", "x")``; ``"TF"`` -> ``("TF", "")`` (both axes)."""
    key, dot, axis = name.rpartition(".")
    return (key, axis) if dot and axis in AXES else (name, "")


def write_uncertainty(
    uncertainty: Uncertainty, path: str | Path, comment: str = "", description: str = ""
) -> Path:
    """Write an uncertainty file (:meth:`Uncertainty.to_toml`), read back the same by
    :func:`load_uncertainty`.

    Parameters
    ----------
    uncertainty : Uncertainty
        The distributions (and correlation) to write.
    path : str or Path
        The file.
    comment : str
        Lines written as TOML comments at the top.
    description : str
        The file's ``description``.

    Returns
    -------
    Path
        The file written.
    """
    return files.write_text(path, uncertainty.to_toml(comment, description))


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
        The distributions and their correlation, checked.

    Raises
    ------
    InputError
        For a bad file, distribution or correlation, naming the file and the parameter
        or key.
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
    correlation = data.pop("correlation", None)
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
        for name, entry in _axis_tables(key, table, path):
            parameters[name] = _distribution(key, name, entry, path)
    if not parameters:
        raise InputError(f"{path}: no uncertain parameters")
    if correlation is not None:
        correlation = read_correlation(correlation, list(parameters), str(path))
    _check_axes(parameters, independent, str(path))
    result = Uncertainty(parameters, independent, path.stem, correlation)
    object.__setattr__(result, "source", str(path))
    return result


def _axis_tables(key: str, table: dict, path: Path) -> list[tuple[str, dict]]:
    """``[TF]`` -> ``[("TF", table)]``; ``[TF.x]`` and ``[TF.y]`` -> one per axis."""
    inner = [k for k, v in table.items() if isinstance(v, dict)]
    if not inner:
        return [(key, table)]
    if len(inner) < len(table):
        raise InputError(
            f"{path}: '{key}': give [{key}] (both axes) or [{key}.x] / [{key}.y] (one "
            f"axis each), not both"
        )
    for axis in inner:
        if axis not in AXES:
            raise InputError(f"{path} [{key}.{axis}]: unknown axis '{axis}' (x or y)")
    return [(f"{key}.{axis}", table[axis]) for axis in inner]


def _distribution(key: str, name: str, table: dict, path: Path) -> Distribution:
    """One parameter's distribution, checked (its upper bound leaves a valid value)."""
    dist = files.validate(Distribution, table, f"{path} [{name}]")
    low, inclusive = valid_range(key)
    if dist.upper is not None and (dist.upper < low or (dist.upper == low and not inclusive)):
        raise InputError(
            f"{path} [{name}]: key 'upper': {dist.upper} leaves no valid "
            f"value ({key} must be {'>=' if inclusive else '>'} {low:g})"
        )
    return dist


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
