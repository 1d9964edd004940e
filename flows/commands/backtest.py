"""``leonid backtest``: scenarios x dispersions over a histories directory, through the Prefect flow."""

from __future__ import annotations

from pathlib import Path


def register(sub) -> None:
    from flows.commands import _args as A
    from leonid_core.spaceweather.forecast_methods import DEFAULT_SOLAR_FORECAST, METHOD_CHOICES
    from flows.runtime import add_runtime_arguments
    from leonid_core.backtest import scenarios as S
    from leonid_core.drag.solar_correction import CB_METHOD_HELP, CB_METHODS, DEFAULT_CB_METHOD
    from leonid_core.spaceweather.fluctuations import DEFAULT_FLUCTUATIONS, FLUCTUATION_CHOICES

    auto = "; ".join(f"{m}: " + " / ".join(f"{s} {100 * d:g} %%" for s, d in t.items())
                     for m, t in S.AUTO_DISPERSION.items())
    p = sub.add_parser(
        "backtest",
        help="backtest lifetime predictions against decayed objects (the main job)",
        description="Predict the 300 km crossing of decayed objects from one year before it and score "
        "the predictions (CRPS, median error, rank-percentile calibration). Runs through the Prefect "
        "backtest flow with cached artefacts: reruns compute only what changed.",
    )
    p.add_argument("--histories", type=A.histories_dir, default=None, metavar="DIR",
                   help="directory with index.csv + histories/ (default: the embedded real sample)")
    p.add_argument("--scenario", type=A.scenarios, default=list(S.SCENARIOS), metavar="NAME[,NAME]",
                   help=f"{', '.join(S.SCENARIOS)}, all, or a comma list (default all)")
    p.add_argument("--dispersion", type=A.dispersions, default=[], metavar="D[,D...]|auto",
                   help="drag dispersion d as a fraction (0.25 = 25 %%), or a comma list (a sweep: the "
                        f"CvM-optimal d is reported), or 'auto' = the calibrated d per scenario ({auto}; "
                        f"{S.AUTO_DISPERSION_SOURCE}) (default auto)")
    p.add_argument("--cases", type=A.positive_int, default=S.DEFAULT_CASES,
                   help=f"dispersed cases per object (default {S.DEFAULT_CASES})")
    p.add_argument("--predictive-cases", type=A.positive_int, default=S.DEFAULT_PREDICTIVE_CASES,
                   help=f"dispersed cases for the predictive scenario (default {S.DEFAULT_PREDICTIVE_CASES}, "
                        "as the whitepaper)")
    p.add_argument("--lookback-days", type=A.positive_float, default=S.DEFAULT_LOOKBACK_DAYS, metavar="DAYS",
                   help=f"C_B lookback window before the start for historical/predictive [days > 0] "
                        f"(default {S.DEFAULT_LOOKBACK_DAYS:g})")
    p.add_argument("--lead-days", type=A.positive_float, default=S.DEFAULT_LEAD_DAYS, metavar="DAYS",
                   help=f"start = truth - lead [days] (default {S.DEFAULT_LEAD_DAYS:g})")
    p.add_argument("--lookback-study", type=A.positive_floats, default=None, metavar="DAYS[,DAYS]",
                   help="comma list of C_B lookback windows, e.g. 7,30,365: the historical scenario with "
                        "each over the dispersion sweep (whitepaper Figure 11); needs a --dispersion list")
    p.add_argument("--cb-method", default=DEFAULT_CB_METHOD, choices=CB_METHODS,
                   help="C_B estimation and propagation density, the same in both: "
                        + "; ".join(f"'{m}' = {CB_METHOD_HELP[m]}" for m in CB_METHODS)
                        + f" (default {DEFAULT_CB_METHOD})")
    p.add_argument("--cb-source", choices=("tle", "discos"), default="tle",
                   help="where C_B comes from: tle = estimated from the element sets (default); discos = "
                        "2.2 xSectAvg / mass from the DISCOS table of --discos (objects without mass/area "
                        "excluded with that reason)")
    p.add_argument("--discos", type=A.existing_file, default=None, metavar="FILE",
                   help="DISCOS object table (Parquet/CSV: satno, mass [kg], xSectAvg [m^2]); your own copy, "
                        "see README 'DISCOS'")
    p.add_argument("--compare-cb-sources", action="store_true",
                   help="run both C_B sources on the same set-ups and write the comparison report "
                        "(cb_comparison.json/.parquet, <scenario>_cb_comparison.png, Table 2 rows); needs --discos")
    p.add_argument("--solar-forecast", default="default", choices=METHOD_CHOICES,
                   help="solar-cycle forecast of the predictive scenario: msfc (NASA MSFC issue as published, the "
                        "whitepaper's), anchored (MSFC anchored to the observed recent level), analog (anchored averaged "
                        "with a phase-analog regression on the observed record), default (= "
                        + DEFAULT_SOLAR_FORECAST + ")")
    p.add_argument("--driver-fluctuations", default=DEFAULT_FLUCTUATIONS, choices=FLUCTUATION_CHOICES,
                   help="predictive scenario: none (default; every case sees the solar forecast's smooth F10.7/Ap "
                        "level) or bootstrap (each case's drivers carry day-to-day and storm fluctuations "
                        "block-bootstrapped from the observed record before the start)")
    A.add_norad_ids(p)
    A.add_space_weather_file(p)
    p.add_argument("--n-boot", type=A.positive_int, default=S.DEFAULT_N_BOOT,
                   help=f"bootstrap resamples per object (default {S.DEFAULT_N_BOOT})")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    A.add_out_dir(p, required=True, what="predictions, scores, summary.json, table2.md and figures")
    p.add_argument("--json", action="store_true", help="print summary.json instead of the table")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    add_runtime_arguments(p)
    p.set_defaults(func=run)


def validate(args) -> None:
    """Checks that need more than one argument (before any server or cluster starts)."""
    from flows.commands._args import check_norad_ids_in_index
    from leonid_core.io.tle_store import embedded_sample_dir
    from leonid_core.errors import UsageError

    if (args.cb_source == "discos" or args.compare_cb_sources) and not args.discos:
        raise UsageError("--cb-source discos and --compare-cb-sources need --discos FILE (a DISCOS object table)")
    if args.lookback_study and len(args.dispersion) < 2:
        raise UsageError("--lookback-study needs a --dispersion sweep (e.g. 0.1,0.2,0.3,0.4): each window is "
                         "reported at its CvM-optimal d")
    check_norad_ids_in_index(args.histories or str(embedded_sample_dir()), args.norad_ids)
    if args.cb_source == "discos" or args.compare_cb_sources:
        from flows.commands._args import check_discos_table

        check_discos_table(args.discos)


def flow_parameters(args) -> dict:
    """The backtest flow's parameters from the parsed arguments (names as in the flow signature)."""
    from flows.runtime import refresh_stages

    return dict(histories=args.histories or "", out=str(Path(args.out).resolve()), scenarios=args.scenario,
                dispersions=args.dispersion, cases=args.cases, predictive_cases=args.predictive_cases,
                lookback_days=args.lookback_days, lead_days=args.lead_days, n_boot=args.n_boot,
                norad_ids=args.norad_ids or [], artefacts=args.artefacts or "",
                space_weather_file=args.space_weather_file or "", figures=not args.no_figures,
                lookback_study=args.lookback_study or [], refresh=refresh_stages(args) or [],
                cb_source=args.cb_source, discos=str(Path(args.discos).resolve()) if args.discos else "",
                compare_cb_sources=bool(args.compare_cb_sources), solar_forecast=args.solar_forecast,
                cb_method=args.cb_method, driver_fluctuations=args.driver_fluctuations)


def run(args) -> int:
    import json
    import sys

    from flows.runtime import configure_prefect_env, run_flow

    validate(args)
    configure_prefect_env()
    from tasks.progress import announce, progress_enabled

    progress_enabled(not args.quiet and not args.json)
    announce(f"outputs in {args.out}")
    if args.no_prefect:  # the implementation alone: Prefect is not imported
        from flows.backtest_impl import backtest

        flow = None
    else:
        from flows.backtest import backtest, backtest_flow as flow

    summary = run_flow(flow, flow_parameters(args), impl=backtest, no_prefect=args.no_prefect,
                       runner=args.runner, dask_address=args.dask_address, n_workers=args.workers)
    if args.json:
        print(json.dumps(summary, indent=2, default=str))
    else:
        print_table(summary)
    return backtest_exit_status(summary, summary["out"], stream=sys.stderr if args.json else sys.stdout)


def backtest_exit_status(summary: dict, out: str, *, stream=None) -> int:
    """1 with a one-line error when no object could be scored; 4 when objects were scored but
    some were excluded (the line ``N of M objects excluded (see OUT/exclusions.csv)``; written
    to ``stream``: stdout after the table, stderr with --json); else 0."""
    import sys

    from flows.commands._exit import EXIT_DATA, exclusions_status

    if not summary.get("table2"):
        print(f"leonid backtest: error: no object could be scored ({summary.get('n_objects_ingested', 0)} ingested, "
              f"{summary.get('n_objects_set_up', 0)} set up, {len(summary.get('excluded') or [])} excluded; "
              f"reasons in {Path(out) / 'exclusions.csv'})", file=sys.stderr)
        return EXIT_DATA
    return exclusions_status(summary.get("excluded") or [], int(summary.get("n_objects_total") or 0),
                             str(Path(out) / "exclusions.csv"), stream=stream)


def print_table(summary: dict) -> None:
    print("Backtest: 1-year lifetime predictions scored against the true 300 km crossing")
    print(f"{'scenario':<12} {'d':>5} {'chosen':>7} {'objects':>7} {'median CRPS':>18} {'p90 CRPS':>9} "
          f"{'median err':>10} {'CvM':>6} {'compute':>8}")
    for r in summary["table2"]:
        crps = f"{r['median_crps_days']:.1f} d ({r['median_crps_pct']:.1f}%)"
        compute_s = r.get("propagation_compute_s")  # absent for the comparison rows (same runs)
        compute = f"{compute_s:.0f}s" if compute_s is not None and compute_s == compute_s else "-"
        if r.get("label"):
            print(f"  {r['label']}:")
        print(f"{r['scenario']:<12} {100 * r['dispersion']:>4.0f}% {r.get('dispersion_choice', ''):>7} "
              f"{r['n_objects']:>7} {crps:>18} {r['p90_crps_days']:>7.1f} d {r['median_error_days']:>+8.1f} d "
              f"{r['cvm']:>6.3f} {compute:>8}")
    st = summary.get("stages", {})
    print("artefacts: " + ", ".join(f"{k} {v['computed']} computed / {v['reused']} reused"
                                    + (f" / {v['recomputed_damaged']} recomputed (damaged)"
                                       if v.get("recomputed_damaged") else "") for k, v in st.items()))
    for r in summary.get("lookback_study") or []:
        print(f"lookback {r['label']:>6}: median CRPS {r['median_crps_days']:.1f} d at d = {100 * r['dispersion']:.0f}% "
              f"(CvM {r['cvm']:.3f}, {r['n_objects']} objects)")
    for c in summary.get("cb_comparison") or []:
        print(f"C_B comparison ({c['scenario']}): {c['n_common']} objects with both; median CRPS "
              f"{c['median_crps_days_tle']:.1f} d (TLE) vs {c['median_crps_days_discos']:.1f} d (DISCOS): "
              f"ratio {c['ratio_median_crps']:.2f}")
    out = summary["out"]
    print(f"runtime {summary['runtime_s']:.1f} s; outputs in {out}")
