"""How flows run: Prefect settings, the API they talk to, task runners and executors.

Importing this module does not import Prefect (settings must be in the environment
before Prefect is first imported). Typical use in a ``leonid`` subcommand::

    from flows import runtime
    runtime.configure_prefect_env()            # before any flow module is imported
    from flows.backtest import backtest_flow, backtest   # flow + its executor-level impl
    summary = runtime.run_flow(backtest_flow, dict(...), impl=backtest,
                               runner="dask", no_prefect=args.no_prefect)

The API
-------
* If a Prefect API is configured (``PREFECT_API_URL`` in the environment or the active
  profile), flows report to it (a long-lived server or Prefect Cloud; ``leonid serve``).
* Otherwise :func:`prefect_api` starts ONE temporary local server -- the same
  subprocess server Prefect's ephemeral mode starts, with its SQLite database under
  ``PREFECT_HOME`` -- and exports its URL in ``PREFECT_API_URL`` so Dask worker
  processes inherit it. Without that, every Dask worker process starts its own
  ephemeral server (~5-10 s each, all writing the same SQLite file): measured on this
  2-core box, 8 trivial tasks took 40 s instead of 10 s.

Task runners (:func:`make_task_runner`): ``dask`` (prefect-dask ``DaskTaskRunner`` on a
``distributed.LocalCluster`` of worker *processes*, one thread each, n_workers = CPU
count; or an existing scheduler via ``dask_address`` / ``$LEONID_DASK_ADDRESS``),
``thread`` (Prefect's ``ThreadPoolTaskRunner``) and ``none`` (a one-thread pool: tasks run
one after another in the flow process, still recorded by Prefect).

Gotchas (measured/observed with Prefect 3.9, prefect-dask 0.3.7, distributed 2026.11):

* A script that runs a flow on the Dask runner needs ``if __name__ == "__main__":`` --
  LocalCluster starts its workers with ``spawn``, which re-imports the main module.
* Steps shipped to Dask workers are pickled by reference: define them at module level
  in importable modules (``tasks/...``), not in a flow file loaded by path.
* Prefect's per-task cost is ~5 ms on the thread runner but ~0.15 s wall (0.3-0.5 s of
  worker time under CPU load) on Dask on a 2-core box; threads give no speed-up for the
  propagator (GIL-bound), Dask worker processes do. Batch objects per task accordingly
  (``batch_size``; bench/orchestration_overhead.py).

Executors: stage flows are written once against an executor --
:class:`PrefectExecutor` (inside a Prefect flow: tasks submitted to the flow's task runner,
progress artefacts, failures collected) or :class:`DirectExecutor` (``--no-prefect``: the
same cached steps called directly, sequentially or on a local process pool).
"""

from __future__ import annotations

import contextlib
import math
import os
import pathlib
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

#: stage names ``--refresh`` accepts (defined once, with the flows' RefreshStage type)
from leonid_core.backtest.scenarios import REFRESH_STAGES

DASK_ADDRESS_ENV = "LEONID_DASK_ADDRESS"
RUNNER_ENV = "LEONID_RUNNER"
WORKERS_ENV = "LEONID_WORKERS"
DASHBOARD_ENV = "LEONID_DASK_DASHBOARD"
#: The local Dask cluster's dashboard listens on the loopback interface only, unless
#: ``$LEONID_DASK_DASHBOARD`` asks otherwise (``HOST:PORT``, ``:PORT`` for every interface, or
#: ``off``).
DEFAULT_DASHBOARD_ADDRESS = "127.0.0.1:8787"
RUNNER_KINDS = ("dask", "thread", "none")


# --------------------------------------------------------------------------- settings
def default_prefect_home() -> pathlib.Path:
    """Leonid's own PREFECT_HOME: ``platformdirs.user_data_dir("leonid")/prefect``."""
    import platformdirs

    return pathlib.Path(platformdirs.user_data_dir("leonid")) / "prefect"


def configure_prefect_env(*, quiet: bool = True, prefect_home: str | os.PathLike | None = None
                          ) -> dict[str, str]:
    """Set Prefect/Dask environment defaults; call before Prefect is first imported.

    * ``PREFECT_HOME``: ``prefect_home`` if given; else, when the user has no Prefect
      configuration (no ``PREFECT_HOME``, no ``PREFECT_API_URL``, no ``~/.prefect``),
      :func:`default_prefect_home` -- so Leonid's run history never mixes with other
      projects'. An existing user configuration is respected.
    * ``PREFECT_SERVER_ANALYTICS_ENABLED=false`` (no telemetry from the local server).
    * ``quiet``: console shows warnings only (``PREFECT_LOGGING_HANDLERS_CONSOLE_LEVEL``,
      ``DASK_LOGGING__DISTRIBUTED``); INFO run logs still go to the API and the UI.

    Existing environment values always win. Returns the variables this call set.
    """
    import sys

    wanted: dict[str, str] = {"PREFECT_SERVER_ANALYTICS_ENABLED": "false"}
    if prefect_home is not None:
        wanted["PREFECT_HOME"] = str(pathlib.Path(prefect_home).expanduser())
    elif not (os.environ.get("PREFECT_HOME") or os.environ.get("PREFECT_API_URL")
              or (pathlib.Path.home() / ".prefect").exists()):
        wanted["PREFECT_HOME"] = str(default_prefect_home())
    if quiet:
        wanted["PREFECT_LOGGING_HANDLERS_CONSOLE_LEVEL"] = "WARNING"
        wanted["DASK_LOGGING__DISTRIBUTED"] = "warning"
    applied = {}
    for name, value in wanted.items():
        if name == "PREFECT_HOME" and prefect_home is not None or name not in os.environ:
            os.environ[name] = value
            applied[name] = value
    if "PREFECT_HOME" in applied:
        pathlib.Path(applied["PREFECT_HOME"]).mkdir(parents=True, exist_ok=True)
    if "prefect" in sys.modules and applied:
        import warnings

        warnings.warn("configure_prefect_env() called after Prefect was imported; "
                      f"{sorted(applied)} apply only to subprocesses", RuntimeWarning, stacklevel=2)
    if quiet:
        import logging

        logging.getLogger("distributed").setLevel(logging.WARNING)
    return applied


def configured_api_url() -> str | None:
    """The Prefect API URL from the environment or the active profile, else None."""
    if os.environ.get("PREFECT_API_URL"):
        return os.environ["PREFECT_API_URL"]
    from prefect.settings import get_current_settings

    return get_current_settings().api.url or None


def _export_api_url() -> None:
    """Copy the in-process API URL (e.g. from a profile) into the environment, so
    Dask worker processes started later talk to the same API."""
    url = configured_api_url()
    if url and not os.environ.get("PREFECT_API_URL"):
        os.environ["PREFECT_API_URL"] = url


@contextlib.contextmanager
def prefect_api(*, startup_timeout_s: float = 60.0) -> Iterator[str]:
    """Ensure a Prefect API for the block; yields its URL.

    Uses the configured API if any. Otherwise starts one temporary local server
    (Prefect's ephemeral-mode server, database under PREFECT_HOME), exports its URL in
    ``PREFECT_API_URL`` for the block (worker processes inherit it), and on exit drains
    the log/event queues and stops it. A watchdog process (:mod:`flows.watchdog`) stops the
    server if this process dies without cleanup (SIGKILL).
    """
    url = configured_api_url()
    if url:
        _export_api_url()
        yield url
        return
    import prefect.settings as ps

    from flows.prefect_internals import drain_queues, start_temporary_server
    from flows.watchdog import guard

    try:
        server = start_temporary_server(startup_timeout_s, guard)
    except BaseException as exc:
        for w in getattr(exc, "guards", []):
            w.stop()
        raise
    from tasks.progress import announce

    announce(f"temporary Prefect server: UI at {server.api_url.removesuffix('/api')}")
    watchdogs = server.guards
    previous = os.environ.get("PREFECT_API_URL")
    os.environ["PREFECT_API_URL"] = server.api_url
    try:
        with ps.temporary_settings(updates={ps.PREFECT_API_URL: server.api_url}):
            try:
                yield server.api_url
            finally:
                drain_queues()
    finally:
        if previous is None:
            os.environ.pop("PREFECT_API_URL", None)
        else:
            os.environ["PREFECT_API_URL"] = previous
        for w in watchdogs:
            w.stop()
        server.stop()


# --------------------------------------------------------------------------- task runners
def resolve_dask_address(dask_address: str | None = None) -> str | None:
    """``dask_address`` if given, else ``$LEONID_DASK_ADDRESS``, else None (local cluster)."""
    return dask_address or os.environ.get(DASK_ADDRESS_ENV) or None


def make_task_runner(kind: str = "dask", dask_address: str | None = None,
                     n_workers: int | None = None, threads_per_worker: int = 1, *,
                     dashboard_address: str | None = "default", **cluster_kwargs: Any):
    """A Prefect task runner.

    ``kind="dask"``: ``DaskTaskRunner`` -- connected to ``dask_address`` (or
    ``$LEONID_DASK_ADDRESS``) when given, else creating a ``distributed.LocalCluster``
    with ``n_workers`` worker processes (default: CPU count), ``threads_per_worker``
    threads each (1: the numerics are single-threaded numpy/pymsis), ``dashboard_address``
    (None disables the dashboard; ``"default"``: :func:`dashboard_address_from_env`, i.e.
    127.0.0.1:8787 unless ``$LEONID_DASK_DASHBOARD`` says otherwise) and further ``cluster_kwargs``. The cluster lives for
    one flow run. Remote workers must reach the same Prefect API (``PREFECT_API_URL``)
    and the same artefact directory (a shared filesystem).
    ``kind="thread"``: ``ThreadPoolTaskRunner(max_workers=n_workers)``.
    ``kind="none"``: ``ThreadPoolTaskRunner(max_workers=1)`` (sequential).
    """
    if kind not in RUNNER_KINDS:
        raise ValueError(f"task runner {kind!r}: choose one of {', '.join(RUNNER_KINDS)}")
    _export_api_url()
    if kind == "thread":
        from prefect.task_runners import ThreadPoolTaskRunner

        return ThreadPoolTaskRunner(max_workers=n_workers)
    if kind == "none":
        from prefect.task_runners import ThreadPoolTaskRunner

        return ThreadPoolTaskRunner(max_workers=1)
    from prefect_dask import DaskTaskRunner

    address = resolve_dask_address(dask_address)
    if address:
        if cluster_kwargs or n_workers is not None:
            raise ValueError("n_workers/cluster options apply to a local cluster, not to "
                             f"an existing scheduler at {address}")
        return DaskTaskRunner(address=address)
    if dashboard_address == "default":
        dashboard_address = dashboard_address_from_env()
    kwargs = {"n_workers": n_workers or os.cpu_count() or 1, "threads_per_worker": threads_per_worker,
                  "processes": True, "dashboard_address": dashboard_address}
    kwargs.update(cluster_kwargs)
    return DaskTaskRunner(cluster_class="distributed.LocalCluster", cluster_kwargs=kwargs)


def dashboard_address_from_env() -> str | None:
    """The local cluster's dashboard address: ``$LEONID_DASK_DASHBOARD`` (``off``/``none``/empty
    disables it) or :data:`DEFAULT_DASHBOARD_ADDRESS` (loopback only)."""
    value = os.environ.get(DASHBOARD_ENV)
    if value is None:
        return DEFAULT_DASHBOARD_ADDRESS
    value = value.strip()
    return None if value.lower() in ("", "off", "none", "0") else value


def default_task_runner():
    """The task runner flows are decorated with: kind from ``$LEONID_RUNNER`` (default
    ``dask``), workers from ``$LEONID_WORKERS``, scheduler from ``$LEONID_DASK_ADDRESS``.
    Served and UI-triggered runs use it; ``run_flow`` overrides it per call."""
    kind = os.environ.get(RUNNER_ENV, "dask")
    workers = os.environ.get(WORKERS_ENV)
    n = int(workers) if workers else None
    if kind == "dask" and resolve_dask_address():
        n = None
    return make_task_runner(kind, n_workers=n)


# --------------------------------------------------------------------------- executors
def wait_for_file(path, proc, what: str, timeout_s: float = 120.0) -> None:
    """Wait until a child process ``proc`` has written ``path`` (e.g. a Dask scheduler its
    scheduler file); RuntimeError naming ``what`` when it exits first or ``timeout_s`` passes."""
    import time

    deadline = time.monotonic() + timeout_s
    while not pathlib.Path(path).exists():
        if proc.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"{what} did not start (exit {proc.poll()})")
        time.sleep(0.2)


def stop_processes(procs, timeout_s: float = 30.0) -> None:
    """Stop child processes this process started (e.g. a Dask scheduler and workers): SIGTERM
    to every one still running, then wait ``timeout_s`` for each; one that does not end is
    killed."""
    import subprocess

    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=10)


def chunks(items: Sequence[Any], size: int) -> list[list[Any]]:
    """Split ``items`` into consecutive lists of at most ``size`` (>= 1)."""
    if size < 1:
        raise ValueError(f"chunk size must be >= 1, got {size}")
    items = list(items)
    return [items[i:i + size] for i in range(0, len(items), size)]


#: Prefect cost per task [s of worker time] measured by bench/orchestration_overhead.py
#: on a 2-core box under CPU load (dask: 0.22-0.28 s idle, 0.40-0.53 s loaded; thread: 5-9 ms)
TASK_OVERHEAD_S = {"dask": 0.4, "thread": 0.01, "none": 0.01}


def choose_batch_size(n_items: int, seconds_per_item: float, *, runner: str = "dask",
                      n_workers: int | None = None, max_overhead: float = 0.05,
                      min_tasks_per_worker: int = 2) -> int:
    """Items per task so Prefect's per-task cost stays <= ``max_overhead`` of compute.

    ``k >= o (1 - f) / (f c)`` with o = :data:`TASK_OVERHEAD_S` [runner], c =
    ``seconds_per_item`` (all Monte Carlo cases of an object batched), f = ``max_overhead``;
    but never so large that fewer than ``min_tasks_per_worker`` tasks per worker remain
    (idle workers cost more than overhead). Returns k in [1, n_items].
    """
    if n_items <= 0:
        return 1
    if seconds_per_item <= 0 or not 0 < max_overhead < 1:
        raise ValueError("seconds_per_item must be > 0 and 0 < max_overhead < 1")
    o = TASK_OVERHEAD_S[runner]
    k = math.ceil(o * (1.0 - max_overhead) / (max_overhead * seconds_per_item))
    workers = n_workers or os.cpu_count() or 1
    k_parallel = max(1, math.ceil(n_items / (min_tasks_per_worker * workers)))
    return int(max(1, min(k, k_parallel, n_items)))


class DirectExecutor:
    """Run cached stage steps without Prefect (``--no-prefect``).

    ``max_workers=1`` (default): in this process, in order. ``max_workers>1``: a local
    process pool (steps must be module-level in importable modules). Failures are
    collected like :func:`tasks.artefact_tasks.gather_steps` does: every batch runs,
    then StageFailedError lists the failures.
    """

    uses_prefect = False

    def __init__(self, max_workers: int = 1):
        self.max_workers = max(1, int(max_workers))

    def map_steps(self, step, store, items: Sequence[Mapping[str, Any]], *, batch_size: int = 1,
                  counter=None, progress_key: str | None = None,
                  progress_description: str | None = None, label: str = "", refresh: bool = False) -> list:
        """Reuse or compute one artefact per item (``{"params", "upstream", "item"}``);
        returns the StepResults in item order and records them in ``counter``.
        ``refresh``: recompute even where the artefact exists; ``label``: names the work in logs."""
        from tasks.artefact_tasks import StageFailedError

        from tasks.progress import stage_progress

        batches = chunks(items, batch_size) if items else []
        outcomes: list[Any] = []
        with stage_progress(step.stage, len(items)) as bar:
            if self.max_workers == 1 or len(batches) <= 1:
                for b in batches:
                    try:
                        outcomes.append(step.run_batch(store, b, refresh))
                    except Exception as exc:  # noqa: BLE001 - collected, raised after all batches
                        outcomes.append(exc)
                    bar.advance(len(b))
            else:
                from concurrent.futures import ProcessPoolExecutor

                with ProcessPoolExecutor(self.max_workers) as pool:
                    futs = [pool.submit(step.run_batch, store, b, refresh) for b in batches]
                    for b, f in zip(batches, futs):
                        try:
                            outcomes.append(f.result())
                        except Exception as exc:  # noqa: BLE001 - collected, raised after all batches
                            outcomes.append(exc)
                        bar.advance(len(b))
        results, failures = [], []
        for b, out in zip(batches, outcomes):
            if isinstance(out, BaseException):
                failures.append((f"{step.stage}[{b[0].get('item')}..]", out))
                continue
            for r in out:
                if counter is not None:
                    counter.add(r)
                results.append(r)
        if failures:
            raise StageFailedError(step.stage, failures)
        return results

    def logger(self):
        import logging

        return logging.getLogger("leonid")


class PrefectExecutor:
    """Run cached stage steps as Prefect tasks on the current flow's task runner.

    Use inside a ``@flow``. ``map_steps`` submits one ``step.batch`` task per chunk of
    ``batch_size`` items (choose it so orchestration stays <= 5 % of compute, see
    bench/orchestration_overhead.py), then waits for all with ``gather_steps``.
    """

    uses_prefect = True

    def __init__(self):
        self._progress: dict[str, Any] = {}
        self._expected: dict[str, int] = {}
        self._announced = False

    def _announce_runner(self, stage: str) -> None:
        """Once per run, before the first tasks: say which task runner runs them. A local Dask
        cluster starts only with the first submitted task, and its workers import the pipeline
        before that task begins, so the run page shows no task for a while: the log says why."""
        if self._announced:
            return
        self._announced = True
        from prefect.context import FlowRunContext

        ctx = FlowRunContext.get()
        runner = getattr(ctx, "task_runner", None)
        name = type(runner).__name__ if runner is not None else "the flow's task runner"
        extra = ""
        if "Dask" in name:
            address = getattr(runner, "address", None)
            extra = (f" at {address}" if address else
                     " (a local cluster starts now: its worker processes start and import the pipeline "
                     "before the first task begins)")
        self.logger().info("%s: submitting the first tasks to %s%s", stage, name, extra)

    def expect(self, stage: str, n_items: int) -> None:
        """Announce how many artefacts of ``stage`` this run will handle in all (e.g. objects x
        sweep points), so the stage has ONE progress artifact for the run."""
        self._expected[stage] = self._expected.get(stage, 0) + int(n_items)

    def _stage_progress(self, stage: str, n_items: int, key: str | None, description: str | None):
        from tasks.artefact_tasks import Progress

        prog = self._progress.get(stage)
        if prog is None:
            total = max(self._expected.get(stage, 0), n_items)
            what = "artefact" if total == 1 else "artefacts"
            prog = self._progress[stage] = Progress(
                total, key=key or f"{stage}-progress",
                description=description or f"{stage}: {total} {what} in this run")
        elif prog.done + n_items > prog.total:
            prog.grow(prog.done + n_items - prog.total)
        return prog

    def map_steps(self, step, store, items: Sequence[Mapping[str, Any]], *, batch_size: int = 1,
                  counter=None, progress_key: str | None = None,
                  progress_description: str | None = None, label: str = "", refresh: bool = False) -> list:
        """One ``step.batch`` task per chunk of ``batch_size`` items, named
        ``"<stage> <label> batch i/n: <objects>"``; ``refresh`` maps to Prefect's
        ``refresh_cache`` (the step then recomputes instead of reusing)."""
        from tasks.artefact_tasks import gather_steps, item_list

        items = list(items)
        if not items:
            return []
        batches = chunks(items, batch_size)
        refresh = refresh or step.stage in getattr(store, "refresh", ())  # --refresh STAGE
        task = step.batch.with_options(refresh_cache=True) if refresh else step.batch
        prefix = f"{label} " if label else ""
        if len(items) == 1 and label:  # e.g. the score of one scenario and d over all objects
            names = [label]
        else:
            names = [f"{prefix}batch {i}/{len(batches)}: {item_list(b)}" for i, b in enumerate(batches, 1)]
        self._announce_runner(step.stage)
        futures = [task.submit(store, b, label=name) for b, name in zip(batches, names)]
        progress = self._stage_progress(step.stage, len(items), progress_key, progress_description)
        return gather_steps(futures, counter, stage=step.stage, progress=progress,
                            batch_sizes=[len(b) for b in batches])

    def logger(self):
        from tasks.artefact_tasks import run_logger

        return run_logger()


def run_flow(flow, parameters: Mapping[str, Any] | None = None, *,
             impl: Callable[..., Any] | None = None, no_prefect: bool = False,
             runner: str = "dask", dask_address: str | None = None, n_workers: int | None = None,
             **runner_kwargs: Any):
    """Run a flow through Prefect (default) or its implementation directly.

    Prefect: ``flow.with_options(task_runner=make_task_runner(runner, ...))(**parameters)``
    inside :func:`prefect_api` (configured API or one temporary local server).
    ``no_prefect=True``: ``impl(DirectExecutor(n_workers or 1), **parameters)`` -- the
    flow's executor-level implementation, which must then be given as ``impl``.
    Returns the flow's return value.
    """
    parameters = dict(parameters or {})
    if no_prefect:
        if impl is None:
            raise ValueError(f"--no-prefect needs the implementation function of {flow!r}")
        workers = n_workers if (n_workers and runner != "none") else 1
        return impl(DirectExecutor(workers), **parameters)
    with prefect_api():
        task_runner = make_task_runner(runner, dask_address, n_workers, **runner_kwargs)
        return flow.with_options(task_runner=task_runner)(**parameters)




def refresh_stages(args) -> list[str] | None:
    """The stages named by ``--refresh`` (flattened, validated), or None."""
    names = [n for group in (getattr(args, "refresh", None) or []) for n in group]
    bad = [n for n in names if n not in REFRESH_STAGES]
    if bad:
        raise ValueError(f"--refresh: unknown stage {', '.join(bad)}; choose from {', '.join(REFRESH_STAGES)}")
    return sorted(set(names)) or None


def _positive_int(text: str) -> int:
    from flows.commands._args import positive_int

    return positive_int(text)


def _refresh_list(text: str) -> list[str]:
    """argparse type of ``--refresh``: a comma list of stage names (an unknown one is a usage error)."""
    import argparse

    names = [s.strip() for s in text.split(",") if s.strip()]
    bad = [n for n in names if n not in REFRESH_STAGES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"unknown stage {', '.join(bad) or repr(text)}; "
                                         f"choose from {', '.join(REFRESH_STAGES)}")
    return names


def add_runtime_arguments(parser, *, default_runner: str = "dask") -> None:
    """Add the common runtime options to a subcommand parser: ``--artefacts DIR|URL``,
    ``--refresh STAGE``, ``--no-prefect``, ``--runner``, ``--dask-address``, ``--workers``."""
    parser.add_argument("--artefacts", metavar="DIR|URL", default=None,
                        help="artefact store: a directory or an fsspec URL such as s3://BUCKET/PREFIX "
                             "(extra [cluster]; endpoint from AWS_ENDPOINT_URL) (default: $LEONID_ARTEFACTS, "
                             "else the per-user cache folder .../leonid/artefacts)")
    parser.add_argument("--refresh", metavar="STAGE", action="append", default=None, type=_refresh_list,
                        help="recompute this stage's artefacts even when they are stored and intact "
                             "(repeat or comma list, e.g. --refresh cb,propagate)")
    parser.add_argument("--no-prefect", action="store_true",
                        help="run the same stage functions directly, without Prefect")
    parser.add_argument("--runner", choices=RUNNER_KINDS, default=default_runner,
                        help=f"Prefect task runner (default {default_runner})")
    parser.add_argument("--dask-address", default=None, metavar="ADDR",
                        help=f"existing Dask scheduler, e.g. tcp://host:8786 (default ${DASK_ADDRESS_ENV}, "
                             "else a local cluster)")
    parser.add_argument("--workers", type=_positive_int, default=None,
                        help="local worker processes (default: CPU count)")
