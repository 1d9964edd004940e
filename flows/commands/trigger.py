"""``leonid trigger``: create a flow run of a served deployment through the Prefect API.

Exactly what the UI's "Run" button does: the API creates a scheduled flow run for the
deployment; the ``leonid serve`` process picks it up and executes it.
"""

from __future__ import annotations

import json
import sys


def register(sub) -> None:
    p = sub.add_parser(
        "trigger",
        help="start a run of a served deployment (as the Prefect UI does)",
        description="Create a flow run of DEPLOYMENT ('flow-name/deployment-name', or just the "
        "deployment name when it is unique) on the Prefect server at $PREFECT_API_URL.",
    )
    p.add_argument("deployment", help="deployment name, e.g. backtest or leonid-demo/smoke-test")
    p.add_argument("--param", action="append", default=[], metavar="KEY=VALUE",
                   help="flow parameter (repeatable); VALUE is parsed as JSON when it can be "
                        "(numbers, lists, true/false, null), else taken as a string")
    p.add_argument("--wait", action="store_true", help="wait for the run to finish")
    from flows.commands import _args as A

    p.add_argument("--timeout", type=A.positive_float, default=None,
                   help="with --wait: give up after this many seconds (default: no limit)")
    p.add_argument("--json", action="store_true", help="print the run as JSON")
    p.set_defaults(func=run)


def parse_params(pairs: list[str]) -> dict:
    """``["a=1", "b=x", "c=[1,2]"]`` -> ``{"a": 1, "b": "x", "c": [1, 2]}``."""
    out = {}
    for pair in pairs:
        if "=" not in pair:
            raise ValueError(f"--param {pair!r}: expected KEY=VALUE")
        k, v = pair.split("=", 1)
        k = k.strip()
        if not k:
            raise ValueError(f"--param {pair!r}: empty key")
        if k in out:
            raise ValueError(f"--param {k!r} given twice")
        try:
            out[k] = json.loads(v)
        except json.JSONDecodeError:
            out[k] = v
    return out


def resolve_deployment_name(name: str) -> str:
    """``flow/deployment`` as given; a bare deployment name -> its unique ``flow/deployment``."""
    if "/" in name:
        return name
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import DeploymentFilter, DeploymentFilterName

    with get_client(sync_client=True) as client:
        deps = client.read_deployments(
            deployment_filter=DeploymentFilter(name=DeploymentFilterName(any_=[name])))
        matches = []
        for d in deps:
            flow = client.read_flow(d.flow_id)
            matches.append(f"{flow.name}/{d.name}")
    if not matches:
        raise ValueError(f"no deployment named {name!r} on the server (is `leonid serve` running?)")
    if len(matches) > 1:
        raise ValueError(f"deployment name {name!r} is ambiguous: {', '.join(sorted(matches))}")
    return matches[0]


def run(args) -> int:
    from flows import runtime

    runtime.configure_prefect_env(quiet=True)
    params = parse_params(args.param)
    url = runtime.configured_api_url()
    if not url:
        raise ValueError("leonid trigger needs a Prefect server: set PREFECT_API_URL "
                         "(e.g. http://127.0.0.1:4200/api; see deployments/README.md)")
    import httpx
    from prefect.deployments import run_deployment

    from leonid_core.errors import InputDataError

    timeout = args.timeout if args.wait else 0
    try:
        full_name = resolve_deployment_name(args.deployment)
        flow_run = run_deployment(full_name, parameters=params, timeout=timeout, as_subflow=False,
                                  poll_interval=2)
    except httpx.HTTPStatusError as exc:
        raise api_refusal(exc, args.deployment) from None
    except httpx.TransportError as exc:
        raise InputDataError(f"cannot reach the Prefect API at {url}: {exc}") from None
    state = flow_run.state
    ui = url.removesuffix("/api")
    info = {"deployment": full_name, "flow_run_id": str(flow_run.id), "flow_run_name": flow_run.name,
            "state": state.type.value if state else None, "parameters": params,
            "url": f"{ui}/runs/flow-run/{flow_run.id}"}
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        print(f"{full_name}: flow run {flow_run.name} ({flow_run.id}) -> "
              f"{info['state']}\n  {info['url']}")
    if args.wait:
        if state is None or not state.is_final():
            print(f"leonid trigger: run not finished after {args.timeout} s", file=sys.stderr)
            return 3
        if not state.is_completed():
            print(f"leonid trigger: error: run {flow_run.name} ended {state.type.value}: {failure_reason(flow_run)}",
                  file=sys.stderr)
            return 1
    return 0


def failure_reason(flow_run) -> str:
    """Why a finished run did not complete: the state's message (Prefect puts the flow's
    exception there) and the run's last ERROR log line, else the state name."""
    state = flow_run.state
    parts = [(state.message or "").strip()] if state and state.message else []
    try:
        from prefect.client.orchestration import get_client
        from prefect.client.schemas.filters import LogFilter, LogFilterFlowRunId, LogFilterLevel

        with get_client(sync_client=True) as client:
            logs = client.read_logs(log_filter=LogFilter(flow_run_id=LogFilterFlowRunId(any_=[flow_run.id]),
                                                         level=LogFilterLevel(ge_=40)))
        lines = [ln.strip() for lg in logs for ln in lg.message.splitlines() if ln.strip()]
        if lines and not any(lines[-1] in p for p in parts):
            parts.append(lines[-1])
    except Exception:  # noqa: BLE001, S110 - the state's own message is still reported
        pass
    return " | ".join(parts) or (state.name if state else "no state")


def api_refusal(exc, deployment: str):
    """A LeonidError for an HTTP error answer of the API, named for what it is."""
    from leonid_core.errors import InputDataError, UsageError

    code = exc.response.status_code
    try:
        detail = exc.response.json().get("detail", exc.response.text)
    except ValueError:
        detail = exc.response.text
    if code == 409:
        return UsageError(f"the Prefect server refused the run of {deployment!r} (409 Conflict: the parameters "
                          f"do not validate against the deployment's schema): {detail}")
    if code == 404:
        return UsageError(f"the Prefect server has no deployment {deployment!r} (404): {detail}")
    return InputDataError(f"the Prefect API answered {code} for {deployment!r}: {detail}")
