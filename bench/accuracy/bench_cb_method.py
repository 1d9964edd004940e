"""Cost of the solar-corrected C_B method (both forms) against the seed method, side by side.

    python bench/accuracy/bench_cb_method.py [--objects 4] [--repeats 3] [--scenario historical]

Times :func:`leonid_core.backtest.predict.predict_object` (C_B estimate from the stored pair
tables, the 21 dispersed cases, batched propagation: the propagate stage of a backtest) for the
seed method and the two forms of solar-corrected (the F81 power law, the response fraction of
leonid_core.drag.response_correction) on the same objects, interleaved (seed, power law,
response, seed, ...) so machine load hits all alike, and prints the ratios of the summed
medians (target: <= 1.20). The response table is built once per process before the timing and
its cost printed apart. The set-ups (the cb stage, identical for every method) come from the
artefact store (see common.py).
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
from leonid_core.drag.response_correction import ResponseDensityCorrection, response_table  # noqa: E402
from leonid_core.drag.solar_correction import SolarDensityCorrection  # noqa: E402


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
    t0 = time.perf_counter()
    response_table()
    print(f"response table (once per process): {time.perf_counter() - t0:.2f} s")
    variants = {"seed": ("seed", None), "power-law": ("solar-corrected", SolarDensityCorrection()),
                "response": ("response-corrected", ResponseDensityCorrection())}
    for nid in ids[:1]:  # compile / warm caches outside the timing
        for m, c in variants.values():
            predict_object(setups[nid], args.scenario, args.dispersion, 2, hist, cb_method=m, coefficients=c)
    times = {v: {n: [] for n in ids} for v in variants}
    for _ in range(args.repeats):
        for nid in ids:
            for v, (m, c) in variants.items():
                t0 = time.perf_counter()
                predict_object(setups[nid], args.scenario, args.dispersion, args.cases, hist, cb_method=m,
                               coefficients=c)
                times[v][nid].append(time.perf_counter() - t0)
    med = {v: np.array([np.median(t[n]) for n in ids]) for v, t in times.items()}
    for i, nid in enumerate(ids):
        print(f"object {nid}: " + ", ".join(f"{v} {med[v][i]:.2f} s" for v in variants))
    tot = {v: med[v].sum() for v in variants}
    print(f"{args.scenario}, {args.cases + 1} cases, {len(ids)} objects x {args.repeats} repeats: "
          + ", ".join(f"{v} {tot[v]:.2f} s" for v in variants)
          + f"; ratio power-law/seed {tot['power-law'] / tot['seed']:.3f}, response/seed {tot['response'] / tot['seed']:.3f}, "
          f"response/power-law {tot['response'] / tot['power-law']:.3f} (target <= 1.20)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
