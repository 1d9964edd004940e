"""A Dask worker process is SIGKILLed mid-run; the Prefect flow still completes with every
artefact present and correct.

What makes it robust (found with this test): the Dask scheduler notices the lost worker
and reschedules the tasks it held (up to ``distributed.scheduler.allowed-failures`` = 3
worker deaths per task) on the surviving worker and on the worker the nanny restarts;
the re-executed Prefect task reuses its task-run id and reports Completed. Prefect task
retries play no part (a killed process raises nothing to retry). The artefact store
makes re-execution safe: a step killed mid-write left only a temporary directory (never
an artefact), and a step killed after its commit is simply reused by the rerun.
"""

from __future__ import annotations

import math
import os
import pathlib
import signal
import threading
import time

import pytest

pytestmark = pytest.mark.slow

MU_KM3_S2 = 398600.4418  # EGM-96 / WGS-84 GM [km^3/s^2]
RE_KM = 6378.137  # WGS-84 equatorial radius [km]


def _executing(dask_worker):
    """On a worker: keys of the tasks it is executing right now."""
    return [str(ts.key) for ts in dask_worker.state.executing]


def _kill_one_busy_worker(address: str, orbit_dir: pathlib.Path, log: dict, stop: threading.Event):
    import distributed

    with distributed.Client(address, timeout=30) as client:
        log["pids_before"] = sorted(client.run(os.getpid).values())
        # wait until the run is well under way: two artefacts committed
        while not stop.is_set() and len(list(orbit_dir.glob("*/meta.json"))) < 2:
            time.sleep(0.05)
        while not stop.is_set():
            busy = [w for w, keys in client.run(_executing).items() if keys]
            if busy:
                pid = client.run(os.getpid, workers=busy[:1])[busy[0]]
                log["committed_at_kill"] = len(list(orbit_dir.glob("*/meta.json")))
                os.kill(pid, signal.SIGKILL)
                log["killed_pid"] = pid
                break
            time.sleep(0.02)
        # the nanny restarts the worker; record the pids once two workers answer again
        deadline = time.time() + 60
        while time.time() < deadline:
            pids = sorted(client.run(os.getpid, on_error="ignore").values())
            if len(pids) == 2 and log.get("killed_pid") not in pids:
                log["pids_after"] = pids
                break
            time.sleep(0.2)


def test_flow_survives_a_killed_dask_worker(tmp_path, prefect_api):
    import distributed
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import (
        FlowFilter,
        FlowFilterName,
        FlowRunFilter,
        FlowRunFilterId,
    )
    from prefect.client.schemas.sorting import FlowRunSort

    from flows import runtime
    from flows._demo import demo, demo_flow
    from leonid_core.store.artefact_store import ArtefactStore

    altitudes = [300.0 + 50.0 * i for i in range(8)]
    art = tmp_path / "art"
    t0 = time.time()
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        log: dict = {}
        stop = threading.Event()
        killer = threading.Thread(target=_kill_one_busy_worker, daemon=True,
                                  args=(cluster.scheduler_address, art / "demo-orbit", log, stop))
        killer.start()
        try:
            summary = runtime.run_flow(
                demo_flow, {"artefacts": str(art), "altitudes_km": altitudes, "work_seconds": 1.5},
                impl=demo, runner="dask", dask_address=cluster.scheduler_address)
        finally:
            stop.set()
            killer.join(timeout=90)
    elapsed = time.time() - t0

    # a worker really died mid-run and was replaced
    assert "killed_pid" in log, f"no worker was killed: {log}"
    assert log["killed_pid"] in log["pids_before"] and log["killed_pid"] not in log["pids_after"]
    assert 2 <= log["committed_at_kill"] < len(altitudes)

    # the run completed with every artefact, each committed once
    orbit = summary["stages"]["demo-orbit"]
    assert orbit["computed"] + orbit["reused"] == len(altitudes) and summary["excluded"] == []
    assert summary["stages"]["demo-total"] == {"computed": 1, "reused": 0, "recomputed_damaged": 0}
    store = ArtefactStore(art)
    assert sorted(store.keys("demo-orbit")) == sorted(summary["keys"]["demo-orbit"])
    periods = store.read_table("demo-total", summary["keys"]["demo-total"], "periods")
    assert periods["altitude_km"].tolist() == altitudes
    for h, p in zip(periods["altitude_km"], periods["period_min"]):
        assert p == pytest.approx(2 * math.pi * math.sqrt((RE_KM + h) ** 3 / MU_KM3_S2) / 60.0, rel=1e-12)
    store.clean_temp()  # a write interrupted by the kill leaves only a dead writer's temp dir
    assert list((art / ".tmp").iterdir()) == []

    # Prefect recorded the flow run and all its task runs as Completed
    with get_client(sync_client=True) as client:
        (run,) = client.read_flow_runs(flow_filter=FlowFilter(name=FlowFilterName(any_=["leonid-demo"])),
                                       sort=FlowRunSort.START_TIME_DESC, limit=1)
        assert run.state.is_completed()
        tasks = client.read_task_runs(flow_run_filter=FlowRunFilter(id=FlowRunFilterId(any_=[run.id])))
    assert len(tasks) == len(altitudes) + 1
    assert all(t.state.is_completed() for t in tasks), [(t.name, t.state.type) for t in tasks]
    assert elapsed < 110
