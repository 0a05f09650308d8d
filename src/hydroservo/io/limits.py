"""How long a run may be: refuse, before allocating, a run too long to simulate.

A long or slow program is not an error, but a contour at a feed of 1e-5 in/min, or a
G-code move ``G1 X100000 F24``, asks for days of simulated motion: at the default step of
2e-4 s that is billions of steps and far more memory than a machine has. Every
:class:`hydroservo.Simulation` therefore estimates its run before it allocates anything
and refuses one that exceeds

* ``max_time``: the simulated time (contour duration plus lead-out), s. The default,
  ``DEFAULT_MAX_TIME`` = 4 h: long runs are streamed in chunks with bounded memory (below),
  so the limit is one of time, not memory: a one-hour program takes about 23 s here
  (``python benchmarks/bench_long.py --hour``), four hours about a minute and a half,
  while a mistyped feed or a far move (days of motion) is refused at once. Raise it with
  ``--max-time`` (or :func:`max_time_limit`) for a longer program. A run short enough to
  keep its traces in one piece (up to ``simulation.prepared.CHUNK_STEPS`` steps) peaks at about
  ``BYTES_PER_STEP`` = 500 bytes per step (measured with tracemalloc).
* the memory: the estimated peak must stay below half of this machine's physical memory,
  whatever ``max_time`` allows (a small ``dt`` multiplies the steps).

A long run (more than ``simulation.prepared.CHUNK_STEPS`` steps) is simulated and scored in chunks
and keeps no trace unless asked (``Simulation(keep_trace=True)``): its memory is that of
one chunk plus the contour's own tables and does not grow with its length, so for it
``max_time`` is a limit on time (a one-hour program takes minutes), not on memory; a
streamed run of more than ``MAX_STEPS`` steps (a tiny ``dt``) is refused.

Set the limit for a block of code with ``with max_time_limit(3600): ...``; the CLI does
so for each command from its ``--max-time`` option.

What is not a :class:`~hydroservo.Simulation` but is sized by the input (the planner's
time grid, a sine sweep's runs, a test motion, a batch of sampled machines) is checked
the same way before it is allocated: :func:`check_motion_time` (simulated or planned
time against ``max_time``) and :func:`check_samples` (an array's size against the memory
and ``MAX_STEPS``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator
from contextlib import contextmanager

from hydroservo.errors import InputError

__all__ = [
    "BYTES_PER_STEP",
    "MAX_STEPS",
    "DEFAULT_MAX_TIME",
    "MAX_TIME_LIMIT",
    "check_motion_time",
    "check_run_size",
    "check_samples",
    "current_max_time",
    "max_time_limit",
    "physical_memory",
]

DEFAULT_MAX_TIME = 4 * 3600.0  # s of simulated motion (see the module docstring)
MAX_TIME_LIMIT = 30 * 24 * 3600.0  # s: the largest max_time allowed (a month of motion)
BYTES_PER_STEP = 500.0  # peak memory of one evaluation per time step (measured)
BYTES_PER_COMMAND_ROW = 100.0  # the contour's command table, per row, with temporaries
BYTES_PER_SEGMENT = 2000.0  # a contour's segment objects and per-segment tables
MEMORY_SHARE = 0.5  # of the physical memory one run may take at its peak
# A streamed run's memory does not grow with its steps, its time does: more steps than
# this (55 h of motion at dt = 2e-4 s, hours of computing) are refused whatever max_time.
MAX_STEPS = 1e9

_max_time = [DEFAULT_MAX_TIME]


def _checked(seconds: float, what: str = "max_time") -> float:
    if (
        isinstance(seconds, bool)
        or not isinstance(seconds, (int, float))
        or not math.isfinite(seconds)
        or seconds <= 0
        or seconds > MAX_TIME_LIMIT
    ):
        raise InputError(
            f"{what}: must be a positive number of seconds up to {MAX_TIME_LIMIT:g} "
            f"(30 days), got {seconds!r}"
        )
    return float(seconds)


def current_max_time() -> float:
    """The limit on simulated time now in force, s (``DEFAULT_MAX_TIME`` unless set)."""
    return _max_time[-1]


@contextmanager
def max_time_limit(seconds: float | None, name: str = "max_time") -> Iterator[float]:
    """Allow runs of up to ``seconds`` of simulated time inside the ``with`` block.

    Parameters
    ----------
    seconds : float or None
        The limit, s (None: keep the one in force), at most ``MAX_TIME_LIMIT``.
    name : str
        The option or parameter named in the message (``"--max-time"``).

    Yields
    ------
    float
        The limit in force inside the block.

    Raises
    ------
    InputError
        If ``seconds`` is not a positive finite number.
    """
    value = current_max_time() if seconds is None else _checked(seconds, name)
    _max_time.append(value)
    try:
        yield value
    finally:
        _max_time.pop()


def physical_memory() -> float | None:
    """This machine's physical memory, bytes (None where it cannot be read)."""
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        return None


def _gb(n: float) -> str:
    return f"{n / 1e9:.3g} GB"


def check_run_size(
    contour,
    dt: float,
    time_limit: float,
    max_time: float | None = None,
    command_rows: float = 0.0,
    stream_steps: int | None = None,
) -> None:
    """Refuse, before anything is allocated, a run too long or too large to simulate.

    Parameters
    ----------
    contour : Contour
        What is run (named in the message, by its file where known).
    dt : float
        Time step, s.
    time_limit : float
        Simulated time of the run, s.
    max_time : float, optional
        The limit on simulated time, s (default: :func:`current_max_time`).
    command_rows : float
        Rows of the contour's command table (arcs are sampled finely).
    stream_steps : int, optional
        The run is simulated in chunks of this many steps and keeps no trace: its memory
        is that of one chunk (and of its share of the command table) plus the contour's
        tables, whatever its length.

    Raises
    ------
    InputError
        One line saying why: the simulated time, steps and memory the run would need,
        and the limit it exceeds.
    """
    max_time = current_max_time() if max_time is None else _checked(max_time)
    name = getattr(contour, "source", "") or f"contour {contour.name}"
    steps = time_limit / dt
    if stream_steps is None:
        need = steps * BYTES_PER_STEP + command_rows * BYTES_PER_COMMAND_ROW
    else:
        share = min(1.0, 2.0 * stream_steps / max(steps, 1.0))
        need = (
            stream_steps * BYTES_PER_STEP
            + share * command_rows * BYTES_PER_COMMAND_ROW
            + len(contour.segments) * BYTES_PER_SEGMENT
        )
    size = f"{steps:.3g} steps of dt = {dt:g} s, about {_gb(need)} of memory"
    if time_limit > max_time:
        raise InputError(
            f"{name}: the run would need {time_limit:.6g} s of simulated motion "
            f"({size}), above the limit max_time = {max_time:g} s; raise it "
            f"(--max-time) to run a program this long"
        )
    if stream_steps is not None and steps > MAX_STEPS:
        raise InputError(
            f"{name}: the run would need {steps:.3g} steps of dt = {dt:g} s for "
            f"{time_limit:.6g} s of simulated motion, more than {MAX_STEPS:.3g} steps "
            f"(hours of computing) whatever max_time allows; use a larger time step "
            f"(--dt) or a shorter program"
        )
    memory = physical_memory()
    if memory is not None and need > MEMORY_SHARE * memory:
        raise InputError(
            f"{name}: the run would need {size} for {time_limit:.6g} s of "
            f"simulated motion, above half of this machine's {_gb(memory)}; "
            f"use a larger time step (--dt) or a shorter program"
        )


def check_motion_time(
    seconds: float, what: str, max_time: float | None = None, advice: str = ""
) -> None:
    """Refuse, before anything is allocated, motion (simulated or planned) that lasts
    longer than ``max_time``.

    Parameters
    ----------
    seconds : float
        How long the motion would last, s (inf or NaN: it never ends).
    what : str
        What it is, named first in the message (``"a sine of 1e-07 Hz"``).
    max_time : float, optional
        The limit, s (default: :func:`current_max_time`).
    advice : str
        What else to change, added to the message (``"give higher frequencies"``).

    Raises
    ------
    InputError
        One line: how long it would take, the limit, and the option that raises it.
    """
    max_time = current_max_time() if max_time is None else _checked(max_time)
    if not math.isfinite(seconds) or seconds > max_time:
        also = f", or {advice}" if advice else ""
        raise InputError(
            f"{what}: would take {seconds:.6g} s of motion, above the limit max_time = "
            f"{max_time:g} s; raise it (--max-time) to run motion this long{also}"
        )


def check_samples(samples: float, bytes_each: float, what: str, advice: str = "") -> None:
    """Refuse, before it is allocated, an array of ``samples`` samples of ``bytes_each``
    bytes each (with their temporaries) that this machine's memory cannot hold, or of more
    than ``MAX_STEPS`` samples.

    Parameters
    ----------
    samples : float
        Samples (time steps, grid points, sampled machines).
    bytes_each : float
        Peak memory per sample, bytes.
    what : str
        What is sized so, named first in the message.
    advice : str
        What to change, added to the message (``"use a larger time step (--dt)"``).

    Raises
    ------
    InputError
        One line: the samples and memory it would need, and the limit it exceeds.
    """
    need = samples * bytes_each
    also = f"; {advice}" if advice else ""
    if not math.isfinite(samples) or samples > MAX_STEPS:
        raise InputError(
            f"{what}: would need {samples:.3g} samples, more than the limit of "
            f"{MAX_STEPS:.3g}{also}"
        )
    memory = physical_memory()
    if memory is not None and need > MEMORY_SHARE * memory:
        raise InputError(
            f"{what}: would need {samples:.3g} samples, about {_gb(need)} of memory, above "
            f"half of this machine's {_gb(memory)}{also}"
        )
