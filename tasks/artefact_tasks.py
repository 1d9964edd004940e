"""Cached stage steps as thin Prefect tasks, and the flow-side helpers that collect them.

A *stage step* is a pure function ``compute(store, params, upstream) -> {name: DataFrame | JSON}``
that reads its upstream artefacts from the store (by the keys in ``upstream``) and
returns the files of its own artefact. :func:`stage_task` turns it into

* ``step(store, params, upstream=None, item=None) -> StepResult`` -- a Prefect task for
  one artefact (reuse if committed, else compute + write + commit);
* ``step.batch(store, items) -> list[StepResult]`` -- a Prefect task computing many
  artefacts (``items``: list of ``{"params", "upstream", "item"}`` dicts), so one Dask task
  can carry several objects (orchestration granularity, see bench/orchestration_overhead.py)
  while every object keeps its own artefact (adding one object computes only that object);
* ``step.run(store, params, upstream=None, item=None)`` / ``step.run_batch(store, items)``
  -- the same logic without Prefect (``--no-prefect``);
* ``step.compute`` -- the undecorated function; ``step.key(params, upstream)`` -- its key.

Failures: exceptions of the types in ``exclude_on`` (deterministic domain errors of one
item, e.g. too few TLEs) become ``excluded`` results with the reason and are never
retried; transient I/O errors (:func:`is_transient_error`) are retried by Prefect
(``retries``/``retry_delay_seconds``, condition :func:`retry_on_transient`); every other
exception fails the task, and :func:`gather_steps` fails the flow after collecting every
result.
"""

from __future__ import annotations

import errno
import functools
import logging
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from prefect import task
from prefect.cache_policies import NO_CACHE
from prefect.futures import PrefectFuture, as_completed

from leonid_core.store.artefact_store import ArtefactStore
from leonid_core.store.keys import make_key
from leonid_core.store.steps import RunCounter, StepResult, cached_step

__all__ = [
    "Progress",
    "StageFailedError",
    "StageStep",
    "gather_steps",
    "is_transient_error",
    "publish_markdown",
    "publish_stage_counts",
    "publish_table",
    "retry_on_transient",
    "run_logger",
    "stage_task",
]

#: errno values treated as transient (network filesystems, busy devices, dropped connections)
TRANSIENT_ERRNOS = frozenset(
    getattr(errno, n) for n in (
        "EIO", "EAGAIN", "EBUSY", "EINTR", "ETIMEDOUT", "ECONNRESET", "ECONNREFUSED",
        "ECONNABORTED", "EPIPE", "ESTALE", "ENETDOWN", "ENETUNREACH", "EHOSTUNREACH",
        "EHOSTDOWN", "ENOLCK",
    ) if hasattr(errno, n)
)


class StageFailedError(RuntimeError):
    """One or more stage tasks failed (not excluded): raised after collecting every result."""

    def __init__(self, stage: str, failures: list[tuple[str, BaseException]]):
        self.stage = stage
        self.failures = failures
        lines = [f"{len(failures)} task(s) of stage {stage!r} failed:"]
        lines += [f"  {name}: {type(exc).__name__}: {exc}" for name, exc in failures[:20]]
        if len(failures) > 20:
            lines.append(f"  ... and {len(failures) - 20} more")
        super().__init__("\n".join(lines))


def is_transient_error(exc: BaseException) -> bool:
    """True for errors worth retrying: timeouts, dropped connections, busy/stale I/O.

    FileNotFoundError, PermissionError, ValueError and every domain error are *not*
    transient: retrying a deterministic failure only delays the report.
    """
    if isinstance(exc, (FileNotFoundError, PermissionError, IsADirectoryError, NotADirectoryError)):
        return False
    if isinstance(exc, (TimeoutError, ConnectionError, BlockingIOError, InterruptedError)):
        return True
    if isinstance(exc, OSError):
        return exc.errno in TRANSIENT_ERRNOS
    name = type(exc).__name__
    # httpx / urllib3 / requests transport errors, without importing them
    return name in {"ConnectTimeout", "ReadTimeout", "WriteTimeout", "PoolTimeout",
                    "ConnectError", "ReadError", "RemoteProtocolError", "ProtocolError"}


def retry_on_transient(task_obj, task_run, state) -> bool:
    """Prefect ``retry_condition_fn``: retry only when the failure is transient."""
    exc = state.data if isinstance(getattr(state, "data", None), BaseException) else None
    if exc is None:
        try:
            exc = state.result(raise_on_failure=False)
        except Exception as err:  # noqa: BLE001 - result not loadable: decide on that error
            exc = err
    return isinstance(exc, BaseException) and is_transient_error(exc)


def run_logger() -> logging.Logger | logging.LoggerAdapter:
    """``get_run_logger()`` inside a flow/task run, else the ``leonid`` logger (``--no-prefect``)."""
    try:
        from prefect import get_run_logger
        from prefect.exceptions import MissingContextError

        try:
            return get_run_logger()
        except MissingContextError:
            pass
    except ImportError:  # pragma: no cover
        pass
    return logging.getLogger("leonid")


def _as_store(store: ArtefactStore | str) -> ArtefactStore:
    return store if isinstance(store, ArtefactStore) else ArtefactStore(store)


class StageStep:
    """A cached stage step: a pure compute function plus its Prefect tasks (see module doc)."""

    def __init__(
        self,
        compute: Callable[[ArtefactStore, dict, dict], Mapping[str, Any]],
        *,
        stage: str,
        code_version: str,
        exclude_on: tuple[type[BaseException], ...] = (),
        retries: int = 2,
        retry_delay_seconds: float | Sequence[float] = (2.0, 10.0),
        task_name: str | None = None,
        tags: Iterable[str] = (),
        **task_kwargs: Any,
    ):
        self.compute = compute
        self.stage = stage
        self.code_version = code_version
        self.exclude_on = tuple(exclude_on)
        functools.update_wrapper(self, compute)
        name = task_name or f"{stage}-{compute.__name__}"
        common = dict(
            retries=retries,
            retry_delay_seconds=list(retry_delay_seconds)
            if isinstance(retry_delay_seconds, (list, tuple)) else retry_delay_seconds,
            retry_condition_fn=retry_on_transient,
            tags=[f"stage:{stage}", *tags],
            # the artefact store is the cache and the result store: Prefect keeps nothing
            persist_result=False,
            cache_policy=NO_CACHE,
            **task_kwargs,
        )
        self._task_options = dict(retries=retries, retry_delay_seconds=retry_delay_seconds,
                                  task_name=task_name, tags=tuple(tags), **task_kwargs)
        self.task = task(self.run, name=name, task_run_name=self._run_name, **common)
        self.batch = task(self.run_batch, name=f"{name}-batch",
                          task_run_name=self._batch_run_name, **common)

    # Prefect task-run names: the item label (or the batch size), visible in the UI
    def _run_name(self) -> str:
        from prefect.runtime import task_run

        item = task_run.parameters.get("item")
        return f"{self.stage}[{item}]" if item is not None else self.stage

    def _batch_run_name(self) -> str:
        from prefect.runtime import task_run

        items = task_run.parameters.get("items") or []
        first = items[0].get("item") if items else None
        if first is None:
            return f"{self.stage}[{len(items)} items]"
        return f"{self.stage}[{first}]" if len(items) == 1 else f"{self.stage}[{first} +{len(items) - 1}]"

    def key(self, params: Mapping[str, Any], upstream: Mapping[str, Any] | None = None) -> str:
        """Artefact key this step would produce for ``params``/``upstream``."""
        return make_key(self.stage, params, self.code_version, upstream)

    def run(self, store: ArtefactStore | str, params: Mapping[str, Any],
            upstream: Mapping[str, Any] | None = None, item: str | None = None,
            inputs: Mapping[str, Any] | None = None) -> StepResult:
        """Reuse or compute one artefact (no Prefect needed; the Prefect task calls this).

        ``inputs``: values the computation needs that must NOT be part of the key (e.g. the
        path of a file whose content fingerprint is in ``params``); ``compute`` sees them
        merged into ``params``.
        """
        st = _as_store(store)
        merged = {**dict(params), **dict(inputs or {})}
        res = cached_step(st, self.stage, params, self.code_version, upstream,
                          lambda: self.compute(st, merged, dict(upstream or {})),
                          item=None if item is None else str(item), exclude_on=self.exclude_on)
        if res.status == "excluded":
            run_logger().warning("%s: %s excluded: %s", self.stage, item, res.reason)
        elif res.status == "recomputed_damaged":
            run_logger().warning("%s: %s: stored artefact was damaged, recomputed: %s", self.stage, item, res.reason)
        return res

    def run_batch(self, store: ArtefactStore | str, items: Sequence[Mapping[str, Any]]) -> list[StepResult]:
        """Reuse or compute one artefact per entry of ``items`` (``params``, ``upstream``,
        ``item``, optional ``inputs``), in order. A non-excluded exception aborts the batch
        (committed artefacts stay, so a retry or rerun resumes where it stopped)."""
        st = _as_store(store)
        return [self.run(st, it["params"], it.get("upstream"), it.get("item"), it.get("inputs")) for it in items]

    def __reduce__(self):
        # pickle by reference (module + name) so Dask workers import the step instead of
        # receiving a copy of it and its Prefect tasks; fall back to a by-value copy when
        # the step is not reachable at module level
        try:
            if _resolve_step(self.__module__, self.__qualname__) is self:
                return (_resolve_step, (self.__module__, self.__qualname__))
        except Exception:  # noqa: BLE001, S110 - not importable by name: pickle by value
            pass
        return (_rebuild_step, (self.compute, self.stage, self.code_version, self.exclude_on,
                                self._task_options))

    def __call__(self, *args, **kwargs) -> StepResult:
        """Inside a flow: run the Prefect task synchronously; outside: :meth:`run`."""
        from prefect.context import FlowRunContext

        if FlowRunContext.get() is None:
            return self.run(*args, **kwargs)
        return self.task(*args, **kwargs)

    def submit(self, *args, **kwargs) -> PrefectFuture:
        return self.task.submit(*args, **kwargs)

    def map(self, *args, **kwargs):
        return self.task.map(*args, **kwargs)


def _resolve_step(module: str, qualname: str) -> StageStep:
    import importlib

    obj: Any = importlib.import_module(module)
    for part in qualname.split("."):
        obj = getattr(obj, part)
    return obj


def _rebuild_step(compute, stage, code_version, exclude_on, options) -> StageStep:
    return StageStep(compute, stage=stage, code_version=code_version, exclude_on=exclude_on, **options)


def stage_task(stage: str, code_version: str, **options: Any) -> Callable[[Callable[..., Mapping[str, Any]]], StageStep]:
    """Decorator: make ``compute(store, params, upstream) -> {name: DataFrame | JSON}`` a
    cached stage step (:class:`StageStep`).

    ``stage``: artefact stage name (``ingest``, ``cb``, ``propagate``, ``score``...);
    ``code_version``: bump it whenever the step's numerics change (it is part of the key);
    ``exclude_on``: exception types that exclude one item (reported, not retried);
    ``retries``/``retry_delay_seconds``: Prefect retries, applied to transient I/O only;
    ``task_name``, ``tags``; further keywords go to ``prefect.task`` (e.g. ``timeout_seconds``)
    -- the ``options`` are :class:`StageStep`'s keyword arguments, with its defaults.

    Define steps at module level in an importable module (``tasks/...``) so Dask workers
    can unpickle them by reference.
    """

    def deco(compute):
        return StageStep(compute, stage=stage, code_version=code_version, **options)

    return deco


# --------------------------------------------------------------------------- visibility
class Progress:
    """A Prefect progress artifact (0-100 %) for a long stage; a no-op outside a run.

    ``Progress(total, key="propagate-progress", description=...)``; ``advance(n=1)``.
    Updates are rate-limited to whole-percent changes.
    """

    def __init__(self, total: int, key: str | None = None, description: str | None = None):
        self.total = max(int(total), 0)
        self.done = 0
        self._last_pct = -1.0
        self.artifact_id = None
        from prefect.context import FlowRunContext, TaskRunContext

        if FlowRunContext.get() is None and TaskRunContext.get() is None:
            return
        from prefect.artifacts import create_progress_artifact

        self.artifact_id = create_progress_artifact(0.0 if self.total else 100.0, key=key,
                                                    description=description)

    def advance(self, n: int = 1) -> None:
        self.done += n
        if self.artifact_id is None or not self.total:
            return
        pct = round(100.0 * min(self.done, self.total) / self.total, 0)
        if pct > self._last_pct:
            from prefect.artifacts import update_progress_artifact

            update_progress_artifact(self.artifact_id, float(pct))
            self._last_pct = pct


def _future_label(fut: PrefectFuture) -> str:
    """The task run's name (as the UI shows it), else its id."""
    try:
        from prefect.client.orchestration import get_client

        with get_client(sync_client=True) as client:
            return f"{client.read_task_run(fut.task_run_id).name} ({fut.task_run_id})"
    except Exception:  # noqa: BLE001 - API unreachable: the id still identifies the run
        return str(fut.task_run_id)


def gather_steps(
    futures: Sequence[PrefectFuture] | Iterable[PrefectFuture],
    counter: RunCounter | None = None,
    *,
    stage: str = "stage",
    progress_key: str | None = None,
    progress_description: str | None = None,
    batch_sizes: Sequence[int] | None = None,
) -> list[StepResult]:
    """Wait for every future of a stage (each returning a StepResult or a list of them),
    record them in ``counter``, update a progress artifact, and return the results in
    the order of ``futures``.

    A failed task does not stop the collection: every future is awaited first, then
    :class:`StageFailedError` lists all failures (so a flow fails with the whole story).
    Excluded items are results, not failures.
    """
    futures = list(futures)
    index = {id(f): i for i, f in enumerate(futures)}
    n_items = sum(batch_sizes) if batch_sizes else None
    from tasks.progress import stage_progress

    progress = Progress(len(futures), key=progress_key, description=progress_description)
    out: list[Any] = [None] * len(futures)
    failures: list[tuple[str, BaseException]] = []
    log = run_logger()
    with stage_progress(stage, n_items if n_items is not None else len(futures)) as bar:
        for fut in as_completed(futures):
            i = index[id(fut)]
            try:
                value = fut.result()
            except BaseException as exc:  # noqa: BLE001 - collect, report after all are done
                failures.append((_future_label(fut), exc))
                log.error("%s task %s failed: %s: %s", stage, fut.task_run_id, type(exc).__name__, exc)
            else:
                out[i] = value
            progress.advance()
            bar.advance(batch_sizes[i] if batch_sizes else 1)
    results: list[StepResult] = []
    for value in out:
        if value is None:
            continue
        for r in (value if isinstance(value, list) else [value]):
            if not isinstance(r, StepResult):
                raise TypeError(f"gather_steps: a task returned {type(r).__qualname__}, not StepResult")
            if counter is not None:
                counter.add(r)
            results.append(r)
    if failures:
        raise StageFailedError(stage, failures)
    return results


def publish_table(rows: list[dict[str, Any]] | dict[str, list[Any]], key: str,
                  description: str | None = None):
    """A Prefect table artifact (``key``: lowercase letters, digits, dashes); no-op outside a run."""
    from prefect.context import FlowRunContext, TaskRunContext

    if FlowRunContext.get() is None and TaskRunContext.get() is None:
        return None
    from prefect.artifacts import create_table_artifact

    return create_table_artifact(rows, key=key, description=description)


def publish_markdown(markdown: str, key: str, description: str | None = None):
    """A Prefect markdown artifact; no-op outside a run."""
    from prefect.context import FlowRunContext, TaskRunContext

    if FlowRunContext.get() is None and TaskRunContext.get() is None:
        return None
    from prefect.artifacts import create_markdown_artifact

    return create_markdown_artifact(markdown, key=key, description=description)


def publish_stage_counts(counter: RunCounter, key: str = "stage-counts"):
    """Table artifact of the run's computed/reused/excluded counts per stage."""
    summary = counter.summary()
    excluded_by_stage: dict[str, int] = {}
    for e in summary["excluded"]:
        excluded_by_stage[e["stage"]] = excluded_by_stage.get(e["stage"], 0) + 1
    rows = [{"stage": s, "computed": c["computed"], "reused": c["reused"],
             "recomputed_damaged": c.get("recomputed_damaged", 0),
             "excluded": excluded_by_stage.get(s, 0)} for s, c in summary["stages"].items()]
    return publish_table(rows, key=key, description="artefacts computed vs reused per stage")
