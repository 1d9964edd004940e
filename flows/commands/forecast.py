"""``leonid forecast``: deorbit-date distributions for objects flying at a date (operational use)."""

from __future__ import annotations


#: exclusions listed on the terminal (all of them are in forecast.json)
MAX_LISTED = 10


def register(sub) -> None:
    from flows.commands import _args as A
    from leonid_core.spaceweather.forecast_methods import DEFAULT_SOLAR_FORECAST, METHOD_CHOICES
    from flows.runtime import add_runtime_arguments
    from leonid_core.backtest.scenarios import (DEFAULT_FORECAST_CASES, DEFAULT_FORECAST_CB_METHOD,
                                                DEFAULT_FORECAST_DISPERSION)
    from leonid_core.drag.solar_correction import CB_METHODS
    from leonid_core.spaceweather.fluctuations import DEFAULT_FLUCTUATIONS, FLUCTUATION_CHOICES

    p = sub.add_parser("forecast", help="deorbit-date distribution of objects flying at a date",
                       description="Latest element sets -> C_B -> observed space weather, then the MSFC forecast "
                       "published by the date -> Monte Carlo deorbit-date distribution (predictive-scenario "
                       "dispersion). Data ages are reported; old element sets or space weather give warnings.")
    p.add_argument("--histories", type=A.histories_dir, default=None, metavar="DIR",
                   help="local histories directory (index.csv + histories/); default: the embedded sample, or "
                   "with --watch-list / --norad-ids the latest element sets fetched online (cached)")
    p.add_argument("--watch-list", type=A.existing_file, default=None, metavar="CSV",
                   help="CSV with a norad_id column (objects to forecast)")
    A.add_norad_ids(p)
    p.add_argument("--at", type=A.utc_date, default=None, metavar="DATE",
                   help="forecast date, UTC ISO 8601 (default: the current time)")
    p.add_argument("--cases", type=A.positive_int, default=DEFAULT_FORECAST_CASES,
                   help=f"dispersed cases (default {DEFAULT_FORECAST_CASES})")
    p.add_argument("--dispersion", type=A.dispersion_or_auto, default=DEFAULT_FORECAST_DISPERSION, metavar="D|auto",
                   help="drag dispersion d as a fraction, or auto (default): the predictive scenario's calibrated d "
                        "for the C_B method")
    p.add_argument("--lookback-days", type=A.lookback_days, default=None, metavar="DAYS|all",
                   help="C_B window ending at the latest element set [days > 0], or 'all' (default all)")
    p.add_argument("--cb-source", choices=("tle", "discos"), default="tle",
                   help="tle = C_B estimated from the element sets (default); discos = 2.2 xSectAvg / mass "
                        "from the DISCOS table of --discos")
    p.add_argument("--discos", type=A.existing_file, default=None, metavar="FILE",
                   help="DISCOS object table (Parquet/CSV: satno, mass [kg], xSectAvg [m^2])")
    p.add_argument("--cb-method", default=DEFAULT_FORECAST_CB_METHOD, choices=CB_METHODS,
                   help=f"C_B estimation and propagation density (default {DEFAULT_FORECAST_CB_METHOD} = NRLMSISE-00 "
                   "alone, whose p05..p95 band measured calibrated; solar-corrected = the backtest's default, "
                   "the F81 power law; response-corrected = the response-fraction form)")
    p.add_argument("--tle-warn-days", type=A.nonnegative_float, default=3.0,
                   help="warn when the latest element set is older than this at the date [days] (default 3)")
    p.add_argument("--space-weather-warn-days", type=A.nonnegative_float, default=7.0,
                   help="warn when observed space weather ends more than this before the date [days] (default 7)")
    A.add_space_weather_file(p)
    p.add_argument("--solar-forecast", default="default", choices=METHOD_CHOICES,
                   help="solar-cycle forecast: msfc (NASA MSFC issue as published), anchored (MSFC anchored to the "
                        "observed recent level), analog (anchored averaged with a phase-analog regression "
                        "on the observed record), default (= " + DEFAULT_SOLAR_FORECAST + ")")
    p.add_argument("--driver-fluctuations", default=DEFAULT_FLUCTUATIONS, choices=FLUCTUATION_CHOICES,
                   help="none (default): every case sees the forecast's smooth F10.7/Ap level; bootstrap: each "
                        "dispersed case's drivers carry day-to-day and storm fluctuations block-bootstrapped from "
                        "the observed record before the date (leonid_core.spaceweather.fluctuations)")
    A.add_out_dir(p, what="forecast.json, forecast.md and the deorbit-date figure")
    p.add_argument("--json", action="store_true", help="print the forecast as JSON")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    add_runtime_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    import json
    import sys
    from pathlib import Path

    from flows.runtime import configure_prefect_env, refresh_stages, run_flow

    from flows.commands._args import check_norad_ids_in_index
    from leonid_core.errors import UsageError
    from leonid_core.io.tle_store import embedded_sample_dir, read_watch_list

    if args.cb_source == "discos" and not args.discos:
        raise UsageError("--cb-source discos needs --discos FILE (a DISCOS object table)")
    if args.cb_source == "discos":
        from flows.commands._args import check_discos_table

        check_discos_table(args.discos)
    if args.watch_list:
        read_watch_list(args.watch_list)  # a bad watch-list fails here, before anything starts
    if args.histories:
        check_norad_ids_in_index(args.histories, args.norad_ids)
    configure_prefect_env()
    from flows.forecast import default_at, forecast_flow, forecast_from_parameters
    from tasks.progress import announce, progress_enabled

    progress_enabled(not args.quiet and not args.json)
    at = args.at or default_at()
    histories = args.histories or (None if (args.watch_list or args.norad_ids) else str(embedded_sample_dir()))
    announce(f"forecast at {at}" + (f"; outputs in {args.out}" if args.out else ""))
    params = dict(histories=histories, watch_list=args.watch_list, at=at, cases=args.cases,
                  dispersion=args.dispersion, lookback_days=args.lookback_days, out=args.out,
                  artefacts=args.artefacts, refresh=refresh_stages(args), tle_warn_days=args.tle_warn_days,
                  space_weather_warn_days=args.space_weather_warn_days, space_weather_file=args.space_weather_file,
                  solar_forecast=args.solar_forecast, driver_fluctuations=args.driver_fluctuations,
                  cb_source=args.cb_source, discos=str(Path(args.discos).resolve()) if args.discos else None,
                  cb_method=args.cb_method, norad_ids=args.norad_ids)
    flow_params = {k: ("" if v is None else v) for k, v in params.items()} | {
        "lookback_days": "all" if params["lookback_days"] is None else params["lookback_days"],
        "norad_ids": params["norad_ids"] or [], "refresh": params["refresh"] or []}
    s = run_flow(forecast_flow, flow_params, impl=forecast_from_parameters, no_prefect=args.no_prefect,
                 runner=args.runner, dask_address=args.dask_address, n_workers=args.workers)
    from flows.commands._exit import EXIT_DATA, exclusions_status

    where = s["report"]["exclusions"] if s.get("report") else "the 'not forecast' lines" if not args.json else "the JSON's 'excluded'"
    if args.json:
        print(json.dumps(s, indent=2, default=str))
        if not s["forecasts"]:
            return EXIT_DATA
        return exclusions_status(s.get("excluded", []), s.get("n_objects_total", 0), where, stream=sys.stderr)
    for n in s.get("notes", []):
        print(f"note: {n}")
    if not s["forecasts"]:
        print(s["message"], file=sys.stderr)
        return 1
    inp = s["forecasts"][0]["inputs"]
    print(f"forecast at {s['at']}: {len(s['forecasts'])} of {s['n_objects']} object(s); space weather observed to "
          f"{inp['space_weather_last_observed']} ({inp['space_weather_age_days']:.0f} d before), then MSFC "
          f"{inp['msfc_issue']} (published {inp['msfc_issue_published']}); C_B from {inp['cb_window']}")
    print(f"{'NORAD':>7} {'TLE age d':>9} {'p05':>11} {'p50':>11} {'p95':>11} {'P(<1y)':>7} {'P(<5y)':>7} "
          f"{'P(<25y)':>7} {'C_B m2/kg':>16}")
    for f in s["forecasts"]:
        q = f["deorbit_quantiles"]
        print(f"{f['norad_id']:>7} {f['inputs']['element_set_age_days']:>9.1f} {str(q['p05']):>11} "
              f"{str(q['p50']):>11} {str(q['p95']):>11} {f['p_deorbit_within_1y']:>7.2f} "
              f"{f['p_deorbit_within_5y']:>7.2f} {f['p_deorbit_within_25y']:>7.2f} "
              f"{f['cb_m2_per_kg']:>8.4f}" + (f"±{f['cb_sigma_m2_per_kg']:<7.4f}" if f["cb_sigma_m2_per_kg"] is not None
                                               else f" ({f['cb_source']})"))
    warned = {w for f in s["forecasts"] for w in f["warnings"] if "space weather" in w or "MSFC" in w}
    for w in sorted(warned):
        print(f"warning: {w}")
    for f in s["forecasts"]:
        for w in f["warnings"]:
            if w not in warned:
                print(f"warning: {f['norad_id']}: {w}")
    excluded = s.get("excluded", [])
    for e in excluded[:MAX_LISTED]:
        print(f"  not forecast: {e['item']}: {e['reason']}")
    if len(excluded) > MAX_LISTED:
        where = f" (all in {s['report']['json']})" if s.get("report") else " (all with --json or --out)"
        print(f"  ... and {len(excluded) - MAX_LISTED} more not forecast{where}")
    if s.get("report"):
        print(f"report: {s['report']['markdown']}")
    return exclusions_status(excluded, s.get("n_objects_total", 0), where)
