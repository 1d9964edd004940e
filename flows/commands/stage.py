"""``leonid stage NAME``: rerun one pipeline stage from a terminal (its upstream artefacts are reused)."""

from __future__ import annotations


def register(sub) -> None:
    from flows.commands import _args as A
    from leonid_core.spaceweather.forecast_methods import DEFAULT_SOLAR_FORECAST, METHOD_CHOICES
    from flows.runtime import add_runtime_arguments
    from leonid_core.backtest import scenarios as S

    p = sub.add_parser("stage", help="run one stage (ingest, cb, propagate, score) with cached artefacts",
                       description="Run one stage flow. Upstream stages run through the same artefact store, "
                       "so only what is missing or changed is computed; the JSON printed lists the stage "
                       "counts (computed / reused) and the artefact keys.")
    p.add_argument("name", choices=S.STAGES, help="the stage to run (with its upstream stages, reused when cached)")
    p.add_argument("--histories", type=A.histories_dir, default=None, metavar="DIR",
                   help="histories directory, index.csv + histories/ (default: the embedded real sample)")
    A.add_norad_ids(p)
    A.add_space_weather_file(p)
    p.add_argument("--scenario", default="historical", choices=S.SCENARIOS,
                   help="scenario for propagate/score (default historical)")
    p.add_argument("--dispersion", type=A.float_in(0.0, 9.999), default=None, metavar="D",
                   help="drag dispersion d as a fraction, 0.25 = 25 %% (default: the scenario's auto d, "
                        + ", ".join(f"{s} {S.auto_dispersion(s):g}" for s in S.SCENARIOS) + " with the default C_B method)")
    p.add_argument("--cases", type=A.positive_int, default=None,
                   help=f"dispersed cases per object (default {S.DEFAULT_CASES}, predictive "
                        f"{S.DEFAULT_PREDICTIVE_CASES})")
    p.add_argument("--lookback-days", type=A.positive_float, default=S.DEFAULT_LOOKBACK_DAYS, metavar="DAYS",
                   help=f"C_B lookback window before the start [days] (default {S.DEFAULT_LOOKBACK_DAYS:g})")
    p.add_argument("--lead-days", type=A.positive_float, default=S.DEFAULT_LEAD_DAYS, metavar="DAYS",
                   help=f"start = truth - lead [days] (default {S.DEFAULT_LEAD_DAYS:g})")
    p.add_argument("--n-boot", type=A.positive_int, default=S.DEFAULT_N_BOOT,
                   help=f"bootstrap resamples per object for score (default {S.DEFAULT_N_BOOT})")
    p.add_argument("--solar-forecast", default="default", choices=METHOD_CHOICES,
                   help="solar-cycle forecast of the predictive scenario (msfc, anchored, analog; "
                        "default: default = " + DEFAULT_SOLAR_FORECAST + ")")
    add_runtime_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    import json

    from flows.commands._args import check_norad_ids_in_index
    from flows.runtime import configure_prefect_env, refresh_stages, run_flow
    from leonid_core.backtest import scenarios as S
    from leonid_core.io.tle_store import embedded_sample_dir

    hist = args.histories or str(embedded_sample_dir())
    check_norad_ids_in_index(hist, args.norad_ids)
    configure_prefect_env()
    import flows.cb
    import flows.ingest
    import flows.propagate
    import flows.score

    base = dict(histories=hist, artefacts=args.artefacts or "", norad_ids=args.norad_ids or [],
                refresh=refresh_stages(args) or [])
    if args.name == "ingest":
        fl, impl, params = flows.ingest.ingest_flow, flows.ingest.ingest, base
    elif args.name == "cb":
        fl, impl = flows.cb.cb_flow, flows.cb.cb
        params = {**base, "lead_days": args.lead_days, "space_weather_file": args.space_weather_file or ""}
    else:
        d = args.dispersion if args.dispersion is not None else S.auto_dispersion(args.scenario)
        n = args.cases or S.cases_for(args.scenario)
        params = {**base, "scenario": args.scenario, "dispersion": d, "cases": n,
                  "lookback_days": args.lookback_days, "lead_days": args.lead_days,
                  "space_weather_file": args.space_weather_file or "", "solar_forecast": args.solar_forecast}
        if args.name == "propagate":
            fl, impl = flows.propagate.propagate_flow, flows.propagate.propagate
        else:
            fl, impl, params = flows.score.score_flow, flows.score.score, {**params, "n_boot": args.n_boot}
    out = run_flow(fl, params, impl=impl, no_prefect=args.no_prefect, runner=args.runner,
                   dask_address=args.dask_address, n_workers=args.workers)
    print(json.dumps(out, indent=2, default=str))
    import sys

    from flows.commands._exit import exclusions_status

    excluded = out.get("excluded", []) if isinstance(out, dict) else []
    keys = out.get("keys", {}) if isinstance(out, dict) else {}
    n_total = len(keys) + len({str(e.get("item")).split(":")[0] for e in excluded})
    return exclusions_status(excluded, n_total, "the JSON's 'excluded'", stream=sys.stderr)
