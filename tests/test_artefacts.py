"""Artefact store: keys, atomic commits, concurrency, counters, credential guard; the cached
stage steps with and without Prefect (thread runner), retries and failure collection."""

from __future__ import annotations

import concurrent.futures
import datetime as dt
import errno
import hashlib
import multiprocessing
import pathlib
import subprocess
import sys
import textwrap
import threading

import numpy as np
import pandas as pd
import pytest

from leonid_core.store.artefact_store import ArtefactNotFoundError, ArtefactStore
from leonid_core.store.keys import CredentialInParamsError, canonical_json, make_key
from leonid_core.store.steps import RunCounter, StepResult, cached_step

UP = "0123456789abcdef"


# --------------------------------------------------------------------------- keys
def test_key_is_sha256_of_the_documented_canonical_material():
    # independent reference: the canonical JSON written out by hand (sorted keys, compact)
    text = ('{"code_version":"cb-1","params":{"a":0.1,"n":3,"s":"x"},"stage":"cb",'
            '"upstream":{"ingest":"0123456789abcdef"}}')
    expected = hashlib.sha256(text.encode()).hexdigest()[:16]
    assert make_key("cb", {"s": "x", "n": 3, "a": 0.1}, "cb-1", {"ingest": UP}) == expected


def test_key_is_stable_under_equivalent_spellings(tmp_path, monkeypatch):
    base = make_key("propagate", {"a": 1, "b": [1.5, 2.5], "c": {"y": 2, "x": 1}}, "p-1", {"cb": UP})
    same = [
        {"c": {"x": 1, "y": 2}, "b": (1.5, 2.5), "a": 1},
        {"a": np.int64(1), "b": np.array([1.5, 2.5]), "c": {"x": np.int32(1), "y": 2}},
        {"a": 1, "b": [np.float64(1.5), np.float32(2.5)], "c": {"y": 2, "x": 1}},
    ]
    for params in same:
        assert make_key("propagate", params, "p-1", {"cb": UP}) == base
    monkeypatch.chdir(tmp_path)
    rel = make_key("ingest", {"f": pathlib.Path("x.csv")}, "i-1")
    assert rel == make_key("ingest", {"f": tmp_path / "x.csv"}, "i-1")
    assert rel == make_key("ingest", {"f": tmp_path / "sub" / ".." / "x.csv"}, "i-1")


def test_key_changes_with_each_ingredient():
    ref = {"stage": "propagate", "params": {"scale": 0.1, "n": 21}, "code_version": "p-1",
               "upstream": {"cb": UP}}
    k0 = make_key(**ref)
    variants = [
        dict(ref, stage="score"),
        dict(ref, params={"scale": float(np.nextafter(0.1, 1.0)), "n": 21}),  # one ulp
        dict(ref, params={"scale": 0.1, "n": 22}),
        dict(ref, params={"scale": 0.1, "n": 21.0}),  # int vs float: never a false reuse
        dict(ref, params={"scale": 0.1, "n": 21, "extra": None}),
        dict(ref, code_version="p-2"),
        dict(ref, upstream={"cb": "0123456789abcdee"}),
        dict(ref, upstream={"cb2": UP}),
        dict(ref, upstream={}),
    ]
    keys = [make_key(**v) for v in variants]
    assert k0 not in keys and len(set(keys)) == len(keys)
    # order of an upstream key list is significant (callers sort sets)
    assert make_key("s", {}, "v", {"x": [UP, "fedcba9876543210"]}) != make_key(
        "s", {}, "v", {"x": ["fedcba9876543210", UP]})


def test_canonical_values_and_refusals():
    assert canonical_json({"x": float("nan"), "y": "nan"}) == '{"x":{"__float__":"nan"},"y":"nan"}'
    assert canonical_json({"t": dt.datetime(2020, 1, 1, 1, tzinfo=dt.timezone(dt.timedelta(hours=1)))}) \
        == '{"t":"2020-01-01T00:00:00+00:00"}'
    assert canonical_json({"s": {3, 1, 2}}) == '{"s":[1,2,3]}'
    assert canonical_json({"b": True, "i": 1}) == '{"b":true,"i":1}'
    with pytest.raises(ValueError, match="naive datetime"):
        make_key("s", {"t": dt.datetime(2020, 1, 1)}, "v")
    with pytest.raises(ValueError, match="never data"):
        make_key("s", {"big": np.zeros(5000)}, "v")
    with pytest.raises(TypeError, match=r"params\.df"):
        make_key("s", {"df": pd.DataFrame({"a": [1]})}, "v")
    with pytest.raises(ValueError, match="artefact key"):
        make_key("s", {}, "v", {"cb": "not-a-key"})
    with pytest.raises(ValueError, match="stage name"):
        make_key("Bad/Stage", {}, "v")
    with pytest.raises(ValueError, match="code_version"):
        make_key("s", {}, "")


@pytest.mark.parametrize("params", [
    {"password": "x"},
    {"spacetrack": {"identity": "me", "passwd": "x"}},
    {"apiToken": "x"},
    {"api_key": "x"},
    {"client_secret": "x"},
    {"auth": "x"},
    {"list": [{"AWS_ACCESS_KEY": "x"}]},
])
def test_credential_guard_refuses_credential_names(params):
    with pytest.raises(CredentialInParamsError, match="credential"):
        make_key("ingest", params, "v")


def test_credential_guard_refuses_secret_values_and_meta(tmp_path):
    from pydantic import SecretStr

    with pytest.raises(CredentialInParamsError):
        make_key("ingest", {"identity": SecretStr("hunter2")}, "v")
    store = ArtefactStore(tmp_path)
    with pytest.raises(CredentialInParamsError):
        cached_step(store, "ingest", {}, "v", None, lambda: {"t": {"a": 1}},
                    extra_meta={"session_token": "abc"})
    assert store.keys("ingest") == []
    # ordinary names that merely contain letters of a credential word pass
    make_key("ingest", {"author": "x", "bypass_cache": True, "keys": [1], "n_passes": 2}, "v")


# --------------------------------------------------------------------------- store
def _outputs():
    return {"tab": pd.DataFrame({"t_mjd": [58849.0, 58850.5], "a_km": [6900.0, 6899.2]}),
            "summary": {"n": np.int64(2), "mean_a_km": np.float64(6899.6), "ids": np.array([1, 2])}}


def test_write_read_roundtrip_and_meta(tmp_path):
    store = ArtefactStore(tmp_path)
    res = cached_step(store, "ingest", {"norad": 25544}, "ingest-1", None, _outputs, item="25544")
    assert res.status == "computed" and res.computed and res.ok
    assert store.exists("ingest", res.key) and store.keys("ingest") == [res.key]
    pd.testing.assert_frame_equal(store.read_table("ingest", res.key, "tab"), _outputs()["tab"])
    assert store.read_json("ingest", res.key, "summary") == {"n": 2, "mean_a_km": 6899.6, "ids": [1, 2]}
    meta = store.read_meta("ingest", res.key)
    assert meta["stage"] == "ingest" and meta["key"] == res.key
    assert meta["params"] == {"norad": 25544} and meta["code_version"] == "ingest-1"
    assert meta["files"]["tab"] == {"file": "tab.parquet", "kind": "table", "rows": 2,
                                    "columns": ["t_mjd", "a_km"],
                                    "bytes": (store.path("ingest", res.key) / "tab.parquet").stat().st_size,
                                    "sha256": hashlib.sha256((store.path("ingest", res.key) / "tab.parquet")
                                                             .read_bytes()).hexdigest()}
    assert meta["created_utc"].endswith("Z") and meta["item"] == "25544"
    with pytest.raises(ArtefactNotFoundError, match="has no table 'nope'"):
        store.read_table("ingest", res.key, "nope")
    with pytest.raises(ArtefactNotFoundError):
        store.read_meta("ingest", "ffffffffffffffff")
    # the second call reuses without calling compute
    again = cached_step(store, "ingest", {"norad": 25544}, "ingest-1", None,
                        lambda: pytest.fail("compute called for an existing artefact"))
    assert again.status == "reused" and again.key == res.key


def test_exception_inside_write_leaves_no_artefact_and_next_run_recomputes(tmp_path):
    store = ArtefactStore(tmp_path)
    calls = []

    def failing():
        calls.append(1)
        return {"a": pd.DataFrame({"x": [1]}), "b": {"bad": float("nan")}}  # 2nd file fails

    with pytest.raises(ValueError, match="non-finite"):
        cached_step(store, "score", {"k": 1}, "s-1", None, failing)
    key = make_key("score", {"k": 1}, "s-1")
    assert not store.exists("score", key) and not store.path("score", key).exists()
    assert list((tmp_path / ".tmp").iterdir()) == []  # the temporary copy was removed
    with pytest.raises(RuntimeError), store.writer("score", key) as w:
        w.write_table("a", pd.DataFrame({"x": [1]}))
        raise RuntimeError("crash mid-write")
    assert not store.exists("score", key)
    res = cached_step(store, "score", {"k": 1}, "s-1", None, lambda: {"a": pd.DataFrame({"x": [2]})})
    assert res.status == "computed" and store.read_table("score", key, "a")["x"].tolist() == [2]


def test_killed_writer_leaves_only_an_ignored_temp_dir_that_is_cleaned(tmp_path):
    # a real crash: the writing process is SIGKILLed after writing one file
    script = textwrap.dedent(f"""
        import os, signal, pandas as pd
        from leonid_core.store.artefact_store import ArtefactStore
        store = ArtefactStore({str(tmp_path)!r})
        with store.writer("propagate", "00000000000000aa") as w:
            w.write_table("cases", pd.DataFrame({{"x": range(1000)}}))
            os.kill(os.getpid(), signal.SIGKILL)
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, timeout=60, check=False)
    assert proc.returncode == -9, proc.stderr.decode()
    store = ArtefactStore(tmp_path)
    assert not store.exists("propagate", "00000000000000aa")
    assert store.keys("propagate") == []
    leftovers = list((tmp_path / ".tmp").iterdir())
    assert len(leftovers) == 1 and (leftovers[0] / "cases.parquet").exists()
    # a live writer's temp dir survives cleaning; the dead one's is removed
    live = store.begin("propagate", "00000000000000bb")
    assert store.clean_temp() == 1
    assert [p.name for p in (tmp_path / ".tmp").iterdir()] == [live.tmp_dir.name]
    live.abort()
    res = cached_step(store, "propagate", {}, "v", None, lambda: {"cases": pd.DataFrame({"x": [1]})})
    assert res.status == "computed"


def test_debris_directory_without_meta_is_not_an_artefact(tmp_path):
    store = ArtefactStore(tmp_path)
    key = make_key("cb", {"n": 1}, "v")
    store.path("cb", key).mkdir(parents=True)
    (store.path("cb", key) / "half.parquet").write_bytes(b"garbage")
    assert not store.exists("cb", key)
    res = cached_step(store, "cb", {"n": 1}, "v", None, lambda: {"t": {"v": 1}})
    assert res.status == "computed" and store.read_json("cb", key, "t") == {"v": 1}
    assert not (store.path("cb", key) / "half.parquet").exists()


def test_concurrent_threads_same_key_first_rename_wins(tmp_path):
    store = ArtefactStore(tmp_path)
    n = 8
    barrier = threading.Barrier(n)

    def compute(i):
        barrier.wait()  # all threads have passed the exists() check and compute together
        return {"t": pd.DataFrame({"writer": [i] * 100}), "s": {"writer": i}}

    with concurrent.futures.ThreadPoolExecutor(n) as pool:
        results = list(pool.map(
            lambda i: cached_step(store, "propagate", {"p": 1}, "v", None, lambda: compute(i)), range(n)))
    assert sorted(r.status for r in results) == ["computed"] + ["reused"] * (n - 1)
    key = results[0].key
    assert all(r.key == key for r in results)
    writer = store.read_json("propagate", key, "s")["writer"]
    assert store.read_table("propagate", key, "t")["writer"].eq(writer).all()  # one writer's files
    assert list((tmp_path / ".tmp").iterdir()) == []


_BARRIER = None


def _proc_init(barrier):
    global _BARRIER
    _BARRIER = barrier


def _proc_write(root: str, i: int) -> str:
    def compute():
        _BARRIER.wait()
        return {"t": pd.DataFrame({"writer": [i] * 50})}
    return cached_step(ArtefactStore(root), "propagate", {"p": 2}, "v", None, compute).status


@pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods(), reason="needs fork")
def test_concurrent_processes_same_key(tmp_path):
    ctx = multiprocessing.get_context("fork")
    n = 4
    barrier = ctx.Barrier(n)
    with concurrent.futures.ProcessPoolExecutor(n, mp_context=ctx, initializer=_proc_init,
                                                initargs=(barrier,)) as pool:
        statuses = list(pool.map(_proc_write, [str(tmp_path)] * n, range(n)))
    assert sorted(statuses) == ["computed"] + ["reused"] * (n - 1)
    store = ArtefactStore(tmp_path)
    (key,) = store.keys("propagate")
    assert store.read_table("propagate", key, "t")["writer"].nunique() == 1


# --------------------------------------------------------------------------- counts
def test_run_counter_summary_shape_and_merge():
    c = RunCounter(["ingest", "cb"])
    c.add(StepResult("ingest", UP, "computed"))
    c.add(StepResult("ingest", UP, "reused"))
    c.add(StepResult("ingest", UP, "reused"))
    c.add(StepResult("cb", UP, "excluded", item="25544", reason="DomainError: 2 TLEs"))
    other = RunCounter()
    other.record("propagate", computed=True)
    c.merge(other)
    s = c.summary()
    assert s["stages"] == {"ingest": {"computed": 1, "reused": 2, "recomputed_damaged": 0}, "cb": {"computed": 0, "reused": 0, "recomputed_damaged": 0},
                           "propagate": {"computed": 1, "reused": 0, "recomputed_damaged": 0}}
    assert s["excluded"] == [{"stage": "cb", "item": "25544", "reason": "DomainError: 2 TLEs"}]
    assert c.computed("ingest") == 1 and c.reused("ingest") == 2


def test_excluded_item_is_remembered_not_recomputed(tmp_path):
    class TooFewTles(ValueError):
        pass

    calls = []

    def compute():
        calls.append(1)
        raise TooFewTles("object 12345: 1 TLE in the window, need 3")

    store = ArtefactStore(tmp_path)
    res = cached_step(store, "cb", {"norad": 12345}, "v", None, compute, item="12345",
                      exclude_on=(TooFewTles,))
    assert res.status == "excluded" and not res.ok and "need 3" in res.reason
    assert store.read_meta("cb", res.key)["excluded"] == res.reason
    again = cached_step(store, "cb", {"norad": 12345}, "v", None, compute, item="12345",
                        exclude_on=(TooFewTles,))
    assert again.status == "excluded" and again.reason == res.reason and len(calls) == 1
    # new code version: tried afresh
    cached_step(store, "cb", {"norad": 12345}, "v2", None, compute, item="12345", exclude_on=(TooFewTles,))
    assert len(calls) == 2
    with pytest.raises(KeyError):  # not excluded: the error propagates
        cached_step(store, "cb", {"norad": 1}, "v", None, lambda: {}["x"], exclude_on=(TooFewTles,))


# --------------------------------------------------------------------------- incremental runs
def test_incremental_reruns_without_prefect(tmp_path):
    from flows._demo import demo_direct

    s1 = demo_direct([400.0, 500.0, 600.0], artefacts=str(tmp_path))
    assert s1["stages"] == {"demo-orbit": {"computed": 3, "reused": 0, "recomputed_damaged": 0},
                            "demo-total": {"computed": 1, "reused": 0, "recomputed_damaged": 0}}
    s2 = demo_direct([400.0, 500.0, 600.0], artefacts=str(tmp_path))
    assert s2["stages"] == {"demo-orbit": {"computed": 0, "reused": 3, "recomputed_damaged": 0},
                            "demo-total": {"computed": 0, "reused": 1, "recomputed_damaged": 0}}
    s3 = demo_direct([400.0, 500.0, 600.0, 700.0, 50.0], artefacts=str(tmp_path), batch_size=2)
    assert s3["stages"] == {"demo-orbit": {"computed": 1, "reused": 3, "recomputed_damaged": 0},
                            "demo-total": {"computed": 1, "reused": 0, "recomputed_damaged": 0}}
    assert s3["excluded"] == [{"stage": "demo-orbit", "item": "50km",
                               "reason": "DemoOrbitError: altitude 50.0 km is below 100 km"}]
    store = ArtefactStore(tmp_path)
    periods = store.read_table("demo-total", s3["keys"]["demo-total"], "periods")
    assert periods["altitude_km"].tolist() == [400.0, 500.0, 600.0, 700.0]
    # 400 km circular orbit: 92.56 min (Vallado, Fundamentals of Astrodynamics, T = 2 pi sqrt(a^3/mu))
    assert periods["period_min"].iloc[0] == pytest.approx(92.56, abs=0.01)


def test_demo_opens_its_store_like_every_flow_so_debris_is_cleaned(tmp_path):
    """The demo (the reference stage flow) opens its store with the one constructor of the
    flows (flows.stages.open_store): a killed writer's temporary files are removed at its start."""
    import subprocess
    import sys

    from flows._demo import demo_direct
    from leonid_core.store.artefact_store import _host

    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    dead = tmp_path / ".tmp" / f"demo-orbit.{'0' * 16}.{_host()}.{p.pid}.deadbeef"
    dead.mkdir(parents=True)
    (dead / "orbit.parquet").write_bytes(b"half a file")
    demo_direct([400.0], artefacts=str(tmp_path))
    assert not dead.exists() and list((tmp_path / ".tmp").iterdir()) == []


def test_direct_executor_process_pool_gives_the_same_artefacts(tmp_path):
    from flows._demo import demo
    from flows.runtime import DirectExecutor

    alts = [300.0, 350.0, 400.0, 450.0, 500.0]
    a = demo(DirectExecutor(max_workers=2), str(tmp_path / "a"), alts, batch_size=2)
    b = demo(DirectExecutor(), str(tmp_path / "b"), alts)
    assert a["keys"] == b["keys"]  # keys do not depend on batching or workers
    assert a["stages"]["demo-orbit"] == {"computed": 5, "reused": 0, "recomputed_damaged": 0}
    sa, sb = ArtefactStore(tmp_path / "a"), ArtefactStore(tmp_path / "b")
    pd.testing.assert_frame_equal(sa.read_table("demo-total", a["keys"]["demo-total"], "periods"),
                                  sb.read_table("demo-total", b["keys"]["demo-total"], "periods"))


# --------------------------------------------------------------------------- with Prefect
from tasks.artefact_tasks import (
    StageFailedError,
    gather_steps,
    is_transient_error,
    stage_task,
)

_ATTEMPTS: dict[str, int] = {}


@stage_task("flaky", "flaky-1", retries=2, retry_delay_seconds=0)
def flaky_step(store, params, upstream):
    """Fails with a transient error on its first attempt, then succeeds."""
    name = params["name"]
    _ATTEMPTS[name] = _ATTEMPTS.get(name, 0) + 1
    if params["mode"] == "transient" and _ATTEMPTS[name] == 1:
        raise OSError(errno.EIO, "I/O error on the cache disk")
    if params["mode"] == "domain":
        raise RuntimeError(f"{name}: deterministic failure")
    return {"t": {"name": name, "attempt": _ATTEMPTS[name]}}


def test_transient_classification():
    assert is_transient_error(OSError(errno.EIO, "x")) and is_transient_error(TimeoutError())
    assert is_transient_error(ConnectionResetError())
    assert not is_transient_error(FileNotFoundError(errno.ENOENT, "x"))
    assert not is_transient_error(PermissionError(errno.EACCES, "x"))
    assert not is_transient_error(ValueError("bad TLE"))
    assert not is_transient_error(OSError(errno.ENOSPC, "disk full"))


def _flows():
    from prefect import flow
    from prefect.task_runners import ThreadPoolTaskRunner

    @flow(task_runner=ThreadPoolTaskRunner(max_workers=3))
    def retry_flow(root: str, modes: list[str]):
        counter = RunCounter()
        futs = [flaky_step.submit(root, {"name": f"{m}{i}", "mode": m}, None, item=f"{m}{i}")
                for i, m in enumerate(modes)]
        results = gather_steps(futs, counter, stage="flaky", progress_key="flaky-progress")
        return results, counter.summary()

    return retry_flow


def test_prefect_retries_transient_io_only_and_collects_every_failure(tmp_path, prefect_api):
    retry_flow = _flows()
    _ATTEMPTS.clear()
    results, summary = retry_flow(str(tmp_path), ["transient", "ok"])
    assert [r.status for r in results] == ["computed", "computed"]
    assert _ATTEMPTS == {"transient0": 2, "ok1": 1}  # retried once, after the EIO
    assert summary["stages"] == {"flaky": {"computed": 2, "reused": 0, "recomputed_damaged": 0}}

    _ATTEMPTS.clear()
    with pytest.raises(StageFailedError) as info:
        retry_flow(str(tmp_path), ["domain", "ok", "domain"])
    assert _ATTEMPTS["domain0"] == 1 and _ATTEMPTS["domain2"] == 1  # never retried
    assert len(info.value.failures) == 2 and "deterministic failure" in str(info.value)
    store = ArtefactStore(tmp_path)
    assert store.exists("flaky", flaky_step.key({"name": "ok1", "mode": "ok"}))  # collected, committed


def test_demo_flow_on_prefect_thread_runner_reports_counts_and_artifacts(tmp_path, prefect_api):
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import ArtifactFilter, ArtifactFilterKey

    from flows import runtime
    from flows._demo import demo, demo_flow

    params = {"artefacts": str(tmp_path), "altitudes_km": [400.0, 450.0, 30.0], "batch_size": 2}
    s1 = runtime.run_flow(demo_flow, params, impl=demo, runner="thread", n_workers=2)
    assert s1["stages"]["demo-orbit"] == {"computed": 2, "reused": 0, "recomputed_damaged": 0}
    assert [e["item"] for e in s1["excluded"]] == ["30km"]
    s2 = runtime.run_flow(demo_flow, params, impl=demo, no_prefect=True)
    assert s2["stages"]["demo-orbit"] == {"computed": 0, "reused": 2, "recomputed_damaged": 0}
    assert s2["keys"] == s1["keys"]  # the same artefacts with and without Prefect
    with get_client(sync_client=True) as client:
        arts = client.read_artifacts(artifact_filter=ArtifactFilter(
            key=ArtifactFilterKey(any_=["demo-stage-counts"])))
    assert arts and "demo-orbit" in str(arts[0].data)


def test_choose_batch_size_bounds_overhead_and_keeps_workers_busy():
    from flows.runtime import TASK_OVERHEAD_S, choose_batch_size

    o = TASK_OVERHEAD_S["dask"]
    for c in (0.05, 0.23, 1.3, 10.0):
        k = choose_batch_size(10_000, c, runner="dask", n_workers=2)
        assert o / (o + k * c) <= 0.05 + 1e-12  # the <= 5 % rule holds
        assert k == 1 or o / (o + (k - 1) * c) > 0.05  # and k is the smallest such
    # few items: parallelism wins -- at least 2 tasks per worker
    assert choose_batch_size(10, 0.23, n_workers=2) == 3
    assert choose_batch_size(1, 0.23, n_workers=2) == 1
    assert choose_batch_size(900, 0.23, runner="thread", n_workers=2) == 1


def test_stage_code_versions_cover_imported_numerics():
    """A stage's code version hashes every leonid_core module its named modules import, so
    editing e.g. the compiled right-hand side invalidates the propagate artefacts."""
    from leonid_core.store.code_versions import leonid_core_closure

    closure = leonid_core_closure(["leonid_core.dynamics.propagator"])
    assert {"leonid_core.dynamics.orbit_average", "leonid_core.dynamics.atmosphere", "leonid_core.dynamics.geodesy",
            "leonid_core.spaceweather.source"} <= set(closure)
    assert "leonid_core.elements.tle" not in closure
