"""Cost of the predictive scenario's driver fluctuations (leonid_core.spaceweather.fluctuations).

    python bench/accuracy/bench_fluctuations.py [--objects 3] [--repeats 2] [--cases 20]

Times, interleaved on the same objects, the predictive propagate step
(:func:`leonid_core.backtest.predict.predict_object`: forecast source, causal C_B, batched
propagation) with ``fluctuations="none"`` (the smooth forecast) and ``"bootstrap"`` (pool,
per-case realisations, per-call driver lookup). Prints the medians and their ratio
bootstrap / none (target <= 1.20).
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
from leonid_core.io.msfc_files import default_archive  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--objects", type=int, default=3)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--cases", type=int, default=20)
    ap.add_argument("--cb-method", default="solar-corrected")
    args = ap.parse_args(argv)
    setups = load_setups()
    ids = sorted(setups)[:: max(1, len(setups) // args.objects)][: args.objects]
    hist, arch = history(), default_archive()
    for fl in ("none", "bootstrap"):  # warm-up (compilation, caches)
        predict_object(setups[ids[0]], "predictive", 0.25, 2, hist, archive=arch, cb_method=args.cb_method,
                       fluctuations=fl)
    t = {"none": [], "bootstrap": []}
    for _ in range(args.repeats):
        for nid in ids:
            for fl in t:
                t0 = time.perf_counter()
                predict_object(setups[nid], "predictive", 0.25, args.cases, hist, archive=arch,
                               cb_method=args.cb_method, fluctuations=fl)
                t[fl].append(time.perf_counter() - t0)
    a, b = np.median(t["none"]), np.median(t["bootstrap"])
    print(f"{len(ids)} objects x {args.repeats} repeats, {args.cases + 1} cases, {args.cb_method}: predictive step "
          f"median {a:.2f} s smooth, {b:.2f} s with fluctuations: ratio {b / a:.3f} (target <= 1.20)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
