"""Warnings as the user sees them: one literal line each, never a library's raw form.

The command line runs every command inside :func:`routed`:

* a :class:`~hydroservo.errors.Notice` (something to know about a valid request) is
  printed once as ``notice: MESSAGE``;
* any other warning hydroservo issues (its own :class:`UserWarning`) is printed once as
  ``warning: MESSAGE``;
* a warning of another library (numpy's ``RuntimeWarning`` of an overflow or a 0/0 in
  an intermediate value, scipy's, python-control's, numba's performance warnings,
  deprecations) is a detail of how a result was computed, not of the result: hydroservo
  reports what matters of it itself (a run that diverged, a fit that failed) and the
  warning is not shown. ``HYDROSERVO_WARNINGS=show`` prints each once as
  ``warning: Category (module): MESSAGE`` to look into one; ``HYDROSERVO_WARNINGS=error``
  turns them into errors (how the tests check that the library's paths raise none).
"""

from __future__ import annotations

import os
import re
import sys
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from hydroservo.errors import Notice

__all__ = ["ENVIRONMENT", "is_ours", "routed"]

ENVIRONMENT = "HYDROSERVO_WARNINGS"  # show | error: what to do with other libraries' warnings
PACKAGE = Path(__file__).resolve().parent


def is_ours(category: type[Warning], filename: str) -> bool:
    """Whether a warning is hydroservo's to tell the user: a warning class of its own, or a
    :class:`UserWarning` issued by its code (not a numerical ``RuntimeWarning`` that numpy
    raised inside it)."""
    if category.__module__.split(".")[0] == "hydroservo":
        return True
    if not issubclass(category, UserWarning):
        return False
    try:
        return Path(filename).resolve().is_relative_to(PACKAGE)
    except (OSError, ValueError):
        return False


def _one_line(message) -> str:
    """The message in one line, without terminal colours (numba's)."""
    return " ".join(re.sub(r"\x1b\[[0-9;]*m", "", str(message)).split())


@contextmanager
def routed(stream=None) -> Iterator[None]:
    """Inside the block, warnings reach ``stream`` (default standard error) as described
    in the module's docstring, each distinct one once.

    Parameters
    ----------
    stream : file, optional
        Where the lines go (default ``sys.stderr`` at the time of each warning).
    """
    mode = os.environ.get(ENVIRONMENT, "").strip().lower()
    shown: set[str] = set()
    with warnings.catch_warnings():
        warnings.simplefilter("always", Notice)
        if mode == "error":
            warnings.simplefilter("error")
            warnings.simplefilter("always", Notice)
        elif mode != "show":
            warnings.simplefilter("always", UserWarning)  # hydroservo's: each said once

        def show(message, category, filename, lineno, file=None, line=None):
            text = _one_line(message)
            if issubclass(category, Notice):
                prefix = "notice: "
            elif is_ours(category, filename):
                prefix = "warning: "
            elif mode == "show":
                module = Path(filename).stem
                prefix = f"warning: {category.__name__} ({module}): "
            else:
                return  # another library's numerical detail
            if prefix + text in shown:
                return
            shown.add(prefix + text)
            out = stream or sys.stderr
            out.write(f"{prefix}{text}\n")
            out.flush()

        warnings.showwarning = show
        yield
