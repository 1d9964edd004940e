"""The smoothing bias (issue 11 predictive / issue 13 forecast): how much later does an object
decay when NRLMSISE-00 is fed SMOOTHED drivers of the same level instead of the fluctuating
observed ones? No forecast is involved.

    python bench/smoothing_bias.py --out OUT [--every N] [--part I/N] [--norad-ids ID,...]
    python bench/smoothing_bias.py --out OUT --summarise ROWS.csv,...   # parts run in parallel

The solar-cycle forecast gives NRLMSISE-00 a smooth driver: daily F10.7 = F81 = the forecast
level, every 3-hourly ap = a smooth Ap curve. Real drivers fluctuate (27-day rotation, flares,
storms with Ap 50-200), so the mean density under fluctuating drivers differs from the density
at the mean driver (Jensen): mildly convex in the flux (fluctuations add drag), concave in ap
(NRLMSISE-00's geomagnetic term saturates: fluctuations remove drag). Which wins, and by how
much of the remaining life, is measured here on the shared set-ups (the backtest's
``cb`` stage artefacts in ``$LEONID_ARTEFACTS``, see bench/accuracy/common.py): the
historical scenario's nominal case (C_B of the 30 days before the start, seed method, scale 1)
is propagated from the start with

* ``observed``: the observed record (HistoricalSpaceWeather: previous day's F10.7, centred
  81-day F10.7, 3-hourly ap history) -- the reference;
* ``smooth81``: f107 = f107a = the observed centred 81-day F10.7 F81(t), every ap = the centred
  81-day mean of daily Ap (the forecast's structure near the start, with a perfect level);
* ``smooth13``: f107 = f107a = the observed 13-month smoothed F10.7 (monthly means, the
  standard 13-month smoothing, interpolated daily), every ap = the 13-month smoothed Ap (the
  forecast's structure at longer leads: what MSFC forecasts);
* ``flux81``: only the daily F10.7 smoothed (f107 := F81), ap observed (the flux part);
* ``ap81``: only ap smoothed (every ap := the 81-day mean Ap), F10.7 observed (the storm part);
* ``flux13``, ``ap13``: the same with the 13-month smoothed curves.

Printed: per variant the number of objects, the median (and 25/75 %) of
Delta = T_variant - T_observed [d] and Delta / (T_observed - start) [%], overall and by start
altitude and by the observed mean F81 over the object's predicted life. Rows go to
OUT/smoothing_bias_rows.csv and the summary to OUT/smoothing_bias.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent / "accuracy"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

VARIANTS = ("observed", "smooth81", "smooth13", "flux81", "ap81", "flux13", "ap13")
ALT_BINS = ((0, 400), (400, 500), (500, 1e9))
F81_BINS = ((0, 120), (120, 170), (170, 1e9))


class SmoothedDrivers:
    """A SpaceWeatherSource whose drivers are the observed ones with parts replaced by daily
    smooth curves (``f_smooth`` for f107 and f107a, ``ap_smooth`` for every ap element; None
    keeps the observed input). The curves are daily values at day midpoints, interpolated
    linearly; coverage = the observed source's where the curves are finite."""

    max_step_days = 1.0

    def __init__(self, observed, day_mjd, f_smooth=None, ap_smooth=None, name=""):
        self.obs = observed
        self.day_mid = np.asarray(day_mjd, float) + 0.5
        self.f = f_smooth
        self.ap = ap_smooth
        ok = np.ones(self.day_mid.size, bool)
        for c in (f_smooth, ap_smooth):
            if c is not None:
                ok &= np.isfinite(c)
        lo, hi = observed.coverage_mjd
        good = np.flatnonzero(ok & (self.day_mid > lo + 1) & (self.day_mid < hi - 1))
        # the longest run of finite days inside the observed coverage
        brk = np.flatnonzero(np.diff(good) > 1)
        runs = np.split(good, brk + 1)
        run = max(runs, key=len)
        self.coverage_mjd = (float(self.day_mid[run[0]]), float(self.day_mid[run[-1]]))
        self.description = f"observed drivers, smoothed: {name}"

    def msis_inputs(self, mjd_utc, case=None):
        from leonid_core.spaceweather.source import MsisInputs, check_coverage

        t = np.asarray(mjd_utc, float)
        check_coverage(t, self.coverage_mjd, self.description)
        d = self.obs.msis_inputs(t)
        f107, f107a, ap = d.f107, d.f107a, d.ap
        if self.f is not None:
            f107 = f107a = np.interp(t, self.day_mid, self.f)
        if self.ap is not None:
            a = np.interp(t, self.day_mid, self.ap)
            ap = np.broadcast_to(a[..., None], t.shape + (7,)).copy()
        return MsisInputs(f107=np.asarray(f107, float), f107a=np.asarray(f107a, float), ap=ap)


def smooth_curves(observed):
    """Daily (day_mjd, F81 centred, Ap 81-day centred, F 13-month smoothed, Ap 13-month smoothed)
    over the observed record (NaN where a window is incomplete)."""
    from leonid_core.spaceweather.climatology import monthly_means, smooth13

    lo, hi = observed.coverage_mjd
    day = np.arange(np.ceil(lo), np.floor(hi) - 1)
    d = observed.msis_inputs(day + 0.5)
    f81 = np.asarray(d.f107a, float)
    ap_day = np.asarray(d.ap[:, 0], float)
    k = np.ones(81) / 81.0
    ap81 = np.full(day.size, np.nan)
    ap81[40:-40] = np.convolve(ap_day, k, mode="valid")
    dates = np.datetime64("1858-11-17") + day.astype(int).astype("timedelta64[D]")
    # daily F10.7 as NRLMSISE-00 sees it (flare rule applied): the previous day's value, shifted back
    f_day = np.asarray(observed.msis_inputs(day + 1.5).f107, float)
    out = []
    for series in (f_day, ap_day):
        mm = monthly_means(dates, series)
        months, sm = smooth13(mm.months, mm.mean_sfu)
        mid = (months.astype("datetime64[D]") - np.datetime64("1858-11-17")).astype(float) + 14.5
        ok = np.isfinite(sm)
        out.append(np.interp(day + 0.5, mid[ok], sm[ok], left=np.nan, right=np.nan))
    return day, f81, ap81, out[0], out[1]


def forecast_levels(setup, observed) -> dict:
    """Mean nominal F81 [sfu] and Ap of the default forecast made at the start over [start, truth),
    and the observed ones (HistoricalSpaceWeather: centred F81, daily Ap)."""
    from common import history
    from leonid_core.io.msfc_files import default_archive
    from leonid_core.spaceweather.forecast_methods import contemporary_source

    tt = np.arange(setup.start_mjd, setup.truth_mjd, 1.0)
    fc = contemporary_source("default", setup.start_mjd, archive=default_archive(), history=history())
    f, o = fc.msis_inputs(tt), observed.msis_inputs(tt)
    return {"f81_forecast_sfu": float(np.mean(f.f107a)), "ap_forecast": float(np.mean(f.ap[:, 0])),
            "ap_observed": float(np.mean(o.ap[:, 0]))}


def main(argv=None) -> int:
    from common import history, load_setups, observed_sw
    from leonid_core.backtest.predict import DEFAULT_MAX_DURATION_FACTOR, ObjectExcluded, cb_for_scenario
    from leonid_core.dynamics.propagator import STATUS_DEORBITED, propagate

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--every", type=int, default=1)
    ap.add_argument("--norad-ids", default=None)
    ap.add_argument("--part", default=None, metavar="I/N",
                    help="only the I-th of N interleaved parts of the objects (I = 1..N), rows to smoothing_bias_rows_I.csv")
    ap.add_argument("--summarise", default=None, metavar="CSV,...",
                    help="no propagation: summarise these rows files (of --part runs) together")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--levels", action="store_true",
                    help="also the level part: the mean F81 and Ap the predictive scenario's default forecast "
                         "(nominal, made at the start) puts over [start, truth] against the observed ones")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    if a.summarise:
        df = pd.concat([pd.read_csv(f) for f in a.summarise.split(",")], ignore_index=True)
        df = df.drop_duplicates("norad_id").sort_values("norad_id")
        df.to_csv(out / "smoothing_bias_rows.csv", index=False)
        return summarise(df, [v for v in VARIANTS if f"T_{v}" in df.columns], out, None, "f81_forecast_sfu" in df)
    ids = [int(x) for x in a.norad_ids.split(",")] if a.norad_ids else None
    setups = load_setups(None, ids)
    setups = {k: setups[k] for k in sorted(setups)[:: a.every]}
    rows_file = "smoothing_bias_rows.csv"
    if a.part:
        i, n = (int(x) for x in a.part.split("/"))
        if not 1 <= i <= n:
            raise SystemExit(f"--part {a.part}: need 1 <= I <= N")
        setups = {k: setups[k] for k in sorted(setups)[i - 1:: n]}
        rows_file = f"smoothing_bias_rows_{i}.csv"
    obs = observed_sw()
    day, f81, ap81, f13, ap13 = smooth_curves(obs)
    srcs = {"observed": obs,
            "smooth81": SmoothedDrivers(obs, day, f81, ap81, "F10.7 = F81, ap = 81-day Ap"),
            "smooth13": SmoothedDrivers(obs, day, f13, ap13, "F10.7 = 13-month F10.7, ap = 13-month Ap"),
            "flux81": SmoothedDrivers(obs, day, f81, None, "F10.7 = F81"),
            "ap81": SmoothedDrivers(obs, day, None, ap81, "ap = 81-day Ap"),
            "flux13": SmoothedDrivers(obs, day, f13, None, "F10.7 = 13-month F10.7"),
            "ap13": SmoothedDrivers(obs, day, None, ap13, "ap = 13-month Ap")}
    variants = a.variants.split(",")
    rows = []
    t0 = time.time()
    for i, (nid, s) in enumerate(setups.items()):
        try:
            cb = cb_for_scenario(s, "historical", 30.0, None, None)
        except ObjectExcluded as exc:
            print(f"{nid}: excluded: {exc.reason}", file=sys.stderr)
            continue
        tt = np.arange(s.start_mjd, s.truth_mjd, 1.0)
        r = {"norad_id": nid, "start_mjd": s.start_mjd, "truth_mjd": s.truth_mjd,
             "start_alt_km": float(np.atleast_1d(s.elements.sma_alt_km)[0]),
             "f81_life_sfu": float(np.mean(obs.msis_inputs(tt).f107a)), "cb_m2_per_kg": cb.cb_m2_per_kg}
        if a.levels:
            r |= forecast_levels(s, obs)
        for v in variants:
            res = propagate(s.elements, s.start_mjd, cb.cb_m2_per_kg, srcs[v], scale=np.ones(1),
                            max_days=DEFAULT_MAX_DURATION_FACTOR * s.remaining_days, stop_at_coverage_end=True)
            r[f"T_{v}"] = float(res.deorbit_mjd[0]) if res.status[0] == STATUS_DEORBITED else np.nan
        life_obs = r["T_observed"] - s.start_mjd
        r["life_observed_days"] = life_obs
        rows.append(r)
        print(f"[{i + 1}/{len(setups)}] {nid} ({time.time() - t0:.0f} s) " +
              " ".join(f"{v} {r[f'T_{v}'] - r['T_observed']:+.1f}" for v in variants[1:]), file=sys.stderr, flush=True)
    df = pd.DataFrame(rows)
    df.to_csv(out / rows_file, index=False)
    return summarise(df, variants, out, t0, a.levels)


def summarise(df: pd.DataFrame, variants, out: Path, t0, levels: bool) -> int:
    """Print and write (OUT/smoothing_bias.json) the per-variant summary of the rows ``df``."""
    summ = []
    for v in variants[1:]:
        dd = df[f"T_{v}"] - df["T_observed"]
        pct = 100.0 * dd / df["life_observed_days"]
        groups = [("all", np.ones(len(df), bool))]
        groups += [(f"alt {lo:g}-{hi:g} km", (df["start_alt_km"] >= lo) & (df["start_alt_km"] < hi)) for lo, hi in ALT_BINS]
        groups += [(f"F81 {lo:g}-{hi:g} sfu", (df["f81_life_sfu"] >= lo) & (df["f81_life_sfu"] < hi)) for lo, hi in F81_BINS]
        for name, m in groups:
            ok = np.asarray(m) & np.isfinite(dd.to_numpy())
            if not ok.any():
                continue
            x, p = dd[ok].to_numpy(), pct[ok].to_numpy()
            summ.append({"variant": v, "group": name, "n": int(ok.sum()),
                         "median_delta_days": float(np.median(x)), "q25_delta_days": float(np.quantile(x, 0.25)),
                         "q75_delta_days": float(np.quantile(x, 0.75)), "median_delta_pct": float(np.median(p)),
                         "share_later": float(np.mean(x > 0))})
    s = pd.DataFrame(summ)
    runtime = None if t0 is None else time.time() - t0
    (out / "smoothing_bias.json").write_text(json.dumps({"n_objects": len(df), "runtime_s": runtime,
                                                          "summary": summ}, indent=1) + "\n")
    pd.set_option("display.width", 200)
    print(f"{len(df)} objects" + ("" if runtime is None else f", {runtime:.0f} s") + "; Delta = T(smoothed drivers) - T(observed), nominal, "
          "historical C_B")
    print(s.to_string(index=False, float_format=lambda x: f"{x:.2f}"))
    if levels:
        fr = df["f81_forecast_sfu"] / df["f81_life_sfu"]
        ar = df["ap_forecast"] / df["ap_observed"]
        print(f"level part ({len(df)} objects): forecast / observed mean F81 over the life: median {fr.median():.3f} "
              f"(25-75 % {fr.quantile(0.25):.3f}-{fr.quantile(0.75):.3f}); mean Ap: median {ar.median():.3f} "
              f"({ar.quantile(0.25):.3f}-{ar.quantile(0.75):.3f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
