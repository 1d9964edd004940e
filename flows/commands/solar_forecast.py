"""``leonid solar-forecast``: the solar-cycle forecast a backtest at a date would use, and its next months.

Examples::

    leonid solar-forecast --at 2010-06-15 --json                  # the default method (analog)
    leonid solar-forecast --at 2010-06-15 --method msfc --json    # the MSFC issue as published
    leonid solar-forecast --at 2026-05-10 --update-cache          # fetch newer issues first
    leonid solar-forecast --score out/                            # score every issue with every method
    leonid solar-forecast --score out/ --method msfc,default      # METHOD_forecast_scores_by_lead.csv each
"""

from __future__ import annotations

import json
import sys


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "solar-forecast",
        help="contemporary NASA MSFC solar-cycle forecast for a date (and forecast scoring)",
        description=(
            "Select the most recent NASA MSFC monthly solar-cycle forecast issue already published at a date "
            "(issue M counts as published from the 1st of M+1 by default) and print its 13-month smoothed "
            "F10.7 for the next months."
        ),
    )
    from flows.commands import _args as A
    from leonid_core.spaceweather.forecast_methods import DEFAULT_SOLAR_FORECAST

    p.add_argument("--at", type=A.utc_date, metavar="DATE", help="date (YYYY-MM-DD or ISO time, UTC) of the simulation start")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.add_argument("--months", type=A.positive_int, default=12,
                   help="number of months after the date's month (default 12)")
    p.add_argument(
        "--rule", default="next-month", choices=["next-month", "mid-month"], help="publication-lag rule"
    )
    p.add_argument("--archive-dir", action="append", type=A.existing_dir, metavar="DIR",
                   help="MSFC issue folder(s), repeatable (default: packaged + cache)")
    p.add_argument("--update-cache", action="store_true", help="download issues newer than the archive first")
    A.add_space_weather_file(p)
    p.add_argument("--score", type=A.output_dir, metavar="DIR",
                   help="score all issues; write scores.parquet/csv and figures into DIR")
    p.add_argument("--method", default=None, metavar="NAME",
                   help="solar-cycle forecast method: msfc (NASA MSFC as published), anchored (MSFC anchored to "
                        "the observed recent level), analog (anchored averaged with a phase-analog regression on the "
                        "observed record), default (= " + DEFAULT_SOLAR_FORECAST + "); with --score a comma list or 'all' "
                        "(the default there: every method)")
    p.set_defaults(func=run)


def _load_archive(args):
    from leonid_core.io.msfc_files import default_archive, load_archive

    return load_archive(args.archive_dir) if args.archive_dir else default_archive()


def run(args) -> int:
    import numpy as np

    from leonid_core.spaceweather.forecast_methods import parse_methods, resolve_method
    from leonid_core.spaceweather.msfc import select_issue
    from leonid_core.timeutil import mjd_to_iso, to_mjd

    if not args.at and not args.score:
        from leonid_core.errors import UsageError

        raise UsageError("give --at DATE and/or --score DIR")
    archive = _load_archive(args)
    if args.update_cache:
        from leonid_core.io.msfc_files import update_cache

        res = update_cache(archive)
        print(f"MSFC cache: {res.summary()}", file=sys.stderr)
        archive = _load_archive(args)
    if args.score:
        for method in parse_methods(args.method):
            _score(archive, args.score, args.space_weather_file, method)
    if not args.at:
        return 0
    at = to_mjd(args.at)
    method = resolve_method(args.method or "default")
    base = select_issue(archive, at, rule=args.rule)
    anchored = analog = None
    if method == "anchored":
        from leonid_core.io.spaceweather_files import latest_history
        from leonid_core.spaceweather.anchored import anchored_forecast

        anchored = anchored_forecast(archive, latest_history(args.space_weather_file), at, rule=args.rule,
                                     max_anchor_age_months=None)  # as leonid forecast; the anchor month is shown
        issue = anchored.issue
    elif method == "analog":
        from leonid_core.io.spaceweather_files import latest_history
        from leonid_core.spaceweather.analog import analog_forecast

        analog = analog_forecast(archive, latest_history(args.space_weather_file), at, rule=args.rule,
                                 max_anchor_age_months=None)
        anchored, issue = analog.anchored, analog.issue
    else:
        issue = base
    m0 = np.datetime64(mjd_to_iso(at)[:7], "M")
    months = m0 + 1 + np.arange(args.months)
    idx = (months - issue.months[0]).astype(int)
    ok = (idx >= 0) & (idx < issue.months.size)
    rows = [
        {
            "month": str(m),
            "f107_p50_sfu": float(issue.f107_p50[i]),
            "f107_p5_sfu": float(issue.f107_p5[i]),
            "f107_p95_sfu": float(issue.f107_p95[i]),
            "ap_p50": float(issue.ap_p50[i]),
        }
        for m, i, good in zip(months, idx, ok)
        if good
    ]
    out = {
        "at": mjd_to_iso(at),
        "method": method,
        "issue_month": str(issue.issue_month),
        "issue_file": base.name,
        "issue_path": base.source_path,
        "published_from": mjd_to_iso(issue.published_mjd(args.rule)),
        "publication_rule": args.rule,
        "issue_last_month": str(issue.last_month),
        "quantity": "13-month smoothed F10.7 [sfu] (50 %, with 5 % and 95 %)",
        "next_months": rows,
    }
    if anchored is not None:
        f = anchored.fit
        out["anchored"] = {
            "description": anchored.describe(), "departure_sfu": anchored.departure_sfu,
            "anchor_month": str(anchored.anchor_month), "gain": f.gain, "tau_months": f.tau_months,
            "n_training_issues": f.n_training_issues, "n_training_rows": f.n_training_rows,
            "sigma_scale_at_lead_0_12_60": [float(v) for v in f.scale_at([0, 12, 60])],
        }
    if analog is not None:
        j = int(np.argmin(np.abs(base.lead_months() - 12)))
        k12 = float(analog.analog_sfu[j])
        out["analog"] = {
            "description": analog.describe(),
            "phase_analog_sfu_at_lead_12": k12 if np.isfinite(k12) else None,
            "n_calibration_rows": analog.n_calibration_rows,
        }
    out.update(_observed_join(archive, at, args, method))
    age_days = at - issue.published_mjd(args.rule)
    if age_days > 62:
        out["warning"] = (
            f"the newest issue in the archive was published {age_days:.0f} days before the date; "
            "run with --update-cache to fetch newer issues"
        )
    if len(rows) < args.months:
        out["note"] = f"the issue ends {issue.last_month}; {args.months - len(rows)} month(s) not covered"
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"{out['at']}: {method} forecast from MSFC issue {issue.issue_month} ({base.name}), "
              f"published from {out['published_from']}")
        if anchored is not None:
            print(anchored.describe())
        if analog is not None:
            print(analog.describe())
        print(f"observed space weather: {out['space_weather_file']}")
        for key in ("warning", "note", "observed_join_unavailable"):
            if key in out:
                print(f"{key}: {out[key]}")
        print("month     F10.7 p50   p5     p95    Ap p50")
        for r in rows:
            print(
                f"{r['month']}  {r['f107_p50_sfu']:7.1f} {r['f107_p5_sfu']:7.1f} {r['f107_p95_sfu']:7.1f} "
                f"{r['ap_p50']:6.1f}"
            )
    return 0


def _observed_join(archive, at: float, args, method: str = "msfc") -> dict:
    """The observed side a backtest starting at ``at`` joins the issue to, from the space-weather
    file of the one rule (``--space-weather-file``, else the newest observed of cached and packaged
    files): the file, its last observed day before the start and the 81-day mean F10.7 there, or,
    when that file cannot serve the date, why not."""
    from leonid_core.io.spaceweather_files import latest_history
    from leonid_core.spaceweather.forecast_methods import contemporary_source
    from leonid_core.spaceweather.source import SpaceWeatherCoverageError
    from leonid_core.timeutil import mjd_to_iso

    history = latest_history(args.space_weather_file)
    out = {"space_weather_file": history.source.split(" [")[0]}
    try:
        fc = contemporary_source(method, at, None, archive, history, rule=args.rule)
    except (SpaceWeatherCoverageError, ValueError) as exc:
        out["observed_join_unavailable"] = str(exc)
        return out
    out["observed_join"] = {
        "last_observed_day_end": mjd_to_iso(fc.observed.t_obs_mjd),
        "f107_81d_mean_sfu": fc.observed.f107_81d_sfu,
        "join_offset_sfu": float(fc.join_offset_sfu),
    }
    return out


def _score(archive, outdir, space_weather_file=None, method: str = "msfc") -> None:
    """Score every issue of ``method`` (each made at its publication date) -> METHOD_forecast_scores*.

    Files: ``METHOD_forecast_scores.parquet`` (one row per issue and month),
    ``METHOD_forecast_scores_by_lead.csv`` (per lead: n_rows, n_issues, median_abs_error_sfu,
    mean_error_sfu, rmse_sfu, p90_abs_error_sfu, calibration_5_95, frac_above_p95, frac_below_p5),
    ``METHOD_forecast_scores_by_cycle.csv`` (the same per solar cycle 23/24/25 of the issue month),
    ``METHOD_forecast_scores.png``; for msfc also ``msfc_forecasts.png`` (the archive).
    """
    from pathlib import Path

    import numpy as np

    from leonid_core.spaceweather import forecast_scoring as fs
    from leonid_core.spaceweather.forecast_methods import method_archive
    from leonid_core.plotting import forecast as pf
    from leonid_core.io.spaceweather_files import latest_history

    out = Path(outdir)
    hist = latest_history(space_weather_file)
    issues, skipped = method_archive(method, archive, hist)
    for name, reason in skipped:
        print(f"{method}: issue {name} not scored: {reason}", file=sys.stderr)
    table, summary = fs.score_archive(issues, hist)
    fs.write_table(table, out / f"{method}_forecast_scores.parquet")
    fs.write_table(summary, out / f"{method}_forecast_scores_by_lead.csv")
    fs.write_table(fs.summarise_by_cycle(table), out / f"{method}_forecast_scores_by_cycle.csv")
    if method == "msfc":
        # observed 81-day centred average, recomputed from observed days only (full windows)
        o = np.asarray(hist.observed, dtype=bool)
        f_obs = np.asarray(hist.f107_obs, dtype=float)[o]
        ctr81 = np.convolve(f_obs, np.ones(81) / 81.0, mode="valid")
        dates = np.asarray(hist.dates)[o][40:-40]
        pf.plot_msfc_archive(archive, out / "msfc_forecasts.png", dates, ctr81)
    pf.plot_forecast_scores(summary, out / f"{method}_forecast_scores.png")
    s12 = summary[summary["lead_months"] == 12]
    msg = f"{method}: scored {table['issue'].nunique()} issues, {len(table)} rows -> {out}"
    if len(s12):
        r = s12.iloc[0]
        msg += (
            f"; 12-month lead: RMSE {r['rmse_sfu']:.1f} sfu, median |error| {r['median_abs_error_sfu']:.1f} sfu, "
            f"5-95 % calibration {r['calibration_5_95']:.2f}"
        )
    print(msg, file=sys.stderr)
