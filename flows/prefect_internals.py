"""Every use of Prefect's non-public API, in one place.

Leonid needs three things Prefect has no public API for:

* a temporary local server that worker processes can share (the ephemeral-mode
  ``prefect.server.api.server.SubprocessASGIServer``; Prefect starts one per process on
  its own, which costs 5-10 s per Dask worker), guarded from the moment its process is
  spawned (``_run_uvicorn_command``), so it dies with the parent even on SIGKILL;
* draining the run-log and event queues (``prefect.logging.handlers.APILogWorker`` and
  ``prefect.events.worker.EventsWorker``) before that server stops, so the logs arrive
  and Prefect's exit handlers do not retry for a minute against a stopped server.

These names and signatures were checked against the Prefect versions pyproject.toml allows
(``prefect>=3.9,<3.10``); raise that bound only after tests/test_prefect_server.py and
tests/test_safe_defaults.py pass on the new version.
"""

from __future__ import annotations

from collections.abc import Callable


def start_temporary_server(startup_timeout_s: float, on_spawn: Callable[[int], object]):
    """Start Prefect's subprocess API server; ``on_spawn(pid)`` is called as soon as its
    process exists (e.g. to start a watchdog) and its results are kept in ``server.guards``.
    Returns the started server (``api_url``, ``stop()``); on failure it is stopped, the
    guards are handed to the caller through the exception's ``guards`` attribute."""
    from prefect.server.api.server import SubprocessASGIServer

    guards: list = []

    class GuardedServer(SubprocessASGIServer):
        def _run_uvicorn_command(self):
            proc = super()._run_uvicorn_command()
            guards.append(on_spawn(proc.pid))
            return proc

    server = GuardedServer()
    try:
        server.start(timeout=int(startup_timeout_s))
        if not guards:  # an instance Prefect had created for the same port: guard it now
            guards.append(on_spawn(server.server_process.pid))
    except BaseException as exc:
        exc.guards = guards  # type: ignore[attr-defined]
        server.stop()
        raise
    server.guards = guards
    return server


def drain_queues(timeout_s: float = 10.0) -> None:
    """Send queued run logs and events to the API now."""
    import inspect

    from prefect.events.worker import EventsWorker
    from prefect.logging.handlers import APILogWorker
    from prefect.utilities.asyncutils import run_coro_as_sync

    async def drain():
        for worker in (APILogWorker, EventsWorker):
            try:
                result = worker.drain_all(timeout=timeout_s)
                if inspect.isawaitable(result):
                    await result
            except RuntimeError:  # never started
                pass

    run_coro_as_sync(drain())
