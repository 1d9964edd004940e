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

Importing this module does not import Prefect: a step's Prefect tasks are built on first use
(``step.task``, ``step.batch``), and outside a Prefect run -- Prefect not imported in the process --
the helpers below run without it, so ``--no-prefect`` runs and their worker processes do not pay
its import (~1.1 CPU s per process, bench/README.md, cost per object).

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
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

from leonid_core.store.artefact_store import ArtefactStore
from leonid_core.store.keys import make_key
from leonid_core.store.steps import RunCounter, StepResult, cached_step

if TYPE_CHECKING:
    from prefect.futures import PrefectFuture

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


def in_prefect_run() -> bool:
    """True inside a Prefect flow or task run. A process that has not imported Prefect is in no run
    (checked first, so asking does not import it)."""
    if "prefect.context" not in sys.modules:
        return False
    from prefect.context import FlowRunContext, TaskRunContext

    return FlowRunContext.get() is not None or TaskRunContext.get() is not None


def run_logger() -> logging.Logger | logging.LoggerAdapter:
    """``get_run_logger()`` inside a flow/task run, else the ``leonid`` logger (``--no-prefect``)."""
    if not in_prefect_run():
        return logging.getLogger("leonid")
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
        self._task_options = dict(retries=retries, retry_delay_seconds=retry_delay_seconds,
                                  task_name=task_name, tags=tuple(tags), **task_kwargs)

    def _prefect_task(self, body, suffix: str, run_name):
        """One Prefect task around ``body`` (imports Prefect: built on first use, see module doc)."""
        from prefect import task
        from prefect.cache_policies import NO_CACHE

        o = dict(self._task_options)
        name = o.pop("task_name") or f"{self.stage}-{self.compute.__name__}"
        retries, delay, tags = o.pop("retries"), o.pop("retry_delay_seconds"), o.pop("tags")
        return task(body, name=name + suffix, task_run_name=run_name, retries=retries,
                    retry_delay_seconds=list(delay) if isinstance(delay, (list, tuple)) else delay,
                    retry_condition_fn=retry_on_transient, tags=[f"stage:{self.stage}", *tags],
                    # the artefact store is the cache and the result store: Prefect keeps nothing
                    persist_result=False, cache_policy=NO_CACHE, **o)

    @functools.cached_property
    def task(self):
        """The Prefect task for one artefact (``step.task.submit(store, params, upstream, item)``)."""
        return self._prefect_task(self._prefect_one, "", self._run_name)

    @functools.cached_property
    def batch(self):
        """The Prefect task for a batch of artefacts (``step.batch.submit(store, items, label)``)."""
        return self._prefect_task(self._prefect_batch, "-batch", self._batch_run_name)

    # Prefect task-run names, visible in the UI: "<stage> <label>" where the executor's
    # label lists the objects ("historical d=0.25 batch 2/5: 4814, 42775")
    def _run_name(self) -> str:
        from prefect.runtime import task_run

        item = task_run.parameters.get("item")
        return f"{self.stage}: {item}" if item is not None else self.stage

    def _batch_run_name(self) -> str:
        from prefect.runtime import task_run

        label = task_run.parameters.get("label")
        if label:
            return f"{self.stage} {label}"
        items = task_run.parameters.get("items") or []
        return f"{self.stage} batch: {item_list(items)}"

    # the Prefect task bodies: the same logic as run / run_batch, then a final state that
    # shows reuse (a step whose artefacts all existed is "Cached") and logs what it did
    def _prefect_one(self, store, params, upstream=None, item=None, inputs=None):
        res = self.run(store, params, upstream, item, inputs, refresh=_prefect_refresh())
        return visible_state(self.stage, [res], single=True)

    def _prefect_batch(self, store, items, label: str = ""):
        return visible_state(self.stage, self.run_batch(store, items, refresh=_prefect_refresh()))

    def key(self, params: Mapping[str, Any], upstream: Mapping[str, Any] | None = None) -> str:
        """Artefact key this step would produce for ``params``/``upstream``."""
        return make_key(self.stage, params, self.code_version, upstream)

    def run(self, store: ArtefactStore | str, params: Mapping[str, Any],
            upstream: Mapping[str, Any] | None = None, item: str | None = None,
            inputs: Mapping[str, Any] | None = None, refresh: bool = False) -> StepResult:
        """Reuse or compute one artefact (no Prefect needed; the Prefect task calls this).

        ``inputs``: values the computation needs that must NOT be part of the key (e.g. the
        path of a file whose content fingerprint is in ``params``); ``compute`` sees them
        merged into ``params``. ``refresh``: recompute even if the artefact exists (as when the
        store was opened with this stage in its ``refresh`` set, ``--refresh STAGE``).
        """
        st = _as_store(store)
        if refresh and self.stage not in st.refresh:
            st = st.with_refresh(st.refresh | {self.stage})
        merged = {**dict(params), **dict(inputs or {})}
        res = cached_step(st, self.stage, params, self.code_version, upstream,
                          lambda: self.compute(st, merged, dict(upstream or {})),
                          item=None if item is None else str(item), exclude_on=self.exclude_on)
        if res.status == "excluded":
            run_logger().warning("%s: %s excluded: %s", self.stage, item, res.reason)
        elif res.status == "recomputed_damaged":
            run_logger().warning("%s: %s: stored artefact was damaged, recomputed: %s", self.stage, item, res.reason)
        return res

    def run_batch(self, store: ArtefactStore | str, items: Sequence[Mapping[str, Any]],
                  refresh: bool = False) -> list[StepResult]:
        """Reuse or compute one artefact per entry of ``items`` (``params``, ``upstream``,
        ``item``, optional ``inputs``), in order. A non-excluded exception aborts the batch
        (committed artefacts stay, so a retry or rerun resumes where it stopped)."""
        st = _as_store(store)
        return [self.run(st, it["params"], it.get("upstream"), it.get("item"), it.get("inputs"), refresh)
                for it in items]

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
        if "prefect.context" not in sys.modules:  # no Prefect in this process: in no flow run
            return self.run(*args, **kwargs)
        from prefect.context import FlowRunContext

        if FlowRunContext.get() is None:
            return self.run(*args, **kwargs)
        return self.task(*args, **kwargs)

    def submit(self, *args, **kwargs) -> PrefectFuture:
        return self.task.submit(*args, **kwargs)

    def map(self, *args, **kwargs):
        return self.task.map(*args, **kwargs)


def item_list(items: Sequence[Mapping[str, Any]], limit: int = 12) -> str:
    """The objects of a batch for a task name: ``4814, 42775, 43155`` (``+N`` beyond ``limit``).
    An item label ``"4814:historical:0.25"`` shows as its object, ``4814``."""
    names = [str(it.get("item")).split(":")[0] if it.get("item") is not None else "?" for it in items]
    text = ", ".join(names[:limit])
    return text + (f" +{len(names) - limit}" if len(names) > limit else "")


def _prefect_refresh() -> bool:
    """True when the running task was given ``refresh_cache=True`` (``--refresh STAGE``) or
    Prefect's ``PREFECT_TASKS_REFRESH_CACHE`` is set: recompute instead of reusing."""
    from prefect.context import TaskRunContext
    from prefect.settings import PREFECT_TASKS_REFRESH_CACHE

    ctx = TaskRunContext.get()
    flag = getattr(getattr(ctx, "task", None), "refresh_cache", None)
    return bool(flag if flag is not None else PREFECT_TASKS_REFRESH_CACHE.value())


def visible_state(stage: str, results: list[StepResult], *, single: bool = False):
    """Log what a task did and return its result so the UI shows reuse: when every
    artefact of the task already existed (reused, or an exclusion recorded earlier), a
    Completed state named ``Cached`` whose message names the artefact keys; else the
    results (Completed). ``single``: the task returns one StepResult, not a list."""
    from prefect.states import Completed

    log = run_logger()
    value: Any = results[0] if single else results
    computed = [r for r in results if r.computed]
    fresh_exclusions = [r for r in results if r.status == "excluded" and r.seconds > 0]
    for r in computed:
        log.info("%s %s: computed artefact %s/%s in %.2f s", stage, r.item, stage, r.key, r.seconds)
    reused = [r for r in results if not r.computed and r not in fresh_exclusions]
    if reused:
        log.info("%s: reused %d artefact(s): %s", stage, len(reused),
                 ", ".join(f"{r.item}={stage}/{r.key}" for r in reused))
    if results and not computed and not fresh_exclusions:
        keys = ", ".join(f"{stage}/{r.key}" for r in results[:4]) + (" ..." if len(results) > 4 else "")
        return Completed(name="Cached", data=value,
                         message=f"reused {len(results)} artefact(s) from the artefact store: {keys}")
    return value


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

    ``Progress(total, key="propagate-progress", description=...)``; ``advance(n=1)``;
    ``grow(n)`` when more work of the same stage is added to the run (one progress
    artifact per stage per run). Updates are rate-limited to whole-percent changes.
    """

    def grow(self, n: int) -> None:
        self.total += max(int(n), 0)

    def __init__(self, total: int, key: str | None = None, description: str | None = None):
        self.total = max(int(total), 0)
        self.done = 0
        self._last_pct = -1.0
        self.artifact_id = None
        if not in_prefect_run():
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
    progress: Progress | None = None,
) -> list[StepResult]:
    """Wait for every future of a stage (each returning a StepResult or a list of them),
    record them in ``counter``, update a progress artifact, and return the results in
    the order of ``futures``.

    ``progress``: an existing (run-level) :class:`Progress` to advance by ``batch_sizes[i]``
    (items of future i, default 1) as futures finish; else one is created for these
    futures with ``progress_key``.

    A failed task does not stop the collection: every future is awaited first, then
    :class:`StageFailedError` lists all failures (so a flow fails with the whole story).
    Excluded items are results, not failures.
    """
    futures = list(futures)
    index = {id(f): i for i, f in enumerate(futures)}
    sizes = list(batch_sizes) if batch_sizes else [1] * len(futures)
    from tasks.progress import stage_progress

    if progress is None:
        progress = Progress(sum(sizes), key=progress_key, description=progress_description)
    out: list[Any] = [None] * len(futures)
    failures: list[tuple[str, BaseException]] = []
    log = run_logger()
    from prefect.futures import as_completed

    with stage_progress(stage, sum(sizes)) as bar:
        for fut in as_completed(futures):
            i = index[id(fut)]
            try:
                value = fut.result()
            except BaseException as exc:  # noqa: BLE001 - collect, report after all are done
                failures.append((_future_label(fut), exc))
                log.error("%s task %s failed: %s: %s", stage, fut.task_run_id, type(exc).__name__, exc)
            else:
                out[i] = value
            progress.advance(sizes[i])
            bar.advance(sizes[i])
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
    if not in_prefect_run():
        return None
    from prefect.artifacts import create_table_artifact

    return create_table_artifact(rows, key=key, description=description)


def publish_markdown(markdown: str, key: str, description: str | None = None):
    """A Prefect markdown artifact; no-op outside a run."""
    if not in_prefect_run():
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
