"""Cost of the predictive scenario's causal C_B (space weather as known at the start).

    python bench/accuracy/bench_causal_cb.py [--objects 4] [--repeats 3] [--cases 100]

Times, interleaved on the same objects, (a) the predictive propagate step
(:func:`leonid_core.backtest.predict.predict_object`: forecast source, causal C_B, batched
propagation) and (b) the part of it the causality adds: building the drivers as known at the
start (:func:`leonid_core.spaceweather.known_at_start.known_at_start_source`) and recomputing
the window's late pairs (:func:`leonid_core.drag.estimation.recompute_pairs`). Prints the
medians and the ratio a / (a - b): the predictive step with the fix over the step without it
(target <= 1.20).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import history, load_setups  # noqa: E402

from leonid_core.backtest.dispersion import sample_cases  # noqa: E402
from leonid_core.backtest.predict import predict_object, scenario_space_weather  # noqa: E402
from leonid_core.drag.estimation import recompute_pairs  # noqa: E402
from leonid_core.io.msfc_files import default_archive  # noqa: E402
from leonid_core.spaceweather.known_at_start import CENTRED_REACH_DAYS, known_at_start_source  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--objects", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cases", type=int, default=100)
    ap.add_argument("--cb-method", default="solar-corrected")
    args = ap.parse_args(argv)
    setups = load_setups()
    ids = sorted(setups)[:: max(1, len(setups) // args.objects)][: args.objects]
    hist, arch = history(), default_archive()
    predict_object(setups[ids[0]], "predictive", 0.25, 2, hist, archive=arch, cb_method=args.cb_method)  # warm-up
    full = {n: [] for n in ids}
    extra = {n: [] for n in ids}
    n_pairs = {}
    for _ in range(args.repeats):
        for nid in ids:
            s = setups[nid]
            t0 = time.perf_counter()
            predict_object(s, "predictive", 0.25, args.cases, hist, archive=arch, cb_method=args.cb_method)
            full[nid].append(time.perf_counter() - t0)
            sw = scenario_space_weather("predictive", hist, s.start_mjd,
                                        sample_cases(nid, "predictive", args.cases, 0.25).flux_k, arch)
            since = np.floor(s.start_mjd) - CENTRED_REACH_DAYS - 1.0
            t0 = time.perf_counter()
            known = known_at_start_source(hist, sw, s.start_mjd)
            recompute_pairs(s.inst_to_start, known, since)
            extra[nid].append(time.perf_counter() - t0)
            p = s.inst_to_start.pairs
            n_pairs[nid] = int(((p["t2_mjd"] > since) & (p["reject_reason"] == "")).sum())
    a = np.array([np.median(full[n]) for n in ids])
    b = np.array([np.median(extra[n]) for n in ids])
    for i, nid in enumerate(ids):
        print(f"object {nid}: predictive step {a[i]:.2f} s, of it causal C_B {b[i]:.3f} s "
              f"({n_pairs[nid]} pairs recomputed)")
    ratio = a.sum() / (a.sum() - b.sum())
    print(f"predictive, {args.cases + 1} cases, {args.cb_method}, {len(ids)} objects x {args.repeats} repeats: "
          f"step {a.sum():.2f} s, causal part {b.sum():.3f} s, ratio with/without {ratio:.3f} (target <= 1.20)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
