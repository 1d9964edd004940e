"""How much an 81-day centred F10.7 mean moves when days of its window are missing.

Chooses MIN_F107A_DAYS (leonid_core.spaceweather.history): for every 81-day window of
CelesTrak's observed record (flare bursts replaced as in HistoricalSpaceWeather) the mean over
the window is compared with the mean over the window minus k days, removed at random (a
scattered damage) or as one consecutive block at a random place (a lost stretch of rows).
Prints, per k, the median / 99th / 99.9th percentile / maximum relative change in percent.

    python bench/spaceweather_gaps.py [--file SW-All.csv] [--k 1,3,5,9,12,20] [--seed 1]
"""

from __future__ import annotations

import argparse

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--file", default=None, help="space-weather file (default: the one every command uses)")
    ap.add_argument("--k", default="1,3,5,9,12,20", help="numbers of missing days to try")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()

    from leonid_core.io.spaceweather_files import latest_history
    from leonid_core.spaceweather.history import HistoricalSpaceWeather

    src = HistoricalSpaceWeather(latest_history(args.file))
    f = np.asarray(src.f107_clean, float)
    f = f[np.isfinite(f)]
    w = 81
    win = np.lib.stride_tricks.sliding_window_view(f, w)
    full = win.mean(axis=1)
    rng = np.random.default_rng(args.seed)
    print(f"{src.history.source.split(' [')[0]}: {win.shape[0]} windows of 81 observed days")
    print(f"{'k':>3} {'kind':>8} {'median %':>9} {'p99 %':>7} {'p99.9 %':>8} {'max %':>7}")
    for k in (int(x) for x in args.k.split(",")):
        for kind in ("random", "block"):
            keep = np.ones(win.shape, bool)
            rows = np.arange(win.shape[0])
            if kind == "random":
                drop = np.argsort(rng.random(win.shape), axis=1)[:, :k]
                keep[rows[:, None], drop] = False
            else:
                start = rng.integers(0, w - k + 1, win.shape[0])
                keep[rows[:, None], start[:, None] + np.arange(k)] = False
            part = np.where(keep, win, 0.0).sum(axis=1) / keep.sum(axis=1)
            rel = 100.0 * np.abs(part / full - 1.0)
            q = np.percentile(rel, [50, 99, 99.9])
            print(f"{k:>3} {kind:>8} {q[0]:>9.3f} {q[1]:>7.3f} {q[2]:>8.3f} {rel.max():>7.3f}")


if __name__ == "__main__":
    main()
