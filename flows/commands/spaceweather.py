"""``leonid spaceweather``: which space-weather file is used, its coverage, and values at a date.

    leonid spaceweather [--space-weather-file FILE | --download [--url URL]] [--at DATE] [--include-predicted] [--json]

Without ``--space-weather-file``/``--download`` the newest of the cached download and the packaged offline
files is used (``leonid_core.io.spaceweather_files.latest_history``).
"""

from __future__ import annotations

import argparse
import json


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "spaceweather",
        help="show the space-weather source, its coverage and the NRLMSISE-00 inputs at a date",
        description=(
            "Show which space-weather file is used (newest observed data among the cached "
            "download and the packaged copies, unless --file/--download), its coverage, and "
            "with --at the file's daily values and the NRLMSISE-00 inputs at that time."
        ),
    )
    src = p.add_mutually_exclusive_group()
    from flows.commands import _args as A

    src.add_argument("--space-weather-file", type=A.existing_file, metavar="FILE",
                     help="space-weather file (SW-All.csv/.txt, SpaceWeather-All-v1.2.txt)")
    src.add_argument("--download", action="store_true", help="refresh the cached CelesTrak file first and use it")
    p.add_argument("--url", default=None, help="download URL (default: CelesTrak SW-All.csv)")
    p.add_argument("--max-age-days", type=A.nonnegative_float, default=1.0,
                   help="re-download if the cache is older [days] (default 1)")
    p.add_argument("--at", type=A.utc_date, metavar="DATE", help="UTC date/time (ISO 8601) to show values for")
    p.add_argument(
        "--include-predicted",
        action="store_true",
        help="use daily-predicted rows as data too (default: observed rows only)",
    )
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def _summary(args: argparse.Namespace) -> dict:
    import numpy as np

    from leonid_core.spaceweather.celestrak_format import load_space_weather
    from leonid_core.spaceweather.history import HistoricalSpaceWeather
    from leonid_core.io.spaceweather_files import CELESTRAK_SW_URL, download_space_weather, latest_history
    from leonid_core.timeutil import mjd_to_iso, to_mjd

    if args.space_weather_file:
        history = load_space_weather(args.space_weather_file)
        chosen = "--space-weather-file"
    elif args.download:
        path = download_space_weather(args.url or CELESTRAK_SW_URL, max_age_days=args.max_age_days)
        history = load_space_weather(path)
        chosen = "--download"
    else:
        history = latest_history()
        chosen = "newest observed data among cached and packaged files"
    source = HistoricalSpaceWeather(history, observed_only=not args.include_predicted)
    lo, hi = source.coverage_mjd
    out = {
        "source": history.source,
        "chosen_by": chosen,
        "first_day": str(history.dates[0]),
        "last_observed_day": str(history.last_observed_date),
        "last_daily_row": str(history.dates[-1]),
        "n_days": history.ndays,
        "n_observed_days": history.n_observed,
        "msis_rows": "observed + daily predicted" if args.include_predicted else "observed only",
        "msis_coverage": {"start": mjd_to_iso(lo), "end_exclusive": mjd_to_iso(hi)},
        "flare_burst_days_replaced": [str(d) for d in source.flare_burst_dates],
        "rows": history.report.to_dict(max_entries=20) if history.report is not None else None,
        "days_without_usable_row": {d: r for d, r in history.gaps.items()},
    }
    if args.at:
        mjd = float(to_mjd(args.at))
        inputs = source.msis_inputs(np.array([mjd]))  # raises with the coverage if outside
        i = history.index_of(np.datetime64(mjd_to_iso(mjd).rstrip("Z"), "D"))
        out["at"] = {
            "time": mjd_to_iso(mjd),
            "day": str(history.dates[i]),
            "row_observed": bool(history.observed[i]),
            "f107_obs_sfu": float(history.f107_obs[i]),
            "f107_adj_sfu": float(history.f107_adj[i]),
            "f107_obs_ctr81_file_sfu": float(history.f107_obs_ctr81[i]),
            "f107_obs_lst81_file_sfu": float(history.f107_obs_lst81[i]),
            "ap_daily": float(history.ap_daily[i]),
            "ap_3h": [float(v) for v in history.ap_3h[i]],
            "msis": {
                "f107_prev_day_obs_sfu": float(inputs.f107[0]),
                "f107a_ctr81_sfu": float(inputs.f107a[0]),
                "ap": [float(v) for v in inputs.ap[0]],
            },
        }
    return out


def run(args: argparse.Namespace) -> int:
    out = _summary(args)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"source:             {out['source']}")
    print(f"chosen by:          {out['chosen_by']}")
    print(f"first day:          {out['first_day']}")
    print(f"last observed day:  {out['last_observed_day']}")
    print(f"last daily row:     {out['last_daily_row']} ({out['n_days'] - out['n_observed_days']} daily predicted)")
    cov = out["msis_coverage"]
    print(f"NRLMSISE-00 inputs: {cov['start']} .. {cov['end_exclusive']} (exclusive; {out['msis_rows']})")
    r = out["rows"]
    if r:
        print(f"rows:               read {r['n_read']} = ok {r['n_ok']} + duplicates {r['n_duplicates']} + "
              f"quarantined {r['n_quarantined']} + monthly (skipped) {r['n_skipped_other']}")
        for e in r["quarantine"]:
            print(f"  quarantined: {e['source']}:{e['line']}: {e['code']}: {e['reason']}")
        for note in r["notes"]:
            print(f"  note: {note}")
    gaps = out["days_without_usable_row"]
    if gaps:
        print(f"days without a usable row ({len(gaps)}; a time that needs one is an error): "
              + ", ".join(list(gaps)[:10]) + (" ..." if len(gaps) > 10 else ""))
    if out["flare_burst_days_replaced"]:
        print(f"flare-burst F10.7 days replaced by previous day: {', '.join(out['flare_burst_days_replaced'])}")
    if "at" in out:
        a = out["at"]
        m = a["msis"]
        print(f"at {a['time']} (day {a['day']}, {'observed' if a['row_observed'] else 'predicted'} row):")
        print(f"  F10.7 obs {a['f107_obs_sfu']:.1f}  adj {a['f107_adj_sfu']:.1f}  file Ctr81 {a['f107_obs_ctr81_file_sfu']:.1f}  Lst81 {a['f107_obs_lst81_file_sfu']:.1f} sfu")
        print(f"  Ap {a['ap_daily']:g}  ap(3h) {' '.join(f'{v:g}' for v in a['ap_3h'])}")
        print(f"  NRLMSISE-00: f107 (previous day, observed) {m['f107_prev_day_obs_sfu']:.1f} sfu, "
              f"f107a (81-day centred) {m['f107a_ctr81_sfu']:.2f} sfu")
        print(f"  ap[7] = [{', '.join(f'{v:g}' for v in m['ap'])}]")
    return 0
