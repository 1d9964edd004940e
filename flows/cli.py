"""The ``leonid`` command line: one subcommand per pipeline stage.

Subcommands live in :mod:`flows.commands` (one module each, auto-discovered).

Errors (validated before any server, cluster or stage starts where possible): one line
``leonid CMD: error: <what is wrong>`` on stderr and

* exit status 2 -- usage errors: bad or inconsistent arguments (argparse, or
  :class:`leonid_core.errors.UsageError`);
* exit status 1 -- data errors: a :class:`leonid_core.errors.LeonidError` (or a
  ``ValueError`` / ``OSError`` from the libraries) while reading inputs or computing;
* exit status 4 -- completed with exclusions: N of the run's M objects could not be
  processed (each listed with its stage and reason; the command prints
  ``N of M objects excluded (see OUT/exclusions.csv)``): backtest, forecast, ingest, stage;
* exit status 130 -- interrupted (Ctrl-C).

No traceback is printed unless ``--debug`` is given (before or after the subcommand).
Commands may define further statuses (``leonid cb``: 3 = not converged; ``leonid trigger
--wait``: 3 = not finished). All of them: :mod:`flows.commands._exit`.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from flows import commands
from flows.commands._exit import EXIT_DATA, EXIT_EXCLUDED, EXIT_INTERRUPTED, EXIT_USAGE  # noqa: F401


class LeonidArgumentParser(argparse.ArgumentParser):
    """argparse with one-line errors: ``leonid CMD: error: ...`` (exit 2), no usage dump."""

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = LeonidArgumentParser(
        prog="leonid",
        description="Satellite lifetime prediction and backtesting (see README.md).",
    )
    parser.add_argument("--debug", action="store_true", help="print the traceback of an error")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=LeonidArgumentParser)
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        module.register(sub)
    for p in sub.choices.values():
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                       help="print the traceback of an error")
    return parser


def main(argv: list[str] | None = None) -> int:
    from leonid_core.errors import LeonidError, UsageError

    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    prog = f"leonid {args.command}"
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001 - one line per error; traceback only with --debug
        if args.debug:
            import traceback

            traceback.print_exc()
        status = EXIT_USAGE if isinstance(exc, UsageError) else EXIT_DATA
        print(f"{prog}: error: {_message(exc)}", file=sys.stderr)
        if not isinstance(exc, (LeonidError, ValueError, OSError)) and not args.debug:
            print(f"{prog}: (unexpected {type(exc).__name__}; rerun with --debug for the traceback)",
                  file=sys.stderr)
        return status
    finally:
        from tasks.progress import progress_enabled

        progress_enabled(False)


def _message(exc: BaseException) -> str:
    """The error's message on one line (multi-line messages joined with ' | ')."""
    text = str(exc).strip() or type(exc).__name__
    if isinstance(exc, OSError) and exc.filename and str(exc.filename) not in text:
        text = f"{exc.filename}: {text}"
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return " | ".join(lines)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
