"""Collect Table 2 from the per-d prediction files of table2_oos.py runs (several runs, several
output folders: each scenario / method may have been run separately) and choose d by CvM.

    python bench/accuracy/table2_collect.py --dirs bench/accuracy/results,OTHER --out bench/accuracy/results

Reads every ``table2_oos_<tag>_<scenario>_<d>.parquet``, scores it
(leonid_core.backtest.report.score_predictions, as the backtest does), adds the seed method on the
by-time fold's test objects, and writes ``table2_all.json`` (every sweep and the CvM-optimal d)
and ``table2_all.md`` (the table and the sweeps).
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from table2_oos import summary_row  # noqa: E402

NAME = re.compile(r"table2_oos_(?P<tag>.+)_(?P<scenario>perfect|historical|predictive)_(?P<d>[0-9.]+)\.parquet$")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dirs", required=True)
    ap.add_argument("--out", default="bench/accuracy/results")
    ap.add_argument("--fit", default="bench/accuracy/results/correction_fit.json")
    args = ap.parse_args(argv)
    files = {}
    for d in args.dirs.split(","):
        for f in Path(d).glob("table2_oos_*.parquet"):
            m = NAME.match(f.name)
            if m:
                files[(m["tag"], m["scenario"], float(m["d"]))] = f
    tf = json.loads(Path(args.fit).read_text())["fits"]["F81"]["time_folds"][1]
    test_ids = set(tf["test_ids"])
    res: dict = {}
    for (tag, sc, d), f in sorted(files.items()):
        pr = pd.read_parquet(f)
        res.setdefault(tag, {}).setdefault(sc, []).append(summary_row(pr))
        if tag == "seed":
            res.setdefault(f"seed time{tf['split']}", {}).setdefault(sc, []).append(
                summary_row(pr[pr["norad_id"].isin(test_ids)]))
    out = {t: {sc: {"sweep": sw, "chosen": min(sw, key=lambda r: (r["cvm"], r["dispersion"]))}
               for sc, sw in v.items()} for t, v in res.items()}
    Path(args.out, "table2_all.json").write_text(json.dumps(out, indent=1, default=float))
    lines = ["| scenario | method | d (CvM-optimal) | CvM | objects | median CRPS | 90th pct CRPS | median error |",
             "|---|---|---|---|---|---|---|---|"]
    for sc in ("perfect", "historical", "predictive"):
        for t, v in out.items():
            if sc in v:
                c = v[sc]["chosen"]
                lines.append(f"| {sc} | {t} | {100 * c['dispersion']:.0f} % | {c['cvm']:.3f} | {c['n_objects']} | "
                             f"{c['median_crps_days']:.1f} d ({c['median_crps_pct']:.1f} %) | {c['p90_crps_days']:.1f} d | "
                             f"{c['median_error_days']:+.1f} d |")
    lines.append("")
    for t, v in out.items():
        for sc, r in v.items():
            lines.append(f"- {t}, {sc} (d: CRPS % / median error d / CvM): " + "; ".join(
                f"{100 * x['dispersion']:.0f} %: {x['median_crps_pct']:.1f} / {x['median_error_days']:+.1f} / {x['cvm']:.2f}"
                for x in r["sweep"]))
    text = "\n".join(lines)
    Path(args.out, "table2_all.md").write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
