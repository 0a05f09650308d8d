"""Finding and reading the TOML data files: by name (shipped data) or by path."""

from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from .errors import InputError

__all__ = ["resolve", "read_toml", "validate", "shipped_names", "json_ready"]

KINDS = ("machines", "contours", "indices", "designs", "peaks", "uncertainties")


def shipped_names(kind: str) -> list[str]:
    """Names of the data files shipped for one kind ("machines", "designs", ...)."""
    folder = resources.files("hydroservo") / "data" / kind
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def resolve(name_or_path: str | Path, kind: str) -> Path:
    """Return the file for a shipped name (e.g. ``"paper"``) or an existing path.

    Raises
    ------
    InputError
        If it is neither a file nor a shipped name.
    """
    path = Path(name_or_path)
    if path.is_file():
        return path
    folder = resources.files("hydroservo") / "data" / kind
    shipped = folder / f"{name_or_path}.toml"
    if shipped.is_file():
        return Path(str(shipped))
    names = ", ".join(shipped_names(kind))
    raise InputError(f"{name_or_path}: no such file, and not a shipped {kind[:-1]} name ({names})")


def read_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file, turning any read or syntax error into an ``InputError``."""
    path = Path(path)
    try:
        with open(path, "rb") as handle:
            return tomllib.load(handle)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: malformed TOML: {exc}") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror}") from None


def _describe(error: dict[str, Any]) -> str:
    where = ".".join(str(part) for part in error["loc"]) or "(top level)"
    if error["type"] == "extra_forbidden":
        return f"unknown key '{where}'"
    if error["type"] == "missing":
        return f"missing key '{where}'"
    message = error["msg"]
    if "input" in error and not isinstance(error["input"], (dict, list)):
        message += f" (got {error['input']!r})"
    return f"key '{where}': {message}"


def validate(model: type[BaseModel], data: dict[str, Any], source: str) -> BaseModel:
    """Validate ``data`` against a pydantic model; errors become one-line ``InputError``.

    Parameters
    ----------
    model : type of pydantic.BaseModel
        The schema.
    data : dict
        The values, e.g. read from a TOML file.
    source : str
        Where the values came from (a file name, "design"), named in the message.
    """
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        problems = "; ".join(_describe(e) for e in exc.errors())
        raise InputError(f"{source}: {problems}") from None


def finite(value: float) -> float:
    """Pydantic validator: reject NaN (and keep infinities for the callers that allow them)."""
    if isinstance(value, float) and math.isnan(value):
        raise ValueError("must be a number, not NaN")
    return value


def json_ready(value):
    """A copy for JSON: non-finite floats become None (JSON has no inf or NaN)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    return value
