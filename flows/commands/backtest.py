"""``leonid backtest``: scenarios x dispersions over a histories directory, through the Prefect flow."""

from __future__ import annotations

from pathlib import Path

from leonid_core.backtest.dispersion import auto_dispersion
from leonid_core.drag.solar_correction import CB_METHODS, DEFAULT_CB_METHOD

SCENARIO_CHOICES = ("perfect", "historical", "predictive", "all")


def embedded_sample_dir() -> Path:
    from flows.stages import embedded_sample_dir as f

    return f()


def register(sub) -> None:
    from flows.runtime import add_runtime_arguments

    p = sub.add_parser(
        "backtest",
        help="backtest lifetime predictions against decayed objects (the main job)",
        description="Predict the 300 km crossing of decayed objects from one year before it and score "
        "the predictions (CRPS, median error, rank-percentile calibration). Runs through the Prefect "
        "backtest flow with cached artefacts: reruns compute only what changed.",
    )
    p.add_argument("--histories", default=None, metavar="DIR",
                   help="directory with index.csv + histories/ (default: the embedded real sample)")
    p.add_argument("--scenario", default="all", metavar="NAME",
                   help="perfect, historical, predictive, all, or a comma list (default all)")
    p.add_argument("--dispersion", default="auto", metavar="D",
                   help="drag dispersion d, or a comma list (a sweep; the CvM-optimal d is reported), "
                        "or 'auto' = the d per scenario and C_B method calibrated by CvM on the shared decayed objects "
                        "(leonid_core.backtest.dispersion.AUTO_DISPERSION)")
    p.add_argument("--cases", type=int, default=20, help="dispersed cases per object (default 20)")
    p.add_argument("--predictive-cases", type=int, default=100,
                   help="dispersed cases for the predictive scenario (default 100, as the whitepaper)")
    p.add_argument("--cb-method", default=DEFAULT_CB_METHOD, choices=CB_METHODS,
                   help="C_B estimation and propagation: 'solar-corrected' (default: NRLMSISE-00 with the "
                        "solar-activity density correction of leonid_core.drag.solar_correction, in both) or "
                        "'seed' (the whitepaper's method, NRLMSISE-00 alone)")
    p.add_argument("--lookback-days", type=float, default=30.0,
                   help="C_B lookback before the start for historical/predictive (default 30)")
    p.add_argument("--lookback-study", default=None, metavar="DAYS",
                   help="comma list of C_B lookback windows, e.g. 7,30,365: the historical scenario with "
                        "each over the dispersion sweep (whitepaper Figure 11)")
    p.add_argument("--cb-source", choices=("tle", "discos"), default="tle",
                   help="where C_B comes from: tle = estimated from the element sets (default); discos = "
                        "2.2 xSectAvg / mass from the DISCOS table of --discos (objects without mass/area "
                        "excluded with that reason)")
    p.add_argument("--discos", default=None, metavar="FILE",
                   help="DISCOS object table (Parquet/CSV: satno, mass [kg], xSectAvg [m^2]); your own copy, "
                        "see README 'DISCOS'")
    p.add_argument("--compare-cb-sources", action="store_true",
                   help="run both C_B sources on the same set-ups and write the comparison report "
                        "(cb_comparison.json/.parquet, <scenario>_cb_comparison.png, Table 2 rows); needs --discos")
    p.add_argument("--solar-forecast", default="default", choices=("msfc", "anchored", "default"),
                   help="solar-cycle forecast of the predictive scenario: msfc (NASA MSFC issue as published, the "
                        "whitepaper's), anchored (MSFC anchored to the observed recent level), default (= anchored)")
    p.add_argument("--norad-ids", default=None, help="comma list: only these objects")
    p.add_argument("--n-boot", type=int, default=100, help="bootstrap resamples per object (default 100)")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--out", required=True, metavar="OUTDIR", help="output directory")
    p.add_argument("--json", action="store_true", help="print summary.json instead of the table")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    add_runtime_arguments(p)
    p.set_defaults(func=run)


def parse_scenarios(text: str) -> list[str]:
    names = [s.strip() for s in text.split(",") if s.strip()]
    if "all" in names:
        return ["perfect", "historical", "predictive"]
    bad = [s for s in names if s not in SCENARIO_CHOICES]
    if bad or not names:
        raise ValueError(f"--scenario: unknown {bad or text!r}; choose from {', '.join(SCENARIO_CHOICES)}")
    return names


def parse_dispersions(text: str) -> list[float] | None:
    if text.strip() == "auto":
        return None
    try:
        ds = [float(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise ValueError(f"--dispersion: {text!r} is not 'auto' or a comma list of numbers") from None
    if not ds or any(d < 0 or d >= 10 for d in ds):
        raise ValueError(f"--dispersion: values must be in [0, 10), got {text!r}")
    return ds


def run(args) -> int:
    import json

    from flows.runtime import configure_prefect_env, refresh_stages

    configure_prefect_env()
    from tasks.progress import announce, progress_enabled

    progress_enabled(not args.quiet and not args.json)
    announce(f"outputs in {args.out}")
    scenarios = parse_scenarios(args.scenario)
    dispersions = parse_dispersions(args.dispersion)
    histories = Path(args.histories) if args.histories else embedded_sample_dir()
    ids = [int(s) for s in args.norad_ids.split(",")] if args.norad_ids else None
    if (args.cb_source == "discos" or args.compare_cb_sources) and not args.discos:
        raise ValueError("--cb-source discos and --compare-cb-sources need --discos FILE (a DISCOS object table)")
    if args.discos and not Path(args.discos).is_file():
        raise ValueError(f"--discos: {args.discos} is not a file")
    common = dict(histories=str(histories), out=args.out, cases=args.cases,
                  cb_source=args.cb_source, discos=str(Path(args.discos).resolve()) if args.discos else None,
                  compare_cb_sources=bool(args.compare_cb_sources), solar_forecast=args.solar_forecast,
                  predictive_cases=args.predictive_cases, lookback_days=args.lookback_days,
                  n_boot=args.n_boot, norad_ids=ids, cb_method=args.cb_method, artefacts=args.artefacts,
                  refresh=refresh_stages(args),
                  figures=not args.no_figures,
                  lookback_study=[float(x) for x in args.lookback_study.split(",")] if args.lookback_study else None)
    summaries = []
    if dispersions is None and args.lookback_study:
        raise ValueError("--lookback-study needs an explicit --dispersion sweep (e.g. 0.1,0.2,0.3,0.4)")
    if dispersions is None:  # the auto d per scenario: one flow run per scenario, same store
        for s in scenarios:
            out = args.out if len(scenarios) == 1 else str(Path(args.out) / s)
            summaries.append(_run(args, {**common, "out": out, "scenarios": [s],
                                         "dispersions": [auto_dispersion(s, args.cb_method)]}))
        summary = _merge(summaries, args.out)
    else:
        summary = _run(args, {**common, "scenarios": scenarios, "dispersions": dispersions})
    if args.json:
        print(json.dumps(summary, indent=2, default=str))
    else:
        _print_table(summary, args.out)
    return backtest_exit_status(summary, args.out)


def backtest_exit_status(summary: dict, out: str) -> int:
    """0 when objects were scored (exclusions are listed in the summary and the table's
    ``excluded:`` line); 1 with a one-line error when no object could be scored."""
    import sys

    if summary.get("table2"):
        return 0
    print(f"leonid backtest: error: no object could be scored ({summary.get('n_objects_ingested', 0)} ingested, "
          f"{summary.get('n_objects_set_up', 0)} set up, {len(summary.get('excluded') or [])} excluded; "
          f"reasons in {Path(out) / 'summary.json'})", file=sys.stderr)
    return 1


def _run(args, params: dict) -> dict:
    from flows.backtest import backtest, backtest_flow
    from flows.runtime import run_flow

    return run_flow(backtest_flow, params, impl=backtest, no_prefect=args.no_prefect, runner=args.runner,
                    dask_address=args.dask_address, n_workers=args.workers)


def _merge(summaries: list[dict], out: str) -> dict:
    """One summary.json for per-scenario runs (the first scenario's numbers on top)."""
    from leonid_core.io.atomic import atomic_write_text
    from tasks.report_tasks import summary_json, table2_markdown

    if len(summaries) == 1:
        return summaries[0]
    merged = dict(summaries[0])
    merged["table2"] = [row for s in summaries for row in s["table2"]]
    merged["scenarios"] = {k: v for s in summaries for k, v in s["scenarios"].items()}
    merged["excluded"] = [dict(e, scenario=s["scenario"]) for s in summaries for e in s["excluded"]]
    merged["stages"] = {st: {c: sum(s["stages"][st].get(c, 0) for s in summaries) for c in summaries[0]["stages"][st]}
                        for st in summaries[0]["stages"]}
    merged["runtime_s"] = sum(s["runtime_s"] for s in summaries)
    merged["runs"] = {s["scenario"]: str(Path(out) / s["scenario"]) for s in summaries}
    summary_json(Path(out) / "summary.json", merged)
    atomic_write_text(Path(out) / "table2.md", table2_markdown(merged["table2"]) + "\n")
    return merged


def _print_table(summary: dict, out: str) -> None:
    print("Backtest: 1-year lifetime predictions scored against the true 300 km crossing")
    print(f"{'scenario':<12} {'d':>5} {'objects':>7} {'median CRPS':>18} {'p90 CRPS':>9} {'median err':>10} "
          f"{'CvM':>6} {'compute':>8}")
    for r in summary["table2"]:
        crps = f"{r['median_crps_days']:.1f} d ({r['median_crps_pct']:.1f}%)"
        if r.get("label"):
            print(f"  {r['label']}:")
        print(f"{r['scenario']:<12} {100 * r['dispersion']:>4.0f}% {r['n_objects']:>7} {crps:>18} "
              f"{r['p90_crps_days']:>7.1f} d {r['median_error_days']:>+8.1f} d {r['cvm']:>6.3f} "
              f"{r.get('propagation_compute_s', float('nan')):>7.0f}s")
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
    if summary.get("excluded"):
        print(f"excluded: {len(summary['excluded'])} (reasons in {Path(out) / 'summary.json'})")
    print(f"runtime {summary['runtime_s']:.1f} s; outputs in {out}")
