"""Reuse visible to Prefect: a task whose artefacts all exist ends Cached (keys in its message),
task names list their objects, --refresh maps to Prefect's refresh_cache and recomputes,
and code versions are per stage (a propagator change does not touch the C_B set-up)."""

from __future__ import annotations

from flows._demo import demo_orbit
from flows.runtime import DirectExecutor
from leonid_core.store.artefact_store import ArtefactStore
from leonid_core.store.steps import RunCounter


def test_code_versions_are_per_stage():
    from leonid_core.store.code_versions import leonid_core_closure
    from tasks import backtest_tasks as bt

    cb = leonid_core_closure(["leonid_core.backtest.setup"])
    prop = leonid_core_closure(["leonid_core.backtest.predict"])
    assert "leonid_core.dynamics.propagator" not in cb and "leonid_core.dynamics.orbit_average" not in cb
    assert "leonid_core.dynamics.propagator" in prop and "leonid_core.backtest.setup" in prop
    assert bt.CB_VERSION != bt.PROPAGATE_VERSION


def _items(alts):
    return [{"params": {"altitude_km": float(h), "work_seconds": 0.0}, "item": f"{h:g}km"} for h in alts]


def test_refresh_recomputes_existing_artefacts(tmp_path):
    store, ex = ArtefactStore(tmp_path), DirectExecutor()
    first = ex.map_steps(demo_orbit, store, _items([400, 500]), counter=RunCounter())
    again = ex.map_steps(demo_orbit, store, _items([400, 500]), counter=RunCounter())
    fresh = ex.map_steps(demo_orbit, store, _items([400, 500]), counter=RunCounter(), refresh=True)
    assert [r.status for r in first] == ["computed"] * 2
    assert [r.status for r in again] == ["reused"] * 2
    assert [r.status for r in fresh] == ["computed"] * 2 and [r.key for r in fresh] == [r.key for r in first]


def test_reused_tasks_are_cached_in_prefect(tmp_path, prefect_api):
    from prefect import flow
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import FlowRunFilter, FlowRunFilterId
    from prefect.task_runners import ThreadPoolTaskRunner

    from flows.runtime import PrefectExecutor

    @flow(task_runner=ThreadPoolTaskRunner(max_workers=2))
    def two_orbits(art: str, refresh: bool = False):
        from prefect.runtime import flow_run

        res = PrefectExecutor().map_steps(demo_orbit, ArtefactStore(art), _items([400, 500, 600]), batch_size=2,
                                          counter=RunCounter(), refresh=refresh, label="demo")
        return flow_run.id, [r.status for r in res]

    runs = [two_orbits(str(tmp_path)), two_orbits(str(tmp_path)), two_orbits(str(tmp_path), refresh=True)]
    assert [s for _, s in runs] == [["computed"] * 3, ["reused"] * 3, ["computed"] * 3]
    with get_client(sync_client=True) as client:
        states = []
        for run_id, _ in runs:
            trs = client.read_task_runs(flow_run_filter=FlowRunFilter(id=FlowRunFilterId(any_=[run_id])))
            states.append({t.name: t.state for t in trs})
    assert sorted(states[0]) == ["demo-orbit demo batch 1/2: 400km, 500km", "demo-orbit demo batch 2/2: 600km"]
    assert {s.name for s in states[0].values()} == {"Completed"}
    assert {s.name for s in states[1].values()} == {"Cached"}
    assert all(s.is_completed() and "demo-orbit/" in s.message for s in states[1].values())
    assert {s.name for s in states[2].values()} == {"Completed"}  # refresh: recomputed, not Cached


def test_the_run_log_says_which_task_runner_runs_the_first_tasks(monkeypatch):
    """Before the first tasks of a run, one log line names the task runner: on a local Dask
    cluster the run page shows no task while the workers start, and the log says why."""
    from types import SimpleNamespace

    from prefect_dask import DaskTaskRunner

    from flows.runtime import PrefectExecutor

    for runner, expected in ((DaskTaskRunner(), "a local cluster starts now"),
                             (DaskTaskRunner(address="tcp://10.0.0.5:8786"), "at tcp://10.0.0.5:8786")):
        monkeypatch.setattr("prefect.context.FlowRunContext.get", lambda r=runner: SimpleNamespace(task_runner=r))
        messages: list[str] = []
        ex = PrefectExecutor()
        monkeypatch.setattr(ex, "logger", lambda: SimpleNamespace(info=lambda fmt, *a: messages.append(fmt % a)))
        ex._announce_runner("ingest")
        ex._announce_runner("cb")  # once per run
        assert len(messages) == 1 and messages[0].startswith("ingest: submitting the first tasks to DaskTaskRunner")
        assert expected in messages[0], messages
