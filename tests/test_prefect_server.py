"""A real Prefect server on 127.0.0.1, ``leonid serve`` serving the smoke-test deployment,
and ``leonid trigger`` creating a flow run through the API exactly as the UI's Run button
does; the run is executed by the serve process (on a 2-worker Dask cluster) and reaches
Completed, with its artefacts in the store."""

from __future__ import annotations

import json
import os
import pathlib
import re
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
        "msfc-daily": "flows/refresh.py:refresh_msfc_flow", "smoke-test": "flows/_demo.py:demo_flow",
    }
    for name, ep in expected.items():
        assert defs[name]["entrypoint"] == ep
    text = (PROJECT / "deployments" / "prefect.yaml").read_text()
    assert str(PROJECT) not in text and "/home/" not in text and "/work/" not in text
    assert [s["cron"] for s in defs["forecast-daily"]["schedules"]] == ["0 4 * * *"]
    assert [s["cron"] for s in defs["msfc-daily"]["schedules"]] == ["15 3 * * *"]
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
    art = tmp_path / "artefacts"
    server = serve = None
    serve_log = tmp_path / "serve.log"
    t0 = time.time()
    try:
        server, api, client_env = _start_server(tmp_path)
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


def _start_server(tmp_path):
    """A real Prefect server on 127.0.0.1 (its own home and SQLite database)."""
    port = _free_port()
    api = f"http://127.0.0.1:{port}/api"
    home = tmp_path / "prefect-home"
    home.mkdir()
    base_env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}
    base_env.update(PREFECT_HOME=str(home), PREFECT_SERVER_ANALYTICS_ENABLED="false",
                    PREFECT_LOGGING_HANDLERS_CONSOLE_LEVEL="INFO", DASK_LOGGING__DISTRIBUTED="warning")
    server_env = dict(base_env, PREFECT_API_DATABASE_CONNECTION_URL=f"sqlite+aiosqlite:///{tmp_path / 'prefect.db'}",
                      PREFECT_UI_ENABLED="false")
    log = tmp_path / "server.log"
    with open(log, "wb") as out:
        server = subprocess.Popen([sys.executable, "-m", "prefect", "server", "start", "--host", "127.0.0.1",
                                   "--port", str(port)], env=server_env, cwd=tmp_path, stdout=out,
                                  stderr=subprocess.STDOUT, start_new_session=True)
    try:
        _wait_for(lambda: httpx.get(f"{api}/health", timeout=2).status_code == 200, 90,
                  "the Prefect server's /api/health", [(server, log)])
    except BaseException:
        _stop(server)
        raise
    return server, api, dict(base_env, PREFECT_API_URL=api)


def _post(api: str, path: str, body: dict) -> list:
    r = httpx.post(f"{api}{path}", json=body, timeout=10)
    r.raise_for_status()
    return r.json()


def _run_logs(api: str, flow_run_id: str) -> list[str]:
    """Every log message of a flow run, oldest first: /logs/filter returns at most the server's
    default limit (200) per call, and a Dask-runner backtest writes more than that, so page."""
    out: list[str] = []
    while True:
        page = _post(api, "/logs/filter", {"logs": {"flow_run_id": {"any_": [flow_run_id]}},
                                           "sort": "TIMESTAMP_ASC", "offset": len(out), "limit": 200})
        out += [lg["message"] for lg in page]
        if len(page) < 200:
            return out


@pytest.mark.slow
def test_backtest_deployment_through_the_rest_api(tmp_path):
    """Issue 16 through the REST API of a real server, runs executed on the Dask task runner
    (production: `leonid serve --runner dask`, 2 worker processes): every parameter of the
    backtest deployment is described (scenarios and refresh enums), every artifact of a
    finished run has a key, a second identical run shows its reused tasks as Cached with the
    artefact keys in their messages, a log line names the output folder; a third run with
    every `--refresh` stage name recomputes every stage (nothing Cached) and logs that a
    backtest has no forecast stage; `trigger --wait` names a 409 and prints a failed run's reason."""
    server = serve = None
    art = tmp_path / "artefacts"
    serve_log = tmp_path / "serve.log"
    try:
        server, api, env = _start_server(tmp_path)
        with open(serve_log, "wb") as out:
            serve = subprocess.Popen(
                [sys.executable, "-m", "flows.cli", "serve", "--only", "backtest", "--artefacts", str(art),
                 "--runner", "dask"], env=dict(env, LEONID_WORKERS="2"), cwd=tmp_path, stdout=out,
                stderr=subprocess.STDOUT, start_new_session=True)

        def deployment():
            r = httpx.get(f"{api}/deployments/name/leonid-backtest/backtest", timeout=5)
            return r.json() if r.status_code == 200 else None

        dep = _wait_for(deployment, 90, "the served backtest deployment", [(serve, serve_log)])
        props = dep["parameter_openapi_schema"]["properties"]
        assert {"histories", "out", "scenarios", "dispersions", "lookback_study", "refresh"} <= set(props)
        undescribed = [k for k, v in props.items() if not v.get("description")]
        assert not undescribed, undescribed
        assert "fraction" in props["dispersions"]["description"].lower()
        untyped = [k for k, v in props.items() if not (v.get("type") or v.get("anyOf") or v.get("allOf")
                                                        or v.get("$ref"))]
        assert not untyped, untyped
        enum = json.dumps(props["scenarios"]) + json.dumps(dep["parameter_openapi_schema"].get("definitions", {}))
        assert all(s in enum for s in ("perfect", "historical", "predictive", "all"))
        from flows.runtime import REFRESH_STAGES

        assert props["refresh"]["items"]["enum"] == list(REFRESH_STAGES)  # the CLI's --refresh names

        def trigger(*params, expect=0):
            argv = [sys.executable, "-m", "flows.cli", "trigger", "backtest", "--wait", "--timeout", "400", "--json"]
            for p in params:
                argv += ["--param", p]
            r = subprocess.run(argv, env=env, cwd=tmp_path, capture_output=True, text=True, timeout=500,
                               check=False)
            assert r.returncode == expect, r.stdout + r.stderr + serve_log.read_text()[-4000:]
            return r

        small = ["norad_ids=[4814, 42775]", 'scenarios=["historical"]', "cases=2", "n_boot=10", "figures=false"]
        runs = [json.loads(trigger(*small).stdout) for _ in range(2)]
        assert [r["state"] for r in runs] == ["COMPLETED", "COMPLETED"]

        for run in runs:
            arts = _post(api, "/artifacts/filter", {"artifacts": {"flow_run_id": {"any_": [run["flow_run_id"]]}}})
            assert {"backtest-report", "backtest-outputs", "backtest-table2", "backtest-stage-counts"} <= {
                a["key"] for a in arts}
            assert all(a["key"] for a in arts), [(a["type"], a["description"]) for a in arts if not a["key"]]
            progress = [a["key"] for a in arts if a["type"] == "progress"]
            assert len(progress) == len(set(progress)), progress  # one progress artifact per stage

        def task_states(run):
            trs = _post(api, "/task_runs/filter", {"flow_runs": {"id": {"any_": [run["flow_run_id"]]}}})
            return {t["name"]: t["state"]["name"] for t in trs}

        def task_runs(run):
            return _post(api, "/task_runs/filter", {"flow_runs": {"id": {"any_": [run["flow_run_id"]]}}})

        first, second = task_states(runs[0]), task_states(runs[1])
        assert "Cached" not in first.values(), first
        stage_tasks = {n: s for n, s in second.items() if n.split()[0] in ("ingest", "cb", "propagate", "score")}
        assert {n.split()[0] for n in stage_tasks} == {"ingest", "cb", "propagate", "score"}, second
        assert stage_tasks and all(s == "Cached" for s in stage_tasks.values()), second
        for tr in task_runs(runs[1]):  # the Cached state names the artefact keys it reused
            stage = tr["name"].split()[0]
            if stage in stage_tasks and tr["name"] in stage_tasks:
                assert tr["state"]["type"] == "COMPLETED" and f"{stage}/" in tr["state"]["message"], tr["state"]

        batches = [n for n in stage_tasks if re.search(r"batch \d+/\d+: ", n)]  # "... batch i/n: ids"
        for nid in ("4814", "42775"):  # the names list the objects
            assert any(nid in n.split(": ")[-1] for n in batches if n.startswith("propagate")), stage_tasks

        deadline = time.monotonic() + 30  # the run's last lines reach the API after its final state
        while True:
            logs = _run_logs(api, runs[1]["flow_run_id"])
            out_lines = [m for m in logs if "outputs in" in m]
            if out_lines or time.monotonic() > deadline:
                break
            time.sleep(1.0)
        assert out_lines, (len(logs), logs[-20:])
        folder = out_lines[-1].split("outputs in ")[1].split(" (")[0]
        assert str(art) in folder and (pathlib.Path(folder) / "summary.json").is_file()
        summary = json.loads((pathlib.Path(folder) / "summary.json").read_text())
        assert summary["scenarios"]["historical"]["dispersion_choice"] == "auto"
        assert summary["dispersion"] == 0.25  # the UI's default d is the CLI's auto d
        cached_logs = [m for m in logs if "reused" in m]
        assert cached_logs

        # every --refresh stage name is a valid parameter: all four stages recompute (none Cached,
        # the same task names), and the run says that a backtest has no forecast stage
        third = json.loads(trigger(*small, f"refresh={json.dumps(list(REFRESH_STAGES))}").stdout)
        assert third["state"] == "COMPLETED"
        refreshed = task_states(third)
        assert {n: s for n, s in refreshed.items() if n in stage_tasks} == dict.fromkeys(stage_tasks, "Completed")
        logs3 = _run_logs(api, third["flow_run_id"])
        assert any("refresh forecast: a backtest has no forecast stage" in m for m in logs3), logs3
        assert any("computed artefact propagate/" in m for m in logs3)

        # a parameter the schema refuses: named as a 409, exit 2
        bad = trigger("cases=\"many\"", expect=2)
        assert "409" in bad.stderr and "Traceback" not in bad.stderr
        # a run that fails: the reason is printed
        failed = trigger("histories=/nonexistent", *small[1:], expect=1)
        assert "FAILED" in failed.stderr and "/nonexistent" in failed.stderr and "index.csv" in failed.stderr
    finally:
        _stop(serve)
        _stop(server)


@pytest.mark.slow
def test_installed_package_ships_the_deployment_file_and_serve_finds_it(tmp_path):
    """`leonid serve` from an installed package: setuptools' build of the packages (what a wheel
    holds) has deployments/prefect.yaml and catalogs/watch_list.csv; serve run from that copy in
    another directory uses the packaged file; a ./deployments/prefect.yaml takes precedence."""
    lib = tmp_path / "lib"
    r = subprocess.run([sys.executable, "-c", "from setuptools import setup; setup()", "-q", "build_py",
                        "--build-lib", str(lib)], cwd=PROJECT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    for f in ("deployments/prefect.yaml", "catalogs/watch_list.csv", "flows/backtest.py", "flows/cli.py"):
        assert (lib / f).is_file(), f
    run = tmp_path / "elsewhere"
    run.mkdir()
    code = (f"import sys; sys.path.insert(0, {str(lib)!r})\nimport deployments, flows.cli\n"
            f"assert deployments.__file__.startswith({str(lib)!r}), deployments.__file__\n"
            "sys.exit(flows.cli.main(['serve', '--list']))")
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_API")}
    listing = subprocess.run([sys.executable, "-c", code], cwd=run, env=env, capture_output=True, text=True,
                             timeout=120)
    assert listing.returncode == 0, listing.stderr[-3000:]
    assert f"deployments from {lib / 'deployments' / 'prefect.yaml'}" in listing.stdout
    assert "backtest" in listing.stdout and "msfc-daily" in listing.stdout
    own = run / "deployments"
    own.mkdir()
    (own / "prefect.yaml").write_text("deployments:\n  - name: mine\n    entrypoint: flows/_demo.py:demo_flow\n")
    listing = subprocess.run([sys.executable, "-c", code], cwd=run, env=env, capture_output=True, text=True,
                             timeout=120)
    assert f"deployments from {own / 'prefect.yaml'}" in listing.stdout and "mine" in listing.stdout
    help_text = subprocess.run([sys.executable, "-m", "flows.cli", "serve", "--help"], capture_output=True,
                               text=True, timeout=120).stdout
    assert "./deployments/prefect.yaml" in help_text and "installed" in help_text


def test_every_flow_parameter_is_described_and_typed():
    """What the UI's run form shows: a description and a type for every parameter of every
    deployed flow (no parameter whose only type is None)."""
    import importlib

    import yaml
    from prefect.utilities.callables import parameter_schema

    spec = yaml.safe_load((PROJECT / "deployments" / "prefect.yaml").read_text())
    for dep in spec["deployments"]:
        assert not re.search(r"<[A-Za-z/]", dep.get("description", "")), dep["name"]
        path, name = dep["entrypoint"].split(":")
        fl = getattr(importlib.import_module(path.removesuffix(".py").replace("/", ".")), name)
        props = parameter_schema(fl).model_dump()["properties"]
        for p, v in props.items():
            assert v.get("description"), f"{dep['name']}: parameter {p} has no description"
            # the UI renders descriptions as markdown: an HTML-like <placeholder> would vanish
            assert not re.search(r"<[A-Za-z/]", v["description"]), f"{dep['name']}: {p}: {v['description']}"
            types = [v.get("type")] + [a.get("type") for a in v.get("anyOf", [])]
            assert any(t not in (None, "null") for t in types) or v.get("allOf") or v.get("$ref") or \
                v.get("items"), f"{dep['name']}: parameter {p} has no type: {v}"


def test_shared_parameter_descriptions_reach_every_flow_that_takes_them():
    """The stage flows and the backtest flow describe their common parameters once
    (flows.parameters): each flow's schema carries the shared text unless the flow words it
    itself, and a parameter without any description fails at import, naming flow and parameter."""
    from prefect.utilities.callables import parameter_schema

    from flows.backtest import backtest_flow
    from flows.cb import cb_flow
    from flows.parameters import PARAMETER_DOCS, described
    from flows.propagate import propagate_flow
    from flows.score import score_flow

    def norm(text):
        return " ".join(text.split())

    for fl in (cb_flow, propagate_flow, score_flow):
        props = parameter_schema(fl).model_dump()["properties"]
        for name, v in props.items():
            assert norm(v["description"]) == norm(PARAMETER_DOCS[name]), (fl.name, name)
        assert "Args:" in fl.description and fl.description.count("Args:") == 1
    props = parameter_schema(backtest_flow).model_dump()["properties"]
    assert norm(props["n_boot"]["description"]) == norm(PARAMETER_DOCS["n_boot"])
    assert "each must be in index.csv" in props["norad_ids"]["description"]

    def f(histories: str = "", nothing_known: int = 0):
        """A flow."""

    with pytest.raises(TypeError, match="f: parameter 'nothing_known' has no description"):
        described()(f)
    with pytest.raises(TypeError, match="does not have: typo"):
        described(typo="x")(f)

    def g(histories: str = ""):
        """A flow.

        Args:
            histories: written twice
        """

    with pytest.raises(TypeError, match="Args: section already"):
        described()(g)


def test_every_flow_accepts_every_refresh_stage_name(tmp_path, caplog):
    """`--refresh` has one vocabulary: every deployed flow with a ``refresh`` parameter accepts
    every stage name the CLI accepts (Prefect validates a UI/`trigger` run's parameters against
    the flow signature); a stage the run does not have is logged, not silently ignored."""
    import importlib
    import logging

    import yaml

    from flows import stages
    from flows.runtime import REFRESH_STAGES

    spec = yaml.safe_load((PROJECT / "deployments" / "prefect.yaml").read_text())
    checked = []
    for dep in spec["deployments"]:
        path, name = dep["entrypoint"].split(":")
        fl = getattr(importlib.import_module(path.removesuffix(".py").replace("/", ".")), name)
        if "refresh" not in fl.parameters.properties:
            continue
        for stage in REFRESH_STAGES:
            assert fl.validate_parameters({"refresh": [stage]})["refresh"] == [stage], (dep["name"], stage)
        assert fl.validate_parameters({"refresh": list(REFRESH_STAGES)})["refresh"] == list(REFRESH_STAGES)
        with pytest.raises(Exception, match="refresh"):
            fl.validate_parameters({"refresh": ["nonsense"]})
        checked.append(dep["name"])
    assert {"backtest", "ingest", "cb", "propagate", "score", "forecast-daily"} <= set(checked), checked

    with caplog.at_level(logging.WARNING, logger="leonid"):
        store = stages.open_store(str(tmp_path), ["propagate", "forecast"], runs=("ingest", "cb", "propagate",
                                                                                   "score"), what="a backtest")
    assert store.refresh == {"propagate", "forecast"}
    assert "refresh forecast: a backtest has no forecast stage (its stages: ingest, cb, propagate, score)" \
        in caplog.text
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="leonid"):
        stages.open_store(str(tmp_path), ["propagate"], runs=("ingest", "cb", "propagate", "score"))
    assert "refresh" not in caplog.text
