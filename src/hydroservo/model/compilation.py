"""The numba-compiled kernels and their on-disk cache: say so when the first run compiles.

The kernels (``kernel``, ``path_error``, ``index``, ``peaks``, ``oscillation``) are
compiled on their first call and cached next to the sources (``__pycache__``, or
``NUMBA_CACHE_DIR``). The first run after installing (or after a kernel source changed)
compiles them, which takes several seconds; :func:`announce_compilation` prints one line
on standard error (when it is a terminal) before that happens, so the wait is explained.
"""

from __future__ import annotations

import importlib
import sys

__all__ = [
    "KERNEL_MODULES",
    "COMPILE_SECONDS",
    "DRIVE_COMPILE_SECONDS",
    "announce_compilation",
    "announce_drive_kernel",
    "cache_is_cold",
]

KERNEL_MODULES = (
    "model.kernel",
    "scoring.path_error",
    "scoring.index",
    "scoring.peaks",
    "scoring.oscillation",
    "scoring.one_pass",
)
# Kernels a plain run never calls (an index with goals compiles them when it first runs):
# they do not make the cache cold, or the notice would be said on every run without goals.
ON_DEMAND = frozenset(
    {("hydroservo.scoring.one_pass", "goal_maxima"), ("hydroservo.scoring.one_pass", "_in_any")}
)
COMPILE_SECONDS = 10  # measured: 8-9 s of a first `hydroservo evaluate` with an empty cache
# measured: 20-30 s for the first run of a (plant, controller) pair on a loaded machine
DRIVE_COMPILE_SECONDS = 20
_drive_announced: set = set()

_announced = False


def _dispatchers():
    """The cached numba dispatchers of the kernel modules (inlined helpers have no cache)."""
    from numba.core.caching import FunctionCache
    from numba.core.registry import CPUDispatcher

    for name in KERNEL_MODULES:
        module = importlib.import_module(f"hydroservo.{name}")
        for value in vars(module).values():
            if (
                isinstance(value, CPUDispatcher)
                and value.__module__ == module.__name__
                and value.targetoptions.get("inline", "never") == "never"
                and isinstance(value._cache, FunctionCache)
                and (module.__name__, value.__name__) not in ON_DEMAND
            ):
                yield value


def cache_is_cold() -> bool:
    """True if some kernel has no valid compiled code in numba's cache (it will compile).

    A kernel's cache index is valid when it was written for the current source file
    (numba stores the source's time stamp and size in it and ignores a stale one).
    """
    try:
        for dispatcher in _dispatchers():
            if not dispatcher._cache._cache_file._load_index():
                return True
    except Exception:  # numba internals changed, or caching is off: say nothing
        return False
    return False


def announce_compilation(stream=None) -> bool:
    """Print one line before the kernels compile, once per process, if the cache is cold.

    Parameters
    ----------
    stream : file-like, optional
        Where to write (default ``sys.stderr``, and only when it is a terminal, so piped
        output and captured test output stay as they are).

    Returns
    -------
    bool
        Whether the line was written.
    """
    global _announced
    if _announced:
        return False
    _announced = True
    if stream is None:
        stream = sys.stderr
        if not (hasattr(stream, "isatty") and stream.isatty()):
            return False
    if not cache_is_cold():
        return False
    stream.write(
        f"compiling the simulation kernel (first run after installing, "
        f"about {COMPILE_SECONDS} s)...\n"
    )
    stream.flush()
    return True


def announce_drive_kernel(dispatcher, what: str, stream=None) -> bool:
    """One line before the drive kernel (:mod:`hydroservo.model.kernels.drive`, one for
    every plant and controller) compiles, when its cache is cold, naming the axes ``what``
    (once per ``what`` and process); on standard error only when it is a terminal (as
    :func:`announce_compilation`).

    Returns
    -------
    bool
        Whether the line was written.
    """
    if what in _drive_announced:
        return False
    _drive_announced.add(what)
    if stream is None:
        stream = sys.stderr
        if not (hasattr(stream, "isatty") and stream.isatty()):
            return False
    try:
        if dispatcher._cache._cache_file._load_index():
            return False
    except Exception:  # numba internals changed, or caching is off: say nothing
        return False
    stream.write(
        f"compiling the drive kernel for {what} (its first run, about "
        f"{DRIVE_COMPILE_SECONDS} s)...\n"
    )
    stream.flush()
    return True
