"""What every ``lsqi-prep`` command shares: exit codes and the mapping of errors to them.

Library errors become a one-line message on stderr, never a traceback (set
``LSQI_PREP_DEBUG=1`` to see one for an internal error).
"""

from __future__ import annotations

import functools
import os
import sys

import click

from ..errors import LsqiError

#: 0 success, 1 findings (validate, check), 2 bad input or usage, 3 internal error.
EXIT_OK, EXIT_FINDINGS, EXIT_INPUT, EXIT_INTERNAL = 0, 1, 2, 3


def _fail(message: str, code: int) -> None:
    click.echo(f"lsqi-prep: error: {message}", err=True)
    sys.exit(code)


def guarded(fn):
    """Map library errors to exit 2 and anything unexpected to exit 3, without a traceback."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except (click.exceptions.Exit, click.ClickException, click.Abort, SystemExit):
            raise
        except LsqiError as e:
            _fail(str(e), e.exit_code)
        except (OSError, UnicodeDecodeError) as e:
            _fail(str(e), EXIT_INPUT)
        except KeyboardInterrupt:
            _fail("interrupted", 130)
        except Exception as e:  # an internal error: say so plainly
            if os.environ.get("LSQI_PREP_DEBUG"):
                raise
            _fail(
                f"internal error: {type(e).__name__}: {e} (rerun with LSQI_PREP_DEBUG=1 for a "
                "traceback, and please report it)",
                EXIT_INTERNAL,
            )

    return wrapper
