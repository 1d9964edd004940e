"""Cached stage steps and run counts (Prefect-free).

:func:`cached_step` reuses a committed artefact only after verifying it (manifest and
content hashes, :meth:`ArtefactStore.verify`); a damaged or incomplete one is discarded and
recomputed, never reused and never fatal. Stages named in ``store.refresh`` are recomputed
on demand (``--refresh STAGE``).

Run summaries
-------------
:class:`RunCounter` counts per stage how many artefacts were computed, reused, and
recomputed because the committed copy was damaged, and records excluded items with their
reason; ``summary()`` returns
``{"stages": {"ingest": {"computed": n, "reused": m, "recomputed_damaged": k}, ...},
"excluded": [...]}`` (every artefact a run touched is in exactly one of the three counts or
the exclusions).
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Callable, Mapping
from typing import Any

from leonid_core.store.artefact_store import ArtefactDamagedError, ArtefactNotFoundError, ArtefactStore
from leonid_core.store.keys import canonical, canonical_upstream, make_key

__all__ = ["COUNT_NAMES", "RunCounter", "StepResult", "cached_step"]


@dataclasses.dataclass(frozen=True)
class StepResult:
    """Outcome of one cached stage step (small and picklable: what tasks return).

    ``status``: ``"computed"`` (this call wrote the artefact), ``"recomputed_damaged"``
    (this call rewrote an artefact whose committed copy failed verification; ``reason``
    says what was wrong), ``"reused"`` (it existed and verified, or a concurrent writer
    committed it first) or ``"excluded"`` (a domain error for this item: ``key`` is the
    key that would have been written, ``reason`` says why).
    ``item``: an optional label (e.g. the NORAD id) for reports.
    """

    stage: str
    key: str
    status: str
    item: str | None = None
    reason: str | None = None
    seconds: float = 0.0

    @property
    def computed(self) -> bool:
        """This call wrote the artefact (fresh or replacing a damaged copy)."""
        return self.status in ("computed", "recomputed_damaged")

    @property
    def ok(self) -> bool:
        return self.status in ("computed", "recomputed_damaged", "reused")


#: the counts of one stage in a run summary
COUNT_NAMES = ("computed", "reused", "recomputed_damaged")


def _zero() -> dict[str, int]:
    return dict.fromkeys(COUNT_NAMES, 0)


class RunCounter:
    """Per-stage computed / reused / recomputed_damaged counts of one run, plus excluded
    items (thread-safe).

    >>> c = RunCounter(); c.add(StepResult("cb", "0123456789abcdef", "reused"))
    >>> c.summary()["stages"]
    {'cb': {'computed': 0, 'reused': 1, 'recomputed_damaged': 0}}
    """

    def __init__(self, stages: list[str] | tuple[str, ...] = ()):
        self._counts: dict[str, dict[str, int]] = {s: _zero() for s in stages}
        self._excluded: list[dict[str, Any]] = []
        self._lock = threading.Lock()

    def record(self, stage: str, computed: bool | str) -> None:
        """Count one artefact of ``stage``: ``computed`` True / False (reused) or a count
        name (:data:`COUNT_NAMES`)."""
        name = computed if isinstance(computed, str) else ("computed" if computed else "reused")
        if name not in COUNT_NAMES:
            raise ValueError(f"unknown count {name!r}; one of {COUNT_NAMES}")
        with self._lock:
            self._counts.setdefault(stage, _zero())[name] += 1

    def exclude(self, stage: str, item: str | None, reason: str) -> None:
        """Record an item excluded from ``stage`` with the reason."""
        with self._lock:
            self._counts.setdefault(stage, _zero())
            self._excluded.append({"stage": stage, "item": item, "reason": reason})

    def add(self, result: StepResult) -> StepResult:
        """Record a :class:`StepResult` (computed, reused or excluded); returns it."""
        if result.status == "excluded":
            self.exclude(result.stage, result.item, result.reason or "")
        else:
            self.record(result.stage, result.status)
        return result

    def computed(self, stage: str) -> int:
        return self._counts.get(stage, {}).get("computed", 0)

    def reused(self, stage: str) -> int:
        return self._counts.get(stage, {}).get("reused", 0)

    def recomputed_damaged(self, stage: str) -> int:
        return self._counts.get(stage, {}).get("recomputed_damaged", 0)

    @property
    def excluded(self) -> list[dict[str, Any]]:
        with self._lock:
            return list(self._excluded)

    def merge(self, other: RunCounter) -> None:
        """Add another counter's counts and exclusions into this one."""
        for stage, c in other._counts.items():
            with self._lock:
                mine = self._counts.setdefault(stage, _zero())
                for name in COUNT_NAMES:
                    mine[name] += c.get(name, 0)
        with self._lock:
            self._excluded.extend(other.excluded)

    def summary(self) -> dict[str, Any]:
        """``{"stages": {stage: {"computed": n, "reused": m, "recomputed_damaged": k}},
        "excluded": [...]}``
        (stages in first-seen order; ``excluded`` entries: stage, item, reason)."""
        with self._lock:
            return {"stages": {s: dict(c) for s, c in self._counts.items()},
                    "excluded": list(self._excluded)}


def cached_step(
    store: ArtefactStore,
    stage: str,
    params: Mapping[str, Any],
    code_version: str,
    upstream: Mapping[str, str | list[str]] | None,
    compute: Callable[[], Mapping[str, Any]],
    *,
    item: str | None = None,
    exclude_on: tuple[type[BaseException], ...] = (),
    extra_meta: Mapping[str, Any] | None = None,
) -> StepResult:
    """Reuse artefact ``stage/key`` if committed and intact, else compute, write and commit it.

    ``compute()`` returns a mapping file name -> DataFrame (written as Parquet) or a
    JSON-able object; it is called only when no intact artefact exists (or ``stage`` is in
    ``store.refresh``). A committed artefact that fails :meth:`ArtefactStore.verify`
    (unreadable manifest, missing/truncated/altered file) is discarded and recomputed:
    status ``recomputed_damaged`` with the damage in ``reason``. Exceptions of the types in
    ``exclude_on`` (deterministic domain errors for this item) are turned into an
    ``excluded`` :class:`StepResult` carrying the message, and the exclusion itself is
    committed as the artefact (``meta.json`` with ``excluded``: the reason), so a rerun
    with the same inputs and code reports it again without recomputing; changed code or
    inputs give a new key and are tried afresh. Every other exception propagates (and
    nothing is committed).
    """
    key = make_key(stage, params, code_version, upstream)
    damage = None
    present = store.exists(stage, key)
    if present and stage not in store.refresh:
        try:
            meta = store.verify(stage, key)
        except ArtefactNotFoundError:  # removed between the two calls
            present = False
        except ArtefactDamagedError as exc:
            damage = str(exc)
        else:
            if meta.get("excluded"):
                return StepResult(stage, key, "excluded", item, meta["excluded"])
            return StepResult(stage, key, "reused", item)
    if damage is not None:
        store.discard(stage, key)
        present = False
    t0 = time.perf_counter()
    base = {"params": canonical(dict(params), "params"), "code_version": code_version,
            "upstream": canonical_upstream(upstream), "item": item}
    try:
        outputs = compute()
    except exclude_on as exc:  # type: ignore[misc]
        reason = f"{type(exc).__name__}: {exc}"
        if present:  # --refresh: replace the committed copy
            store.discard(stage, key)
        with store.writer(stage, key, {**base, "excluded": reason}):
            pass
        return StepResult(stage, key, "excluded", item, reason, time.perf_counter() - t0)
    if not isinstance(outputs, Mapping):
        raise TypeError(f"stage {stage!r}: compute() must return a mapping name -> DataFrame/JSON, "
                        f"got {type(outputs).__qualname__}")
    from leonid_core import __version__ as leonid_version

    meta = {**base, "leonid_version": leonid_version, "compute_seconds": round(time.perf_counter() - t0, 6)}
    if extra_meta:
        for k in extra_meta:
            if k in meta or k in ("stage", "key", "files"):
                raise ValueError(f"extra_meta may not override {k!r}")
        meta.update(extra_meta)
    if present:  # --refresh: the new copy replaces the committed one
        store.discard(stage, key)
    with store.writer(stage, key, meta) as w:
        for name, value in outputs.items():
            w.write(name, value)
    if not w.won:
        return StepResult(stage, key, "reused", item, None, time.perf_counter() - t0)
    status = "recomputed_damaged" if damage is not None else "computed"
    return StepResult(stage, key, status, item, damage, time.perf_counter() - t0)
