"""Shared test set-up: Prefect is isolated from the user's configuration.

At import (before any test module imports Prefect):

* ``PREFECT_HOME`` -> a fresh temporary folder for this test session (its own profiles
  and SQLite database), removed at exit;
* ``PREFECT_API_URL`` / ``PREFECT_API_KEY`` removed, so no test talks to a real server;
  Prefect runs in ephemeral mode (see the ``prefect_api`` fixture);
* telemetry off, console logging at WARNING, Dask's at warning;
* ``LEONID_ARTEFACTS`` -> a temporary folder, so nothing lands in the user's cache.

Fixtures: ``prefect_api`` (session): one temporary local Prefect server shared by the
tests that run flows, via ``flows.runtime.prefect_api``; yields its API URL.
"""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile

import pytest

_SESSION_DIR = tempfile.mkdtemp(prefix="leonid-tests-")
atexit.register(shutil.rmtree, _SESSION_DIR, True)

for _name in ("PREFECT_API_URL", "PREFECT_API_KEY", "PREFECT_PROFILES_PATH", "PREFECT_PROFILE",
              "LEONID_DASK_ADDRESS"):
    os.environ.pop(_name, None)
os.environ["PREFECT_HOME"] = os.path.join(_SESSION_DIR, "prefect-home")
os.makedirs(os.environ["PREFECT_HOME"], exist_ok=True)
os.environ["PREFECT_SERVER_ANALYTICS_ENABLED"] = "false"
os.environ.setdefault("PREFECT_LOGGING_HANDLERS_CONSOLE_LEVEL", "WARNING")
os.environ.setdefault("DASK_LOGGING__DISTRIBUTED", "warning")
os.environ["LEONID_ARTEFACTS"] = os.path.join(_SESSION_DIR, "artefacts")


@pytest.fixture(scope="session")
def prefect_api():
    """One temporary local Prefect API for the session (ephemeral-mode server). Its start (database
    migrations included) is given 180 s: on a loaded 2-core machine it took more than the CLI's 60 s
    and every test using it errored at set-up."""
    from flows import runtime

    with runtime.prefect_api(startup_timeout_s=180.0) as url:
        yield url


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="session")
def s3_server(tmp_path_factory):
    """A real S3-compatible server (moto's server mode) on 127.0.0.1, started for the session
    and stopped after it. Yields its endpoint URL; tests set ``AWS_ENDPOINT_URL`` to it (the
    standard variable boto/s3fs read) with dummy credentials."""
    import subprocess
    import sys
    import time
    import urllib.request

    pytest.importorskip("moto.server")
    pytest.importorskip("s3fs")
    port = _free_port()
    log = tmp_path_factory.mktemp("moto") / "moto.log"
    with open(log, "wb") as fh:
        proc = subprocess.Popen([sys.executable, "-m", "moto.server", "-H", "127.0.0.1", "-p", str(port)],
                                stdout=fh, stderr=subprocess.STDOUT, cwd=log.parent)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                urllib.request.urlopen(url + "/moto-api/", timeout=2).close()  # noqa: S310 - localhost
                break
            except OSError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f"moto server did not start: {log.read_text()[-2000:]}") from None
                time.sleep(0.2)
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


S3_ENV = {"AWS_ACCESS_KEY_ID": "testing", "AWS_SECRET_ACCESS_KEY": "testing",  # moto's dummy values
          "AWS_DEFAULT_REGION": "us-east-1"}


@pytest.fixture
def s3_bucket(s3_server, monkeypatch):
    """A fresh bucket on the session's moto server; ``AWS_ENDPOINT_URL`` and dummy credentials
    set in this process's environment (subprocesses inherit them). Yields ``s3://BUCKET``."""
    import uuid

    import fsspec

    monkeypatch.setenv("AWS_ENDPOINT_URL", s3_server)
    for k, v in S3_ENV.items():
        monkeypatch.setenv(k, v)
    fsspec.config.conf.pop("s3", None)
    import s3fs

    s3fs.S3FileSystem.clear_instance_cache()
    bucket = f"leonid-{uuid.uuid4().hex[:12]}"
    s3fs.S3FileSystem().mkdir(bucket)
    yield f"s3://{bucket}"
    s3fs.S3FileSystem.clear_instance_cache()
