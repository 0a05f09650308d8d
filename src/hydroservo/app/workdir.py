"""The one folder the tuner's page reads and writes files in (``hydroservo tune --workdir``).

The page is driven over a websocket; whatever it asks for is a name typed into a field, so
every name is checked here before the file system is touched:

- a name is relative to the working folder: an absolute path, a ``..`` part, or a name
  that resolves (through a link) outside the folder is refused, with one message whatever
  exists out there;
- design files end in ``.toml`` (a shipped name such as ``A`` is read from the package);
- a write never replaces a file without being told to (:class:`WouldOverwrite` names the
  files; the page asks, then writes with ``overwrite=True``), and goes to a temporary
  name in the same folder, renamed into place once every file of the write is written;
- at most one new folder is made (the export's), inside an existing one: never a chain;
- errors name the file as typed and what is wrong with it, never what the file holds
  (a design file's own errors are for ``hydroservo margins --design NAME`` to show).
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path

from hydroservo.errors import InputError
from hydroservo.io.files import read_toml, shipped_names
from hydroservo.model.design import Design, load_design

__all__ = ["WorkingFolder", "WouldOverwrite", "MAX_DESIGN_BYTES"]

MAX_DESIGN_BYTES = 1_000_000  # a design file is a few hundred bytes: larger is not one


class WouldOverwrite(InputError):
    """A write would replace files that exist; nothing was written.

    Attributes
    ----------
    names : list of str
        The files that exist, relative to the working folder.
    """

    def __init__(self, message: str, names: Sequence[str]):
        super().__init__(message)
        self.names = list(names)


class WorkingFolder:
    """The folder every file the page reads or writes lies in.

    Parameters
    ----------
    root : str or Path, optional
        An existing folder (default: the current directory).

    Raises
    ------
    InputError
        ``root`` is not an existing folder.
    """

    def __init__(self, root: str | Path | None = None):
        root = Path.cwd() if root is None else Path(root)
        if not root.is_dir():
            raise InputError(f"--workdir {root}: not an existing folder")
        self.root = root.resolve()

    def __repr__(self) -> str:
        return f"WorkingFolder({str(self.root)!r})"

    # --- names --------------------------------------------------------------------------

    def path(self, name: str | Path, action: str) -> Path:
        """The absolute path of ``name``, a name relative to the working folder.

        Raises
        ------
        InputError
            An empty name, an absolute path, a ``..`` part, or a name that resolves
            outside the folder (one message for all of them: nothing outside is looked at
            to tell them apart).
        """
        text = str(name).strip()
        if not text:
            raise InputError(f"{action}: give a file name (relative to the working folder)")
        if any(ord(character) < 32 or ord(character) == 127 for character in text):
            raise InputError(f"{action}: the name holds a control character: type a file name")
        relative = Path(text)
        refused = (
            relative.is_absolute()
            or relative.anchor != ""
            or ".." in relative.parts
            or text.startswith("~")
        )
        if not refused:
            resolved = (self.root / relative).resolve()
            refused = not resolved.is_relative_to(self.root)
        if refused:
            raise InputError(
                f"{action}: {text!r} is not a name inside the working folder (give a name "
                "relative to it: no absolute path, no '..', no link out of it)"
            )
        return resolved

    def shown(self, path: Path) -> str:
        """``path`` as the page shows it: relative to the working folder."""
        relative = path.relative_to(self.root)
        return str(relative) if relative.parts else "."

    # --- reading ------------------------------------------------------------------------

    def read_design(self, name: str | Path, action: str = "load", convert=None) -> Design:
        """The design of a shipped name (``A``, ``B``) or of a ``.toml`` file in the folder.

        ``convert``: what makes a design of the file's values (or of a shipped name),
        e.g. an SI drive machine's ``as_drive_design``; default the paper's Design.

        Raises
        ------
        InputError
            A name the folder refuses (:meth:`path`), not a ``.toml`` name, no such file,
            not a regular file, larger than ``MAX_DESIGN_BYTES``, or not a design file;
            the message never quotes the file.
        """
        text = str(name).strip()
        shipped = shipped_names("designs")
        if text in shipped:
            return load_design(text) if convert is None else self._converted(convert, text, action)
        path = self.path(text, action)
        names = ", ".join(shipped)
        if path.suffix.lower() != ".toml":
            raise InputError(
                f"{action}: {text}: give a design file ending in .toml, or a shipped name ({names})"
            )
        try:
            info = path.stat()
        except FileNotFoundError:
            raise InputError(
                f"{action}: {text}: no such file in the working folder, and not a shipped "
                f"design name ({names})"
            ) from None
        except OSError as exc:
            raise InputError(f"{action}: {text}: cannot read it ({exc.strerror})") from None
        if not stat.S_ISREG(info.st_mode):
            raise InputError(f"{action}: {text}: not a file")
        if info.st_size > MAX_DESIGN_BYTES:
            raise InputError(
                f"{action}: {text}: larger than {MAX_DESIGN_BYTES:,} bytes: not a design file"
            )
        why = f"`hydroservo margins --design {text}` names the problem"
        try:
            data = read_toml(path)
        except InputError:  # its message may quote the file
            raise InputError(f"{action}: {text}: not a UTF-8 TOML file ({why})") from None
        if convert is not None:
            return self._converted(convert, data, action, text)
        try:
            return Design.from_mapping(data, source=text)
        except InputError:  # its message quotes values of the file
            raise InputError(f"{action}: {text}: not a valid design file ({why})") from None

    @staticmethod
    def _converted(convert, values, action: str, text: str | None = None):
        """``convert(values)``; its InputError as one line naming the design (a key the
        controller does not know, a value out of its range), never the file's values."""
        text = values if text is None else text
        try:
            return convert(values)
        except InputError as exc:
            key = str(exc).partition("key '")[2].partition("'")[0]
            what = f" (key '{key}')" if key else ""
            raise InputError(
                f"{action}: {text}: not a design of this machine's controller{what}"
            ) from None

    # --- writing ------------------------------------------------------------------------

    def file(self, name: str | Path, action: str, suffix: str) -> Path:
        """The path a file named ``name`` (ending in ``suffix``) is written to: in an
        existing folder inside the working folder, not a folder itself.

        Raises
        ------
        InputError
            A name the folder refuses, another suffix, a folder that does not exist.
        """
        path = self.path(name, action)
        text = str(name).strip()
        if path.suffix.lower() != suffix:
            raise InputError(f"{action}: {text}: give a file name ending in {suffix}")
        if path.is_dir():
            raise InputError(f"{action}: {text} is a folder; give a file name such as x{suffix}")
        if not path.parent.is_dir():
            raise InputError(
                f"{action}: folder {self.shown(path.parent)} does not exist in the working "
                "folder (the tuner makes no folders for a file)"
            )
        return path

    def folder(self, name: str | Path, action: str) -> tuple[Path, bool]:
        """The folder named ``name`` (empty: the working folder itself), and whether it
        must be made: one new folder inside an existing one, never a chain of them.

        Raises
        ------
        InputError
            A name the folder refuses, a file, a folder whose parent does not exist.
        """
        text = str(name).strip()
        path = self.root if text in ("", ".") else self.path(text, action)
        if path.exists():
            if not path.is_dir():
                raise InputError(f"{action}: {text} is a file, not a folder")
            return path, False
        if not path.parent.is_dir():
            raise InputError(
                f"{action}: folder {self.shown(path.parent)} does not exist in the working "
                "folder (the tuner makes one new folder, not a chain of them)"
            )
        return path, True

    def write(
        self,
        files: Sequence[tuple[Path, Callable[[Path], None]]],
        action: str,
        overwrite: bool = False,
    ) -> list[Path]:
        """Write files (paths from :meth:`file` or in a :meth:`folder`), each with its
        writer ``write(path)`` called on a temporary name in the same folder; the files
        are renamed into place once every one is written.

        Raises
        ------
        WouldOverwrite
            Some of the files exist and ``overwrite`` is False; nothing is written.
        """
        existing = [self.shown(path) for path, _ in files if os.path.lexists(path)]
        if existing and not overwrite:
            raise WouldOverwrite(
                f"{action}: {', '.join(existing)} exists in the working folder", existing
            )
        written: list[tuple[Path, Path]] = []
        made: list[Path] = []
        done = False
        try:
            for path, writer in files:
                if not path.parent.is_dir():  # an export's one new folder
                    path.parent.mkdir()
                    made.append(path.parent)
                handle, partial = tempfile.mkstemp(
                    dir=path.parent, prefix=f".{path.stem}-", suffix=path.suffix
                )
                os.close(handle)
                written.append((Path(partial), path))
                writer(Path(partial))
            for partial, path in written:
                os.replace(partial, path)
            done = True
        finally:
            for partial, _ in written:
                with contextlib.suppress(FileNotFoundError):
                    partial.unlink()
            if not done:
                for folder in made:
                    with contextlib.suppress(OSError):
                        folder.rmdir()
        return [path for _, path in written]
