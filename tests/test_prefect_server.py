"""A real Prefect server on 127.0.0.1, ``leonid serve`` serving the smoke-test deployment,
and ``leonid trigger`` creating a flow run through the API exactly as the UI's Run button
does; the run is executed by the serve process (on a 2-worker Dask cluster) and reaches
Completed, with its artefacts in the store."""

from __future__ import annotations

import json
import os
import pathlib
import signal
import socket
import subprocess
import sys
import time

import httpx
import pytest

PROJECT = pathlib.Path(__file__).resolve().parents[1]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for(predicate, timeout_s: float, what: str, procs=()):
    deadline = time.time() + timeout_s
    while time.time() < deadline:
        for p, log in procs:
            if p.poll() is not None:
                raise AssertionError(f"{what}: process exited with {p.returncode}:\n{log.read_text()[-3000:]}")
        try:
            value = predicate()
        except (httpx.HTTPError, OSError):
            value = None
        if value:
            return value
        time.sleep(0.5)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


def _stop(proc: subprocess.Popen | None) -> None:
    """SIGTERM the process group, SIGKILL it after 15 s."""
    if proc is None or proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=15)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=15)
    except ProcessLookupError:
        pass


def test_deployment_file_is_portable_and_complete():
    from flows.commands.serve import (
        entrypoint_module,
        find_prefect_file,
        load_definitions,
    )

    defs = {d["name"]: d for d in load_definitions(find_prefect_file(None))}
    expected = {
        "backtest": "flows/backtest.py:backtest_flow", "ingest": "flows/ingest.py:ingest_flow",
        "cb": "flows/cb.py:cb_flow", "propagate": "flows/propagate.py:propagate_flow",
        "score": "flows/score.py:score_flow", "forecast-daily": "flows/forecast.py:forecast_flow",
        "space-weather-daily": "flows/refresh.py:refresh_space_weather_flow",
        "msfc-monthly": "flows/refresh.py:refresh_msfc_flow", "smoke-test": "flows/_demo.py:demo_flow",
    }
    for name, ep in expected.items():
        assert defs[name]["entrypoint"] == ep
    text = (PROJECT / "deployments" / "prefect.yaml").read_text()
    assert str(PROJECT) not in text and "/home/" not in text and "/work/" not in text
    assert [s["cron"] for s in defs["forecast-daily"]["schedules"]] == ["0 4 * * *"]
    assert [s["cron"] for s in defs["msfc-monthly"]["schedules"]] == ["0 5 8 * *"]
    assert "schedules" not in defs["backtest"]  # on demand
    assert entrypoint_module("flows/backtest.py:backtest_flow") == ("flows.backtest", "backtest_flow")
    assert entrypoint_module("flows.cb:cb_flow") == ("flows.cb", "cb_flow")
    with pytest.raises(ValueError, match="relative"):
        entrypoint_module("/abs/flows/x.py:f")


def test_trigger_parameter_parsing():
    from flows.commands.trigger import parse_params

    assert parse_params(["a=1", "b=x", "c=[1, 2.5]", "d=true", "e=", "f=a=b"]) == {
        "a": 1, "b": "x", "c": [1, 2.5], "d": True, "e": "", "f": "a=b"}
    with pytest.raises(ValueError, match="KEY=VALUE"):
        parse_params(["novalue"])
    with pytest.raises(ValueError, match="twice"):
        parse_params(["a=1", "a=2"])


@pytest.mark.slow
def test_serve_and_trigger_through_a_real_prefect_server(tmp_path):
    port = _free_port()
    api = f"http://127.0.0.1:{port}/api"
    home = tmp_path / "prefect-home"
    home.mkdir()
    base_env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}
    base_env.update(
        PREFECT_HOME=str(home),
        PREFECT_SERVER_ANALYTICS_ENABLED="false",
        PREFECT_LOGGING_HANDLERS_CONSOLE_LEVEL="INFO",
        DASK_LOGGING__DISTRIBUTED="warning",
    )
    server_env = dict(base_env,
                      PREFECT_API_DATABASE_CONNECTION_URL=f"sqlite+aiosqlite:///{tmp_path / 'prefect.db'}",
                      PREFECT_UI_ENABLED="false")
    client_env = dict(base_env, PREFECT_API_URL=api)
    art = tmp_path / "artefacts"
    server = serve = None
    server_log, serve_log = tmp_path / "server.log", tmp_path / "serve.log"
    t0 = time.time()
    try:
        with open(server_log, "wb") as out:
            server = subprocess.Popen(
                [sys.executable, "-m", "prefect", "server", "start", "--host", "127.0.0.1",
                 "--port", str(port)],
                env=server_env, cwd=tmp_path, stdout=out, stderr=subprocess.STDOUT,
                start_new_session=True)
        _wait_for(lambda: httpx.get(f"{api}/health", timeout=2).status_code == 200, 90,
                  "the Prefect server's /api/health", [(server, server_log)])
        t_server = time.time() - t0

        with open(serve_log, "wb") as out:
            serve = subprocess.Popen(
                [sys.executable, "-m", "flows.cli", "serve", "--only", "smoke-test",
                 "--artefacts", str(art), "--runner", "dask"],
                env=dict(client_env, LEONID_WORKERS="2"), cwd=tmp_path, stdout=out,
                stderr=subprocess.STDOUT, start_new_session=True)

        def deployment():
            r = httpx.get(f"{api}/deployments/name/leonid-demo/smoke-test", timeout=5)
            return r.json() if r.status_code == 200 else None

        dep = _wait_for(deployment, 60, "the served deployment", [(serve, serve_log)])
        assert dep["parameters"] == {"altitudes_km": [400.0, 500.0, 600.0]}

        # trigger exactly as the UI does (POST /deployments/{id}/create_flow_run), and wait
        trig = subprocess.run(
            [sys.executable, "-m", "flows.cli", "trigger", "smoke-test", "--param",
             "altitudes_km=[400, 450, 500, 550]", "--wait", "--timeout", "120", "--json"],
            env=client_env, cwd=tmp_path, capture_output=True, text=True, timeout=180, check=False)
        assert trig.returncode == 0, trig.stdout + trig.stderr + serve_log.read_text()[-3000:]
        info = json.loads(trig.stdout)
        assert info["deployment"] == "leonid-demo/smoke-test" and info["state"] == "COMPLETED"

        run = httpx.get(f"{api}/flow_runs/{info['flow_run_id']}", timeout=5).json()
        assert run["state"]["type"] == "COMPLETED"
        assert run["deployment_id"] == dep["id"]
        assert run["parameters"]["altitudes_km"] == [400, 450, 500, 550]

        # the run's artefacts are in the store given to `leonid serve`
        from leonid_core.store.artefact_store import ArtefactStore

        store = ArtefactStore(art)
        assert len(store.keys("demo-orbit")) == 4 and len(store.keys("demo-total")) == 1
        periods = store.read_table("demo-total", store.keys("demo-total")[0], "periods")
        assert periods["altitude_km"].tolist() == [400.0, 450.0, 500.0, 550.0]
        print(f"server ready in {t_server:.1f} s; whole test {time.time() - t0:.1f} s")
    finally:
        _stop(serve)
        _stop(server)


def test_every_deployment_entrypoint_imports_with_matching_parameters():
    """Each deployment in prefect.yaml names an importable flow whose signature accepts the
    deployment's parameters, and whose required parameters all have defaults (UI triggers)."""
    import importlib
    import inspect
    from pathlib import Path

    import yaml

    spec = yaml.safe_load((Path(__file__).parents[1] / "deployments" / "prefect.yaml").read_text())
    for dep in spec["deployments"]:
        path, name = dep["entrypoint"].split(":")
        module = importlib.import_module(path.removesuffix(".py").replace("/", "."))
        fl = getattr(module, name)
        sig = inspect.signature(fl.fn)
        for p in dep.get("parameters") or {}:
            assert p in sig.parameters, f"{dep['name']}: flow {name} has no parameter {p!r}"
        required = [p for p, v in sig.parameters.items() if v.default is inspect.Parameter.empty
                    and p not in (dep.get("parameters") or {})]
        assert not required, f"{dep['name']}: parameters without defaults {required}"
