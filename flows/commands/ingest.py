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
    p.add_argument("--strict", action="store_true", help="fail at the first malformed record instead of quarantining it")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--max-entries", type=int, default=50, metavar="N", help="quarantine entries to print (default 50)")
    p.set_defaults(func=run)


def run(args) -> int:
    from leonid_core.io.tle_store import ingest_histories_dir

    report = ingest_histories_dir(args.histories, args.out, strict=args.strict)
    if args.json:
        out = {"histories": str(args.histories), "store": str(args.out), **report.to_dict(max_entries=args.max_entries)}
        print(json.dumps(out, indent=2, default=str))
    else:
        print(f"histories: {args.histories}  ->  store: {args.out}")
        print(report.summary(max_entries=args.max_entries))
    return 0 if report.n_ok > 0 else 1
