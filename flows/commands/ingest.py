"""``leonid ingest``: validate a TLE histories directory and write the Parquet store."""

from __future__ import annotations

import json
import sys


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
    from flows.commands import _args as A

    p.add_argument("--histories", required=True, type=A.output_dir, metavar="DIR",
                   help="histories directory (index.csv + histories/); with --from-spacetrack it is created/updated")
    A.add_out_dir(p, required=True, what="Parquet TLE store")
    p.add_argument("--from-spacetrack", action="store_true",
                   help="first download the --norad-ids objects' Space-Track gp_history into DIR (index.csv merged; "
                        "credentials from SPACETRACK_USERNAME/SPACETRACK_PASSWORD or the Prefect Secret block "
                        "'spacetrack-credentials'; raw replies cached, never re-requested)")
    A.add_norad_ids(p, "NORAD ids to download with --from-spacetrack")
    p.add_argument("--strict", action="store_true", help="fail at the first malformed record instead of quarantining it")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--max-entries", type=A.nonnegative_int, default=50, metavar="N", help="quarantine entries to print (default 50)")
    p.set_defaults(func=run)


def _download(args) -> None:
    import sys

    from flows.credentials import spacetrack_credentials
    from leonid_core.io.latest_elements import fetch_spacetrack_histories

    ids = list(args.norad_ids)  # parsed and checked by argparse
    from leonid_core.io.spacetrack import SpaceTrackCredentialsError

    try:
        _, fetched = fetch_spacetrack_histories(ids, args.histories, spacetrack_credentials=spacetrack_credentials)
    except SpaceTrackCredentialsError as exc:  # the message names where they were looked for, never values
        raise ValueError(str(exc)) from None
    for problem in fetched.object_problems:
        print(f"Space-Track: {problem}", file=sys.stderr)


def run(args) -> int:
    from leonid_core.io.tle_store import ingest_histories_dir

    import argparse

    from flows.commands._args import histories_dir
    from leonid_core.errors import UsageError

    if args.from_spacetrack:
        if not args.norad_ids:
            raise UsageError("--from-spacetrack needs --norad-ids")
        _download(args)
    elif args.norad_ids:
        raise UsageError("--norad-ids is only used with --from-spacetrack here")
    else:
        try:
            histories_dir(args.histories)
        except argparse.ArgumentTypeError as exc:
            raise UsageError(f"--histories: {exc}") from None
    report = ingest_histories_dir(args.histories, args.out, strict=args.strict)
    from pathlib import Path

    from flows.commands._exit import EXIT_DATA, exclusions_status
    from tasks.report_tasks import EXCLUSIONS_FILE, exclusions_csv

    # an object whose history cannot be used is an exclusion (the store holds the others)
    excluded = [{"norad_id": p.norad_id if p.norad_id is not None else p.source, "stage": "ingest",
                 "reason": f"{p.source}: {p.reason}"} for p in report.object_problems]
    where = exclusions_csv(Path(args.out) / EXCLUSIONS_FILE, excluded)
    if args.json:
        out = {"histories": str(args.histories), "store": str(args.out), **report.to_dict(max_entries=args.max_entries)}
        print(json.dumps(out, indent=2, default=str))
    else:
        print(f"histories: {args.histories}  ->  store: {args.out}")
        print(report.summary(max_entries=args.max_entries))
    if report.n_ok == 0:
        print(f"leonid ingest: error: no valid element set in {args.histories} (see {where})", file=sys.stderr)
        return EXIT_DATA
    return exclusions_status(excluded, report.n_objects + len({e["norad_id"] for e in excluded}), str(where),
                             stream=sys.stderr if args.json else sys.stdout)
