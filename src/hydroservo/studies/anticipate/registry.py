"""The anticipation methods by name: each method module registers itself here.

The registry only holds names: it checks that a method has the attributes of
:class:`~hydroservo.studies.anticipate.base.AnticipationMethod` but does not import that
contract, so ``base`` may read the registry (``settings_from`` names the method an option
belongs to) without an import circle.
"""

from __future__ import annotations

from typing import Any, TypeVar

from hydroservo.errors import InputError

__all__ = ["register", "get", "methods", "unregister"]

_Method = TypeVar("_Method")

_METHODS: dict[str, Any] = {}


def register(method: _Method) -> _Method:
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


def methods() -> dict[str, Any]:
    """The registered methods by name, in registration order."""
    return dict(_METHODS)


def get(name: str) -> Any:
    """The method of that name; an unknown name raises ``InputError`` listing the known."""
    try:
        return _METHODS[name]
    except (KeyError, TypeError):
        raise InputError(
            f"unknown method '{name}' (known anticipation methods: {', '.join(_METHODS)})"
        ) from None
