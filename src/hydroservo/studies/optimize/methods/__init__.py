"""The optimizer contract and its registry: one module per method.

Every method is an object satisfying :class:`Optimizer` (a name, whether it is
stochastic, its settings class and ``run(problem, seed, settings) -> str``) and registers
itself with :func:`register` when its module is imported. Every module of this package is
imported when the registry is first read, so adding a method is adding one module here
(or registering an object from anywhere else before calling ``optimize``).

>>> from hydroservo.studies.optimize.methods import methods
>>> sorted(methods())                                         # doctest: +SKIP
['cma-es', 'hill-climb', 'l-bfgs-b', 'nelder-mead', 'powell']
"""

from __future__ import annotations

import importlib
import pkgutil
from typing import Any, Protocol, runtime_checkable

from hydroservo.errors import InputError

__all__ = ["Optimizer", "register", "get", "methods", "method_names"]


@runtime_checkable
class Optimizer(Protocol):
    """What a method of :func:`hydroservo.optimize` provides.

    Attributes
    ----------
    name : str
        The method's name (``--method``).
    stochastic : bool
        Whether the seed changes the run. A deterministic method records the seed in its
        result but ignores it.
    settings_type : type
        Its settings class (a frozen dataclass); ``settings_type()`` gives the defaults.
    """

    name: str
    stochastic: bool
    settings_type: type

    def run(self, problem: Any, seed: int | None, settings: Any) -> str:
        """Minimise ``problem`` (a :class:`hydroservo.studies.optimize.Problem`) from u = 0.

        Evaluate points only through ``problem.trial(u)`` or ``problem.penalized(u, ref)``
        (they record, cache and count every evaluation and raise ``Problem.Budget`` when
        the budget is used up: let it propagate or catch it and return). Return why the
        method stopped (one line).
        """
        ...


BUILT_IN = ("hill_climb", "scipy_methods", "cma_es")  # modules imported first
ORDER = ("hill-climb", "nelder-mead", "powell", "l-bfgs-b", "cma-es")  # and listed first
_REGISTRY: dict[str, Optimizer] = {}
_loaded = False


def register(optimizer: Optimizer) -> Optimizer:
    """Add a method (an instance) to the registry and return it; a second method of the
    same name replaces the first."""
    if not isinstance(optimizer, Optimizer):
        raise TypeError(
            f"{optimizer!r} does not satisfy the Optimizer protocol "
            "(name, stochastic, settings_type, run)"
        )
    _REGISTRY[optimizer.name] = optimizer
    return optimizer


def _load() -> None:
    global _loaded
    if not _loaded:
        _loaded = True
        names = [m.name for m in pkgutil.iter_modules(__path__)]
        for name in [*BUILT_IN, *sorted(set(names) - set(BUILT_IN))]:
            importlib.import_module(f"{__name__}.{name}")


def methods() -> dict[str, Optimizer]:
    """Every registered method by name (the built-in ones first, in the paper's order)."""
    _load()
    first = [n for n in ORDER if n in _REGISTRY]
    return {n: _REGISTRY[n] for n in [*first, *(n for n in _REGISTRY if n not in ORDER)]}


def method_names() -> tuple[str, ...]:
    """Names of the registered methods."""
    return tuple(methods())


def get(name: str) -> Optimizer:
    """The method called ``name``; an unknown name raises ``InputError`` listing the known."""
    known = methods()
    if name not in known:
        raise InputError(f"unknown method '{name}' (known: {', '.join(known)})")
    return known[name]
