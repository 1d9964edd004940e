"""Per-object comparison of two predictive Table 2 runs (``table2_oos.py --seam level`` against
``--seam observed-window``, or any two ``--out`` directories of the same objects).

    python bench/accuracy/compare_seams.py --dirs A,B [--tags seed_predictive_0.25,solar-kfold_predictive_0.4]

Per run and tag (the ``table2_oos_<tag>.parquet`` predictions): median |p50 - truth| / remaining
life, median and mean p50 - truth [d], the median p05..p95 width / remaining life, the share of
truths inside p05..p95, the objects predicted late, and how many objects B predicts closer than A.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd


def per_object(path: Path) -> pd.DataFrame:
    d = pd.read_parquet(path)
    g = d.groupby("norad_id")
    life = g["truth_mjd"].first() - g["start_mjd"].first()
    tr = g["truth_mjd"].first()
    q05, q50, q95 = (g["predicted_mjd"].quantile(q) for q in (0.05, 0.5, 0.95))
    return pd.DataFrame({"err_days": q50 - tr, "rel_abs": (q50 - tr).abs() / life, "width_rel": (q95 - q05) / life,
                         "inside": (q05 <= tr) & (tr <= q95)})


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dirs", required=True, help="A,B: two table2_oos.py --out directories")
    ap.add_argument("--tags", default="seed_predictive_0.25,seed_predictive_0.4,solar-kfold_predictive_0.25,"
                                      "solar-kfold_predictive_0.4")
    a = ap.parse_args(argv)
    da, db = (Path(x) for x in a.dirs.split(","))
    for tag in a.tags.split(","):
        x, y = per_object(da / f"table2_oos_{tag}.parquet"), per_object(db / f"table2_oos_{tag}.parquet")
        y = y.loc[x.index]
        print(f"{tag} ({len(x)} objects), A -> B: median |p50 - truth| / life {x.rel_abs.median():.3f} -> "
              f"{y.rel_abs.median():.3f}; median p50 - truth {x.err_days.median():+.1f} -> {y.err_days.median():+.1f} d; "
              f"mean |p50 - truth| {x.err_days.abs().mean():.1f} -> {y.err_days.abs().mean():.1f} d; "
              f"p05..p95 width / life {x.width_rel.median():.3f} -> {y.width_rel.median():.3f}; "
              f"inside {x.inside.mean():.2f} -> {y.inside.mean():.2f}; late {int((x.err_days > 0).sum())} -> "
              f"{int((y.err_days > 0).sum())}; B closer on {int((y.err_days.abs() < x.err_days.abs()).sum())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
