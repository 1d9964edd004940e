"""Stage flow: C_B estimation set-up per object (ingest reused from the artefact store)."""

from __future__ import annotations

from prefect import flow

from flows import stages
from flows.runtime import PrefectExecutor, default_task_runner
from leonid_core.store.steps import RunCounter


def cb(executor, histories: str | None = None, artefacts: str | None = None, lead_days: float = 365.0,
       norad_ids: list[int] | None = None,
       refresh: list[str] | None = None) -> dict:
    store = stages.open_store(artefacts, refresh)
    counter = RunCounter(["ingest", "cb"])
    ingested = stages.ingest_stage(executor, store, counter, histories, norad_ids)
    keys = stages.cb_stage(executor, store, counter, ingested, lead_days)
    return {**counter.summary(), "keys": {str(k): v for k, v in keys.items()}}


@flow(name="leonid-cb", task_runner=default_task_runner())
def cb_flow(histories: str | None = None, artefacts: str | None = None, lead_days: float = 365.0,
            norad_ids: list[int] | None = None,
            refresh: list[str] | None = None) -> dict:
    return cb(PrefectExecutor(), histories, artefacts, lead_days, norad_ids, refresh)
