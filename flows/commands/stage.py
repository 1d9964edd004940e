"""``leonid stage NAME``: rerun one pipeline stage from a terminal (its upstream artefacts are reused)."""

from __future__ import annotations

STAGES = ("ingest", "cb", "propagate", "score")


def register(sub) -> None:
    from flows.runtime import add_runtime_arguments

    p = sub.add_parser("stage", help="run one stage (ingest, cb, propagate, score) with cached artefacts",
                       description="Run one stage flow. Upstream stages run through the same artefact store, "
                       "so only what is missing or changed is computed; the JSON printed lists the stage "
                       "counts (computed / reused) and the artefact keys.")
    p.add_argument("name", choices=STAGES)
    p.add_argument("--histories", default=None, metavar="DIR", help="histories directory (default: embedded sample)")
    p.add_argument("--norad-ids", default=None, help="comma list: only these objects")
    p.add_argument("--scenario", default="historical", choices=("perfect", "historical", "predictive"))
    p.add_argument("--dispersion", type=float, default=0.25)
    p.add_argument("--cases", type=int, default=20)
    p.add_argument("--lookback-days", type=float, default=30.0)
    p.add_argument("--lead-days", type=float, default=365.0)
    p.add_argument("--n-boot", type=int, default=100)
    p.add_argument("--solar-forecast", default="default", choices=("msfc", "anchored", "default"),
                   help="solar-cycle forecast of the predictive scenario (default: default = anchored)")
    add_runtime_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    import json

    from flows.commands.backtest import embedded_sample_dir
    from flows.runtime import configure_prefect_env, refresh_stages, run_flow

    configure_prefect_env()
    import flows.cb
    import flows.ingest
    import flows.propagate
    import flows.score

    hist = args.histories or str(embedded_sample_dir())
    ids = [int(s) for s in args.norad_ids.split(",")] if args.norad_ids else None
    base = dict(histories=hist, artefacts=args.artefacts, norad_ids=ids, refresh=refresh_stages(args))
    if args.name == "ingest":
        fl, impl, params = flows.ingest.ingest_flow, flows.ingest.ingest, base
    elif args.name == "cb":
        fl, impl, params = flows.cb.cb_flow, flows.cb.cb, {**base, "lead_days": args.lead_days}
    else:
        params = {**base, "scenario": args.scenario, "dispersion": args.dispersion, "cases": args.cases,
                  "lookback_days": args.lookback_days, "lead_days": args.lead_days,
                  "solar_forecast": args.solar_forecast}
        if args.name == "propagate":
            fl, impl = flows.propagate.propagate_flow, flows.propagate.propagate
        else:
            fl, impl, params = flows.score.score_flow, flows.score.score, {**params, "n_boot": args.n_boot}
    out = run_flow(fl, params, impl=impl, no_prefect=args.no_prefect, runner=args.runner,
                   dask_address=args.dask_address, n_workers=args.workers)
    print(json.dumps(out, indent=2, default=str))
    return 0
