"""The one exception type for bad input, so the CLI can print it and exit with status 2."""

__all__ = ["InputError"]


class InputError(ValueError):
    """Bad user input: an unknown or missing key, an invalid value, an unreadable file.

    The message names what is wrong and where (file, line or key) in one line.
    """
