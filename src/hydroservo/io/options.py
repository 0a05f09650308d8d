"""Checks of option values and output paths, shared by the library and the command line.

Every check raises :class:`~hydroservo.errors.InputError` with one line that names the
option (``name``: ``"--seed"`` on the command line, ``"seed"`` in Python) and the value,
so a bad value is refused before anything runs or is written.

Every number has an upper bound (the ``MAX_*`` constants, stated in each option's
``--help``): a count sizes lists, arrays or the work a run does, and a value far beyond any
machine's is a typing error, refused at once instead of running for hours or exhausting
the memory.
"""

from __future__ import annotations

import math
import os
import socket
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path
from urllib.parse import urlsplit

from hydroservo.errors import InputError
from hydroservo.io.files import shown

__all__ = [
    "CONNECT_TIMEOUT",
    "IMAGE_SUFFIXES",
    "MAX_DT",
    "MAX_EVALS",
    "MAX_ITERATIONS",
    "MAX_ROBUST_MACHINES",
    "MAX_ROBUST_SAMPLES",
    "MAX_SAMPLES",
    "SEED_LIMIT",
    "applies",
    "at_most",
    "choice",
    "max_workers",
    "count",
    "non_negative",
    "output_file",
    "output_folder",
    "positive",
    "same_file",
    "scheduler",
    "scheduler_reachable",
    "seed",
    "workers",
    "workers_or_scheduler",
]

SEED_LIMIT = 2**32 - 1  # numpy's legacy seeding and CMA-ES (seed + 1) need < 2**32
# Upper bounds of counts: each sizes the work (and the lists kept) of a run.
MAX_EVALS = 1_000_000  # simulations of one search: hours at 10-50 ms each
MAX_SAMPLES = 100_000  # sampled machines of a Monte Carlo run (a day of simulations)
MAX_ROBUST_SAMPLES = 1_000  # sampled machines every robust evaluation runs
MAX_ITERATIONS = 1_000  # iterations of a learning or optimal command
MAX_BOOTSTRAP = 2_000  # refits of identify --bootstrap (a few simulations each)
MAX_ROBUST_MACHINES = 64  # machines an optimal command is optimized on together (6: 30 s)
WORKERS_PER_CORE = 4  # local worker processes per core at most (each holds a simulation)
# Upper bounds of values, in the option's unit.
MAX_DT = 0.1  # s: the largest time step (the servo's fastest poles are ~1 ms; a step
# this coarse is refused by its dt/4 check, not by the option)
MAX_MAGNIFICATION = 1e9  # of a plotted path error
MAX_BOUND_FACTOR = 1e6  # the default bounds around the start
MAX_GAIN_MARGIN_DB = 100.0
MAX_PHASE_MARGIN_DEG = 180.0
MAX_TOOL_RADIUS_IN = 10.0
MAX_WEIGHT = 1e6  # a weight of one term of an objective against another
# A test motion (hydroservo experiment).
TEST_FEED_IN_PER_MIN = (0.01, 1000.0)  # the slowest (a ramp runs at 1/16 of it) and fastest
MAX_TEST_AMPLITUDE_IN = 10.0  # the size of a test motion
MAX_TEST_CYCLES = 100  # repeats of a step or reversal test
CHIRP_SECONDS = (0.1, 60.0)  # the shortest and longest chirp
CONNECT_TIMEOUT = 3.0  # s: a Dask scheduler that does not answer by then is refused
IMAGE_SUFFIXES = (
    "eps",
    "gif",
    "jpeg",
    "jpg",
    "pdf",
    "png",
    "ps",
    "raw",
    "rgba",
    "svg",
    "svgz",
    "tif",
    "tiff",
    "webp",
)


def _integer(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        if isinstance(value, float) and value.is_integer():
            return int(value)
        raise InputError(f"{name}: must be a whole number, got {value!r}")
    return int(value)


def count(value, name: str, minimum: int = 1, maximum: int | None = None) -> int:
    """A whole number from ``minimum`` to ``maximum`` (samples, evaluations, iterations).

    Parameters
    ----------
    value : int
        The value to check.
    name : str
        The option or parameter named in the message.
    minimum : int
        The smallest value allowed.
    maximum : int, optional
        The largest value allowed.

    Returns
    -------
    int
        The value.

    Raises
    ------
    InputError
        If the value is not a whole number or outside the range.
    """
    number = _integer(value, name)
    if number < minimum:
        raise InputError(f"{name}: must be at least {minimum}, got {number}")
    if maximum is not None and number > maximum:
        raise InputError(
            f"{name}: must be a whole number from {minimum} to {maximum}, got {number}"
        )
    return number


def seed(value, name: str = "seed") -> int | None:
    """A random seed: None or a whole number from 0 to 2**32 - 2.

    Parameters
    ----------
    value : int or None
        The seed.
    name : str
        The option or parameter named in the message.

    Returns
    -------
    int or None
        The seed.
    """
    if value is None:
        return None
    number = _integer(value, name)
    if not 0 <= number < SEED_LIMIT:
        raise InputError(f"{name}: must be a whole number from 0 to {SEED_LIMIT - 1}, got {number}")
    return number


def workers(value, name: str = "workers") -> int | None:
    """Worker processes: None (all cores) or a whole number of at least 1.

    Parameters
    ----------
    value : int or None
        The number of workers.
    name : str
        The option or parameter named in the message.

    Returns
    -------
    int or None
        The value.
    """
    if value is None:
        return None
    return count(value, name, 1, max_workers())


def max_workers() -> int:
    """The most local worker processes allowed: ``WORKERS_PER_CORE`` per core (each holds
    a simulation in its own memory; more only share the same cores)."""
    return WORKERS_PER_CORE * (os.cpu_count() or 1)


def scheduler(value, name: str = "scheduler") -> str | None:
    """A Dask scheduler: None, ``"local"`` or an address ``tcp://host:port``.

    Parameters
    ----------
    value : str or None
        The scheduler.
    name : str
        The option or parameter named in the message.

    Returns
    -------
    str or None
        The value.
    """
    if value is None or value == "local":
        return value
    hint = "must be 'local' or a Dask scheduler address tcp://host:port"
    if not isinstance(value, str):
        raise InputError(f"{name}: {hint}, got {value!r}")
    try:
        parts = urlsplit(value)
        port = parts.port
    except ValueError:
        raise InputError(
            f"{name} {value!r}: {hint} (the port must be a number from 1 to 65535)"
        ) from None
    if parts.scheme != "tcp" or not parts.hostname or port is None:
        raise InputError(f"{name} {value!r}: {hint}")
    if (
        not 0 < port < 65536
        or parts.path not in ("", "/")
        or parts.query
        or parts.fragment
        or parts.username
        or parts.password
    ):
        raise InputError(f"{name} {value!r}: {hint}")
    return value


def workers_or_scheduler(workers, scheduler, names=("workers", "scheduler")) -> None:
    """Refuse local worker processes asked for beside a Dask scheduler (whose cluster has
    workers of its own: the number would be ignored).

    Parameters
    ----------
    workers : int or None
    scheduler : str or None
    names : (str, str)
        The two options, named in the message.
    """
    applies(
        names[0],
        workers is not None,
        scheduler is None,
        f"to local worker processes, not with {names[1]} (its cluster has its own workers)",
    )


def scheduler_reachable(value, name: str = "scheduler", timeout: float = CONNECT_TIMEOUT) -> None:
    """Refuse, within ``timeout`` seconds, a ``tcp://`` scheduler that does not accept a
    connection (``None`` and ``"local"`` pass).

    Parameters
    ----------
    value : str or None
        The scheduler (checked with :func:`scheduler` first).
    name : str
        The option or parameter named in the message.
    timeout : float
        Seconds to wait for the connection.
    """
    if scheduler(value, name) in (None, "local"):
        return
    parts = urlsplit(value)
    try:
        with socket.create_connection((parts.hostname, parts.port), timeout=timeout):
            pass
    except OSError as exc:
        reason = exc.strerror or str(exc) or type(exc).__name__
        if isinstance(exc, (socket.timeout, TimeoutError)):
            reason = f"no answer within {timeout:g} s"
        raise InputError(
            f"{name} {value}: cannot connect to the Dask scheduler ({reason})"
        ) from None


def _finite_number(value) -> bool:
    """True for a finite int or float (not a bool)."""
    return not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)


def positive(value, name: str, maximum: float | None = None, unit: str = "") -> float:
    """A finite number > 0 (a time step, a factor), at most ``maximum``.

    Parameters
    ----------
    value : float
        The number.
    name : str
        The option or parameter named in the message.
    maximum : float, optional
        The largest value allowed.
    unit : str
        The value's unit, for the message (``"s"``).

    Returns
    -------
    float
        The value.
    """
    if not _finite_number(value) or value <= 0:
        raise InputError(f"{name}: must be a positive number, got {value!r}")
    _at_most(value, name, maximum, unit, "a positive number")
    return float(value)


def non_negative(value, name: str, maximum: float | None = None, unit: str = "") -> float:
    """A finite number >= 0 (a required margin), at most ``maximum``.

    Parameters
    ----------
    value : float
        The number.
    name : str
        The option or parameter named in the message.
    maximum : float, optional
        The largest value allowed.
    unit : str
        The value's unit, for the message (``"dB"``).

    Returns
    -------
    float
        The value.
    """
    if not _finite_number(value) or value < 0:
        raise InputError(f"{name}: must be a number >= 0, got {value!r}")
    _at_most(value, name, maximum, unit, "a number >= 0")
    return float(value)


def at_most(value, name: str, maximum: float, unit: str = "") -> None:
    """Refuse a number above ``maximum`` (other checks of the value are the caller's).

    Parameters
    ----------
    value : float
        The number.
    name : str
        The option or parameter named in the message.
    maximum : float
        The largest value allowed.
    unit : str
        The value's unit, for the message (``"in"``).
    """
    if _finite_number(value) or value == math.inf:
        _at_most(value, name, maximum, unit, "at most")


def _at_most(value, name: str, maximum: float | None, unit: str, what: str) -> None:
    if maximum is not None and value > maximum:
        unit = f" {unit}" if unit else ""
        largest = str(maximum) if isinstance(maximum, int) else f"{maximum:g}"
        bound = f"at most {largest}" if what == "at most" else f"{what} up to {largest}"
        raise InputError(f"{name}: must be {bound}{unit}, got {value!r}")


def applies(name: str, given: bool, applicable: bool, where: str) -> None:
    """Refuse an option given where it does not apply (it would be silently ignored).

    Parameters
    ----------
    name : str
        The option (``"--pitch"``).
    given : bool
        Whether it was given.
    applicable : bool
        Whether it applies to what was asked.
    where : str
        Where it applies, for the message (``"to measured data (--data)"``).

    Raises
    ------
    InputError
        ``--pitch: applies only to measured data (--data)``.
    """
    if given and not applicable:
        raise InputError(f"{name}: applies only {where}")


def choice(value, name: str, known: Sequence[str], what: str = "value") -> str:
    """One of ``known``.

    Parameters
    ----------
    value : str
        The choice.
    name : str
        The option or parameter named in the message.
    known : sequence of str
        The values allowed.
    what : str
        What a value is, for the message (``"method"``).

    Returns
    -------
    str
        The value.
    """
    if value not in known:
        raise InputError(f"{name}: unknown {what} {value!r} (known: {', '.join(known)})")
    return value


def output_file(path, name: str, suffixes: Iterable[str] | None = None) -> Path:
    """Refuse, before anything runs, a file path that cannot be written.

    The parent must be an existing, writable folder; the path must not be a folder (nor
    an existing file that cannot be written); with ``suffixes``, the file name must end
    in one of them (e.g. an image format).

    Parameters
    ----------
    path : str or Path
        The file to be written.
    name : str
        The option named in the message (``"--plot"``).
    suffixes : iterable of str, optional
        Allowed suffixes without the dot (lowercase).

    Returns
    -------
    Path
        The path.
    """
    path = Path(path)
    if str(path) in ("", "."):
        raise InputError(f"{name}: needs a file name")
    _names_fit(path, name)
    if path.is_dir():
        raise InputError(f"{name} {path}: is a folder, not a file")
    parent = path.parent
    if not parent.exists():
        raise InputError(f"{name} {path}: folder {parent} does not exist")
    if not parent.is_dir():
        raise InputError(f"{name} {path}: {parent} is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{name} {path}: folder {parent} is not writable")
    if path.exists() and not (path.is_file() and os.access(path, os.W_OK)):
        raise InputError(f"{name} {path}: exists and cannot be written")
    if suffixes is not None:
        allowed = tuple(suffixes)
        suffix = path.suffix[1:].lower()
        if suffix not in allowed:
            raise InputError(
                f"{name} {path}: unknown file type '{path.suffix}' "
                f"(known: {', '.join('.' + s for s in allowed)})"
            )
    return path


def output_folder(path, name: str) -> Path:
    """Refuse, before anything runs, a folder that cannot be created or written into.

    An existing path must be a writable folder; otherwise its nearest existing parent
    must be a writable folder (the folder is created later, with its parents).

    Parameters
    ----------
    path : str or Path
        The folder.
    name : str
        The option named in the message (``"--out"``).

    Returns
    -------
    Path
        The path.
    """
    path = Path(path)
    if str(path) == "":
        raise InputError(f"{name}: needs a folder name")
    _names_fit(path, name)
    if path.exists():
        if not path.is_dir():
            raise InputError(f"{name} {path}: exists and is not a folder")
        if not _can_write_in(path):
            raise InputError(f"{name} {path}: folder is not writable")
        return path
    ancestor = path.absolute().parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent

    if not ancestor.is_dir():
        raise InputError(f"{name} {path}: cannot be created, {ancestor} is not a folder")
    if not _can_write_in(ancestor):
        raise InputError(f"{name} {path}: cannot be created, {ancestor} is not writable")
    return path


def _names_fit(path: Path, name: str) -> None:
    """Refuse a path with a file or folder name longer than file systems take."""
    try:
        longest = os.pathconf(os.curdir, "PC_NAME_MAX")
    except (OSError, ValueError):
        longest = 255
    for part in path.parts:
        length = len(os.fsencode(part))
        if length > longest:
            raise InputError(
                f"{name} {shown(str(path))}: the name {part[:20]}... is {length} bytes long, "
                f"longer than the {longest} a file or folder name may have"
            )


def _can_write_in(folder: Path) -> bool:
    """Whether a folder takes a new entry: one made there and removed at once (``os.access``
    alone says yes to root everywhere, also on /proc and read-only mounts)."""
    if not os.access(folder, os.W_OK | os.X_OK):
        return False
    try:
        tempfile.TemporaryDirectory(dir=folder, prefix=".hydroservo-probe-").cleanup()
    except OSError:
        return False
    return True


def same_file(paths: dict[str, Path | None]) -> None:
    """Refuse two output options that name the same file (``{"--trace": path, ...}``).

    Parameters
    ----------
    paths : dict
        Option name to path (None: not given).
    """
    seen: dict[Path, str] = {}
    for option, path in paths.items():
        if path is None:
            continue
        key = Path(path).absolute()
        if key in seen:
            raise InputError(f"{option} {path}: the same file as {seen[key]}")
        seen[key] = option
