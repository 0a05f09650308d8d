"""The ``hydroservo`` command line: one small module per command (parse, call the
library, print).

Bad input (unknown key, invalid value, unreadable file) prints one line naming the
problem and exits with status 2, never a traceback.
"""

from __future__ import annotations

import sys
from contextlib import contextmanager

import typer

from hydroservo.cli import (  # noqa: F401  (each module registers its command)
    accept,
    anticipate,
    calibrate,
    circle,
    commission,
    compare,
    evaluate,
    experiment,
    identify,
    margins,
    montecarlo,
    optimize,
    plan,
    reproduce,
    response,
    sensitivity,
    tune,
)
from hydroservo.cli.common import app
from hydroservo.errors import InputError, SearchFailed, WorkersLost


def report_error(message: str) -> None:
    """Print one line ``error: MESSAGE`` to standard error, literally (no markup)."""
    text = " ".join(str(message).split())
    sys.stderr.write(f"error: {text}\n")
    sys.stderr.flush()


@contextmanager
def printed_notices():
    """Route every warning of the command (:func:`hydroservo.io.warning_lines.routed`): a library
    :class:`~hydroservo.errors.Notice` as one line ``notice: MESSAGE``, hydroservo's
    other warnings as ``warning: MESSAGE``, each once; numerical warnings of numpy,
    scipy, control, numba... are not shown (``HYDROSERVO_WARNINGS=show`` shows them as
    ``warning:`` lines, ``=error`` makes them errors)."""
    from hydroservo.io.warning_lines import routed

    with routed():
        yield


_command = None


def command():
    """The click command of the app, built once per process: typer builds it from the
    commands' signatures, which costs ~40 ms, so a process (or a test suite) running
    many commands does not pay it for each."""
    global _command
    if _command is None:
        _command = typer.main.get_command(app)
    return _command


def main(argv: list[str] | None = None) -> int:
    """Console entry point: run the app, turning bad input into one line and status 2.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: ``sys.argv[1:]``); tests pass them to run in-process.

    Returns
    -------
    int
        The exit status (also passed to ``sys.exit`` when run as a command).
    """
    from typer._click import exceptions as click_errors  # typer >= 0.29 vendors click

    from hydroservo.io.files import outputs

    try:
        # every file the command writes is put in place when it succeeds, none if it fails
        with printed_notices(), outputs(commit_on=(typer.Exit,)):
            code = command()(args=argv, prog_name="hydroservo", standalone_mode=False)
        code = code if isinstance(code, int) else 0
    except typer.Exit as exc:
        code = exc.exit_code
    except (typer.Abort, KeyboardInterrupt):
        report_error("aborted")
        code = 130
    except click_errors.NoArgsIsHelpError as exc:
        sys.stdout.write(exc.ctx.get_help() + "\n")
        code = 0
    except click_errors.ClickException as exc:
        report_error(exc.format_message())
        code = 2
    except InputError as exc:
        report_error(str(exc))
        code = 2
    except WorkersLost as exc:  # not bad input: the workers were lost mid-run
        report_error(str(exc))
        code = 3
    except SearchFailed as exc:  # not bad input: the search found nothing acceptable
        report_error(str(exc))
        code = 1
    except OSError as exc:
        report_error(str(exc))
        code = 2
    if argv is None:
        sys.exit(code)
    return code
