"""``leonid ingest``: validate a TLE histories directory and write the Parquet store."""

from __future__ import annotations

import json
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "ingest",
        help="validate TLE histories (index.csv + histories/) and store them as Parquet partitioned by NORAD id",
        description=(
            "Parse every history listed in DIR/index.csv (3le, 2le, Space-Track gp_history CSV/JSON), "
            "verify checksums and field formats, quarantine malformed records (file, line, reason), "
            "deduplicate, sort by epoch and write STORE/norad_id=<id>/data.parquet plus "
            "STORE/_ingest_report.json. Prints the ingest report."
        ),
    )
    p.add_argument("--histories", required=True, type=Path, metavar="DIR", help="histories directory (index.csv + histories/)")
    p.add_argument("--out", required=True, type=Path, metavar="STORE", help="Parquet store directory (created if needed)")
    p.add_argument("--from-spacetrack", action="store_true",
                   help="first download the --norad-ids objects' Space-Track gp_history into DIR (index.csv merged; "
                        "credentials from SPACETRACK_USERNAME/SPACETRACK_PASSWORD or the Prefect Secret block "
                        "'spacetrack-credentials'; raw replies cached, never re-requested)")
    p.add_argument("--norad-ids", default=None, metavar="IDS",
                   help="comma-separated NORAD ids to download with --from-spacetrack")
    p.add_argument("--strict", action="store_true", help="fail at the first malformed record instead of quarantining it")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--max-entries", type=int, default=50, metavar="N", help="quarantine entries to print (default 50)")
    p.set_defaults(func=run)


def _download(args) -> None:
    import sys

    from flows.credentials import spacetrack_credentials
    from leonid_core.io.latest_elements import fetch_spacetrack_histories

    try:
        ids = [int(s) for s in (args.norad_ids or "").split(",") if s.strip()]
    except ValueError:
        raise ValueError(f"--norad-ids must be comma-separated integers, not {args.norad_ids!r}") from None
    if not ids:
        raise ValueError("--from-spacetrack needs --norad-ids (the objects to download)")
    from leonid_core.io.spacetrack import SpaceTrackCredentialsError

    try:
        _, fetched = fetch_spacetrack_histories(ids, args.histories, spacetrack_credentials=spacetrack_credentials)
    except SpaceTrackCredentialsError as exc:  # the message names where they were looked for, never values
        raise ValueError(str(exc)) from None
    for problem in fetched.object_problems:
        print(f"Space-Track: {problem}", file=sys.stderr)


def run(args) -> int:
    from leonid_core.io.tle_store import ingest_histories_dir

    if args.from_spacetrack:
        _download(args)
    elif args.norad_ids:
        raise ValueError("--norad-ids is only used with --from-spacetrack here")
    report = ingest_histories_dir(args.histories, args.out, strict=args.strict)
    if args.json:
        out = {"histories": str(args.histories), "store": str(args.out), **report.to_dict(max_entries=args.max_entries)}
        print(json.dumps(out, indent=2, default=str))
    else:
        print(f"histories: {args.histories}  ->  store: {args.out}")
        print(report.summary(max_entries=args.max_entries))
    return 0 if report.n_ok > 0 else 1
