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


def fetch_latest_histories(norad_ids: list[int]):
    """Latest CelesTrak GP element sets of the objects, appended to a cached histories dir."""
    import datetime as dt

    import pandas as pd

    from leonid_core.io.cache import cache_dir
    from leonid_core.io.celestrak import fetch_gp_many

    root = cache_dir("watch_histories")
    (root / "histories").mkdir(parents=True, exist_ok=True)
    table, report = fetch_gp_many(norad_ids, fmt="tle")
    rows = []
    for nid, g in table.groupby("norad_id"):
        path = root / "histories" / f"{int(nid)}.tle"
        old = path.read_text() if path.exists() else ""
        new = "".join(f"{r.object_name or nid}\n{r.line1}\n{r.line2}\n" for r in g.itertuples()
                      if r.line1 not in old)
        path.write_text(old + new)
        rows.append({"norad_id": int(nid), "decay_date": None, "format": "3le",
                     "source": f"celestrak {dt.date.today()}"})
    if report.object_problems:
        import logging

        logging.getLogger("leonid").warning("watch-list fetch: %s", "; ".join(map(str, report.object_problems)))
    pd.DataFrame(rows).to_csv(root / "index.csv", index=False)
    return root


@flow(name="leonid-ingest", task_runner=default_task_runner())
def ingest_flow(histories: str | None = None, watch_list: str | None = None, artefacts: str | None = None,
                norad_ids: list[int] | None = None,
                refresh: list[str] | None = None) -> dict:
    return ingest(PrefectExecutor(), histories, watch_list, artefacts, norad_ids, refresh)
