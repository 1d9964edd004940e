"""A child process that must not outlive its parent: the temporary Prefect server.

The temporary server :func:`flows.runtime.prefect_api` starts is a subprocess of the
``leonid`` process. A normal exit, an exception or Ctrl-C stops it (``server.stop()``), but a
SIGKILL (or an OOM kill) of ``leonid`` runs no cleanup: the server would be reparented and
keep running. :func:`guard` starts a small watchdog process (``python -m flows.watchdog
PARENT CHILD``, in its own session so terminal signals do not reach it) that polls every
0.2 s: when the parent is gone (the watchdog's parent pid changes, i.e. it was reparented),
it sends SIGTERM to the child, then SIGKILL after :data:`GRACE_S`; when the child is gone,
it exits. On Linux the watchdog also asks the kernel for SIGTERM when its parent dies
(``PR_SET_PDEATHSIG``), which only shortens the reaction to a signal handler run.

The guarding process stops the watchdog (:meth:`Guard.stop`) before it stops the child
normally, so the watchdog never acts on a reused pid.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

POLL_S = 0.2
GRACE_S = 5.0

__all__ = ["GRACE_S", "Guard", "guard", "main"]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _terminate(pid: int) -> None:
    try:
        os.kill(pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    deadline = time.monotonic() + GRACE_S
    while time.monotonic() < deadline:
        if not _alive(pid):
            return
        time.sleep(0.05)
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def _parent_death_signal() -> None:
    """Linux: get SIGTERM when the parent dies (no-op elsewhere)."""
    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        pr_set_pdeathsig = 1
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, int(signal.SIGTERM), 0, 0, 0)
    except (OSError, AttributeError):
        pass


def main(argv: list[str] | None = None) -> int:
    """``python -m flows.watchdog PARENT_PID CHILD_PID``: kill CHILD when PARENT dies."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2 or not all(a.isdigit() for a in args):
        print("usage: python -m flows.watchdog PARENT_PID CHILD_PID", file=sys.stderr)
        return 2
    parent, child = int(args[0]), int(args[1])
    parent_gone = False

    def on_term(signum, frame):  # parent-death signal (Linux) or an explicit stop
        nonlocal parent_gone
        parent_gone = os.getppid() != parent

    signal.signal(signal.SIGTERM, on_term)
    _parent_death_signal()
    while True:
        if parent_gone or os.getppid() != parent:
            _terminate(child)
            return 0
        if not _alive(child):
            return 0
        time.sleep(POLL_S)


class Guard:
    """A running watchdog for ``child_pid`` (see module docstring)."""

    def __init__(self, child_pid: int):
        self.child_pid = int(child_pid)
        self.process = subprocess.Popen(
            [sys.executable, "-m", "flows.watchdog", str(os.getpid()), str(self.child_pid)],
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )

    def stop(self) -> None:
        """Stop the watchdog without touching the child (the caller stops it)."""
        if self.process.poll() is None:
            self.process.kill()
        self.process.wait()


def guard(child_pid: int) -> Guard:
    """Start a watchdog that kills ``child_pid`` if this process dies first."""
    return Guard(child_pid)


if __name__ == "__main__":
    sys.exit(main())
