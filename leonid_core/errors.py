"""The one base class of Leonid's domain errors.

Every error that means "the input or the request cannot be processed as given" (bad data
in a file, a date outside the space-weather coverage, an object that cannot be
forecast, ...) derives from :class:`LeonidError`, so the ``leonid`` command catches it in
one place and prints one line ``leonid CMD: error: <message>`` with exit status 1 (data
errors); usage errors -- bad command-line arguments -- exit with 2 (argparse).
Subclasses may also derive from a builtin (``ValueError``, ``RuntimeError``) so existing
``except ValueError`` callers keep working.

The message must say what was wrong and where (file and line, object, date, parameter).
"""

from __future__ import annotations


class LeonidError(Exception):
    """A domain error with a one-line, user-facing message (exit status 1 in the CLI)."""


class InputDataError(LeonidError, ValueError):
    """Input data (a file, a table, an index) that cannot be used; the message names it."""


class UsageError(LeonidError, ValueError):
    """A request that is inconsistent as given (exit status 2 in the CLI), found after
    argument parsing (e.g. two options that exclude each other, an object id not in the
    histories index)."""
