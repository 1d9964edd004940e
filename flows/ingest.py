"""Stage flow: TLE ingest of a histories directory (one cached artefact per object)."""

from __future__ import annotations

from prefect import flow

from flows import stages
from flows.parameters import described
from flows.runtime import PrefectExecutor, default_task_runner
from leonid_core.backtest.scenarios import RefreshStage
from leonid_core.store.steps import RunCounter


def watch_list_histories(executor, histories: str, watch_list: str, norad_ids,
                         notes: list[str] | None = None) -> tuple[str, list[int]]:
    """(histories directory, object ids) of a run: ``norad_ids`` plus the watch-list's (read
    once, :func:`leonid_core.io.tle_store.read_watch_list`); without ``histories`` the objects'
    latest element sets are fetched into the cached watch-list histories directory first (a
    retried Prefect task under Prefect). ``notes`` collects what the fetch reported."""
    from leonid_core.errors import UsageError
    from leonid_core.io.tle_store import read_watch_list

    ids = list(norad_ids or [])
    if watch_list:
        ids += [i for i in read_watch_list(watch_list) if i not in ids]
    if histories:
        return histories, ids
    if not ids:
        raise UsageError("give a histories directory (--histories DIR), a watch-list or NORAD ids")
    if executor.uses_prefect:
        from tasks.fetch_tasks import fetch_latest_histories_task

        root, got = fetch_latest_histories_task(ids)
        if notes is not None:
            notes.extend(got)
        return root, ids
    from tasks.fetch_tasks import fetch_latest_histories

    return str(fetch_latest_histories(ids, notes)), ids


def ingest(executor, histories: str = "", watch_list: str = "", artefacts: str = "", norad_ids=(),
           refresh=()) -> dict:
    """Ingest ``histories`` (index.csv + histories/); see :func:`ingest_flow`."""
    store = stages.open_store(artefacts or None, refresh, runs=("ingest",), what="the ingest flow")
    counter = RunCounter(["ingest"])
    histories, ids = watch_list_histories(executor, histories, watch_list, norad_ids)
    keys = stages.ingest_stage(executor, store, counter, histories, ids or None)
    return {**counter.summary(), "keys": {str(k): v["key"] for k, v in keys.items()}}


@flow(name="leonid-ingest", task_runner=default_task_runner())
@described(
    histories="Histories directory (index.csv + histories/NORAD_ID.tle|.csv|.json). Empty: the watch-list "
              "objects' latest element sets, merged into the cached watch-list histories directory.",
    watch_list="CSV with a norad_id column (e.g. catalogs/watch_list.csv): these objects only.",
    norad_ids="Only these NORAD ids (added to the watch-list's). Empty: every indexed object.")
def ingest_flow(histories: str = "", watch_list: str = "", artefacts: str = "",
                norad_ids: list[int] = [], refresh: list[RefreshStage] = []) -> dict:  # noqa: B006
    """TLE ingest: one checked, deduplicated Parquet table per object, cached."""
    return ingest(PrefectExecutor(), histories, watch_list, artefacts, norad_ids, refresh)
