"""``leonid catalog``: apply the whitepaper's test-set filters 1-8 and print the report."""

from __future__ import annotations

import json
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "catalog",
        help="apply the test-set selection filters (1-4 on SATCAT, 5-8 on TLE histories) and report counts",
        description=(
            "Filters 1-4 (object type, RCS size, decay before 2025-01-01, >= 1 year + 90 days in orbit) "
            "on a SATCAT (CelesTrak or Space-Track layout); with --histories or --store also filters 5-8 "
            "(history exists, first perigee/apogee 80-2000 km, first SMA altitude > 300 km, last perigee "
            "< 500 km). Prints, per filter, how many objects it removed and how many remain."
        ),
    )
    from flows.commands import _args as A

    p.add_argument("--satcat", required=True, type=A.existing_file, metavar="FILE", help="SATCAT CSV/JSON")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--histories", type=A.histories_dir, metavar="DIR",
                     help="histories directory (index.csv + histories/)")
    src.add_argument("--store", type=A.existing_dir, metavar="STORE", help="Parquet TLE store written by 'leonid ingest'")
    p.add_argument("--filters", type=A.existing_file, metavar="JSON",
                   help="filter definitions (default: leonid_core/data/whitepaper_filters.json)")
    A.add_out_dir(p, what="selected SATCAT rows (catalog_selection.csv)")
    p.add_argument("--ids", action="store_true", help="include the selected NORAD ids in the output")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from leonid_core.catalog.satcat import apply_satcat_filters, apply_tle_filters, load_satcat

    satcat = load_satcat(args.satcat)
    result = apply_satcat_filters(satcat, args.filters)
    tle_notes = []
    if args.histories is not None or args.store is not None:
        if args.histories is not None:
            from leonid_core.io.tle_store import load_histories_dir

            hs = load_histories_dir(args.histories, norad_ids=result.selected)
            histories = hs.histories
            if hs.report.n_quarantined or hs.report.object_problems:
                tle_notes.append(
                    f"TLE load: {hs.report.n_quarantined} record(s) quarantined, "
                    f"{len(hs.report.object_problems)} object problem(s)"
                )
        else:
            from leonid_core.io.tle_store import list_objects, read_object

            present = set(list_objects(args.store))
            histories = {i: read_object(args.store, i) for i in result.selected if i in present}
        result = result.extend(apply_tle_filters(result.selected, histories, args.filters))
    if args.out is not None and result.table is not None:
        from leonid_core.io.atomic import atomic_write_text

        Path(args.out).mkdir(parents=True, exist_ok=True)
        atomic_write_text(Path(args.out) / "catalog_selection.csv", result.table.to_csv(index=False))
    if args.json:
        out = {
            "satcat": str(args.satcat),
            "notes": satcat.notes + tle_notes,
            "n_input": result.n_input,
            "n_selected": len(result.selected),
            "steps": result.to_dict()["steps"],
        }
        if args.ids:
            out["selected"] = result.selected
        print(json.dumps(out, indent=2, default=str))
    else:
        print(f"SATCAT: {args.satcat} ({result.n_input} objects)")
        for n in satcat.notes + tle_notes:
            print(f"note: {n}")
        print(f"{'filter':>6}  {'removed':>8}  {'remaining':>9}  description")
        for s in result.steps:
            flag = "" if s.applied else "  [NOT APPLIED]"
            note = f"  ({s.note})" if s.note else ""
            print(f"{s.filter:>6}  {s.removed:>8}  {s.remaining:>9}  {s.description}{flag}{note}")
        print(f"selected: {len(result.selected)}")
        if args.ids:
            print(" ".join(str(i) for i in result.selected))
    return 0
