"""Artefact integrity and fsspec backends: content hashes verified on reuse, damaged artefacts
recomputed (never reused, never fatal), --refresh, debris of killed runs cleaned at the next
start; the same store on memory:// and on a real S3-compatible server (moto, 127.0.0.1)."""

from __future__ import annotations

import io
import json
import os
import uuid

import pandas as pd
import pytest

from leonid_core.store.artefact_store import ArtefactDamagedError, ArtefactStore
from leonid_core.store.keys import make_key
from leonid_core.store.steps import RunCounter, cached_step


def _outputs(scale: float = 1.0):
    return {"predictions": pd.DataFrame({"case": [0, 1, 2], "predicted_mjd": [60100.0 * scale, 60110.5, 60121.25]}),
            "setup": {"norad_id": 42775, "cb_m2_per_kg": 0.0123}}


@pytest.fixture(params=["local", "memory"])
def store(request, tmp_path):
    if request.param == "local":
        return ArtefactStore(tmp_path / "art")
    return ArtefactStore(f"memory://leonid-{uuid.uuid4().hex[:8]}/art")


def _raw_write(store: ArtefactStore, stage: str, key: str, fname: str, data: bytes) -> None:
    store.fs.pipe_file(f"{store.path(stage, key)}/{fname}", data)


def _parquet_bytes(df: pd.DataFrame) -> bytes:
    buf = io.BytesIO()
    df.to_parquet(buf)
    return buf.getvalue()


def test_manifest_records_a_sha256_per_file_and_keys_match_across_backends(store, tmp_path):
    res = cached_step(store, "propagate", {"d": 0.1}, "v1", None, _outputs)
    assert res.status == "computed"
    assert res.key == make_key("propagate", {"d": 0.1}, "v1")  # same key on every backend
    meta = store.read_meta("propagate", res.key)
    for name, entry in meta["files"].items():
        data = store.fs.cat_file(f"{store.path('propagate', res.key)}/{entry['file']}")
        import hashlib

        assert entry["sha256"] == hashlib.sha256(data).hexdigest() and entry["bytes"] == len(data), name
    assert store.keys("propagate") == [res.key]
    again = cached_step(store, "propagate", {"d": 0.1}, "v1", None, lambda: pytest.fail("recomputed"))
    assert again.status == "reused"
    pd.testing.assert_frame_equal(store.read_table("propagate", res.key, "predictions"), _outputs()["predictions"])


def _truncate(store, key):
    meta = store.read_meta("propagate", key)
    f = meta["files"]["predictions"]["file"]
    data = store.fs.cat_file(f"{store.path('propagate', key)}/{f}")
    _raw_write(store, "propagate", key, f, data[: len(data) // 2])


def _garbage_json(store, key):
    _raw_write(store, "propagate", key, "setup.json", b"\x00not json{{")


def _altered_but_valid(store, key):
    # a readable Parquet file with other numbers: only the content hash can tell
    _raw_write(store, "propagate", key, "predictions.parquet", _parquet_bytes(_outputs(scale=1.001)["predictions"]))


def _garbage_manifest(store, key):
    _raw_write(store, "propagate", key, "meta.json", b"{ truncated")


def _missing_file(store, key):
    store.fs.rm_file(f"{store.path('propagate', key)}/setup.json")


def _manifest_without_hashes(store, key):  # an artefact written before hashes were recorded
    meta = store.read_meta("propagate", key)
    for e in meta["files"].values():
        e.pop("sha256")
    _raw_write(store, "propagate", key, "meta.json", json.dumps(meta).encode())


@pytest.mark.parametrize("damage, what", [
    (_truncate, "predictions.parquet"), (_garbage_json, "setup.json"), (_altered_but_valid, "altered"),
    (_garbage_manifest, "meta.json"), (_missing_file, "missing"), (_manifest_without_hashes, "no content hash"),
])
def test_damaged_artefact_is_recomputed_never_reused(store, damage, what):
    first = cached_step(store, "propagate", {"d": 0.1}, "v1", None, _outputs)
    damage(store, first.key)
    with pytest.raises(ArtefactDamagedError, match="meta.json|setup.json|predictions.parquet"):
        store.verify("propagate", first.key)
    calls = []

    def compute():
        calls.append(1)
        return _outputs()

    counter = RunCounter(["propagate"])
    res = counter.add(cached_step(store, "propagate", {"d": 0.1}, "v1", None, compute))
    assert calls == [1] and res.status == "recomputed_damaged" and res.computed and res.ok
    assert what in res.reason
    assert counter.summary()["stages"]["propagate"] == {"computed": 0, "reused": 0, "recomputed_damaged": 1}
    store.verify("propagate", first.key)  # intact again
    pd.testing.assert_frame_equal(store.read_table("propagate", first.key, "predictions"), _outputs()["predictions"])
    assert cached_step(store, "propagate", {"d": 0.1}, "v1", None, compute).status == "reused" and calls == [1]


def test_readers_refuse_an_altered_file(store):
    res = cached_step(store, "cb", {"n": 1}, "v1", None, _outputs)
    path = f"{store.path('cb', res.key)}/setup.json"
    original = store.fs.cat_file(path)
    altered = original.replace(b"0.0123", b"0.0124")  # same size, other number
    assert len(altered) == len(original) and altered != original
    _raw_write(store, "cb", res.key, "setup.json", altered)
    with pytest.raises(ArtefactDamagedError, match="content hash differs"):
        store.read_json("cb", res.key, "setup")


def test_damaged_exclusion_is_recomputed_too(store):
    class Bad(Exception):
        pass

    def excluded():
        raise Bad("too few TLEs")

    first = cached_step(store, "cb", {"n": 2}, "v1", None, excluded, exclude_on=(Bad,))
    assert first.status == "excluded"
    _raw_write(store, "cb", first.key, "meta.json", b"garbage")
    again = cached_step(store, "cb", {"n": 2}, "v1", None, excluded, exclude_on=(Bad,))
    assert again.status == "excluded" and "too few TLEs" in again.reason
    assert store.read_meta("cb", first.key)["excluded"].endswith("too few TLEs")


def test_refresh_recomputes_only_the_named_stage(store):
    a = cached_step(store, "cb", {"n": 1}, "v1", None, _outputs)
    b = cached_step(store, "propagate", {"n": 1}, "v1", {"cb": a.key}, _outputs)
    fresh = store.with_refresh(["cb"])
    calls = []

    def compute():
        calls.append(1)
        return _outputs(scale=1.0)

    assert cached_step(fresh, "cb", {"n": 1}, "v1", None, compute).status == "computed"
    assert cached_step(fresh, "propagate", {"n": 1}, "v1", {"cb": a.key}, compute).status == "reused"
    assert calls == [1] and fresh.keys("cb") == [a.key] and fresh.keys("propagate") == [b.key]
    fresh.verify("cb", a.key)
    with pytest.raises(ValueError, match="stage name"):
        ArtefactStore(store.url, refresh=["Not A Stage"])


def _dead_pid() -> int:
    import subprocess
    import sys

    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_debris_of_killed_writers_is_cleaned_at_the_next_start(store):
    from flows.stages import open_store
    from leonid_core.store.artefact_store import _host

    dead = f"{store.root}/.tmp/propagate.{'0' * 16}.{_host()}.{_dead_pid()}.deadbeef"
    store.fs.makedirs(dead, exist_ok=True)
    store.fs.pipe_file(f"{dead}/predictions.parquet", b"half a file")
    live = store.begin("cb", "0" * 15 + "1")
    live.write_json("setup", {"x": 1})
    reopened = open_store(store.url)  # what every flow does first
    left = [p.rstrip("/").rsplit("/", 1)[-1] for p in reopened.fs.ls(f"{store.root}/.tmp", detail=False)]
    assert left == [live.tmp_name]  # the killed writer's files are gone, the live writer's kept
    live.abort()
    assert reopened.clean_temp() == 0


def test_stale_listing_cache_is_not_used_for_object_stores(s3_bucket):
    a = ArtefactStore(f"{s3_bucket}/shared")
    b = ArtefactStore(f"{s3_bucket}/shared")
    key = make_key("cb", {"n": 1}, "v1")
    assert a.keys("cb") == [] and not a.exists("cb", key)
    cached_step(b, "cb", {"n": 1}, "v1", None, _outputs)
    assert a.exists("cb", key) and a.keys("cb") == [key]


def test_s3_store_commit_protocol_and_integrity(s3_bucket):
    """Against a real S3 API: payload under a temporary key, manifest last, damage detected."""
    store = ArtefactStore(f"{s3_bucket}/prefix")
    assert store.url == f"{s3_bucket}/prefix" and not store.local
    w = store.begin("propagate", "00000000000000aa")
    w.write_table("predictions", _outputs()["predictions"])
    tmp_objects = store.fs.find(f"{store.root}/.tmp")
    assert [o.rsplit("/", 1)[-1] for o in tmp_objects] == ["predictions.parquet"]
    assert not store.exists("propagate", "00000000000000aa")  # payload only: not committed
    assert w.commit({"params": {}}) is True
    assert store.fs.find(f"{store.root}/.tmp") == []
    assert sorted(o.rsplit("/", 1)[-1] for o in store.fs.find(store.path("propagate", "00000000000000aa"))) \
        == ["meta.json", "predictions.parquet"]
    # a second writer of the same key loses to the committed manifest
    w2 = store.begin("propagate", "00000000000000aa")
    w2.write_json("other", {"x": 1})
    assert w2.commit({"params": {}}) is False
    assert "other" not in store.read_meta("propagate", "00000000000000aa")["files"]
    # the same damage checks as locally
    res = cached_step(store, "propagate", {"d": 0.1}, "v1", None, _outputs)
    _truncate(store, res.key)
    again = cached_step(store, "propagate", {"d": 0.1}, "v1", None, _outputs)
    assert again.status == "recomputed_damaged" and "predictions.parquet" in again.reason
    assert os.environ["AWS_ENDPOINT_URL"].startswith("http://127.0.0.1:")


@pytest.mark.slow
def test_cli_backtest_on_s3_store_recomputes_damage_and_refreshes(s3_bucket, tmp_path):
    """``leonid backtest --artefacts s3://BUCKET/PREFIX`` on the moto server: a rerun reuses
    everything; a truncated predictions.parquet, a garbage setup.json and .tmp debris of a killed
    run are recomputed/cleaned (same results); ``--refresh propagate`` recomputes on demand."""
    import shutil
    import subprocess
    import sys

    from flows.stages import embedded_sample_dir

    src = embedded_sample_dir()
    hist = tmp_path / "hist"
    (hist / "histories").mkdir(parents=True)
    idx = pd.read_csv(src / "index.csv")
    idx[idx["norad_id"] == 42775].to_csv(hist / "index.csv", index=False)
    shutil.copy(src / "histories" / "42775.tle", hist / "histories")
    url = f"{s3_bucket}/runs-a"

    def run(out, *extra):
        cmd = [sys.executable, "-m", "flows.cli", "backtest", "--histories", str(hist), "--scenario", "historical",
               "--dispersion", "0.25", "--cases", "4", "--n-boot", "20", "--no-figures", "--no-prefect",
               "--artefacts", url, "--out", str(tmp_path / out), *extra]
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=dict(os.environ))
        assert p.returncode == 0, p.stderr[-3000:]
        return json.loads((tmp_path / out / "summary.json").read_text())

    s1 = run("o1")
    assert s1["artefacts"] == url and s1["n_objects"] == 1
    assert s1["stages"]["propagate"] == {"computed": 1, "reused": 0, "recomputed_damaged": 0}
    store = ArtefactStore(url)
    assert store.keys("propagate") and store.keys("cb")
    pk, ck = store.keys("propagate")[0], store.keys("cb")[0]
    _truncate(store, pk)
    store.fs.pipe_file(f"{store.path('cb', ck)}/setup.json", b"garbage")
    from leonid_core.store.artefact_store import _host

    dead = f"{store.root}/.tmp/propagate.{pk}.{_host()}.{_dead_pid()}.0badc0de"
    store.fs.pipe_file(f"{dead}/predictions.parquet", b"half")
    s2 = run("o2")
    assert s2["stages"]["cb"] == {"computed": 0, "reused": 0, "recomputed_damaged": 1}
    assert s2["stages"]["propagate"] == {"computed": 0, "reused": 0, "recomputed_damaged": 1}
    assert s2["stages"]["ingest"]["reused"] == 1
    assert s2["median_crps_days"] == s1["median_crps_days"]
    assert store.fs.find(f"{store.root}/.tmp") == []
    s3 = run("o3", "--refresh", "propagate")
    assert s3["stages"]["propagate"] == {"computed": 1, "reused": 0, "recomputed_damaged": 0}
    assert s3["stages"]["cb"]["reused"] == 1 and s3["median_crps_days"] == s1["median_crps_days"]


def test_inputs_published_to_a_remote_store_come_back_as_local_files(tmp_path, monkeypatch):
    from leonid_core.store.inputs import local_input, publish_dir, publish_input

    monkeypatch.setenv("LEONID_INPUT_CACHE", str(tmp_path / "worker-cache"))
    src = tmp_path / "client"
    (src / "msfc").mkdir(parents=True)
    (src / "42775.tle").write_bytes(b"AALTO-1\n1 42775U ...\n")
    (src / "msfc" / "apr1999f10.txt").write_text("issue a")
    (src / "msfc" / "may1999f10.txt").write_text("issue b")
    remote = ArtefactStore(f"memory://leonid-{uuid.uuid4().hex[:8]}/art")
    url = publish_input(remote, src / "42775.tle")
    assert url.startswith("memory://") and "/inputs/" in url and url.endswith("/42775.tle")
    assert publish_input(remote, src / "42775.tle") == url  # content-addressed: published once
    got = local_input(url)
    assert got.read_bytes() == (src / "42775.tle").read_bytes() and str(got).startswith(str(tmp_path / "worker-cache"))
    folder = local_input(publish_dir(remote, src / "msfc"))
    assert sorted(p.name for p in folder.iterdir() if not p.name.startswith(".")) == ["apr1999f10.txt", "may1999f10.txt"]
    (src / "msfc" / "may1999f10.txt").write_text("issue b, revised")
    assert local_input(publish_dir(remote, src / "msfc")) != folder  # a changed file is a new folder
    # a damaged object (content not matching its name) is refused, never used
    bad = url.replace("42775.tle", "x.tle")
    remote.fs.pipe_file(remote.fs._strip_protocol(bad), b"other")
    with pytest.raises(ValueError, match="content hash"):
        local_input(bad)
    # local stores: paths pass through untouched
    local = ArtefactStore(tmp_path / "art")
    assert publish_input(local, src / "42775.tle") == str((src / "42775.tle").resolve())
    assert local_input(str(src / "42775.tle")) == src / "42775.tle"
