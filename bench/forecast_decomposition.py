"""Decompose the operational forecast's error at a date (issue 13's target, a diagnostic).

    python bench/forecast_decomposition.py --histories ../shared/data/tle --at 2024-01-01 --out OUT

For every object ``leonid forecast --histories DIR --at DATE`` would forecast (latest element set
at most 30 days old, above 300 km, >= 3 element sets) that has a ground truth after the date
(:func:`leonid_core.backtest.truth.find_truth`, as bench/forecast_target.py), the forecast is
rebuilt from the library's own pieces (``lifetime_forecast.cb_from_element_sets``,
``lifetime_forecast.forecast_source``, ``dispersion.sample_cases``, ``propagator.propagate``)
with one factor changed at a time:

* space weather after the date: ``observed`` (the observed history -- PERFECT solar knowledge,
  a diagnostic only, never a forecast), ``msfc`` (the MSFC issue as published), ``default``
  (the project's default solar-cycle forecast), and two mixtures that split the forecast's error
  into its drivers (:class:`MixedSpaceWeather`): ``obs-f107`` = observed F10.7 (daily and 81-day)
  with the default forecast's Ap, ``obs-ap`` = the default forecast's F10.7 with the observed Ap;
* the seam: per object the mean f107a / f107 / Ap of every source over the first 30 days after the
  start and over the true remaining life, beside the observed values (how the forecast joins the
  last observed days: the join starts from the trailing 81-day mean, NRLMSISE-00's f107a is centred);
* the C_B window: all element sets up to the date, or the 30 / 90 / 180 days before it;
* the C_B method: ``seed`` (NRLMSISE-00) or ``solar-corrected``;
* the C_B set-up's space weather: as the forecast builds it (see
  ``lifetime_forecast.cb_from_element_sets``).

Every combination is propagated as the nominal case (scale 1, k 0); the combinations named by
``--dispersed`` also with ``--cases`` dispersed cases at ``--dispersion`` (the forecast's
default 50 / 0.25 here), for the p05..p95 coverage. Printed: per combination the number of
objects scored, the median |p50 - truth| / remaining life (target <= 10 %), the median
p50 - truth [d] (positive = predicted too late), and for the dispersed ones the share of truths
inside p05..p95 (target >= 85 %); the same by remaining-life bin. Rows go to OUT/decomposition.json
and OUT/decomposition_rows.parquet. The truth definition is checked too: truth method per object
and the days from the 300 km crossing to the SATCAT decay date.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

SW_CHOICES = ("observed", "msfc", "default", "obs-f107", "obs-ap")
MIXED = {"obs-f107": ("observed", "default"), "obs-ap": ("default", "observed")}  # (F10.7 from, Ap from)
WINDOWS = ("all", "30", "90", "180")
METHODS = ("seed", "solar-corrected")
MAX_TLE_AGE_DAYS = 30.0  # AgeThresholds.max_tle_age_days
BINS = ((0, 180), (180, 365), (365, 1e9))


class MixedSpaceWeather:
    """F10.7 (daily ``f107`` and 81-day ``f107a``) from one source, the 7-element Ap from another.

    A diagnostic for splitting a forecast's error into its two drivers (never a forecast when one
    side is the observed record). Coverage is the intersection; the step bound the smaller one."""

    def __init__(self, f_source, ap_source):
        self.f_source, self.ap_source = f_source, ap_source
        self.coverage_mjd = (max(f_source.coverage_mjd[0], ap_source.coverage_mjd[0]),
                             min(f_source.coverage_mjd[1], ap_source.coverage_mjd[1]))
        self.max_step_days = min(float(getattr(f_source, "max_step_days", np.inf)),
                                 float(getattr(ap_source, "max_step_days", np.inf)))
        self.description = f"F10.7 of {f_source.description}; Ap of {ap_source.description}"

    def msis_inputs(self, mjd_utc, case=None):
        from leonid_core.spaceweather.source import MsisInputs

        f = self.f_source.msis_inputs(mjd_utc, case)
        a = self.ap_source.msis_inputs(mjd_utc, case)
        return MsisInputs(f107=f.f107, f107a=f.f107a, ap=a.ap)


def build_sources(names, start, flux_k, archive, history, observed) -> dict:
    """{name: source} for the SW_CHOICES in ``names`` at ``start`` (the mixtures from their parts)."""
    from leonid_core.operations import lifetime_forecast as lf

    sources = {"observed": observed}
    for m in ("msfc", "default"):
        if m in names or (m == "default" and any(n in MIXED for n in names)):
            sources[m] = lf.forecast_source(m, start, flux_k, archive, history)[0]
    for n in names:
        if n in MIXED:
            fs, aps = MIXED[n]
            sources[n] = MixedSpaceWeather(sources[fs], sources[aps])
    return {n: sources[n] for n in dict.fromkeys(["observed", *names])}


def driver_means(sources: dict, start: float, end: float, prefix: str) -> dict:
    """Mean nominal f107a / f107 / daily Ap [sfu, -] of every source over [start, end) (daily)."""
    out = {}
    tt = np.arange(start, end, 1.0)
    for sw, src in sources.items():
        x = src.msis_inputs(tt)
        out |= {f"{prefix}_f107a_{sw}": float(np.mean(x.f107a)), f"{prefix}_f107_{sw}": float(np.mean(x.f107)),
                f"{prefix}_ap_{sw}": float(np.mean(x.ap[..., 0]))}
    return out


def _parse_combo(s: str) -> tuple[str, str, str]:
    sw, win, method = s.split("/")
    if sw not in SW_CHOICES or win not in WINDOWS or method not in METHODS:
        raise argparse.ArgumentTypeError(f"bad combination {s!r}: SW/WINDOW/METHOD with SW in {SW_CHOICES}, "
                                         f"WINDOW in {WINDOWS}, METHOD in {METHODS}")
    return sw, win, method


def object_rows(nid, table, truth_mjd, at_mjd, history, observed, archive, args, combos_dispersed):
    """All combinations for one object -> list of row dicts (or a skip reason string)."""
    from leonid_core.backtest.dispersion import sample_cases
    from leonid_core.backtest.setup import mean_elements_from_row
    from leonid_core.drag.filtering import estimate_cb
    from leonid_core.drag.estimation import instantaneous_cb, recompute_pairs
    from leonid_core.spaceweather.known_at_start import CENTRED_REACH_DAYS, known_at_start_source
    from leonid_core.drag.solar_correction import corrected_pairs, correction_for
    from leonid_core.dynamics.propagator import STATUS_DEORBITED, propagate
    from leonid_core.operations import lifetime_forecast as lf

    t = table[table["epoch_mjd"] <= at_mjd].sort_values("epoch_mjd")
    if len(t) < 3:
        return "fewer than 3 element sets"
    row = t.iloc[-1]
    start = float(row["epoch_mjd"])
    if at_mjd - start > MAX_TLE_AGE_DAYS:
        return f"latest element set {at_mjd - start:.0f} d old"
    if float(row["sma_alt_km"]) < 300.0:
        return "below 300 km"
    t_obs = lf.last_observed_mjd(history, at_mjd)
    el = mean_elements_from_row(row)
    cases = sample_cases(nid, "predictive", args.cases, args.dispersion)
    sources = build_sources(args.sw, start, cases.flux_k, archive, history, observed)
    t_cb = t[t["epoch_mjd"] <= t_obs]
    inst = instantaneous_cb(t_cb["line1"], t_cb["line2"], observed, epoch_mjd=t_cb["epoch_mjd"].to_numpy(float),
                            object_id=str(nid))
    cb_end = float(t_cb["epoch_mjd"].iloc[-1])
    cbs = {}  # (sw, window, method) -> (estimate, correction)
    for sw in args.sw:
        if sw == "observed":  # perfect knowledge: the observed record (centred F81) for the C_B pairs too
            cb_sw, inst_sw = observed, inst
        else:  # as leonid forecast: the pairs' drivers as known at the start (observed, then this source;
            # for the mixtures their own drivers, so default / obs-ap / obs-f107 differ only by them)
            cb_sw = known_at_start_source(history, sources[sw], start)
            inst_sw = recompute_pairs(inst, cb_sw, np.floor(start) - CENTRED_REACH_DAYS - 1.0)
        for method in args.methods:
            corr = correction_for(method)
            im = inst_sw if corr is None else corrected_pairs(inst_sw, corr, cb_sw)
            for win in args.windows:
                c = estimate_cb(im, at_mjd=cb_end, lookback_days=None if win == "all" else float(win))
                if c.converged:
                    cbs[(sw, win, method)] = (c, corr)
                elif (win, method) == ("all", "seed"):
                    return f"C_B did not converge: {c.reason}"
    horizon_obs = float(observed.coverage_mjd[1]) - start
    rows = []
    life = truth_mjd - at_mjd
    # the solar flux each source gives over the object's true remaining life (nominal, daily)
    obs_end = float(observed.coverage_mjd[1]) - 1.0
    tt = np.arange(start, min(truth_mjd, obs_end), 1.0)
    f81 = {sw: float(np.mean(src.msis_inputs(tt).f107a)) for sw, src in sources.items()}
    drivers = driver_means(sources, start, min(start + 30.0, obs_end), "seam30") | driver_means(
        sources, start, min(truth_mjd, obs_end), "life")
    for (sw, win, method), (cb, corr) in cbs.items():
        disp = (sw, win, method) in combos_dispersed
        n = cases.n_cases if disp else 1
        kw = dict(scale=cases.scale[:n], case=np.arange(n), density_factor=corr)
        if sw in ("observed", "obs-f107", "obs-ap"):
            kw |= dict(max_days=horizon_obs, stop_at_coverage_end=True)
        else:
            kw |= dict(max_days=26 * 365.25)
        res = propagate(el, start, cb.cb_m2_per_kg, sources[sw], **kw)
        d = np.where(res.status == STATUS_DEORBITED, res.deorbit_mjd, np.nan)
        fin = np.where(np.isfinite(d), d, np.inf)
        r = {"norad_id": nid, "sw": sw, "window": win, "method": method, "dispersed": disp,
             "cb_m2_per_kg": cb.cb_m2_per_kg, "truth_mjd": truth_mjd, "remaining_days": life,
             "start_mjd": start, "nominal_mjd": d[0], "f107a_mean_sfu": f81[sw],
             "f107a_observed_mean_sfu": f81["observed"]} | drivers
        if disp:
            q05, q50, q95 = np.quantile(fin, (0.05, 0.5, 0.95))
            r |= {"p05_mjd": q05, "p50_mjd": q50, "p95_mjd": q95,
                  "inside": bool(np.isfinite(q05) and truth_mjd >= q05 and truth_mjd <= q95)}
        rows.append(r)
    return rows


def setup_rows(setup, history, observed, archive, sw_names, correction=None):
    """Table 2's predictive set-up of one object (its own start, the 30-day C_B window; the cb stage
    artefact) propagated as the nominal case with every source in ``sw_names`` -> row dicts.

    ``observed`` takes the historical scenario's C_B (observed drivers to the start); every other
    source the predictive one (pairs recomputed with the drivers as known at the start, observed
    then that source), as ``bench/accuracy/table2_oos.py``."""
    from leonid_core.backtest.predict import DEFAULT_MAX_DURATION_FACTOR, cb_for_scenario
    from leonid_core.dynamics.propagator import STATUS_DEORBITED, propagate
    from leonid_core.spaceweather.known_at_start import known_at_start_source

    start, truth = setup.start_mjd, setup.truth_mjd
    sources = build_sources(sw_names, start, None, archive, history, observed)
    obs_end = float(observed.coverage_mjd[1]) - 1.0
    drivers = driver_means(sources, start, min(start + 30.0, obs_end), "seam30") | driver_means(
        sources, start, min(truth, obs_end), "life")
    rows = []
    for sw, src in sources.items():
        if sw not in sw_names:
            continue
        if sw == "observed":
            cb = cb_for_scenario(setup, "historical", 30.0, correction, observed if correction else None)
        else:
            cb = cb_for_scenario(setup, "predictive", 30.0, correction, observed if correction else None,
                                 known_at_start=known_at_start_source(history, src, start))
        res = propagate(setup.elements, start, cb.cb_m2_per_kg, src, scale=np.ones(1), case=np.zeros(1, int),
                        max_days=DEFAULT_MAX_DURATION_FACTOR * setup.remaining_days, stop_at_coverage_end=True,
                        density_factor=correction)
        d = float(res.deorbit_mjd[0]) if res.status[0] == STATUS_DEORBITED else np.nan
        rows.append({"norad_id": setup.norad_id, "sw": sw, "window": "30", "method": "seed" if correction is None
                     else "solar-corrected", "dispersed": False, "cb_m2_per_kg": cb.cb_m2_per_kg, "truth_mjd": truth,
                     "remaining_days": truth - start, "start_mjd": start, "nominal_mjd": d,
                     "f107a_mean_sfu": drivers[f"life_f107a_{sw}"],
                     "f107a_observed_mean_sfu": drivers["life_f107a_observed"]} | drivers)
    return rows


def summarise(df: pd.DataFrame) -> pd.DataFrame:
    out = []
    for (sw, win, method, disp), g in df.groupby(["sw", "window", "method", "dispersed"], sort=False):
        for lo, hi in ((0, 1e9),) + BINS:
            gg = g[(g["remaining_days"] >= lo) & (g["remaining_days"] < hi)]
            if gg.empty:
                continue
            p50 = gg["p50_mjd"] if disp else gg["nominal_mjd"]
            err = (p50 - gg["truth_mjd"]).to_numpy(float)
            rel = np.where(np.isfinite(err), np.abs(err) / gg["remaining_days"].to_numpy(float), np.inf)
            out.append({"sw": sw, "window": win, "method": method, "dispersed": disp,
                        "life_bin": "all" if hi == 1e9 and lo == 0 else f"{lo:g}-{hi:g} d" if hi < 1e9 else f">{lo:g} d",
                        "n": len(gg), "median_rel_abs_error": float(np.median(rel)),
                        "median_error_days": float(np.nanmedian(np.where(np.isfinite(err), err, np.nan))),
                        "n_beyond": int((~np.isfinite(err)).sum()),
                        "inside_p05_p95": float(gg["inside"].mean()) if disp else None,
                        "median_cb_m2_per_kg": float(gg["cb_m2_per_kg"].median()),
                        "median_f107a_ratio": float((gg["f107a_mean_sfu"] / gg["f107a_observed_mean_sfu"]).median())})
    return pd.DataFrame(out)


def main(argv=None) -> int:
    from bench.forecast_target import truths
    from leonid_core.backtest.truth import decay_date_to_mjd
    from leonid_core.elements.history import parse_history_file
    from leonid_core.io.msfc_files import default_archive
    from leonid_core.io.tle_store import resolve_histories_dir
    from leonid_core.spaceweather.history import HistoricalSpaceWeather
    from leonid_core.timeutil import to_mjd
    from tasks.backtest_tasks import _history, space_weather_params

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--histories", help="element-set histories (with --at)")
    ap.add_argument("--at", help="forecast date (with --histories)")
    ap.add_argument("--setups", help="instead of --histories/--at: Table 2's predictive set-ups, the cb stage "
                    "artefacts under this artefact root (each object at its own start, nominal case only)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--cases", type=int, default=50)
    ap.add_argument("--dispersion", type=float, default=0.25)
    ap.add_argument("--dispersed", type=_parse_combo, nargs="*",
                    default=[("default", "all", "seed"), ("msfc", "all", "seed"), ("observed", "all", "seed"),
                             ("observed", "30", "seed")],
                    help="SW/WINDOW/METHOD combinations also run dispersed")
    ap.add_argument("--sw", nargs="+", default=list(SW_CHOICES), choices=SW_CHOICES)
    ap.add_argument("--windows", nargs="+", default=list(WINDOWS), choices=WINDOWS)
    ap.add_argument("--methods", nargs="+", default=list(METHODS), choices=METHODS)
    ap.add_argument("--norad-ids", default="", help="only these (comma list)")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    history = _history(space_weather_params(None)["space_weather_file"])
    observed = HistoricalSpaceWeather(history)
    archive = default_archive()
    if a.setups:
        return main_setups(a, out, history, observed, archive)
    if not (a.histories and a.at):
        ap.error("give --histories and --at, or --setups")
    at_mjd = float(to_mjd(a.at))
    ids = [int(x) for x in a.norad_ids.split(",") if x.strip()] or None
    entries, index, _ = resolve_histories_dir(Path(a.histories), norad_ids=ids)
    truth = truths(Path(a.histories), [e.norad_id for e in entries])
    decay = index.set_index("norad_id")["decay_date"]
    rows, skipped, checks = [], {}, []
    t0 = time.time()
    for i, e in enumerate(entries):
        tr = truth.get(e.norad_id)
        if tr is None or tr <= at_mjd:
            skipped[e.norad_id] = "no truth after the date"
            continue
        table, _ = parse_history_file(e.path, e.fmt, expected_norad_id=e.norad_id)
        r = object_rows(e.norad_id, table, tr, at_mjd, history, observed, archive, a, set(a.dispersed))
        if isinstance(r, str):
            skipped[e.norad_id] = r
            continue
        rows += r
        dd = decay.get(e.norad_id)
        checks.append({"norad_id": e.norad_id, "truth_mjd": tr,
                       "decay_minus_truth_days": (float(decay_date_to_mjd(dd)) - tr) if dd == dd and dd else None})
        print(f"[{i + 1}/{len(entries)}] {e.norad_id} done ({time.time() - t0:.0f} s)", file=sys.stderr, flush=True)
    df = pd.DataFrame(rows)
    df.to_parquet(out / "decomposition_rows.parquet")
    s = summarise(df)
    ck = pd.DataFrame(checks)
    res = {"at": a.at, "n_objects": int(df["norad_id"].nunique()), "skipped": {str(k): v for k, v in skipped.items()},
           "cases": a.cases, "dispersion": a.dispersion, "runtime_s": time.time() - t0,
           "decay_minus_truth_days": ck["decay_minus_truth_days"].describe().to_dict(),
           "summary": s.to_dict(orient="records")}
    (out / "decomposition.json").write_text(json.dumps(res, indent=2, default=float) + "\n")
    pd.set_option("display.width", 200)
    print(f"forecast at {a.at}: {res['n_objects']} objects, {len(skipped)} skipped, {res['runtime_s']:.0f} s")
    print("SATCAT decay - 300 km truth [d]:", {k: round(v, 2) for k, v in res["decay_minus_truth_days"].items()})
    print(s[s["life_bin"] == "all"].to_string(index=False))
    print(s[s["life_bin"] != "all"].to_string(index=False))
    print(driver_table(df).round(3).to_string(index=False))
    return 0


def driver_table(df: pd.DataFrame) -> pd.DataFrame:
    """Median over objects of each source's mean drivers (first 30 days, remaining life) and their
    ratio to the observed ones."""
    one = df.drop_duplicates("norad_id")
    out = []
    for sw in df["sw"].unique():
        r = {"sw": sw}
        for span in ("seam30", "life"):
            for v in ("f107a", "f107", "ap"):
                c, o = f"{span}_{v}_{sw}", f"{span}_{v}_observed"
                if c in one:
                    r[f"{span}_{v}"] = float(one[c].median())
                    r[f"{span}_{v}_ratio"] = float((one[c] / one[o]).median())
        out.append(r)
    return pd.DataFrame(out)


def main_setups(a, out: Path, history, observed, archive) -> int:
    sys.path.insert(0, str(Path(__file__).resolve().parent / "accuracy"))
    from common import load_setups

    from leonid_core.backtest.predict import ObjectExcluded
    from leonid_core.drag.solar_correction import correction_for

    ids = {int(x) for x in a.norad_ids.split(",") if x.strip()} or None
    setups = load_setups(a.setups, ids)
    rows, skipped, t0 = [], {}, time.time()
    for i, (nid, s) in enumerate(setups.items()):
        for method in a.methods:
            try:
                rows += setup_rows(s, history, observed, archive, a.sw, correction_for(method))
            except (ObjectExcluded, ValueError) as exc:
                skipped[f"{nid}/{method}"] = str(exc)
        print(f"[{i + 1}/{len(setups)}] {nid} done ({time.time() - t0:.0f} s)", file=sys.stderr, flush=True)
    df = pd.DataFrame(rows)
    df.to_parquet(out / "decomposition_rows.parquet")
    s, dr = summarise(df), driver_table(df)
    res = {"setups": str(a.setups), "n_objects": int(df["norad_id"].nunique()), "skipped": skipped,
           "runtime_s": time.time() - t0, "summary": s.to_dict(orient="records"), "drivers": dr.to_dict(orient="records")}
    (out / "decomposition.json").write_text(json.dumps(res, indent=2, default=float) + "\n")
    pd.set_option("display.width", 250)
    print(f"Table 2 set-ups in {a.setups}: {res['n_objects']} objects, {len(skipped)} skipped, {res['runtime_s']:.0f} s")
    print(s[s["life_bin"] == "all"].to_string(index=False))
    print(dr.round(3).to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main())
