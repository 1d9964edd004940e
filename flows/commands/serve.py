"""``leonid serve``: serve the deployments of deployments/prefect.yaml to a Prefect server.

Reads the deployment definitions (name, entrypoint, description, tags, parameters,
schedules, concurrency_limit), imports each flow as a module (``flows/backtest.py:backtest_flow``
-> ``flows.backtest``), builds ``flow.to_deployment(...)`` and calls Prefect's ``serve``:
the process registers the deployments, creates scheduled runs and executes every run
(scheduled, from the UI, or ``leonid trigger``) in a subprocess until interrupted.
See deployments/README.md for running the server itself.
"""

from __future__ import annotations

import os
import pathlib
import sys
from typing import Any

_PROJECT_DIR = pathlib.Path(__file__).resolve().parents[2]


def register(sub) -> None:
    p = sub.add_parser(
        "serve",
        help="serve the Prefect deployments (deployments/prefect.yaml) to a Prefect server",
        description="Serve Leonid's deployments (schedules, UI-triggered runs) to the Prefect "
        "server at $PREFECT_API_URL; runs execute in this machine's processes. "
        "Stop with Ctrl-C.",
    )
    p.add_argument("--prefect-file", default=None, metavar="YAML",
                   help="deployment definitions (default: ./deployments/prefect.yaml when the current "
                        "directory has one, else the deployments/prefect.yaml installed with leonid; "
                        "`leonid serve --list` prints the file used)")
    p.add_argument("--only", action="append", default=[], metavar="DEPLOYMENT",
                   help="serve only this deployment (repeatable); default: all")
    p.add_argument("--artefacts", metavar="DIR", default=None,
                   help="artefact store for served runs (sets $LEONID_ARTEFACTS for them)")
    p.add_argument("--watch-list", default=None, metavar="CSV",
                   help="watch-list for deployments that take a watch_list parameter")
    p.add_argument("--runner", choices=("dask", "thread", "none"), default=None,
                   help="task runner of served runs (sets $LEONID_RUNNER; default dask)")
    p.add_argument("--dask-address", default=None,
                   help="existing Dask scheduler for served runs (sets $LEONID_DASK_ADDRESS)")
    from flows.commands import _args as A

    p.add_argument("--limit", type=A.positive_int, default=None,
                   help="maximum number of concurrent flow runs (default: unlimited)")
    p.add_argument("--no-pause-on-shutdown", action="store_true",
                   help="keep schedules active when this process stops")
    p.add_argument("--list", action="store_true",
                   help="print the deployments and their schedules, do not serve")
    p.set_defaults(func=run)


def packaged_prefect_file() -> pathlib.Path:
    """``deployments/prefect.yaml`` as installed with the package (package data); in a source
    tree whose install predates that package, the file next to ``flows/``."""
    from importlib.resources import files

    try:
        return pathlib.Path(str(files("deployments").joinpath("prefect.yaml")))
    except ModuleNotFoundError:
        return _PROJECT_DIR / "deployments" / "prefect.yaml"


def find_prefect_file(path: str | None) -> pathlib.Path:
    """The deployment file: ``path``; else ``./deployments/prefect.yaml`` of the current
    directory (a user's own definitions take precedence); else the packaged one."""
    candidates = [pathlib.Path(path)] if path else [
        pathlib.Path.cwd() / "deployments" / "prefect.yaml",
        packaged_prefect_file(),
    ]
    for c in candidates:
        if c.is_file():
            return c.resolve()
    raise FileNotFoundError(
        "no deployment file: looked for " + ", ".join(str(c) for c in candidates)
        + " (give --prefect-file)")


def load_definitions(prefect_file: pathlib.Path) -> list[dict[str, Any]]:
    """The ``deployments:`` list of a prefect.yaml, validated (name + entrypoint each)."""
    import yaml

    doc = yaml.safe_load(prefect_file.read_text(encoding="utf-8")) or {}
    deps = doc.get("deployments")
    if not isinstance(deps, list) or not deps:
        raise ValueError(f"{prefect_file}: no 'deployments:' list")
    seen = set()
    for i, d in enumerate(deps):
        if not isinstance(d, dict) or not d.get("name") or not d.get("entrypoint"):
            raise ValueError(f"{prefect_file}: deployment #{i + 1} needs 'name' and 'entrypoint'")
        if d["name"] in seen:
            raise ValueError(f"{prefect_file}: deployment name {d['name']!r} appears twice")
        seen.add(d["name"])
    return deps


def entrypoint_module(entrypoint: str) -> tuple[str, str]:
    """``flows/backtest.py:backtest_flow`` -> (``flows.backtest``, ``backtest_flow``);
    ``flows.backtest:backtest_flow`` is accepted too. Importing by module name (not by
    file) keeps task modules picklable by reference for Dask workers."""
    if ":" not in entrypoint:
        raise ValueError(f"entrypoint {entrypoint!r} must be 'path/to/module.py:flow_name'")
    path, name = entrypoint.rsplit(":", 1)
    if path.endswith(".py"):
        p = pathlib.PurePosixPath(path)
        if p.is_absolute() or ".." in p.parts:
            raise ValueError(f"entrypoint {entrypoint!r} must be relative to the project root")
        module = ".".join(p.with_suffix("").parts)
    else:
        module = path
    return module, name


def load_flow(entrypoint: str):
    """Import the flow object named by ``entrypoint`` (clear error if it is missing)."""
    import importlib

    from prefect import Flow

    module_name, attr = entrypoint_module(entrypoint)
    if str(_PROJECT_DIR) not in sys.path:
        sys.path.insert(0, str(_PROJECT_DIR))
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name and module_name.startswith(exc.name):
            raise FileNotFoundError(f"entrypoint {entrypoint}: module {module_name} not found") from exc
        raise
    flow = getattr(module, attr, None)
    if not isinstance(flow, Flow):
        raise TypeError(f"entrypoint {entrypoint}: {module_name}.{attr} is not a Prefect flow")
    return flow


def resolve_watch_list(path: str) -> str:
    """An absolute watch-list path: as given when it exists (relative to the current
    directory), else the file of that name shipped in the ``catalogs`` package
    (``catalogs/watch_list.csv`` works from an installed leonid too)."""
    p = pathlib.Path(path).expanduser()
    if p.is_file():
        return str(p.resolve())
    from importlib.resources import files

    packaged = pathlib.Path(str(files("catalogs").joinpath(p.name)))
    if p.parts[:1] == ("catalogs",) and packaged.is_file():
        return str(packaged)
    raise FileNotFoundError(f"watch-list {path}: no such file (and no packaged catalogs/{p.name})")


def build_deployments(definitions: list[dict[str, Any]], *, watch_list: str | None = None):
    """RunnerDeployments for the definitions (module-path entrypoints, UTC cron schedules)."""
    from prefect.deployments.runner import EntrypointType
    from prefect.schedules import Cron, Interval, RRule

    out = []
    for d in definitions:
        flow = load_flow(d["entrypoint"])
        params = dict(d.get("parameters") or {})
        if "watch_list" in params:
            params["watch_list"] = resolve_watch_list(watch_list or params["watch_list"])
        schedules = []
        for s in d.get("schedules") or []:
            common = {"timezone": s.get("timezone", "UTC"), "active": bool(s.get("active", True)),
                          "parameters": s.get("parameters") or {}}
            if "cron" in s:
                schedules.append(Cron(s["cron"], day_or=s.get("day_or", True), **common))
            elif "interval" in s:
                schedules.append(Interval(s["interval"], **common))
            elif "rrule" in s:
                schedules.append(RRule(s["rrule"], **common))
            else:
                raise ValueError(f"deployment {d['name']}: schedule {s!r} has no cron/interval/rrule")
        out.append(flow.to_deployment(
            name=d["name"], description=d.get("description"), tags=list(d.get("tags") or []),
            parameters=params, schedules=schedules or None,
            concurrency_limit=d.get("concurrency_limit"),
            entrypoint_type=EntrypointType.MODULE_PATH,
        ))
    return out


def run(args) -> int:
    from flows import runtime

    env = {}
    if args.artefacts:
        env["LEONID_ARTEFACTS"] = str(pathlib.Path(args.artefacts).expanduser().resolve())
    if args.runner:
        env[runtime.RUNNER_ENV] = args.runner
    if args.dask_address:
        env[runtime.DASK_ADDRESS_ENV] = args.dask_address
    os.environ.update(env)  # served runs execute in subprocesses that inherit these
    runtime.configure_prefect_env(quiet=False)

    prefect_file = find_prefect_file(args.prefect_file)
    definitions = load_definitions(prefect_file)
    if args.only:
        names = {d["name"] for d in definitions}
        unknown = sorted(set(args.only) - names)
        if unknown:
            raise ValueError(f"unknown deployment(s) {', '.join(unknown)}; "
                             f"{prefect_file} defines: {', '.join(sorted(names))}")
        definitions = [d for d in definitions if d["name"] in set(args.only)]
    if args.list:
        print(f"deployments from {prefect_file}")
        for d in definitions:
            crons = ", ".join(f"{s.get('cron') or s.get('interval') or s.get('rrule')} "
                              f"{s.get('timezone', 'UTC')}" for s in d.get("schedules") or [])
            print(f"{d['name']:22s} {d['entrypoint']:45s} {crons or 'on demand'}")
        return 0
    url = runtime.configured_api_url()
    if not url:
        raise ValueError("leonid serve needs a Prefect server: start one with `prefect server start` "
                         "and set PREFECT_API_URL=http://127.0.0.1:4200/api (deployments/README.md)")
    os.environ["PREFECT_API_URL"] = url
    deployments = build_deployments(definitions, watch_list=args.watch_list)
    from prefect import serve

    print(f"serving {len(deployments)} deployment(s) from {prefect_file} to {url}", flush=True)
    serve(*deployments, limit=args.limit, pause_on_shutdown=not args.no_pause_on_shutdown)
    return 0
