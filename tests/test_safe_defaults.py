"""Safe defaults: the Dask dashboard on the loopback interface unless asked, output files
with the mode an ordinary write gives (0644 under umask 022), and the temporary Prefect
server dying with its ``leonid`` parent even when that is SIGKILLed."""

from __future__ import annotations

import os
import shutil
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import psutil
import pytest

PROJECT = Path(__file__).resolve().parents[1]


# --------------------------------------------------------------------------- dashboard
def test_dask_dashboard_defaults_to_loopback(monkeypatch):
    from flows import runtime

    monkeypatch.delenv(runtime.DASHBOARD_ENV, raising=False)
    monkeypatch.delenv(runtime.DASK_ADDRESS_ENV, raising=False)
    runner = runtime.make_task_runner("dask", n_workers=1)
    assert runner.cluster_kwargs["dashboard_address"] == "127.0.0.1:8787"
    # served/UI-triggered runs use the same default
    monkeypatch.setenv(runtime.RUNNER_ENV, "dask")
    assert runtime.default_task_runner().cluster_kwargs["dashboard_address"] == "127.0.0.1:8787"


@pytest.mark.parametrize("value, expected", [("off", None), ("", None), ("none", None),
                                             (":8790", ":8790"), ("10.0.0.5:8787", "10.0.0.5:8787")])
def test_dask_dashboard_only_elsewhere_when_asked(monkeypatch, value, expected):
    from flows import runtime

    monkeypatch.setenv(runtime.DASHBOARD_ENV, value)
    monkeypatch.delenv(runtime.DASK_ADDRESS_ENV, raising=False)
    assert runtime.make_task_runner("dask", n_workers=1).cluster_kwargs["dashboard_address"] == expected
    # an explicit argument wins over the environment
    assert runtime.make_task_runner("dask", n_workers=1, dashboard_address=None
                                    ).cluster_kwargs["dashboard_address"] is None


# --------------------------------------------------------------------------- file modes
@pytest.fixture
def umask():
    old = os.umask(0o022)
    try:
        yield lambda m: os.umask(m)
    finally:
        os.umask(old)


def _mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def test_atomic_writes_get_the_ordinary_file_mode(tmp_path, umask):
    from leonid_core.io.atomic import atomic_write_bytes, atomic_write_parquet, atomic_write_text, new_file_mode

    umask(0o022)
    assert new_file_mode() == 0o644
    atomic_write_bytes(tmp_path / "a.bin", b"x")
    atomic_write_text(tmp_path / "b.json", "{}")
    atomic_write_parquet(tmp_path / "c.parquet", pd.DataFrame({"x": [1]}))
    for name in ("a.bin", "b.json", "c.parquet"):
        assert _mode(tmp_path / name) == 0o644, name
    # the umask is respected like open() does: a private umask gives private files
    umask(0o077)
    atomic_write_text(tmp_path / "d.json", "{}")
    assert _mode(tmp_path / "d.json") == 0o600
    # replacing an existing file gives the new file the current mode, and no temporary is left
    umask(0o022)
    atomic_write_text(tmp_path / "d.json", "[]")
    assert _mode(tmp_path / "d.json") == 0o644
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.bin", "b.json", "c.parquet", "d.json"]


def test_tle_store_partitions_get_the_ordinary_file_mode(tmp_path, umask):
    from leonid_core.elements.tle import parse_tle_file
    from leonid_core.io import tle_store

    umask(0o022)
    sample = PROJECT / "leonid_core" / "data" / "sample_histories" / "histories"
    df, _ = parse_tle_file(sorted(sample.glob("*.tle"))[0])
    paths = tle_store.write_store(tmp_path / "store", df)
    assert paths and all(_mode(p) == 0o644 for p in paths)
    assert _mode(tle_store.write_report(tmp_path / "store", tle_store.IngestReport())) == 0o644


# --------------------------------------------------------------------------- watchdog
def test_watchdog_kills_the_child_when_its_parent_dies_and_leaves_it_otherwise():
    """Unit level: a parent process guards a sleeping child, then is SIGKILLed."""
    code = (
        "import subprocess, sys, time\n"
        "from flows.watchdog import guard\n"
        "child = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(120)'])\n"
        "g = guard(child.pid)\n"
        "print(child.pid, g.process.pid, flush=True)\n"
        "time.sleep(120)\n"
    )
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True, cwd=PROJECT)
    child = dog = None
    try:
        child_pid, dog_pid = map(int, parent.stdout.readline().split())
        child, dog = psutil.Process(child_pid), psutil.Process(dog_pid)
        time.sleep(0.5)
        assert psutil.pid_exists(child_pid) and psutil.pid_exists(dog_pid)
        parent.kill()
        parent.wait(10)
        assert _gone_within(child_pid, 10.0), "child survived its SIGKILLed parent"
        assert _gone_within(dog_pid, 10.0), "watchdog did not exit"
    finally:
        parent.kill()
        parent.wait()
        _kill_quietly(child, dog)


def test_watchdog_stop_leaves_the_child_alone():
    from flows.watchdog import guard

    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        g = guard(child.pid)
        time.sleep(0.5)
        g.stop()
        time.sleep(0.5)
        assert child.poll() is None
    finally:
        child.kill()
        child.wait()


def _gone_within(pid: int, timeout_s: float) -> bool:
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        try:
            if psutil.Process(pid).status() == psutil.STATUS_ZOMBIE:
                return True
        except psutil.NoSuchProcess:
            return True
        time.sleep(0.1)
    return False


def _kill_quietly(*procs) -> None:
    """SIGKILL the given psutil processes that still run (psutil checks the creation time,
    so a reused pid is never hit)."""
    for p in procs:
        if p is None:
            continue
        try:
            if p.is_running():
                p.kill()
        except psutil.Error:
            pass


@pytest.mark.slow
def test_sigkill_of_leonid_backtest_takes_its_temporary_prefect_server_down(tmp_path):
    """A real ``leonid backtest`` (Prefect, temporary server) is SIGKILLed as soon as its
    server process exists; the server must be gone within seconds."""
    from leonid_core.io.tle_store import embedded_sample_dir

    src = embedded_sample_dir()
    hist = tmp_path / "hist"
    (hist / "histories").mkdir(parents=True)
    idx = pd.read_csv(src / "index.csv")
    idx.iloc[:1].to_csv(hist / "index.csv", index=False)
    nid = int(idx.iloc[0]["norad_id"])
    shutil.copy(next((src / "histories").glob(f"{nid}.*")), hist / "histories")
    env = {k: v for k, v in os.environ.items() if k not in ("PREFECT_API_URL", "PREFECT_API_KEY")}
    env["PREFECT_HOME"] = str(tmp_path / "prefect-home")
    leonid = shutil.which("leonid", path=str(Path(sys.executable).parent)) or "leonid"
    cmd = [leonid, "backtest", "--histories", str(hist), "--scenario", "historical", "--cases", "2",
           "--runner", "none", "--artefacts", str(tmp_path / "art"), "--out", str(tmp_path / "out")]
    log = (tmp_path / "leonid.log").open("w")
    proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    server_pid = None
    seen: dict[int, psutil.Process] = {}
    try:
        deadline = time.time() + 120
        while time.time() < deadline and server_pid is None:
            assert proc.poll() is None, f"leonid exited early ({proc.returncode}):\n{(tmp_path / 'leonid.log').read_text()[-2000:]}"
            try:
                for c in psutil.Process(proc.pid).children(recursive=True):
                    seen.setdefault(c.pid, c)
                    if any("uvicorn" in part for part in c.cmdline()):
                        server_pid = c.pid
            except psutil.NoSuchProcess:
                pass
            time.sleep(0.2)
        assert server_pid is not None, "no temporary Prefect server process appeared"
        time.sleep(1.0)  # let it get going (the watchdog guards it from its spawn on)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        assert _gone_within(server_pid, 15.0), "the temporary Prefect server outlived its SIGKILLed parent"
    finally:
        log.close()
        if proc.poll() is None:
            proc.kill()
        proc.wait()
        _kill_quietly(*seen.values())


def test_stop_processes_terminates_and_kills_what_ignores_sigterm():
    """flows.runtime.stop_processes (used for the Dask scheduler/workers a test or benchmark
    starts): SIGTERM first; a process that ignores it is killed after the timeout."""
    import subprocess
    import sys

    from flows.runtime import stop_processes

    polite = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    stubborn = subprocess.Popen([sys.executable, "-c", "import signal, sys, time\n"
                                 "signal.signal(signal.SIGTERM, signal.SIG_IGN); print('ready', flush=True)\n"
                                 "time.sleep(60)"], stdout=subprocess.PIPE, text=True)
    assert stubborn.stdout.readline().strip() == "ready"
    done = subprocess.Popen([sys.executable, "-c", "pass"])
    done.wait()
    stop_processes([polite, stubborn, done], timeout_s=1.0)
    assert polite.returncode == -15 and stubborn.returncode == -9 and done.returncode == 0
    stubborn.stdout.close()
