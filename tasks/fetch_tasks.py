"""Downloads as retried Prefect tasks (network errors are transient: retried; a missing
object is reported, not fatal)."""

from __future__ import annotations

from pathlib import Path

from prefect import task

from tasks.artefact_tasks import retry_on_transient


def fetch_latest_histories(norad_ids: list[int], notes: list[str] | None = None,
                           root: str | Path | None = None) -> Path:
    """The objects' latest element sets (CelesTrak; Space-Track with credentials) appended to the
    cached watch-list histories directory (``<cache>/watch_histories``), every write atomic and
    index.csv MERGED, so an object missing from one reply keeps its history and index row
    (:func:`leonid_core.io.latest_elements.fetch_latest_element_sets`). ``notes`` collects what
    happened (offline, objects without data)."""
    from flows.credentials import spacetrack_credentials
    from leonid_core.io.cache import cache_dir
    from leonid_core.io.latest_elements import fetch_latest_element_sets

    root = Path(root) if root is not None else cache_dir("watch_histories")
    return fetch_latest_element_sets(norad_ids, root, notes=notes, spacetrack_credentials=spacetrack_credentials)


@task(name="fetch-latest-histories", retries=2, retry_delay_seconds=[5.0, 30.0],
      retry_condition_fn=retry_on_transient, persist_result=False,
      task_run_name="fetch latest element sets: {norad_ids}")
def fetch_latest_histories_task(norad_ids: list[int]) -> tuple[str, list[str]]:
    """:func:`fetch_latest_histories` as a retried Prefect task -> (directory, notes)."""
    notes: list[str] = []
    return str(fetch_latest_histories(norad_ids, notes)), notes
