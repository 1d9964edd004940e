"""``leonid forecast``: deorbit-date distributions for objects flying at a date (operational use)."""

from __future__ import annotations


def register(sub) -> None:
    from flows.runtime import add_runtime_arguments

    p = sub.add_parser("forecast", help="deorbit-date distribution of objects flying at a date",
                       description="Latest TLEs -> C_B (lookback window) -> the MSFC forecast published by the "
                       "date -> Monte Carlo deorbit-date distribution (predictive-scenario dispersion).")
    p.add_argument("--histories", default=None, metavar="DIR",
                   help="histories directory (index.csv + histories/); default: the embedded sample")
    p.add_argument("--watch-list", default=None, help="CSV with a norad_id column (objects to forecast; "
                   "without --histories their latest element sets are fetched from CelesTrak)")
    p.add_argument("--norad-ids", default=None, help="comma list: only these objects")
    p.add_argument("--at", default=None, help="forecast date (ISO, UTC; default now)")
    p.add_argument("--cases", type=int, default=100, help="dispersed cases (default 100)")
    p.add_argument("--dispersion", type=float, default=0.10, help="drag dispersion d (default 0.10)")
    p.add_argument("--lookback-days", type=float, default=30.0, help="C_B lookback (default 30; 0 = all data)")
    p.add_argument("--cb-source", choices=("tle", "discos"), default="tle",
                   help="tle = C_B estimated from the element sets (default); discos = 2.2 xSectAvg / mass "
                        "from the DISCOS table of --discos")
    p.add_argument("--discos", default=None, metavar="FILE",
                   help="DISCOS object table (Parquet/CSV: satno, mass [kg], xSectAvg [m^2])")
    p.add_argument("--out", default=None, help="write OUT/forecast.json")
    p.add_argument("--json", action="store_true")
    add_runtime_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    import json
    from pathlib import Path

    from flows.commands.backtest import embedded_sample_dir
    from flows.runtime import configure_prefect_env, refresh_stages, run_flow

    configure_prefect_env()
    from flows.forecast import forecast, forecast_flow

    if args.cb_source == "discos" and not args.discos:
        raise ValueError("--cb-source discos needs --discos FILE (a DISCOS object table)")
    histories = args.histories or (None if args.watch_list else str(embedded_sample_dir()))
    params = dict(histories=histories, watch_list=args.watch_list, at=args.at, cases=args.cases,
                  dispersion=args.dispersion, lookback_days=args.lookback_days or None, out=args.out,
                  artefacts=args.artefacts, refresh=refresh_stages(args), cb_source=args.cb_source,
                  discos=str(Path(args.discos).resolve()) if args.discos else None,
                  norad_ids=[int(s) for s in args.norad_ids.split(",")] if args.norad_ids else None)
    s = run_flow(forecast_flow, params, impl=forecast, no_prefect=args.no_prefect, runner=args.runner,
                 dask_address=args.dask_address, n_workers=args.workers)
    if args.json:
        print(json.dumps(s, indent=2, default=str))
        return 0
    print(f"forecast at {s['at']}: {len(s['forecasts'])} object(s)")
    print(f"{'NORAD':>7} {'nominal':>11} {'p05':>11} {'p50':>11} {'p95':>11} {'P(<1y)':>7} {'C_B m2/kg':>10}")
    for f in s["forecasts"]:
        q = f["deorbit_quantiles"]
        print(f"{f['norad_id']:>7} {str(f['nominal_deorbit']):>11} {str(q['p05']):>11} {str(q['p50']):>11} "
              f"{str(q['p95']):>11} {f['p_deorbit_within_1y']:>7.2f} {f['cb_m2_per_kg']:>10.4f}")
    for e in s.get("excluded", []):
        print(f"  not forecast: {e['item']}: {e['reason']}")
    return 0
