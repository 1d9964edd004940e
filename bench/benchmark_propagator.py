"""Seed-case benchmark: the Leonid propagator against Orekit DSST, in one process.

Prints, for the whitepaper's validation case (C_B 0.033 m^2/kg, F10.7 = 180, Ap = 4,
480 x 620 km MEAN orbit at 51.5 deg, 365 days from 2020-01-01T00:00Z, RAAN = w = M = 0):

* both final MEAN semi-major axes and their difference;
* both runtimes (medians of repeated runs; Orekit's excludes JVM start and data
  loading, see ``bench/orekit_dsst.py``) and the speed ratio;
* the cost of a 101-case batch (log-uniform spread of rho*C_B scales, default +-8 %)
  relative to one case (the Leonid propagator only);
* the machine (CPU model, cores, Python and numpy versions).

Orekit is optional (``pip install -e .[reference]``); without it only the Leonid half
runs. ``--plot out.png`` draws the SMA histories (as the whitepaper's Figure 2);
``--json`` prints everything machine-readably. Targets (issue 2): |dA| <= 2 km
(stretch 0.5 km), >= 340x faster than Orekit at tight tolerance (stretch 1000x),
101-case batch <= 20x one case.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

_BENCH = Path(__file__).resolve().parent
for _p in (_BENCH, _BENCH.parent):
    if str(_p) not in sys.path:
        sys.path.insert(0, str(_p))

import orekit_dsst as od  # noqa: E402
from leonid_core.constants import R_EARTH_KM  # noqa: E402

TARGET_DA_KM, STRETCH_DA_KM = 2.0, 0.5
TARGET_SPEEDUP, STRETCH_SPEEDUP = 340.0, 1000.0
TARGET_BATCH_RATIO = 20.0


def batch_scales(n: int, spread: float) -> np.ndarray:
    """n deterministic log-uniform quantiles of the rho*C_B scale on [1/(1+d), 1+d]."""
    if n < 1 or not (0.0 <= spread < 1.0):
        raise ValueError(f"need n >= 1 and 0 <= spread < 1, got n={n}, spread={spread}")
    if n == 1:
        return np.ones(1)
    return np.exp(np.log1p(spread) * np.linspace(-1.0, 1.0, n))


def run_leonid(case: od.SeedCase, scale: np.ndarray, record_history: bool = False,
               short_period_radius: bool = False):
    """The project's propagator on the seed case; returns (result, runtime_s).

    ``short_period_radius=False`` (default here) samples density on the mean orbit, as
    DSST's averaged drag does: the like-for-like comparison. The product default (True)
    adds the J2 short-period radius so density is taken where a TLE-described satellite
    flies; its effect is printed separately."""
    from leonid_core.dynamics.propagator import MeanElements, propagate
    from leonid_core.spaceweather.source import ConstantSpaceWeather

    t0 = time.perf_counter()
    el = MeanElements.from_perigee_apogee(
        perigee_km=case.perigee_km, apogee_km=case.apogee_km, inc_deg=case.inc_deg,
        raan_deg=case.raan_deg, argp_deg=case.argp_deg,
    )
    res = propagate(
        el, case.epoch_mjd, cb_m2_per_kg=case.cb_m2_per_kg,
        space_weather=ConstantSpaceWeather(case.f107_sfu, case.ap), scale=scale,
        max_days=case.duration_days, threshold_km=300.0, record_history=record_history,
        short_period_radius=short_period_radius,
    )
    return res, time.perf_counter() - t0


def time_leonid(case: od.SeedCase, scale: np.ndarray, repeats: int) -> dict:
    """One untimed warm-up run (imports, caches), then ``repeats`` timed runs."""
    res, first = run_leonid(case, scale)
    times = [run_leonid(case, scale)[1] for _ in range(max(1, repeats))]
    return {"n_cases": int(scale.size), "first_run_s": first, "runs_s": times,
            "median_s": statistics.median(times), "n_steps": int(res.n_steps),
            "n_density_calls": int(res.n_density_calls), "final_a_km": res.final_a_km.tolist()}


def compare_histories(leonid_hist: dict, orekit_hist: dict) -> dict:
    """Leonid's step history vs Orekit's daily history (linear interpolation at Leonid's
    step times): max and final |delta a| [km] and delta e."""
    t = leonid_hist["t_mjd"][:, 0]
    ok = np.isfinite(t)
    t, a, e = t[ok], leonid_hist["a_km"][ok, 0], leonid_hist["e"][ok, 0]
    a_ref = np.interp(t, orekit_hist["t_mjd"], orekit_hist["a_km"])
    e_ref = np.interp(t, orekit_hist["t_mjd"], orekit_hist["e"])
    da = a - a_ref
    k = int(np.argmax(np.abs(da)))
    return {"max_abs_da_km": float(abs(da[k])), "max_abs_da_at_day": float(t[k] - t[0]),
            "max_abs_de": float(np.max(np.abs(e - e_ref))), "n_points": int(t.size)}


def plot_sma_comparison(path: Path, leonid_hist: dict, orekit_hist: dict | None, title: str) -> None:
    """Mean SMA altitude with the perigee-apogee band (top) and a difference (bottom)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t0 = leonid_hist["t_mjd"][0, 0]
    ok = np.isfinite(leonid_hist["t_mjd"][:, 0])
    tl = leonid_hist["t_mjd"][ok, 0] - t0
    al, el = leonid_hist["a_km"][ok, 0], leonid_hist["e"][ok, 0]
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True, height_ratios=(3, 1))
    ax.fill_between(tl, al * (1 - el) - R_EARTH_KM, al * (1 + el) - R_EARTH_KM, color="C0", alpha=0.2,
                    label="Leonid perigee-apogee")
    ax.plot(tl, al - R_EARTH_KM, "C0", lw=2, label="Leonid mean SMA altitude")
    if orekit_hist is not None:
        to = orekit_hist["t_mjd"] - t0
        ax.plot(to, orekit_hist["perigee_alt_km"], "C1:", lw=1, label="Orekit DSST perigee / apogee")
        ax.plot(to, orekit_hist["apogee_alt_km"], "C1:", lw=1)
        ax.plot(to, orekit_hist["a_km"] - R_EARTH_KM, "C1--", lw=2, label="Orekit DSST mean SMA altitude")
        ax2.plot(tl, al - np.interp(tl + t0, orekit_hist["t_mjd"], orekit_hist["a_km"]), "k")
        ax2.set_ylabel("Leonid - Orekit\nmean SMA [km]")
    else:
        ax2.plot(tl, el, "k")
        ax2.set_ylabel("eccentricity")
    ax.set_ylabel("altitude above 6378.137 km [km]")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax2.grid(alpha=0.3)
    ax2.set_xlabel("days since epoch")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Leonid propagator vs Orekit DSST on the seed case")
    ap.add_argument("--repeats", type=int, default=5, help="timed runs of the Leonid propagator (median); default 5")
    ap.add_argument("--orekit-repeats", type=int, default=3, help="warm Orekit runs per row (median); default 3")
    ap.add_argument("--batch", type=int, default=101, help="cases in the batch-cost measurement; default 101")
    ap.add_argument("--spread", type=float, default=0.08, help="log-uniform rho*C_B scale spread d; default 0.08")
    ap.add_argument("--no-orekit", action="store_true", help="skip Orekit even if installed")
    ap.add_argument("--plot", type=Path, default=None, help="write an SMA comparison figure (PNG)")
    ap.add_argument("--json", action="store_true", help="print results as JSON")
    args = ap.parse_args(argv)

    case = od.SeedCase()
    out: dict = {"machine": od.machine_description(), "case": asdict(case)}

    # --- Leonid first, before the JVM exists (its threads cannot disturb the timing)
    single = time_leonid(case, np.ones(1), args.repeats)
    batch = time_leonid(case, batch_scales(args.batch, args.spread), args.repeats)
    hist_res, _ = run_leonid(case, np.ones(1), record_history=True)
    osc, _ = run_leonid(case, np.ones(1), short_period_radius=True)
    out["leonid"] = {"single": single, "batch": batch, "final_a_km": single["final_a_km"][0],
                     "batch_ratio": batch["median_s"] / single["median_s"],
                     "final_a_km_osculating_radius": float(osc.final_a_km[0])}

    # --- Orekit, same process
    orekit_hist = None
    if not args.no_orekit and od.orekit_available():
        session = od.start_orekit()
        out["orekit"] = {"orekit_jpype": session.orekit_version, "inputs_impl": session.inputs_impl,
                         "jvm_start_s": session.jvm_start_s, "data_load_s": session.data_load_s,
                         "gravity": session.gravity_constants(case.epoch_utc),
                         "rows": [od.time_dsst(session, case, s, args.orekit_repeats) for s in od.DEFAULT_ROWS]}
        ref = od.run_dsst(session, case, od.DEFAULT_ROWS[0], record_daily=True)
        orekit_hist = ref.history
        out["history_comparison"] = compare_histories(hist_res.history, orekit_hist)
    elif not args.no_orekit:
        out["orekit"] = None
        print("note: orekit-jpype not installed (pip install -e .[reference]); Leonid half only", file=sys.stderr)

    if args.plot:
        plot_sma_comparison(args.plot, hist_res.history, orekit_hist,
                            "Seed case: C_B 0.033 m²/kg, F10.7 180, Ap 4, 480×620 km, 51.5°")
        out["plot"] = str(args.plot)

    if args.json:
        print(json.dumps(out, indent=2, default=float))
        return 0
    _print_report(out)
    return 0


def _print_report(out: dict) -> None:
    lo = out["leonid"]
    print(f"machine: {out['machine']}")
    print("case: 480 x 620 km mean, i 51.5 deg, RAAN = w = M = 0, epoch 2020-01-01T00:00Z, "
          "C_B 0.033 m^2/kg, F10.7 180, Ap 4, 365 days")
    s = lo["single"]
    print(f"Leonid : final mean a {lo['final_a_km']:.4f} km (alt {lo['final_a_km'] - R_EARTH_KM:.3f} km); "
          f"median {s['median_s'] * 1e3:.1f} ms over {len(s['runs_s'])} runs "
          f"(first {s['first_run_s'] * 1e3:.1f} ms); {s['n_steps']} steps, {s['n_density_calls']} density calls")
    print(f"         with density at the osculating radius (product default): final mean a "
          f"{lo['final_a_km_osculating_radius']:.4f} km ({lo['final_a_km_osculating_radius'] - lo['final_a_km']:+.3f} km)")
    b = lo["batch"]
    flag = "OK" if lo["batch_ratio"] <= TARGET_BATCH_RATIO else "MISSED"
    print(f"batch  : {b['n_cases']} cases median {b['median_s'] * 1e3:.1f} ms = {lo['batch_ratio']:.2f}x one case "
          f"(target <= {TARGET_BATCH_RATIO:g}x: {flag}); {b['median_s'] * 1e3 / b['n_cases']:.2f} ms per case")
    ok = out.get("orekit")
    if not ok:
        return
    print(f"Orekit : orekit-jpype {ok['orekit_jpype']}; JVM start {ok['jvm_start_s']:.2f} s, data load "
          f"{ok['data_load_s']:.2f} s (excluded); NRLMSISE-00 inputs implemented in {ok['inputs_impl']}")
    for r in ok["rows"]:
        st = r["settings"]
        da = lo["final_a_km"] - r["final_mean_a_km"]
        speed = r["warm_median_s"] / s["median_s"]
        speed_first = r["first_run_s"] / s["median_s"]
        fda = "OK" if abs(da) <= TARGET_DA_KM else "MISSED"
        fda += " (stretch OK)" if abs(da) <= STRETCH_DA_KM else ""
        fsp = "OK" if speed >= TARGET_SPEEDUP else "MISSED"
        fsp += " (stretch OK)" if speed >= STRETCH_SPEEDUP else ""
        print(f"  [{st['name']}] dP {st['position_tolerance_m']:g} m, steps {st['min_step_s']:g} s .. "
              f"{st['max_step_s'] / 86400:g} d, {r['gauss_points']} drag nodes: final mean a "
              f"{r['final_mean_a_km']:.4f} km; runtime warm median {r['warm_median_s']:.3f} s, first {r['first_run_s']:.3f} s")
        print(f"      Leonid - Orekit = {da:+.4f} km (target |d| <= {TARGET_DA_KM:g} km: {fda}); "
              f"speed ratio {speed:.1f}x warm, {speed_first:.1f}x vs first run "
              f"(target >= {TARGET_SPEEDUP:g}x: {fsp})")
    hc = out.get("history_comparison")
    if hc:
        print(f"history: max |Leonid - Orekit| mean a over the year {hc['max_abs_da_km']:.3f} km "
              f"(day {hc['max_abs_da_at_day']:.0f}); max |de| {hc['max_abs_de']:.2e}")


if __name__ == "__main__":
    raise SystemExit(main())
