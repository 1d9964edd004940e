"""``leonid cb``: ballistic coefficient of one object from its TLE history.

    leonid cb --history 43155.tle --at 2024-03-01 --lookback-days 30 --json

Only element sets with epoch <= ``--at`` are read (the estimate never sees later data).
Space weather: the observed history (``--space-weather-file``, else the newest observed of the cached
downloads and packaged files: :func:`leonid_core.io.spaceweather_files.space_weather_file`);
a date outside its coverage is an error, never a fallback.
Exit status: 0 converged, 3 estimate not converged (the JSON says why), 1 error.
"""

from __future__ import annotations

import json


def register(sub) -> None:
    p = sub.add_parser(
        "cb",
        help="estimate the ballistic coefficient C_B = Cd A/m from a TLE history",
        description="Instantaneous C_B from successive TLE pairs (mean angular-momentum loss vs "
        "NRLMSISE-00 drag along the SGP4 path), filtered (manoeuvres, cross-tags, outliers, "
        "level steps) and reduced to one value over a lookback window ending at --at. "
        "Exit status 0 when converged, 3 when not (the output says why).",
    )
    from flows.commands import _args as A

    p.add_argument("--history", required=True, type=A.existing_file, metavar="FILE",
                   help="TLE history FILE of ONE object: 2/3-line TLE, GP CSV or JSON")
    p.add_argument("--format", default="auto",
                   choices=("auto", "3le", "2le", "spacetrack-gp-history-csv", "gp-history-json"),
                   help="history format (default auto: by extension/content)")
    A.add_norad_ids(p, "the object to use if the file holds several (one NORAD id)")
    p.add_argument("--at", type=A.utc_date, default=None, metavar="DATE",
                   help="estimation date, UTC ISO 8601 (default: the last element set)")
    p.add_argument("--lookback-days", type=A.lookback_days, default=30.0, metavar="DAYS|all",
                   help="window length [days > 0] ending at --at, or 'all' (default 30)")
    A.add_space_weather_file(p)
    A.add_out_dir(p, what="processed C_B trace (cb_trace.png) and the per-pair table (cb_pairs.csv)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=run)


def _read_history(path: str, fmt: str, norad: int | None):
    from pathlib import Path

    from leonid_core.elements import history, tle
    from leonid_core.errors import InputDataError, UsageError

    suffix = Path(path).suffix.lower()
    if fmt == "auto":
        fmt = {".csv": "spacetrack-gp-history-csv", ".json": "gp-history-json"}.get(suffix, "auto")
    if fmt == "auto":
        df, report = tle.parse_tle_file(path, "auto")
    else:
        df, report = history.parse_history_file(path, fmt)
    if len(df) == 0:
        raise InputDataError(f"{path}: no valid element sets ({report})")
    ids = sorted(df["norad_id"].unique())
    if norad is not None:
        df = df[df["norad_id"] == norad]
        if len(df) == 0:
            raise UsageError(f"--norad-ids: {path} has no element sets for NORAD {norad} (objects present: {ids})")
    elif len(ids) > 1:
        raise UsageError(f"{path}: holds {len(ids)} objects {ids[:10]}; choose one with --norad-ids")
    return df.sort_values("epoch_mjd").reset_index(drop=True), report


def run(args) -> int:
    from pathlib import Path

    from leonid_core.io.spaceweather_files import latest_history
    from leonid_core.spaceweather.history import HistoricalSpaceWeather
    from leonid_core.drag.estimation import instantaneous_cb_from_frame
    from leonid_core.drag.filtering import estimate_cb
    from leonid_core.timeutil import mjd_to_iso, to_mjd

    from leonid_core.errors import InputDataError, UsageError

    if args.norad_ids and len(args.norad_ids) > 1:
        raise UsageError(f"--norad-ids: give one object, got {len(args.norad_ids)}")
    lookback = args.lookback_days
    df, report = _read_history(args.history, args.format, args.norad_ids[0] if args.norad_ids else None)
    at = float(to_mjd(args.at)) if args.at else float(df["epoch_mjd"].iloc[-1])
    df = df[df["epoch_mjd"] <= at]
    if len(df) < 2:
        raise InputDataError(f"{args.history}: fewer than 2 element sets at or before {mjd_to_iso(at)}")
    history = latest_history(args.space_weather_file)
    sw = HistoricalSpaceWeather(history)
    inst = instantaneous_cb_from_frame(df, sw)
    est = estimate_cb(inst, at_mjd=at, lookback_days=lookback)
    out = est.to_dict()
    out = {
        "norad_id": int(df["norad_id"].iloc[0]),
        "at": mjd_to_iso(at),
        "lookback_days": lookback,
        "cb_m2_per_kg": out["cb_m2_per_kg"],
        "cb_sigma_m2_per_kg": out["cb_sigma_m2_per_kg"],
        "cb_bstar_m2_per_kg": out["cb_bstar_m2_per_kg"],
        "cb_instantaneous_median_m2_per_kg": out["cb_instantaneous_median_m2_per_kg"],
        "converged": out["converged"],
        "reason": out["reason"],
        "n_pairs_used": out["n_pairs_used"],
        "n_pairs_rejected": out["n_pairs_rejected"],
        "n_pairs_rejected_total": int(sum(out["n_pairs_rejected"].values())),
        "n_sets_in_window": out["n_sets_in_window"],
        "n_sets_screened_in_window": out["n_sets_screened"],
        "n_level_steps": out["n_level_steps"],
        "segment_start": mjd_to_iso(out["segment_start_mjd"]) if out["segment_start_mjd"] is not None else None,
        "decay_snr": out["decay_snr"],
        "sigma_sma_km": out["sigma_sma_km"],
        "history_counts": inst.counts,
        "ingest": {"n_read": report.n_read, "n_ok": report.n_ok, "n_duplicates": report.n_duplicates,
                   "n_quarantined": report.n_quarantined, "n_sets_up_to_at": int(len(df))},
        "space_weather": sw.description,
    }
    if args.out:
        from leonid_core.io.atomic import atomic_write_text
        from leonid_core.plotting.cb import plot_cb_trace

        Path(args.out).mkdir(parents=True, exist_ok=True)
        atomic_write_text(Path(args.out) / "cb_pairs.csv", inst.pairs.to_csv(index=False))
        out["outputs"] = {"pairs_csv": str(Path(args.out) / "cb_pairs.csv"),
                          "figure": str(Path(args.out) / "cb_trace.png")}
        plot_cb_trace(inst, Path(args.out) / "cb_trace.png", space_weather=sw, at_mjd=at, estimate_lookback_days=lookback,
                      lookback_days=30.0, title=f"NORAD {out['norad_id']}: C_B up to {out['at']}")
    if args.json:
        from leonid_core.jsonable import to_jsonable

        print(json.dumps(to_jsonable(out, "leonid cb", non_finite="null"), indent=2))
    else:
        cb, sig = out["cb_m2_per_kg"], out["cb_sigma_m2_per_kg"]
        window = "all data" if lookback is None else f"{lookback:g} days"
        print(f"NORAD {out['norad_id']}  C_B at {out['at']} over {window}:")
        if cb is None:
            print("  no estimate")
        else:
            print(f"  C_B = {cb:.5g} +- {sig:.2g} m^2/kg   (BSTAR conversion {out['cb_bstar_m2_per_kg']:.4g})")
        print(f"  converged: {out['converged']} {out['reason']}".rstrip())
        print(f"  pairs used {out['n_pairs_used']}, rejected {out['n_pairs_rejected']}")
    return 0 if est.converged else 3
