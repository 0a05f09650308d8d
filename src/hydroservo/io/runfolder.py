"""Run folders and their histories: what makes a resume honest.

A run folder holds one run of one command (``optimize``, ``calibrate``, ``reproduce``,
``montecarlo``) and ``run.json``: the command, its settings (readable, to take the stored
values from on resume) and a fingerprint, one hash per setting that changes the result
(design values, the *contents* of the machine, contour, index and uncertainty as loaded,
dt, method, bounds, margins, target, samples, seed, ...). A resume, or a second run into
the same folder, is refused with the option whose setting differs.

Histories are JSON-lines files appended one record a line as results arrive
(:class:`JsonLines`); a line cut off mid-write (the run was killed) is dropped when the
file is read for a resume, never glued to the next record.

An output folder (``--out``) is held by one run at a time (:class:`FolderClaim`): the run
creates ``INCOMPLETE`` in it, locked (``fcntl.flock``) and naming its command and process,
and removes it when everything is written. A second run into a folder whose marker is
locked is refused with the holder's pid; a marker nobody holds is what a killed or failed
run left, and the next run into the folder (or its resume) says so.
"""

from __future__ import annotations

import dataclasses
import datetime
import fcntl
import hashlib
import json
import math
import os
import warnings
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager, suppress
from pathlib import Path
from typing import Any, Self

from hydroservo.errors import InputError, Notice
from hydroservo.io import files, options

__all__ = [
    "MARKER",
    "RUN_FILE",
    "FolderClaim",
    "JsonLines",
    "RunFolder",
    "claimed",
    "digest",
    "plain",
    "source_label",
]

RUN_FILE = "run.json"
MARKER = "INCOMPLETE"  # in a folder whose run has not finished (locked while it runs)
FORMAT = 1
IGNORED_FIELDS = ("name", "description")  # labels, not content: never in a fingerprint


def plain(value: Any) -> Any:
    """A canonical JSON-ready form of a value: pydantic models, dataclasses, numpy arrays,
    mappings and sequences become dicts and lists; names and descriptions are left out.

    Parameters
    ----------
    value : object
        What to convert.

    Returns
    -------
    object
        Built from dict, list, str, int, float (non-finite floats as strings), bool, None.
    """
    if hasattr(value, "model_dump") and callable(value.model_dump):
        value = value.model_dump()
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        value = {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}
    elif hasattr(value, "tolist") and callable(value.tolist):
        value = value.tolist()
    if isinstance(value, Mapping):
        return {
            str(k): plain(v)
            for k, v in sorted(value.items(), key=lambda kv: str(kv[0]))
            if k not in IGNORED_FIELDS
        }
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, float):
        return value if math.isfinite(value) else repr(value)
    if isinstance(value, Path):
        return str(value)
    if value is None or isinstance(value, (str, int, bool)):
        return value
    return repr(value)


def source_label(value: Any) -> str | None:
    """A file or name setting as stored in run.json: an existing file's absolute path, a
    name as given, None for a loaded object (its contents are fingerprinted anyway).

    Parameters
    ----------
    value : str, Path or object
        What the caller gave (``"paper"``, ``"examples/star.nc"``, a loaded Machine).

    Returns
    -------
    str or None
    """
    if isinstance(value, (str, Path)):
        return str(Path(value).resolve()) if Path(value).is_file() else str(value)
    return None


def digest(value: Any) -> str:
    """SHA-256 (hex) of the canonical form of a value (see :func:`plain`).

    Parameters
    ----------
    value : object
        A setting: a number, a string, a design, a loaded machine, contour, index, ...

    Returns
    -------
    str
        The hash, the same for equal content whatever file or name it came from.
    """
    text = json.dumps(plain(value), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _write_atomically(path: Path, text: str) -> None:
    partial = path.with_name(path.name + ".partial")
    partial.write_text(text, encoding="utf-8")
    os.replace(partial, path)


class JsonLines:
    """A JSON-lines history: one record (a JSON object) a line, appended as results arrive.

    Parameters
    ----------
    path : str or Path
        The file.

    Examples
    --------
    >>> with JsonLines(path).open(resume=True) as log:      # doctest: +SKIP
    ...     done = log.records                               # what a killed run finished
    ...     log.append({"i": 3, "result": 0.07})
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.records: list[dict] = []
        self._handle = None

    def _scan(self) -> list[tuple[str, dict]]:
        try:
            text = self.path.read_bytes().decode("utf-8", errors="replace")
        except OSError as exc:
            raise InputError(f"{self.path}: cannot read: {exc.strerror}") from None
        kept = []
        for line in text.split("\n"):
            if not line.strip():
                continue
            try:
                record = json.loads(line)
            except ValueError:
                continue  # cut off mid-write (or glued to a cut-off line)
            if isinstance(record, dict):
                kept.append((line, record))
        return kept

    def read(self) -> list[dict]:
        """The complete records in the file (none if it does not exist).

        A line that is not a whole JSON object (cut off when the run was killed) is
        dropped.

        Returns
        -------
        list of dict
        """
        if not self.path.exists():
            return []
        return [record for _, record in self._scan()]

    def open(self, resume: bool = False) -> JsonLines:
        """Open for appending; ``resume`` keeps (and loads) the complete records, otherwise
        the file starts empty.

        On resume the file is first rewritten to exactly its complete records when
        anything was dropped, so the next record starts on a line of its own.

        Parameters
        ----------
        resume : bool
            Keep what the file holds.

        Returns
        -------
        JsonLines
            Itself (a context manager that closes the file).
        """
        self.close()
        if resume and self.path.exists():
            kept = self._scan()
            self.records = [record for _, record in kept]
            text = "".join(line + "\n" for line, _ in kept)
            if self.path.read_bytes() != text.encode("utf-8"):
                _write_atomically(self.path, text)
            self._handle = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 (kept open)
        else:
            self.records = []
            self._handle = open(self.path, "w", encoding="utf-8")  # noqa: SIM115 (kept open)
        return self

    def append(self, record: Mapping | str) -> None:
        """Append one record (a mapping, or its JSON text) and flush it to the file.

        Parameters
        ----------
        record : mapping or str
            The record; a string must be one line of JSON.
        """
        line = record if isinstance(record, str) else json.dumps(record)
        if "\n" in line:
            raise ValueError("a JSON-lines record must be one line")
        self._handle.write(line + "\n")
        self._handle.flush()

    def close(self) -> None:
        """Close the file (appending again needs :meth:`open`)."""
        if self._handle is not None:
            self._handle.close()
            self._handle = None

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class FolderClaim:
    """One run's hold on its output folder: the locked marker ``INCOMPLETE``.

    :meth:`check` refuses a folder another live run holds and tells what a run that did
    not finish left; :meth:`acquire` creates the folder if needed and locks the marker;
    :meth:`complete` puts the run's outputs in place and removes the marker;
    :meth:`release` lets go of a run that failed (the marker stays where the folder holds
    a partial run).

    Parameters
    ----------
    path : str or Path
        The folder.
    command : str
        The command writing it, named in the marker and in messages.
    option : str
        The option that named the folder, for messages.
    """

    def __init__(self, path: str | Path, command: str, option: str = "--out"):
        self.path = Path(path)
        self.command = command
        self.option = option
        self.marker = self.path / MARKER
        self.stale: dict[str, Any] | None = None  # what an unfinished earlier run left
        self._fd: int | None = None
        self._created = False

    @property
    def held(self) -> bool:
        """Whether this process holds the folder now."""
        return self._fd is not None

    def _read(self, fd: int) -> dict[str, Any]:
        os.lseek(fd, 0, os.SEEK_SET)
        text = os.read(fd, 65536).decode("utf-8", errors="replace")
        try:
            info = json.loads(text)
        except ValueError:
            info = None
        return info if isinstance(info, dict) else {}

    def _who(self, info: Mapping[str, Any]) -> str:
        parts = [str(info.get("command") or "a run")]
        if info.get("pid") is not None:
            parts.append(f"pid {info['pid']}")
        if info.get("started"):
            parts.append(f"started {info['started']}")
        return ", ".join(parts)

    def _refuse_held(self, info: Mapping[str, Any]) -> None:
        raise InputError(
            f"{self.option} {self.path}: another run ({self._who(info)}) is writing into "
            "this folder; wait for it to finish, or use another folder"
        )

    def check(self) -> dict[str, Any] | None:
        """Refuse the folder if another run holds it.

        Returns
        -------
        dict or None
            What the marker of an earlier run that did not finish says (its command, pid
            and start), None when the folder holds no unfinished run.
        """
        if self.held:
            return self.stale
        try:
            fd = os.open(self.marker, os.O_RDWR)
        except FileNotFoundError:
            return None
        except OSError as exc:
            raise InputError(
                f"{self.option} {self.path}: cannot open {MARKER}: {exc.strerror}"
            ) from None
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                self._refuse_held(self._read(fd))
            self.stale = self._read(fd)
            return self.stale
        finally:
            os.close(fd)  # also lets go of the lock taken to look

    def acquire(self) -> None:
        """Create the folder (with its parents) if needed and lock its marker.

        Raises
        ------
        InputError
            If another run holds the folder.
        """
        if self.held:
            return
        self._created = not self.path.exists()
        self.path.mkdir(parents=True, exist_ok=True)
        while True:
            fd = os.open(self.marker, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                info = self._read(fd)
                os.close(fd)
                self._undo_create()
                self._refuse_held(info)
            try:  # the holder may have finished (and removed it) while we waited to lock
                same = os.stat(self.marker).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        earlier = self._read(fd)
        if earlier and self.stale is None:
            self.stale = earlier
        if self.stale is not None:  # what the killed run had staged is of no use now
            for leftover in self.path.glob(f".*{files.STAGED_MARK}*"):
                leftover.unlink(missing_ok=True)
        info = {
            "command": self.command,
            "pid": os.getpid(),
            "host": os.uname().nodename,
            "started": datetime.datetime.now().isoformat(timespec="seconds"),
            "note": "this folder's run has not finished (running, killed or failed)",
        }
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, (json.dumps(info) + "\n").encode("utf-8"))
        self._fd = fd

    def complete(self) -> None:
        """The run finished: put its outputs in place, then remove the marker."""
        if not self.held:
            return
        try:
            files.commit_pending()
        except BaseException:
            self.release(keep=True)
            raise
        self.marker.unlink(missing_ok=True)
        self._close()
        self.stale = None

    def release(self, keep: bool = True) -> None:
        """Let go of a run that did not finish.

        Parameters
        ----------
        keep : bool
            Leave the marker: the folder holds a partial run (a history). Otherwise the
            folder is as before the run (nothing was put in place): the marker is removed
            unless an earlier unfinished run left it, and a folder this run created is
            removed when empty.
        """
        if not self.held:
            return
        if not keep and self.stale is None:
            self.marker.unlink(missing_ok=True)
        self._close()
        if not keep:
            self._undo_create()

    def _close(self) -> None:
        fd, self._fd = self._fd, None
        if fd is not None:
            os.close(fd)

    def _undo_create(self) -> None:
        if self._created:
            self._created = False
            with suppress(OSError):  # not empty: something else is in it now
                self.path.rmdir()

    def notice(self, what: str) -> None:
        """Say (a :class:`~hydroservo.errors.Notice`) that an earlier run into the folder
        did not finish, and ``what`` this run does about it."""
        if self.stale is not None:
            warnings.warn(
                f"{self.option} {self.path}: the run that wrote into it "
                f"({self._who(self.stale)}) did not finish ({MARKER}); {what}",
                Notice,
                stacklevel=3,
            )


@contextmanager
def claimed(
    path: str | Path | None, command: str, option: str = "--out"
) -> Iterator[FolderClaim | None]:
    """Hold an output folder for the block: refused if another run holds it, marked
    ``INCOMPLETE`` until the block ends, the files written inside put in place at its end
    (:func:`hydroservo.io.files.outputs`) and none of them if it raises.

    Parameters
    ----------
    path : str, Path or None
        The folder (created if needed; removed again if the block fails and it is empty);
        None: no folder (the block runs as it is, yielding None).
    command : str
        The command, named in the marker.
    option : str
        The option that named the folder, for messages.

    Yields
    ------
    FolderClaim
    """
    if path is None:
        yield None
        return
    claim = FolderClaim(path, command, option)
    options.output_folder(claim.path, option)
    claim.check()
    claim.acquire()
    claim.notice("this run replaces its files")
    try:
        with files.outputs(own=True):
            yield claim
    except BaseException:
        claim.release(keep=False)
        raise
    claim.complete()


def _option(key: str) -> str:
    return "--" + key.replace("_", "-")


def _shown(value: Any) -> str:
    text = json.dumps(plain(value), sort_keys=True) if not isinstance(value, str) else value
    return text if len(text) <= 60 else text[:57] + "..."


class RunFolder:
    """One run's folder and its ``run.json``: command, settings, fingerprint.

    Parameters
    ----------
    path : str or Path
        The folder.
    command : str
        The command that owns it (``"optimize"``, ``"montecarlo"``, ...).
    settings : dict
        Readable settings, keyed by option name without dashes (``max_evals`` for
        ``--max-evals``); JSON-ready.
    content : dict, optional
        For settings whose value names a file or object, what to hash instead of the
        value (the loaded machine, contour, ... so that a changed file is noticed).
    free : iterable of str
        Settings stored but allowed to differ on resume (they do not change the result).
    option : str
        The option that named the folder (``"--out"``, ``"--resume"``), for messages.
    """

    def __init__(
        self,
        path: str | Path,
        command: str,
        settings: dict[str, Any],
        content: Mapping[str, Any] | None = None,
        free: Iterable[str] = (),
        option: str = "--out",
    ):
        self.path = Path(path)
        self.command = command
        self.settings = dict(settings)
        self.free = frozenset(free)
        self.option = option
        content = dict(content or {})
        self.fingerprint = {
            key: digest(content.get(key, value)) for key, value in self.settings.items()
        }
        self.claim = FolderClaim(self.path, command, option)
        self._resuming = False

    @property
    def run_file(self) -> Path:
        """``run.json`` of this folder."""
        return self.path / RUN_FILE

    def file(self, name: str) -> Path:
        """A file of the run (``history.jsonl``, ...)."""
        return self.path / name

    @staticmethod
    def stored(
        path: str | Path, command: str | None = None, option: str = "--resume"
    ) -> dict[str, Any] | None:
        """What ``run.json`` in ``path`` holds (None if there is none).

        Parameters
        ----------
        path : str or Path
            The folder.
        command : str, optional
            Refuse a folder of another command.
        option : str
            The option that named the folder, for messages.

        Returns
        -------
        dict or None
            ``{"command", "settings", "fingerprint"}``.
        """
        run_file = Path(path) / RUN_FILE
        if not run_file.is_file():
            return None
        try:
            data = json.loads(run_file.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InputError(
                f"{option} {path}: {run_file.name} is unreadable or malformed "
                f"({type(exc).__name__})"
            ) from None
        if not (
            isinstance(data, dict)
            and isinstance(data.get("settings"), dict)
            and isinstance(data.get("fingerprint"), dict)
        ):
            raise InputError(
                f"{option} {path}: {run_file.name} is not a run description of this version"
            )
        if command is not None and data.get("command") != command:
            raise InputError(
                f"{option} {path}: holds a run of '{data.get('command')}', not of '{command}'"
            )
        return data

    def differences(self, stored: Mapping[str, Any]) -> list[str]:
        """Settings (keys) whose fingerprint differs from the stored run's."""
        theirs = stored["fingerprint"]
        keys = list(self.fingerprint) + [k for k in theirs if k not in self.fingerprint]
        return [k for k in keys if k not in self.free and self.fingerprint.get(k) != theirs.get(k)]

    def check(
        self, resume: bool, history: Iterable[str] = (), refuse_existing: bool = False
    ) -> dict[str, Any] | None:
        """Refuse, before anything is written, a run this folder cannot take.

        The folder must be writable (or creatable); a resume needs a stored run of the
        same command with the same settings; a fresh run into a folder of another run
        is refused unless its settings are the same (it then starts afresh), or, with
        ``refuse_existing``, whatever its settings (one line: use ``--resume`` or another
        folder).

        Parameters
        ----------
        resume : bool
            Continue the stored run.
        history : iterable of str
            Files that only a run writes: a folder holding one of them but no
            ``run.json`` is refused (its settings cannot be known).
        refuse_existing : bool
            Refuse a fresh run into a folder that holds any run (the convention of
            ``optimize``, ``calibrate`` and ``reproduce``).

        Returns
        -------
        dict or None
            The stored run, if any.
        """
        options.output_folder(self.path, self.option)
        self.claim.check()  # another run holds it: refused
        unfinished = f" (it did not finish: {MARKER})" if self.claim.stale is not None else ""
        stored = self.stored(self.path, option=self.option)
        if stored is None:
            if resume:
                raise InputError(f"{self.option} {self.path}: no run to resume (no {RUN_FILE})")
            for name in history:
                if self.file(name).exists():
                    raise InputError(
                        f"{self.option} {self.path}: holds {name} of a run "
                        f"without {RUN_FILE} (its settings are unknown); "
                        "use another folder"
                    )
            return None
        if stored.get("command") != self.command:
            raise InputError(
                f"{self.option} {self.path}: holds a run of "
                f"'{stored.get('command')}', not of '{self.command}'; "
                "use another folder"
            )
        if refuse_existing and not resume:
            raise InputError(
                f"{self.option} {self.path}: already holds a run of "
                f"'{self.command}'{unfinished}; use --resume to continue it, or another "
                "folder"
            )
        differ = self.differences(stored)
        if differ:
            key = differ[0]
            theirs = stored["settings"].get(key)
            ours = self.settings.get(key)
            if key in stored["settings"] and key in self.settings and plain(theirs) == plain(ours):
                what = f"the contents of {_shown(ours)} changed since the run was stored"
            elif isinstance(theirs, Mapping) and isinstance(ours, Mapping):
                a, b = plain(theirs), plain(ours)
                what = "; ".join(
                    f"{k}: stored {_shown(a.get(k, '(none)'))}, given {_shown(b.get(k, '(none)'))}"
                    for k in sorted(set(a) | set(b))
                    if a.get(k) != b.get(k)
                )
            else:
                what = f"stored {_shown(theirs)}, given {_shown(ours)}"
            also = f" (also {', '.join(_option(k) for k in differ[1:])})" if differ[1:] else ""
            advice = (
                "resume with the stored settings"
                if resume
                else f"the folder holds another run of '{self.command}'"
            )
            raise InputError(
                f"{self.option} {self.path}: {_option(key)} differs from the "
                f"stored run: {what}{also}; {advice}, or use another folder"
            )
        self._resuming = resume
        return stored

    def create(self) -> None:
        """Create the folder, hold it (marked ``INCOMPLETE`` until :meth:`finish`) and
        write ``run.json`` (after :meth:`check`).

        Raises
        ------
        InputError
            If another run holds the folder.
        """
        self.claim.acquire()
        # said once the run starts (a refusal after the check says nothing more)
        self.claim.notice("resuming it" if self._resuming else "this run starts afresh")
        data = {
            "command": self.command,
            "format": FORMAT,
            "settings": plain(self.settings),
            "fingerprint": self.fingerprint,
        }
        _write_atomically(self.run_file, json.dumps(data, indent=2) + "\n")

    def finish(self) -> None:
        """The run is complete: its outputs put in place, the folder's marker removed and
        the folder let go."""
        self.claim.complete()

    def release(self) -> None:
        """Let go of the folder after a run that did not finish (its marker stays: the
        folder holds a partial run, which ``--resume`` continues); nothing once
        :meth:`finish` has run."""
        self.claim.release(keep=True)
