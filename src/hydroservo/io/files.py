"""Finding and reading the TOML data files: by name (shipped data) or by path; writing
outputs all together or not at all.

Every file a command writes goes through :func:`written` (or :func:`write_text`): it is
written under a temporary name beside its place and renamed into place when all the files
of the command have been written (:func:`outputs`, a transaction the command line opens
for each command). A command that fails half-way, on bad input or a crash, leaves no file
behind and replaces none; a reader never sees a half-written file.
"""

from __future__ import annotations

import csv
import io
import math
import os
import tempfile
import threading
import tomllib
from collections.abc import Iterator
from contextlib import contextmanager
from importlib import resources
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, Field, ValidationError

from hydroservo.errors import InputError

__all__ = [
    "NonNegative",
    "Outputs",
    "Positive",
    "Real",
    "commit_pending",
    "immediate",
    "json_ready",
    "outputs",
    "read_csv_rows",
    "read_text",
    "read_toml",
    "resolve",
    "shipped_names",
    "shown",
    "validate",
    "write_text",
    "written",
]

KINDS = ("machines", "contours", "indices", "designs", "peaks", "uncertainties")
# One of each kind, for messages ("not a shipped index name").
SINGULAR = {
    "machines": "machine",
    "contours": "contour",
    "indices": "index",
    "designs": "design",
    "peaks": "peak table",
    "uncertainties": "uncertainty",
}

# Numbers of every data file are strict: a TOML integer or float, never a boolean or a
# string (pydantic's lax mode would read ``true`` as 1.0 and "5" as 5.0). Finite unless
# a model says otherwise.
Real = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Positive = Annotated[float, Field(strict=True, gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(strict=True, ge=0, allow_inf_nan=False)]
Text = Annotated[str, Field(strict=True)]

UTF8_BOM = b"\xef\xbb\xbf"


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
    if path.is_dir():
        name = SINGULAR.get(kind, kind)
        article = "an" if name[0] in "aeiou" else "a"
        raise InputError(f"{path}: is a directory, not {article} {name} file")
    folder = resources.files("hydroservo") / "data" / kind
    shipped = folder / f"{name_or_path}.toml"
    if shipped.is_file():
        return Path(str(shipped))
    names = ", ".join(shipped_names(kind))
    raise InputError(
        f"{name_or_path}: no such file, and not a shipped {SINGULAR.get(kind, kind)} name ({names})"
    )


def read_text(path: str | Path, what: str = "text") -> str:
    """Read a UTF-8 text file, with a leading byte-order mark stripped.

    Parameters
    ----------
    path : str or Path
        The file.
    what : str
        What the file should be ("TOML", "G-code", "CSV"), named in the message.

    Returns
    -------
    str
        The text, without a UTF-8 byte-order mark.

    Raises
    ------
    InputError
        One line naming the file if it cannot be read, is a directory, holds binary data
        (a NUL byte) or is not valid UTF-8 (with the line of the first bad byte).
    """
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{path}: is a directory, not a {what} file")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot read: {exc.strerror or exc}") from None
    data = data.removeprefix(UTF8_BOM)
    for bom, encoding in (
        (b"\xff\xfe\x00\x00", "UTF-32"),
        (b"\x00\x00\xfe\xff", "UTF-32"),
        (b"\xff\xfe", "UTF-16"),
        (b"\xfe\xff", "UTF-16"),
    ):
        if data.startswith(bom):
            raise InputError(
                f"{path}: not a UTF-8 {what} file: it is {encoding} text (save it as UTF-8)"
            )
    if b"\x00" in data:
        line = data.count(b"\n", 0, data.index(b"\x00")) + 1
        raise InputError(f"{path}: not a {what} file: binary data (a NUL byte at line {line})")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise InputError(
            f"{path}: not a UTF-8 {what} file (byte 0x{data[exc.start]:02x} "
            f"at line {line}; save it as UTF-8)"
        ) from None


def read_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file (UTF-8, a byte-order mark allowed), turning any read, encoding
    or syntax error into a one-line ``InputError`` naming the file."""
    path = Path(path)
    text = read_text(path, "TOML")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: malformed TOML: {exc}") from None
    except RecursionError:
        raise InputError(f"{path}: malformed TOML: nested too deeply") from None


def read_csv_rows(path: str | Path) -> list[list[str]]:
    """The rows of a CSV file (read as :func:`read_text` does), a malformed file turned
    into a one-line ``InputError`` naming it."""
    path = Path(path)
    text = read_text(path, "CSV")
    try:
        return list(csv.reader(io.StringIO(text, newline="")))
    except csv.Error as exc:
        raise InputError(f"{path}: malformed CSV: {exc}") from None


def _describe(error: dict[str, Any]) -> str:
    where = ".".join(str(part) for part in error["loc"])
    if not where:  # a model-level check: its message says it all
        return str(error["msg"]).removeprefix("Value error, ")
    if error["type"] == "extra_forbidden":
        return f"unknown key '{where}'"
    if error["type"] == "missing":
        return f"missing key '{where}'"
    message = error["msg"]
    if "input" in error and not isinstance(error["input"], (dict, list)):
        message += f" (got {shown(error['input'])})"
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


def shown(value: Any, limit: int = 60) -> str:
    """``repr(value)`` for a message, cut to ``limit`` characters (a value can be huge)."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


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


# --- writing outputs: all of a command's files, or none ---------------------------------

STAGED_MARK = ".partial"  # in the temporary name of a file not yet renamed into place
STAGED_NAME = 80  # characters of the target's name kept in the temporary one
_OPEN = threading.local()  # per thread: the transactions open, innermost last (None: none)


def _batches() -> list[Outputs | None]:
    if not hasattr(_OPEN, "batches"):
        _OPEN.batches = []
    return _OPEN.batches


def _nearest_folder(path: Path) -> Path:
    while not path.is_dir() and path != path.parent:
        path = path.parent
    return path


def _cannot_write(target: str | Path, exc: OSError) -> InputError:
    return InputError(f"{target}: cannot write: {exc.strerror or exc}")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


class Outputs:
    """The files of one transaction: staged under temporary names, renamed into place by
    :meth:`commit` (or removed by :meth:`discard`).

    A staged file lies beside its place (in its folder, or in the nearest existing parent
    folder of one that is still to be made), hidden, its name ending in ``.partial`` and
    the target's suffix (a plot is still written in the format of its name).
    """

    def __init__(self) -> None:
        self._staged: dict[Path, Path] = {}

    def __len__(self) -> int:
        return len(self._staged)

    def stage(self, target: str | Path) -> Path:
        """A new temporary file to write ``target``'s contents into (a target staged
        again replaces its first version).

        Parameters
        ----------
        target : str or Path
            Where the file goes once the transaction commits.

        Returns
        -------
        Path
            The temporary file (created empty).
        """
        key = Path(target).absolute()
        if key.is_symlink():  # written through the link, as an open() would
            key = key.resolve()
        self.unstage(key)
        try:
            fd, name = tempfile.mkstemp(
                prefix=f".{key.stem[:STAGED_NAME]}.",
                suffix=f"{STAGED_MARK}{key.suffix}",
                dir=_nearest_folder(key.parent),
            )
        except OSError as exc:
            raise _cannot_write(target, exc) from None
        os.close(fd)
        self._staged[key] = Path(name)
        return Path(name)

    def unstage(self, target: str | Path) -> None:
        """Forget ``target`` (its temporary file removed)."""
        key = Path(target).absolute()
        staged = self._staged.pop(key.resolve() if key.is_symlink() else key, None)
        if staged is not None:
            staged.unlink(missing_ok=True)

    def commit(self) -> list[Path]:
        """Rename every staged file into place (its folders made as needed).

        Returns
        -------
        list of Path
            The files put in place.
        """
        mode = 0o666 & ~_umask()  # a temporary file is private: the usual mode in place
        done = []
        try:
            while self._staged:
                target, staged = next(iter(self._staged.items()))
                try:
                    target.parent.mkdir(parents=True, exist_ok=True)
                    os.chmod(staged, mode)
                    os.replace(staged, target)
                except OSError as exc:
                    raise _cannot_write(target, exc) from None
                del self._staged[target]
                done.append(target)
        except BaseException:
            self.discard()
            raise
        return done

    def discard(self) -> None:
        """Remove every staged file: nothing of the transaction is put in place."""
        for target in list(self._staged):
            self.unstage(target)


@contextmanager
def outputs(
    commit_on: tuple[type[BaseException], ...] = (), own: bool = False
) -> Iterator[Outputs]:
    """A transaction: the files written inside (:func:`written`) are put in place together
    when the block ends normally, and none of them if it raises.

    Inside another transaction, the block joins it: its files are put in place with the
    outer transaction's (unless ``own``).

    Parameters
    ----------
    commit_on : tuple of exception types
        Exceptions that still end the block successfully (the command line's exit with a
        status, after the results were written).
    own : bool
        Put the block's files in place at its end even inside another transaction (an
        output folder is complete when its block ends).

    Yields
    ------
    Outputs
    """
    batches = _batches()
    if not own and batches and batches[-1] is not None:
        yield batches[-1]
        return
    batch = Outputs()
    batches.append(batch)
    try:
        yield batch
    except commit_on:
        batch.commit()
        raise
    except BaseException:
        batch.discard()
        raise
    else:
        batch.commit()
    finally:
        batches.pop()


@contextmanager
def immediate() -> Iterator[None]:
    """Inside the block every file is put in place as soon as it is written (a server that
    saves on request), whatever transaction is open outside it."""
    batches = _batches()
    batches.append(None)
    try:
        yield
    finally:
        batches.pop()


def commit_pending() -> list[Path]:
    """Put in place what the open transaction has staged so far (before a run folder is
    marked complete); nothing outside a transaction.

    Returns
    -------
    list of Path
    """
    batches = _batches()
    if batches and batches[-1] is not None:
        return batches[-1].commit()
    return []


@contextmanager
def written(target: str | Path) -> Iterator[Path]:
    """Write one output file: the block writes the temporary path it is given, which is
    put in place with the transaction's other files (at once outside any).

    Parameters
    ----------
    target : str or Path
        The file's place.

    Yields
    ------
    Path
        The temporary file to write (same suffix as ``target``).

    Examples
    --------
    >>> with written("plot.png") as path:   # doctest: +SKIP
    ...     fig.savefig(path)
    """
    with outputs() as batch:
        staged = batch.stage(target)
        try:
            yield staged
        except OSError as exc:
            batch.unstage(target)
            raise _cannot_write(target, exc) from None
        except BaseException:
            batch.unstage(target)
            raise


def write_text(target: str | Path, text: str) -> Path:
    """Write a UTF-8 text file through :func:`written`; returns ``target`` as a Path."""
    with written(target) as path:
        path.write_text(text, encoding="utf-8")
    return Path(target)
