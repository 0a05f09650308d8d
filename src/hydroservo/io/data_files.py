"""Measured data files (identify's measurements, circular tests): their size limit.

A data file is read whole into memory before its samples are parsed; a file larger than
``MAX_DATA_FILE_BYTES`` is refused before a byte of it is read, with the limit named, so
that a mistaken file (a whole day's log, a video) cannot take the machine's memory.
"""

from __future__ import annotations

from pathlib import Path

from hydroservo.errors import InputError

__all__ = ["MAX_DATA_FILE_BYTES", "check_data_file_size"]

MAX_DATA_FILE_BYTES = 64 * 1024 * 1024  # 64 MiB: about a million rows of a dozen columns


def _megabytes(size: int) -> str:
    return f"{size / 1024 / 1024:.3g} MB"


def check_data_file_size(path: str | Path, what: str, limit: int = MAX_DATA_FILE_BYTES) -> None:
    """Refuse a data file larger than ``limit`` bytes (a missing file is left to the
    reader, which names it).

    Parameters
    ----------
    path : str or Path
    what : str
        What the file is, for the message ("measurement", "circular-test data").
    limit : int
        The largest size accepted, bytes.

    Raises
    ------
    InputError
        ``PATH: 220 MB is more than the 64 MB a measurement file may have ...``.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
    except OSError:
        return
    if path.is_file() and size > limit:
        raise InputError(
            f"{path}: {_megabytes(size)} is more than the {_megabytes(limit)} a {what} file "
            f"may have (it is read whole): keep the rows of the experiment itself, or "
            f"log at a lower rate"
        )
