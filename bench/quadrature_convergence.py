"""Orbit-average quadrature: the drag rates on fewer nodes against a dense rule, on real states (issue 14.3).

    python bench/quadrature_convergence.py --histories DIR --n-objects 30 --nodes 12,10,8,6

Every element set of the first ``--n-objects`` histories of DIR (sorted NORAD ids, as
bench/cost_per_object.py) between ``--alt-min`` and ``--alt-max`` km mean SMA altitude is one
state: its SGP4 (Brouwer) mean elements (:func:`leonid_core.backtest.setup.mean_elements_from_row`)
at its epoch, with the observed space weather of the packaged history at that epoch (the
diurnal bulge, latitude and season of NRLMSISE-00 through the propagator's own compiled right-hand
side, J2 short-period radius on). For each state the orbit-averaged da/dt and de/dt are computed
with the periodic (equally spaced) rule on each node count of ``--nodes`` and on the reference
``--ref-nodes`` (periodic; for e >= 0.003 also Gauss-Legendre ``--ref-nodes``), and with the
propagator's default rule; prints, per eccentricity bin, the median / p90 / p99 / max of
|Δ(da/dt)| / |da/dt| and |Δ(de/dt)| / (|da/dt| / a) (de/dt itself passes through zero, so it is
measured against the natural scale of the drag rates). C_B enters the rates linearly, and the
solar correction is a factor common to all nodes of a state, so neither changes the relative
errors (both left out).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd


def rates(rhs, t_mjd, y, cb):
    """(da/dt [km/s], de/dt [1/s]) of the states y (6, m) at t_mjd (m,), in chunks."""
    dadt, dedt = np.empty(t_mjd.size), np.empty(t_mjd.size)
    for s in range(0, t_mjd.size, 4000):
        sl = slice(s, s + 4000)
        dy, _ = rhs(t_mjd[sl], y[:, sl], cb[sl], None)
        e = np.hypot(y[1, sl], y[2, sl])
        dadt[sl] = dy[0]
        dedt[sl] = (y[1, sl] * dy[1] + y[2, sl] * dy[2]) / np.maximum(e, 1e-12)
    return dadt, dedt


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--histories", type=Path, required=True)
    ap.add_argument("--n-objects", type=int, default=30)
    ap.add_argument("--nodes", default="12,10,8,6")
    ap.add_argument("--ref-nodes", type=int, default=48)
    ap.add_argument("--alt-min", type=float, default=150.0)
    ap.add_argument("--alt-max", type=float, default=700.0)
    ap.add_argument("--ecc-bins", default="0,0.001,0.003,0.02")
    args = ap.parse_args(argv)

    from leonid_core.backtest.setup import mean_elements_from_row
    from leonid_core.constants import OMEGA_EARTH_RAD_S
    from leonid_core.dynamics.atmosphere import density_kg_m3
    from leonid_core.dynamics.propagator import _Rhs, default_quadrature
    from leonid_core.elements.history import parse_history_file
    from leonid_core.io.spaceweather_files import latest_history
    from leonid_core.spaceweather.history import historical_space_weather

    sw = historical_space_weather(latest_history())
    lo, hi = sw.coverage_mjd
    idx = pd.read_csv(args.histories / "index.csv").sort_values("norad_id").head(args.n_objects)
    rows = []
    n_alt = n_cov = 0
    for _, row in idx.iterrows():
        nid = int(row["norad_id"])
        path = next((args.histories / "histories").glob(f"{nid}.*"))
        df, _ = parse_history_file(path, row["format"], expected_norad_id=nid)
        alt_ok = df["sma_alt_km"].between(args.alt_min, args.alt_max)
        # the centred 81-day F10.7 needs 40 days after the epoch, the ap history 57 h before it
        cov_ok = (df["epoch_mjd"] > lo + 3.0) & (df["epoch_mjd"] < hi - 41.0)
        n_alt += int((~alt_ok).sum())
        n_cov += int((alt_ok & ~cov_ok).sum())
        for _, r in df[alt_ok & cov_ok].iterrows():
            el = mean_elements_from_row(r)
            rows.append((nid, float(r["epoch_mjd"]), el.a_km, el.e, el.inc_rad, el.raan_rad, el.argp_rad))
    st = pd.DataFrame(rows, columns=["norad_id", "t_mjd", "a_km", "e", "inc_rad", "raan_rad", "argp_rad"])
    print(f"{len(st)} states of {st['norad_id'].nunique()} objects (left out: {n_alt} outside "
          f"{args.alt_min:.0f}-{args.alt_max:.0f} km, {n_cov} outside the space-weather coverage "
          f"MJD {lo:.0f}-{hi:.0f} less 3 / 41 days)", flush=True)
    t = st["t_mjd"].to_numpy()
    e = st["e"].to_numpy()
    y = np.stack((st["a_km"].to_numpy(), e * np.cos(st["argp_rad"].to_numpy()), e * np.sin(st["argp_rad"].to_numpy()),
                  st["inc_rad"].to_numpy(), st["raan_rad"].to_numpy(), np.zeros(len(st))))
    cb = np.full(len(st), 0.01)

    def rule(n, periodic):
        return _Rhs(sw, n, density_kg_m3, OMEGA_EARTH_RAD_S, True, None, periodic_nodes=periodic)

    t0 = time.process_time()
    ref_p = rates(rule(args.ref_nodes, True), t, y, cb)
    ref_g = rates(rule(args.ref_nodes, False), t, y, cb)
    print(f"references {time.process_time() - t0:.1f} CPU s; periodic {args.ref_nodes} against Gauss-Legendre "
          f"{args.ref_nodes}: median |Δ da/dt| / |da/dt| "
          f"{np.median(np.abs(ref_p[0] - ref_g[0]) / np.abs(ref_g[0])):.1e} (e < 0.003), "
          f"max {np.max(np.abs(ref_p[0] - ref_g[0]) / np.abs(ref_g[0])):.1e}", flush=True)
    edges = [float(x) for x in args.ecc_bins.split(",")] + [1.0]
    variants = [(f"periodic {n}", rule(int(n), True)) for n in args.nodes.split(",")]
    variants += [("Gauss-Legendre 16", rule(16, False))]
    out = {name: rates(r, t, y, cb) for name, r in variants}
    # the default rule per state: the one propagate() picks for a single case with that e
    dflt = np.array([default_quadrature(float(ei)) for ei in e], dtype=object)
    names = [("periodic " if p else "Gauss-Legendre ") + str(n) for n, p in dflt]
    print(f"default rule per state: {pd.Series(names).value_counts().to_dict()}")

    def q(x):
        return "  ".join(f"{v:.1e}" for v in (np.median(x), np.quantile(x, 0.9), np.quantile(x, 0.99), np.max(x)))

    for b0, b1 in zip(edges[:-1], edges[1:]):
        m = (e >= b0) & (e < b1)
        if not m.any():
            continue
        # reference: periodic dense for near-circular states, Gauss-Legendre dense above (its nodes cluster
        # at perigee); both agree to the printed difference
        ref = ref_p if b1 <= 0.003 else ref_g
        scale = np.abs(ref[0][m]) / y[0, m]
        alt = y[0, m] - 6378.137
        print(f"\ne in [{b0}, {b1}): {m.sum()} states, {st['norad_id'][m].nunique()} objects, "
              f"alt {alt.min():.0f}-{alt.max():.0f} km (median {np.median(alt):.0f}); reference "
              f"{'periodic' if b1 <= 0.003 else 'Gauss-Legendre'} {args.ref_nodes}")
        print(f"{'rule':20s}  |Δ da/dt|/|da/dt| median p90 p99 max     |Δ de/dt|/(|da/dt|/a) median p90 p99 max")
        for name, _ in variants:
            da = np.abs(out[name][0][m] - ref[0][m]) / np.abs(ref[0][m])
            de = np.abs(out[name][1][m] - ref[1][m]) / scale
            print(f"{name:20s}  {q(da)}      {q(de)}")


if __name__ == "__main__":
    main()
