"""A Dask cluster without a shared filesystem: a scheduler and two workers as separate
processes on 127.0.0.1, each in its own working and temporary directory, artefacts on a real
S3-compatible server (moto). The workers are forbidden (a Python audit hook) to open any of the
client's input files -- the histories, the space-weather file, the MSFC archive -- so every input
must reach them through the object store. The backtest (historical and predictive) gives the
same predictions as a local run."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pandas as pd
import pytest

pytestmark = pytest.mark.slow

IDS = [42775, 39364]

AUDIT_HOOK = textwrap.dedent('''
    import os, sys
    _FORBIDDEN = [p.rstrip("/") for p in os.environ.get("LEONID_TEST_FORBIDDEN", "").split(os.pathsep) if p]

    def _leonid_no_shared_fs(event, args):
        if event not in ("open", "os.scandir", "os.listdir") or not args or not _FORBIDDEN:
            return
        path = args[0]
        if isinstance(path, int) or path is None:
            return
        p = os.path.abspath(os.fsdecode(os.fspath(path)))
        for f in _FORBIDDEN:
            if p == f or p.startswith(f + "/"):
                raise PermissionError(f"no shared filesystem: worker may not read the client's {p}")

    sys.addaudithook(_leonid_no_shared_fs)
''')


def _sample(dst: Path) -> Path:
    from flows.stages import embedded_sample_dir

    src = embedded_sample_dir()
    (dst / "histories").mkdir(parents=True)
    idx = pd.read_csv(src / "index.csv")
    idx[idx["norad_id"].isin(IDS)].to_csv(dst / "index.csv", index=False)
    for nid in IDS:
        shutil.copy(src / "histories" / f"{nid}.tle", dst / "histories")
    return dst


def test_backtest_on_a_cluster_without_shared_filesystem_matches_local(tmp_path, s3_bucket, prefect_api):
    import distributed

    from flows import runtime
    from flows.backtest import backtest, backtest_flow
    from leonid_core.io.cache import resolve_cache_dir
    from leonid_core.io.msfc_files import packaged_archive_dir
    from leonid_core.io.spaceweather_files import space_weather_file

    client_dir = tmp_path / "client"
    hist = _sample(client_dir / "hist")
    forbidden = [str(hist.resolve()), str(Path(space_weather_file()).resolve()), str(packaged_archive_dir()),
                 str(resolve_cache_dir("msfc"))]
    hook_dir = tmp_path / "hook"
    hook_dir.mkdir()
    (hook_dir / "sitecustomize.py").write_text(AUDIT_HOOK)
    dask_cli = str(Path(sys.executable).with_name("dask"))
    procs: list[subprocess.Popen] = []
    sched_dir = tmp_path / "scheduler"
    sched_dir.mkdir()
    sched_file = sched_dir / "scheduler.json"
    base_env = {k: v for k, v in os.environ.items() if k != "LEONID_ARTEFACTS"}
    try:
        procs.append(subprocess.Popen(
            [dask_cli, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(sched_file)],
            cwd=sched_dir, env={**base_env, "TMPDIR": str(sched_dir)},
            stdout=subprocess.DEVNULL, stderr=open(sched_dir / "log", "wb")))  # noqa: SIM115
        runtime.wait_for_file(sched_file, procs[0], "dask scheduler")
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for i in range(2):
            wdir = tmp_path / f"worker{i}"
            (wdir / "tmp").mkdir(parents=True)
            env = {**base_env, "TMPDIR": str(wdir / "tmp"), "LEONID_INPUT_CACHE": str(wdir / "inputs"),
                   "PYTHONPATH": str(hook_dir), "LEONID_TEST_FORBIDDEN": os.pathsep.join(forbidden),
                   "LEONID_ARTEFACTS": str(wdir / "no-local-artefacts")}
            procs.append(subprocess.Popen(
                [dask_cli, "worker", address, "--nthreads", "1", "--nworkers", "1", "--no-dashboard",
                 "--host", "127.0.0.1", "--local-directory", str(wdir / "dask"), "--name", f"w{i}"],
                cwd=wdir, env=env, stdout=subprocess.DEVNULL, stderr=open(wdir / "log", "wb")))  # noqa: SIM115
        with distributed.Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
            cwds = client.run(os.getcwd)
            assert sorted(cwds.values()) == sorted(str(tmp_path / f"worker{i}") for i in range(2))

            def read_forbidden(path=forbidden[1]):
                try:
                    open(path, "rb").close()
                except PermissionError as exc:
                    return str(exc)
                return "readable"

            # the hook is active on every worker: the client's files are out of reach
            assert all("no shared filesystem" in v for v in client.run(read_forbidden).values())

        params = dict(histories=str(hist), scenarios=["historical", "predictive"], dispersions=[0.25], cases=4,
                      n_boot=20, figures=False)
        url = f"{s3_bucket}/cluster-run"
        remote = runtime.run_flow(backtest_flow, {**params, "artefacts": url, "out": str(client_dir / "out")},
                                  impl=backtest, runner="dask", dask_address=address)
        local = backtest(runtime.DirectExecutor(), **params, artefacts=str(tmp_path / "local-art"),
                         out=str(tmp_path / "local-out"))
    finally:
        runtime.stop_processes(procs, timeout_s=20)
    assert all(p.poll() is not None for p in procs)

    assert remote["artefacts"] == url and remote["n_objects_set_up"] == len(IDS) == local["n_objects_set_up"]
    assert remote["stages"]["ingest"]["computed"] == len(IDS)
    assert remote["stages"]["propagate"]["computed"] == 2 * len(IDS)  # both scenarios, every object
    a = pd.read_parquet(client_dir / "out" / "predictions.parquet")
    b = pd.read_parquet(tmp_path / "local-out" / "predictions.parquet")
    assert set(zip(a["scenario"], a["norad_id"])) == {(s, n) for s in ("historical", "predictive") for n in IDS}
    key = ["scenario", "norad_id", "case"]
    pd.testing.assert_frame_equal(a.sort_values(key, ignore_index=True), b.sort_values(key, ignore_index=True))
    # every input reached the workers through the object store, content-addressed
    import s3fs

    names = {p.rsplit("/", 1)[-1] for p in s3fs.S3FileSystem().find(f"{url}/inputs")}
    assert {f"{n}.tle" for n in IDS} <= names and Path(space_weather_file()).name in names
    assert "apr1999f10.txt" in names  # the MSFC archive
