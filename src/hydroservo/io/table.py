"""A measured table's header and the cells of the columns asked for.

The file is CSV (comma, semicolon or tab separated, quoted cells allowed) or a whitespace
table (columns separated by runs of spaces), told apart by its header line: the first
line that is not blank or a ``#`` comment. Only the columns asked for are kept, so a
logger's file of fifty columns, text among them (a machining stage, a tool's state),
is read for the few the tool uses.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from hydroservo.errors import InputError
from hydroservo.io import files
from hydroservo.io.data_files import check_data_file_size

__all__ = ["Table", "header_listing", "read_table", "table_rows"]

DELIMITERS = (",", ";", "\t")
MAX_LISTED = 60  # header names listed in a message


@dataclass(frozen=True)
class Table:
    """The chosen columns of a table, as text.

    Attributes
    ----------
    path : Path
    header : list of str
        Every column's name, as in the file (stripped).
    header_line : int
    cells : dict
        ``{column name: [cell, ...]}`` for the columns asked for, one cell per data row.
    lines : list of int
        Each data row's line in the file.
    delimiter : str
        ``","``, ``";"``, ``"\\t"`` or ``"whitespace"``.
    """

    path: Path
    header: list[str]
    header_line: int
    cells: dict[str, list[str]]
    lines: list[int]
    delimiter: str


def header_listing(header: list[str]) -> str:
    """The header's names for a message (the first ``MAX_LISTED``)."""
    shown = [repr(n) for n in header[:MAX_LISTED]]
    more = len(header) - MAX_LISTED
    return ", ".join(shown) + (f", ... ({more} more)" if more > 0 else "")


def _delimiter(line: str) -> str:
    for d in DELIMITERS:
        if d in line:
            return d
    return "whitespace"


def table_rows(text: str, delimiter: str, path: Path) -> Iterator[tuple[int, list[str]]]:
    """The non-blank, non-comment rows of a table's text with their line numbers.

    Parameters
    ----------
    text : str
        The file's text.
    delimiter : str
        A CSV delimiter, or ``"whitespace"``.
    path : Path
        The file, for messages.

    Yields
    ------
    tuple of (int, list of str)
        The line number (from 1) and the row's cells.

    Raises
    ------
    InputError
        For a malformed CSV row, naming its line.
    """
    lines = io.StringIO(text, newline="")
    if delimiter == "whitespace":
        for number, line in enumerate(lines, 1):
            if line.strip() and not line.lstrip().startswith("#"):
                yield number, line.split()
        return
    reader = csv.reader(lines, delimiter=delimiter)
    while True:
        try:
            row = next(reader)
        except StopIteration:
            return
        except csv.Error as exc:
            raise InputError(f"{path}: line {reader.line_num}: malformed CSV: {exc}") from None
        if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#"):
            yield reader.line_num, row


def read_table(path: str | Path, wanted: list[str], what: str = "measurement") -> Table:
    """Read a table's header and the cells of the columns ``wanted``.

    Parameters
    ----------
    path : str or Path
    wanted : list of str
        Column names, as in the header.
    what : str
        What the file is, for messages.

    Returns
    -------
    Table

    Raises
    ------
    InputError
        One line: an empty file; a column not in the header (the header's names listed);
        a name the header has twice; a row with too few cells.
    """
    path = Path(path)
    check_data_file_size(path, what)
    text = files.read_text(path, "table")
    start = next(
        (line for line in text.splitlines() if line.strip() and not line.startswith("#")), ""
    )
    delimiter = _delimiter(start)
    rows = table_rows(text, delimiter, path)
    first = next(rows, None)
    if first is None:
        raise InputError(f"{path}: empty file: expected a header row naming the columns")
    header_line, names = first
    header = [n.strip() for n in names]
    index = {}
    for name in wanted:
        if name not in header:
            raise InputError(
                f"{path}: line {header_line}: no column {name!r}; the file's columns are "
                f"{header_listing(header)}"
            )
        if header.count(name) > 1:
            raise InputError(f"{path}: line {header_line}: the header names {name!r} twice")
        index[name] = header.index(name)
    cells: dict[str, list[str]] = {name: [] for name in wanted}
    lines = []
    need = max(index.values(), default=-1) + 1
    for number, row in rows:
        if len(row) < need:
            raise InputError(
                f"{path}: line {number}: {len(row)} cells, but column "
                f"{header[need - 1]!r} is number {need}"
            )
        for name, i in index.items():
            cells[name].append(row[i])
        lines.append(number)
    return Table(path, header, header_line, cells, lines, delimiter)
