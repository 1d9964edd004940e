"""C_B pair sampling: per-orbit samples against the dense result on real pairs (issue 14.3).

    python bench/cb_sampling_convergence.py --histories DIR --n-objects 30 --samples 48,24,16,12

For the first ``--n-objects`` objects of DIR (sorted NORAD ids, as bench/cost_per_object.py),
the backtest set-up (:func:`leonid_core.backtest.setup.prepare_object`: every TLE pair to the
300 km crossing, pairs ending > 365 d before the start on 4 orbits) is computed with each
``samples_per_orbit`` of ``--samples`` (the first is the reference, the rest compared with
it): per pair the relative change of the instantaneous C_B, split by the pair's mean
eccentricity (``--ecc-split``), and per object the relative change of the historical and the
perfect scenario's C_B estimate (solar-corrected, the default method). Prints the medians /
90th percentiles / maxima and the CPU seconds of each set-up pass.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--histories", type=Path, required=True)
    ap.add_argument("--n-objects", type=int, default=30)
    ap.add_argument("--samples", default="48,24,16,12")
    ap.add_argument("--ecc-split", type=float, default=0.003)
    args = ap.parse_args(argv)

    from dataclasses import replace

    import leonid_core.drag.estimation as est
    from leonid_core.backtest.predict import cb_for_scenario, correction_for
    from leonid_core.backtest.scenarios import DEFAULT_LEAD_DAYS
    from leonid_core.backtest.setup import ObjectExcluded, prepare_object
    from leonid_core.drag.config import CbPairConfig
    from leonid_core.drag.solar_correction import DEFAULT_CB_METHOD
    from leonid_core.elements.history import parse_history_file
    from leonid_core.io.spaceweather_files import latest_history
    from leonid_core.spaceweather.history import historical_space_weather
    from leonid_core.backtest.truth import decay_date_to_mjd

    sw = historical_space_weather(latest_history())
    idx = pd.read_csv(args.histories / "index.csv").sort_values("norad_id").head(args.n_objects)
    tables = {}
    for _, row in idx.iterrows():
        nid = int(row["norad_id"])
        path = next((args.histories / "histories").glob(f"{nid}.*"))
        df, _ = parse_history_file(path, row["format"], expected_norad_id=nid)
        decay = row.get("decay_date")
        tables[nid] = (df, None if decay is None or pd.isna(decay) else float(decay_date_to_mjd(decay)))
    correction = correction_for(DEFAULT_CB_METHOD, None)
    samples = [int(s) for s in args.samples.split(",")]
    runs = {}
    for m in samples:
        cfg = replace(CbPairConfig(), samples_per_orbit=m)
        est.instantaneous_cb.__kwdefaults__["config"] = cfg
        t0 = time.process_time()
        out = {}
        for nid, (df, decay) in tables.items():
            try:
                s = prepare_object(nid, df, decay, sw, lead_days=DEFAULT_LEAD_DAYS)
            except ObjectExcluded:
                continue
            cbs = {}
            for scen in ("historical", "perfect"):
                try:
                    cbs[scen] = cb_for_scenario(s, scen, 30.0, correction, sw).cb_m2_per_kg
                except ObjectExcluded:
                    cbs[scen] = np.nan
            p = s.inst_to_truth.pairs
            p = p[p["reject_reason"] == ""]
            e = s.inst_to_truth.sets["e"].to_numpy()
            out[nid] = (cbs, p["cb_m2_per_kg"].to_numpy(), 0.5 * (e[p["i1"].to_numpy()] + e[p["i2"].to_numpy()]))
        runs[m] = (out, time.process_time() - t0)
        print(f"samples_per_orbit {m}: set-up + C_B of {len(out)} objects {runs[m][1]:.1f} CPU s", flush=True)
    ref, _ = runs[samples[0]]
    for m in samples[1:]:
        got, _ = runs[m]
        pair_rel, pair_e = [], []
        obj = {"historical": [], "perfect": []}
        for nid, (cbs, pc, pe) in ref.items():
            if nid not in got:
                continue
            gcbs, gpc, _ = got[nid]
            if gpc.shape == pc.shape:
                pair_rel.append(np.abs(gpc / pc - 1.0))
                pair_e.append(pe)
            for scen in obj:
                obj[scen].append(abs(gcbs[scen] / cbs[scen] - 1.0))
        r, e = np.concatenate(pair_rel), np.concatenate(pair_e)
        print(f"samples_per_orbit {m} vs {samples[0]}:")
        for lab, sel in (("all pairs", np.ones(r.size, bool)), (f"e < {args.ecc_split}", e < args.ecc_split),
                         (f"e >= {args.ecc_split}", e >= args.ecc_split)):
            if sel.any():
                q = np.nanpercentile(r[sel], [50, 90, 99])
                print(f"  per-pair |dC_B/C_B| {lab:<12} n={sel.sum():6d}: median {q[0]:.2e}, p90 {q[1]:.2e}, "
                      f"p99 {q[2]:.2e}, max {np.nanmax(r[sel]):.2e}")
        for scen, v in obj.items():
            v = np.array(v)
            print(f"  {scen} C_B estimate per object (n={np.isfinite(v).sum()}): median {np.nanmedian(v):.2e}, "
                  f"p90 {np.nanpercentile(v, 90):.2e}, max {np.nanmax(v):.2e}")


if __name__ == "__main__":
    main()
