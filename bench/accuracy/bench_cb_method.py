"""Cost of the solar-corrected C_B method against the seed method, side by side.

    python bench/accuracy/bench_cb_method.py [--objects 4] [--repeats 3] [--scenario historical]

Times :func:`leonid_core.backtest.predict.predict_object` (C_B estimate from the stored pair
tables, the 21 dispersed cases, batched propagation: the propagate stage of a backtest) for
both methods on the same objects, interleaved (seed, corrected, seed, ...) so machine load
hits both alike, and prints the ratio of the summed medians (target: <= 1.20). The set-ups
(the cb stage, identical for both methods) come from the artefact store (see common.py).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import history, load_setups  # noqa: E402

from leonid_core.backtest.predict import predict_object  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--objects", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scenario", default="historical")
    ap.add_argument("--dispersion", type=float, default=0.25)
    ap.add_argument("--cases", type=int, default=20)
    args = ap.parse_args(argv)
    setups = load_setups()
    ids = sorted(setups)[:: max(1, len(setups) // args.objects)][: args.objects]
    hist = history()
    for nid in ids[:1]:  # compile / warm caches outside the timing
        predict_object(setups[nid], args.scenario, args.dispersion, 2, hist, cb_method="solar-corrected")
    times = {"seed": {n: [] for n in ids}, "solar-corrected": {n: [] for n in ids}}
    for _ in range(args.repeats):
        for nid in ids:
            for method in ("seed", "solar-corrected"):
                t0 = time.perf_counter()
                predict_object(setups[nid], args.scenario, args.dispersion, args.cases, hist, cb_method=method)
                times[method][nid].append(time.perf_counter() - t0)
    med = {m: np.array([np.median(v[n]) for n in ids]) for m, v in times.items()}
    for i, nid in enumerate(ids):
        print(f"object {nid}: seed {med['seed'][i]:.2f} s, solar-corrected {med['solar-corrected'][i]:.2f} s, "
              f"ratio {med['solar-corrected'][i] / med['seed'][i]:.3f}")
    ratio = med["solar-corrected"].sum() / med["seed"].sum()
    print(f"{args.scenario}, {args.cases + 1} cases, {len(ids)} objects x {args.repeats} repeats: "
          f"seed {med['seed'].sum():.2f} s, solar-corrected {med['solar-corrected'].sum():.2f} s, "
          f"ratio {ratio:.3f} (target <= 1.20)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
