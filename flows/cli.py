"""The ``leonid`` command line: one subcommand per pipeline stage.

Subcommands live in :mod:`flows.commands` (one module each, auto-discovered).
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

from flows import commands


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="leonid",
        description="Satellite lifetime prediction and backtesting (see README.md).",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{commands.__name__}.{info.name}")
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError) as exc:  # domain errors carry a clear message
        print(f"leonid {args.command}: error: {exc}", file=sys.stderr)
        return 1
    finally:
        from tasks.progress import progress_enabled

        progress_enabled(False)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
