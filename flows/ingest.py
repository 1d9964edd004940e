"""Stage flow: TLE ingest of a histories directory (one cached artefact per object)."""

from __future__ import annotations

from prefect import flow

from flows import stages
from flows.runtime import PrefectExecutor, default_task_runner
from leonid_core.store.steps import RunCounter


def ingest(executor, histories: str | None = None, watch_list: str | None = None, artefacts: str | None = None,
           norad_ids: list[int] | None = None,
           refresh: list[str] | None = None) -> dict:
    """Ingest ``histories`` (index.csv + histories/). ``watch_list`` (CSV with a norad_id column)
    restricts the objects; when ``histories`` is not given the watch-list objects' latest GP
    element sets are fetched from CelesTrak into a histories directory under the cache first."""
    store = stages.open_store(artefacts, refresh)
    counter = RunCounter(["ingest"])
    ids = list(norad_ids or [])
    if watch_list:
        import pandas as pd

        ids += [int(i) for i in pd.read_csv(watch_list)["norad_id"]]
    if histories is None:
        if not ids:
            raise ValueError("ingest: give a histories directory or a watch-list")
        histories = str(fetch_latest_histories(ids))
    keys = stages.ingest_stage(executor, store, counter, histories, ids or None)
    return {**counter.summary(), "keys": {str(k): v["key"] for k, v in keys.items()}}


def fetch_latest_histories(norad_ids: list[int], notes: list[str] | None = None):
    """Latest element sets of the objects appended to the cached histories folder
    (:func:`leonid_core.io.latest_elements.fetch_latest_element_sets`; offline: the cache)."""
    from flows.credentials import spacetrack_credentials
    from leonid_core.io.cache import cache_dir
    from leonid_core.io.latest_elements import fetch_latest_element_sets

    return fetch_latest_element_sets(norad_ids, cache_dir("watch_histories"), notes=notes,
                                     spacetrack_credentials=spacetrack_credentials)


@flow(name="leonid-ingest", task_runner=default_task_runner())
def ingest_flow(histories: str | None = None, watch_list: str | None = None, artefacts: str | None = None,
                norad_ids: list[int] | None = None,
                refresh: list[str] | None = None) -> dict:
    return ingest(PrefectExecutor(), histories, watch_list, artefacts, norad_ids, refresh)
