"""Terminal progress of long runs (rich): one bar per stage with objects done / total,
elapsed time and ETA, on stderr (stdout stays for tables and ``--json``).

Off by default (library use and tests); the ``leonid`` commands turn it on unless
``--quiet`` or ``--json`` is given. :func:`announce` prints a line (the output folder,
the temporary Prefect server's UI address) under the same switch.
"""

from __future__ import annotations

import contextlib
import sys
import threading

_STATE = {"enabled": False}
_LOCK = threading.Lock()


def progress_enabled(flag: bool | None = None) -> bool:
    """Set (when ``flag`` is given) and return whether progress is shown."""
    if flag is not None:
        _STATE["enabled"] = bool(flag)
    return _STATE["enabled"]


def announce(message: str) -> None:
    """Print one status line on stderr when progress is on."""
    if _STATE["enabled"]:
        print(message, file=sys.stderr, flush=True)


class _NoBar:
    def advance(self, n: int = 1) -> None:
        pass


class _Bar:
    def __init__(self, progress, task):
        self._p, self._t = progress, task

    def advance(self, n: int = 1) -> None:
        with _LOCK:
            self._p.advance(self._t, n)


@contextlib.contextmanager
def stage_progress(stage: str, total: int, unit: str = "objects"):
    """Context manager yielding an object with ``advance(n)``: a rich bar ``stage  done/total
    unit  elapsed  ETA`` on stderr while progress is on and ``total > 0``, else a no-op."""
    if not _STATE["enabled"] or total <= 0:
        yield _NoBar()
        return
    from rich.console import Console
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                               TimeRemainingColumn)

    progress = Progress(TextColumn(f"{stage:<10}"), BarColumn(), MofNCompleteColumn(), TextColumn(unit),
                        TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                        console=Console(stderr=True), transient=False)
    with progress:
        task = progress.add_task(stage, total=total)
        yield _Bar(progress, task)
