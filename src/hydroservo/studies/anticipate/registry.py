"""The anticipation methods by name: each method module registers itself here."""

from __future__ import annotations

from hydroservo.errors import InputError
from hydroservo.studies.anticipate.base import AnticipationMethod

__all__ = ["register", "get", "methods", "unregister"]

_METHODS: dict[str, AnticipationMethod] = {}


def register(method: AnticipationMethod) -> AnticipationMethod:
    """Add a method (an object with ``name``, ``settings_type`` and ``compute``).

    Raises
    ------
    ValueError
        Another method of that name is registered already.
    """
    for attribute in ("name", "settings_type", "compute"):
        if not hasattr(method, attribute):
            raise TypeError(f"an anticipation method needs '{attribute}'")
    known = _METHODS.get(method.name)
    if known is not None and known is not method:
        raise ValueError(f"anticipation method '{method.name}' is registered already")
    _METHODS[method.name] = method
    return method


def unregister(name: str) -> None:
    """Remove a method (tests, plug-ins that are unloaded)."""
    _METHODS.pop(name, None)


def methods() -> dict[str, AnticipationMethod]:
    """The registered methods by name, in registration order."""
    return dict(_METHODS)


def get(name: str) -> AnticipationMethod:
    """The method of that name; an unknown name raises ``InputError`` listing the known."""
    try:
        return _METHODS[name]
    except (KeyError, TypeError):
        raise InputError(
            f"unknown method '{name}' (known anticipation methods: {', '.join(_METHODS)})"
        ) from None
