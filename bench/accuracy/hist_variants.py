"""The historical scenario per object, and C_B variants evaluated out of sample from the scale
grids (issue 11: what makes the 5-fold historical CRPS and its bias, and what reduces them).

    python bench/accuracy/response_table2.py sweep --scenarios historical --methods ... --out RUN   # grids
    python bench/accuracy/hist_variants.py diagnose --run RUN --out bench/accuracy/results/hist
    python bench/accuracy/hist_variants.py variants --run RUN --out bench/accuracy/results/hist

The historical dispersion is a constant per-case factor s on rho * C_B, so one object's crossing
epoch is a smooth monotone function T(s) (``grid_<tag>_historical.parquet``: 21 scales
1/1.65 .. 1.65). A per-object constant factor m on C_B (another lookback window, a blend of
windows) is then exactly T(s m): its predictions are read off the same grid (PCHIP in ln s, as
``table2_oos.cases_from_grid``) with no propagation. Factors that would read beyond the grid are
reported, never clipped.

``diagnose``: per object (nominal error, ln s* = the C_B factor that would hit the truth, CRPS at
the method's d) against start altitude, eccentricity, remaining life, the window's F81, the F81
change to the prediction year, the object fold and its fitted coefficient; Pearson / Spearman
and the median by terciles.

``variants``: C_B from other lookback windows (and the geometric mean of two windows) of the
same corrected pairs, each with its own CvM-optimal d; the window chosen on the training objects
only (5-fold by object with the coefficients' folds, and by time: train on the objects decaying
before the split date), scored on the held-out objects.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.stats import spearmanr

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import load_setups, observed_sw  # noqa: E402
from response_table2 import corrections  # noqa: E402
from table2_oos import GRID, cases_from_grid  # noqa: E402

from leonid_core.backtest.report import score_predictions  # noqa: E402
from leonid_core.drag.filtering import estimate_cb  # noqa: E402
from leonid_core.drag.solar_correction import corrected_pairs  # noqa: E402

R_E_KM = 6378.137
D_SWEEP = [0.1, 0.15, 0.2, 0.25, 0.3, 0.35]
#: method tag of the sweep -> response_table2 method name
METHODS = {"solar-kfold": "power-refit-kfold", "power-refit-kfold": "power-refit-kfold",
           "power-refit-time": "power-refit-time", "response-kfold": "response-kfold",
           "response-time": "response-time", "seed": "seed"}


class _Cb:
    def __init__(self, cb):
        self.cb_m2_per_kg, self.cb_sigma_m2_per_kg, self.lookback_days = float(cb), np.nan, 30.0


def load_grid(run: Path, tag: str, scenario: str = "historical") -> dict:
    """{norad_id: DataFrame of the scale grid} of one sweep."""
    g = pd.read_parquet(run / f"grid_{tag}_{scenario}.parquet")
    return {int(n): v.sort_values("scale") for n, v in g.groupby("norad_id")}


def predictions(grids: dict, setups: dict, d: float, factor: dict | None = None,
                scenario: str = "historical") -> pd.DataFrame:
    """The Sobol cases of d of every object, its C_B times ``factor[nid]`` (default 1)."""
    out = []
    for nid, g in grids.items():
        m = 1.0 if factor is None else float(factor[nid])
        if not (GRID[0] <= m / (1 + d) and m * (1 + d) <= GRID[-1]):
            raise ValueError(f"object {nid}: C_B factor {m:.3f} at d {d:g} reads beyond the scale grid")
        t = g["crossing_mjd"].to_numpy()
        out.append(cases_from_grid(setups[nid], scenario, d, t, _Cb(g["cb_m2_per_kg"].iloc[0] * m),
                                   float(g["censor_mjd"].iloc[0]), grid=GRID / m))
    return pd.concat(out, ignore_index=True)


def needed_log_factor(g: pd.DataFrame) -> float:
    """ln s*: the constant C_B factor whose nominal crossing is the truth (NaN outside the grid)."""
    t = g["crossing_mjd"].to_numpy()
    ok = np.isfinite(t)
    life = np.log(t[ok] - g["start_mjd"].iloc[0])
    target = np.log(g["truth_mjd"].iloc[0] - g["start_mjd"].iloc[0])
    ls = np.log(g["scale"].to_numpy()[ok])
    if not (life.min() <= target <= life.max()):
        return np.nan
    return float(np.interp(target, life[::-1], ls[::-1]))  # life falls with s


def features(setups: dict, fit: dict, tag: str) -> pd.DataFrame:
    sw = observed_sw()
    kf = fit["S"]["coef_kfold"] if "response" in tag else fit["F81"]["coef_kfold"]
    folds = {c: i for i, c in enumerate(sorted(set(kf.values())))}
    rows = []
    for nid, s in setups.items():
        tw = np.linspace(s.start_mjd - 30.0, s.start_mjd, 61)
        ty = np.linspace(s.start_mjd, s.truth_mjd, 400)
        fw, fy = sw.msis_inputs(tw).f107a.mean(), sw.msis_inputs(ty).f107a.mean()
        e = s.elements
        rows.append({"norad_id": nid, "alt_km": float(np.asarray(e.a_km)) - R_E_KM, "ecc": float(np.asarray(e.e)),
                     "perigee_km": float(np.asarray(e.a_km) * (1 - np.asarray(e.e))) - R_E_KM,
                     "remaining_days": s.remaining_days, "start_mjd": s.start_mjd, "truth_mjd": s.truth_mjd,
                     "f81_window": fw, "ln_f81_year_over_window": np.log(fy / fw),
                     "fold": folds.get(kf.get(str(nid)), -1), "coef": kf.get(str(nid), np.nan),
                     "late": s.truth_mjd >= fit["time_split_mjd"]})
    return pd.DataFrame(rows).set_index("norad_id")


def diagnose(args) -> None:
    run, out = Path(args.run), Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fit = json.loads(Path(args.fit).read_text())
    setups = load_setups()
    lines = []
    for tag, d in zip(args.tags.split(","), [float(v) for v in args.d.split(",")]):
        grids = load_grid(run, tag)
        st = {n: setups[n] for n in grids}
        ft = features(st, fit, tag)
        tab, summ = score_predictions(predictions(grids, st, d))
        tab = tab.set_index("norad_id")
        nom = predictions(grids, st, 0.0).query("case == 0").set_index("norad_id")
        ft["error_days"] = nom["predicted_mjd"] - nom["truth_mjd"]
        ft["ln_life_ratio"] = np.log((nom["predicted_mjd"] - nom["start_mjd"]) / (nom["truth_mjd"] - nom["start_mjd"]))
        ft["ln_s_needed"] = [needed_log_factor(grids[n]) for n in ft.index]
        ft["crps_pct"] = tab["crps_pct"]
        ft.to_csv(out / f"objects_{tag}.csv")
        lines.append(f"## {tag}, d {100 * d:g} %: {len(ft)} objects, median CRPS {ft['crps_pct'].median():.2f} %, "
                     f"median error {ft['error_days'].median():+.1f} d (nominal), CvM {summ['cvm']:.3f}")
        boot = np.median(ft["crps_pct"].to_numpy()[np.random.default_rng(0).integers(0, len(ft), (4000, len(ft)))], 1)
        lines.append(f"bootstrap over objects (4000 resamples): median CRPS SE {boot.std():.2f} points, 5-95 % "
                     f"{np.percentile(boot, 5):.2f}-{np.percentile(boot, 95):.2f} %")
        lines.append(f"median ln s* {np.nanmedian(ft['ln_s_needed']):+.3f}, MAD-scale "
                     f"{1.4826 * np.nanmedian(np.abs(ft['ln_s_needed'] - np.nanmedian(ft['ln_s_needed']))):.3f}")
        lines.append("| feature | Pearson r (ln life ratio) | Spearman | Spearman with CRPS % | "
                     "median CRPS % by tercile (low / mid / high) | median error d by tercile |")
        lines.append("|---|---|---|---|---|---|")
        for f in ("alt_km", "perigee_km", "ecc", "remaining_days", "f81_window", "ln_f81_year_over_window",
                  "start_mjd", "coef"):
            x = ft[f].to_numpy(float)
            r = np.corrcoef(x, ft["ln_life_ratio"])[0, 1]
            rs = spearmanr(x, ft["ln_life_ratio"]).statistic
            rc = spearmanr(x, ft["crps_pct"]).statistic
            q = pd.qcut(ft[f].rank(method="first"), 3, labels=False)
            c = ft.groupby(q)["crps_pct"].median().to_numpy()
            e = ft.groupby(q)["error_days"].median().to_numpy()
            lines.append(f"| {f} | {r:+.2f} | {rs:+.2f} | {rc:+.2f} | {c[0]:.1f} / {c[1]:.1f} / {c[2]:.1f} | "
                         f"{e[0]:+.1f} / {e[1]:+.1f} / {e[2]:+.1f} |")
        for key, grp in (("fold", ft.groupby("fold")), ("decay after the time split", ft.groupby("late"))):
            lines.append(f"by {key}: " + "; ".join(
                f"{k}: n {len(v)}, coef {v['coef'].median():.3f}, CRPS {v['crps_pct'].median():.1f} %, "
                f"error {v['error_days'].median():+.1f} d, ln s* {v['ln_s_needed'].median():+.3f}" for k, v in grp))
        q = pd.to_datetime(ft["start_mjd"] - 40587.0, unit="D").dt.to_period("Q")
        lines.append("by quarter of the start: " + "; ".join(
            f"{k}: n {len(v)}, ln s* {v['ln_s_needed'].median():+.3f}, CRPS {v['crps_pct'].median():.1f} %, "
            f"error {v['error_days'].median():+.1f} d" for k, v in ft.groupby(q)))
        lines.append(f"objects whose truth lies outside the grid's crossings (ln s* undefined): "
                     f"{int(ft['ln_s_needed'].isna().sum())}")
        lines.append("")
    tags = args.tags.split(",")
    if "power-refit-kfold" in tags and "response-kfold" in tags:  # paired: the same resampled objects
        a = pd.read_csv(out / "objects_power-refit-kfold.csv", index_col=0)
        b = pd.read_csv(out / "objects_response-kfold.csv", index_col=0).loc[a.index]
        idx = np.random.default_rng(0).integers(0, len(a), (4000, len(a)))
        dm = np.median(b["crps_pct"].to_numpy()[idx], 1) - np.median(a["crps_pct"].to_numpy()[idx], 1)
        dl = b["ln_s_needed"] - a["ln_s_needed"]
        lines.append(f"response minus power law (paired bootstrap): median CRPS {b['crps_pct'].median() - a['crps_pct'].median():+.2f} "
                     f"points, SE {dm.std():.2f}, 5-95 % {np.percentile(dm, 5):+.2f}..{np.percentile(dm, 95):+.2f}; "
                     f"per-object ln s* difference median {dl.median():+.3f}, standard deviation {dl.std():.3f}")
    text = "\n".join(lines)
    print(text)
    (out / "diagnose.md").write_text(text + "\n")


def window_factors(setups: dict, corr: dict, lookbacks) -> pd.DataFrame:
    """C_B(L) / C_B(30 d) of the same corrected pairs, per object and lookback L [days]."""
    sw = observed_sw()
    rows = []
    for nid, c in corr.items():
        s = setups[nid]
        inst = s.inst_to_start if c is None else corrected_pairs(s.inst_to_start, c, sw)
        base = estimate_cb(inst, at_mjd=s.start_mjd, lookback_days=30.0)
        row = {"norad_id": nid}
        for L in lookbacks:
            e = estimate_cb(inst, at_mjd=s.start_mjd, lookback_days=float(L))
            row[f"L{L:g}"] = e.cb_m2_per_kg / base.cb_m2_per_kg if e.converged else np.nan
        rows.append(row)
    return pd.DataFrame(rows).set_index("norad_id")


def regrid(setup, correction, cb_m2_per_kg: float) -> pd.DataFrame:
    """A fresh scale grid of one object at another C_B (for factors the stored grid cannot read)."""
    from common import history
    from leonid_core.backtest.predict import DEFAULT_MAX_DURATION_FACTOR
    from leonid_core.dynamics.propagator import STATUS_DEORBITED, propagate
    from leonid_core.spaceweather.history import HistoricalSpaceWeather

    res = propagate(setup.elements, setup.start_mjd, cb_m2_per_kg, HistoricalSpaceWeather(history()), scale=GRID,
                    max_days=DEFAULT_MAX_DURATION_FACTOR * setup.remaining_days, stop_at_coverage_end=True,
                    density_factor=correction)
    t = np.where(res.status == STATUS_DEORBITED, res.deorbit_mjd, np.nan)
    return pd.DataFrame({"norad_id": setup.norad_id, "scale": GRID, "crossing_mjd": t,
                         "censor_mjd": float(np.nanmax(res.final_mjd)), "cb_m2_per_kg": cb_m2_per_kg,
                         "start_mjd": setup.start_mjd, "truth_mjd": setup.truth_mjd})


def variant_grids(grids, setups, corr, factor: pd.Series, d_max: float, cache: dict):
    """(grids, factors) of a variant: objects whose factor the stored grid cannot read at d_max
    get a fresh grid at their new C_B (factor 1 on it); the others keep theirs."""
    g2, f2, n_new = dict(grids), {}, 0
    for nid, g in grids.items():
        m = float(factor[nid])
        if GRID[0] <= m / (1 + d_max) and m * (1 + d_max) <= GRID[-1]:
            f2[nid] = m
            continue
        key = (nid, round(m, 9))
        if key not in cache:
            cache[key] = regrid(setups[nid], corr[nid], float(g["cb_m2_per_kg"].iloc[0]) * m)
        g2[nid], f2[nid] = cache[key], 1.0
        n_new += 1
    return g2, f2, n_new


def object_scores(grids, setups, factor) -> dict:
    """{d: per-object score table} of a variant (the bootstrap is seeded per object, so any
    subset's summary is the summary of its rows)."""
    return {d: score_predictions(predictions(grids, setups, d, factor))[0].set_index("norad_id") for d in D_SWEEP}


def summary_of(tables: dict, ids=None) -> tuple[dict, list]:
    """CvM-optimal d of a variant's score tables over ``ids`` (default all) and the sweep rows."""
    from leonid_core.backtest.scoring import summarise

    rows = []
    for d, t in tables.items():
        t = t if ids is None else t.loc[sorted(ids)]
        sm = summarise({k: t[k].to_numpy() for k in ("crps_days", "median_error_days", "rank_percentile")},
                       remaining_lifetime_days=t["remaining_days"].to_numpy()).as_dict()
        rows.append({"dispersion": d, **{k: sm[k] for k in ("n_objects", "median_crps_days", "median_crps_pct",
                                                              "p90_crps_days", "median_error_days", "cvm")}})
    return min(rows, key=lambda r: (r["cvm"], r["dispersion"])), rows


GEO_MEANS = True
TIME_TAG = {"power-refit-kfold": "power-refit-time", "response-kfold": "response-time", "seed": "seed"}


def candidates(run, tag, setups, fit_dir, lookbacks, out, lines):
    """{variant: (grids, factors)} of one sweep's objects, every variant scored on all of them."""
    grids = load_grid(run, tag)
    st = {n: setups[n] for n in grids}
    corr = corrections(METHODS[tag], st, fit_dir, None)
    wf = window_factors(st, corr, lookbacks)
    wf.to_csv(out / f"window_factors_{tag}.csv")
    nc = wf.index[wf.isna().any(axis=1)].tolist()
    cands = {"30 d": pd.Series(1.0, index=wf.index)}
    for L in lookbacks:
        if L != 30.0:
            cands[f"{L:g} d"] = wf[f"L{L:g}"]
            if GEO_MEANS:
                cands[f"geo-mean 30 + {L:g} d"] = np.sqrt(wf[f"L{L:g}"])  # factors are relative to 30 d
    lines.append(f"## {tag}: {len(grids)} objects; a window that does not converge keeps the 30-day C_B "
                 f"({len(nc)} objects: {nc})")
    lines.append("Each variant on all of them at its CvM-optimal d (median CRPS %, median error d, CvM):")
    cache, scored = {}, {}
    for name, f in cands.items():
        f = f.reindex(list(grids)).fillna(1.0)
        g2, f2, n_new = variant_grids(grids, st, corr, f, max(D_SWEEP), cache)
        scored[name] = object_scores(g2, st, f2)
        best, _ = summary_of(scored[name])
        lines.append(f"- {name}: d {100 * best['dispersion']:.0f} %, {best['median_crps_pct']:.2f} %, "
                     f"{best['median_error_days']:+.1f} d, CvM {best['cvm']:.3f}"
                     + (f" ({n_new} objects re-propagated at their new C_B)" if n_new else ""))
    print("\n".join(lines[-(len(cands) + 2):]), flush=True)
    return scored


def held_out(scored_train, scored_test, groups, setups, criterion="median_crps_pct"):
    """Pick the variant with the lowest training ``criterion`` (median CRPS or CvM, at its training
    CvM-optimal d) per group and score the group's test objects with it; the pooled held-out
    summary (its d by CvM)."""
    picks, parts = [], {d: [] for d in D_SWEEP}
    for test, train in groups:
        score = {name: summary_of(t, ids=train)[0][criterion] for name, t in scored_train.items()}
        pick = min(score, key=score.get)
        picks.append(pick)
        for d in D_SWEEP:
            parts[d].append(scored_test[pick][d].loc[sorted(test)])
    return picks, summary_of({d: pd.concat(v) for d, v in parts.items()})[0]


def variants(args) -> None:
    run, out = Path(args.run), Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fit = json.loads(Path(args.fit).read_text())
    setups = load_setups()
    lookbacks = [float(v) for v in args.lookbacks.split(",")]
    global GEO_MEANS
    GEO_MEANS = not args.no_geo_means
    kf = fit["S"]["coef_kfold"]
    rank = {c: i for i, c in enumerate(sorted(set(kf.values())))}
    fold_of = {int(n): rank[c] for n, c in kf.items()}
    late = set(fit["time_test_ids"])
    lines = []
    for tag in args.tags.split(","):
        scored = candidates(run, tag, setups, Path(args.fit).parent, lookbacks, out, lines)
        ids = set(scored["30 d"][D_SWEEP[0]].index)
        kgroups = [({n for n in ids if fold_of[n] == k}, {n for n in ids if fold_of[n] != k}) for k in range(5)]
        for crit in ("median_crps_pct", "cvm"):
            picks, best = held_out(scored, scored, kgroups, setups, crit)
            lines.append(f"- chosen on the training folds by {crit}, 5-fold by object: picks {picks}; held out: d "
                         f"{100 * best['dispersion']:.0f} %, {best['median_crps_pct']:.2f} %, "
                         f"{best['median_error_days']:+.1f} d, CvM {best['cvm']:.3f}")
        ttag = TIME_TAG[tag]
        scored_t = scored if ttag == tag else candidates(run, ttag, setups, Path(args.fit).parent, lookbacks, out,
                                                         lines)
        tids = set(scored_t["30 d"][D_SWEEP[0]].index) & late
        for crit in ("median_crps_pct", "cvm"):
            picks, best = held_out(scored, scored_t, [(tids, ids - late)], setups, crit)
            lines.append(f"- chosen by {crit} on the {len(ids - late)} objects decaying before the split (their "
                         f"5-fold coefficients), scored on the {len(tids)} after ({ttag}): pick {picks}; d "
                         f"{100 * best['dispersion']:.0f} %, {best['median_crps_pct']:.2f} %, "
                         f"{best['median_error_days']:+.1f} d, CvM {best['cvm']:.3f}")
        lines.append("")
        print("\n".join(lines[-5:]), flush=True)
    (out / "variants.md").write_text("\n".join(lines) + "\n")


def window_phase(setups: dict, ids) -> pd.DataFrame:
    """Season of each object's 30-day C_B window (known at the start): cos / sin of the annual and
    semiannual phase of its mid-date (day of year / 365.25)."""
    rows = []
    for n in ids:
        mid = pd.Timestamp(setups[n].start_mjd - 15.0 - 40587.0, unit="D")
        ph = 2 * np.pi * (mid.day_of_year - 1 + mid.hour / 24) / 365.25
        rows.append({"norad_id": n, "c1": np.cos(ph), "s1": np.sin(ph), "c2": np.cos(2 * ph), "s2": np.sin(2 * ph)})
    return pd.DataFrame(rows).set_index("norad_id")


def season(args) -> None:
    """A population-level seasonal C_B factor learned on training objects: ln s* (the C_B factor
    that would have hit the truth, from the training objects' grids) regressed on the window's
    annual + semiannual phase; the test objects' C_B times exp(prediction). Scored 5-fold by object
    and by time (train: objects decaying before the split, with the by-time coefficient's grids)."""
    run, out = Path(args.run), Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fit = json.loads(Path(args.fit).read_text())
    setups = load_setups()
    kf = fit["S"]["coef_kfold"]
    rank = {c: i for i, c in enumerate(sorted(set(kf.values())))}
    fold_of = {int(n): rank[c] for n, c in kf.items()}
    late = set(fit["time_test_ids"])
    lines = []
    for tag, ttag, trtag in (("power-refit-kfold", "power-refit-time", "power-refit-time-train"),
                             ("response-kfold", "response-time", "response-time-train")):
        grids = load_grid(run, tag)
        st = {n: setups[n] for n in grids}
        ph = window_phase(setups, list(grids))
        lns = pd.Series({n: needed_log_factor(g) for n, g in grids.items()})
        corr = corrections(METHODS[tag], st, Path(args.fit).parent, None)
        for terms, intercept in ((["c1", "s1"], False), (["c1", "s1", "c2", "s2"], False),
                                 (["c1", "s1", "c2", "s2"], True)):
            name = "+".join(terms) + (" + intercept" if intercept else "")

            def fitpred(train_ids, test_ids, target):
                tr = [n for n in train_ids if np.isfinite(target[n])]
                X = ph.loc[tr, terms].to_numpy() if not intercept else np.c_[ph.loc[tr, terms].to_numpy(), np.ones(len(tr))]
                coef, *_ = np.linalg.lstsq(X, target[tr].to_numpy(), rcond=None)
                Xt = ph.loc[list(test_ids), terms].to_numpy() if not intercept else np.c_[
                    ph.loc[list(test_ids), terms].to_numpy(), np.ones(len(test_ids))]
                return pd.Series(np.exp(Xt @ coef), index=list(test_ids)), coef, len(train_ids) - len(tr)

            fac, coefs = {}, []
            for k in range(5):
                test = [n for n in grids if fold_of[n] == k]
                f, c, nn = fitpred([n for n in grids if fold_of[n] != k], test, lns)
                fac.update(f.to_dict())
                coefs.append(c)
            g2, f2, n_new = variant_grids(grids, st, corr, pd.Series(fac), max(D_SWEEP), {})
            best, _ = summary_of(object_scores(g2, st, f2))
            base, _ = summary_of(object_scores(grids, st, None))
            cs = np.array(coefs)
            lines.append(f"- {tag}, season {name}, 5-fold by object: d {100 * best['dispersion']:.0f} %, "
                         f"{best['median_crps_pct']:.2f} %, {best['median_error_days']:+.1f} d, CvM {best['cvm']:.3f} "
                         f"(30 d without: {base['median_crps_pct']:.2f} %, {base['median_error_days']:+.1f} d, CvM "
                         f"{base['cvm']:.3f}); coefficients {np.round(cs.min(0), 3).tolist()} .. "
                         f"{np.round(cs.max(0), 3).tolist()}; factors {min(fac.values()):.3f}..{max(fac.values()):.3f}")
            # by time: train on the early objects' grids with the by-time coefficient, test the late ones
            gtr = load_grid(run, trtag)
            ltr = pd.Series({n: needed_log_factor(g) for n, g in gtr.items()})
            gte = load_grid(run, ttag)
            stt = {n: setups[n] for n in gte}
            f, c, nn = fitpred(list(gtr), list(gte), ltr)
            ctt = corrections(METHODS[ttag], stt, Path(args.fit).parent, None)
            g3, f3, _ = variant_grids(gte, stt, ctt, f, max(D_SWEEP), {})
            best, _ = summary_of(object_scores(g3, stt, f3))
            base, _ = summary_of(object_scores(gte, stt, None))
            lines.append(f"- {ttag}, season {name}, by time (train {len(gtr)} - {nn} outside the grid, test {len(gte)}): "
                         f"d {100 * best['dispersion']:.0f} %, {best['median_crps_pct']:.2f} %, "
                         f"{best['median_error_days']:+.1f} d, CvM {best['cvm']:.3f} (without: "
                         f"{base['median_crps_pct']:.2f} %, {base['median_error_days']:+.1f} d, CvM {base['cvm']:.3f}); "
                         f"coefficients {np.round(c, 3).tolist()}; factors {f.min():.3f}..{f.max():.3f}")
            print("\n".join(lines[-2:]), flush=True)
    (out / "season.md").write_text("\n".join(lines) + "\n")


def blend_and_filters(args) -> None:
    """(1) The mean of ln C_B of the power law and the response fraction, approximated by the mean
    ln lifetime of each case of the two grids (same Sobol scales; their per-object C_B differ by a
    few % only); (2) the window's C_B from the exposure-weighted estimator or the median of the
    unfiltered instantaneous values (the filter's noise asymmetry) instead of the time-weighted
    filtered mean, as factors on the same grids, each chosen on training objects like ``variants``."""
    from leonid_core.drag.filtering import CbFilterConfig

    run, out = Path(args.run), Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fit = json.loads(Path(args.fit).read_text())
    setups = load_setups()
    lines = []
    for a, b, split in (("power-refit-kfold", "response-kfold", "5-fold by object"),
                        ("power-refit-time", "response-time", "by time")):
        ga, gb = load_grid(run, a), load_grid(run, b)
        st = {n: setups[n] for n in ga}
        tabs = {}
        for d in D_SWEEP:
            pa, pb = predictions(ga, st, d), predictions(gb, st, d)
            assert (pa["norad_id"].to_numpy() == pb["norad_id"].to_numpy()).all()
            la = np.log(pa["predicted_mjd"] - pa["start_mjd"])
            lb = np.log(pb["predicted_mjd"] - pb["start_mjd"])
            pm = pa.copy()
            both = np.isfinite(la) & np.isfinite(lb)
            pm["predicted_mjd"] = np.where(both, pa["start_mjd"] + np.exp(0.5 * (la + lb)), np.nan)
            pm.loc[~both, "status"] = "max_duration"
            pm.loc[~both, "censor_mjd"] = np.fmin(pa["censor_mjd"], pb["censor_mjd"])[~both]
            pm["predicted_epoch"] = pd.to_datetime(pm["predicted_mjd"] - 40587.0, unit="D")
            tabs[d] = score_predictions(pm)[0].set_index("norad_id")
        best, _ = summary_of(tabs)
        ba, _ = summary_of(object_scores(ga, st, None))
        bb, _ = summary_of(object_scores(gb, st, None))
        lines.append(f"- blend (mean ln lifetime) of {a} and {b}, {split}: d {100 * best['dispersion']:.0f} %, "
                     f"{best['median_crps_pct']:.2f} %, {best['median_error_days']:+.1f} d, CvM {best['cvm']:.3f} "
                     f"(power law {ba['median_crps_pct']:.2f} %, {ba['median_error_days']:+.1f} d, CvM {ba['cvm']:.3f}; "
                     f"response {bb['median_crps_pct']:.2f} %, {bb['median_error_days']:+.1f} d, CvM {bb['cvm']:.3f})")
        print(lines[-1], flush=True)
    sw = observed_sw()
    for tag in ("power-refit-kfold", "power-refit-time", "seed"):
        grids = load_grid(run, tag)
        st = {n: setups[n] for n in grids}
        corr = corrections(METHODS[tag], st, Path(args.fit).parent, None)
        fac = {"exposure": {}, "instantaneous median": {}}
        for n, c in corr.items():
            s_ = st[n]
            inst = s_.inst_to_start if c is None else corrected_pairs(s_.inst_to_start, c, sw)
            base = estimate_cb(inst, at_mjd=s_.start_mjd, lookback_days=30.0)
            ex = estimate_cb(inst, at_mjd=s_.start_mjd, lookback_days=30.0, config=CbFilterConfig(estimator="exposure"))
            fac["exposure"][n] = ex.cb_m2_per_kg / base.cb_m2_per_kg if ex.converged else 1.0
            fac["instantaneous median"][n] = base.cb_instantaneous_median_m2_per_kg / base.cb_m2_per_kg
        for name, f in fac.items():
            f = pd.Series(f)
            g2, f2, n_new = variant_grids(grids, st, corr, f, max(D_SWEEP), {})
            best, _ = summary_of(object_scores(g2, st, f2))
            base, _ = summary_of(object_scores(grids, st, None))
            lines.append(f"- {tag}, window C_B {name} (factor median {f.median():.3f}, 10-90 % "
                         f"{f.quantile(0.1):.3f}-{f.quantile(0.9):.3f}): d {100 * best['dispersion']:.0f} %, "
                         f"{best['median_crps_pct']:.2f} %, {best['median_error_days']:+.1f} d, CvM {best['cvm']:.3f} "
                         f"(time-weighted filtered: {base['median_crps_pct']:.2f} %, {base['median_error_days']:+.1f} d, "
                         f"CvM {base['cvm']:.3f})")
            print(lines[-1], flush=True)
    (out / "blend_filters.md").write_text("\n".join(lines) + "\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name in ("diagnose", "variants", "season", "blend"):
        p = sub.add_parser(name)
        p.add_argument("--run", required=True)
        p.add_argument("--out", required=True)
        p.add_argument("--fit", default="bench/accuracy/results/response_fit.json")
        p.add_argument("--tags", default="power-refit-kfold,response-kfold,seed")
        p.add_argument("--d", default="0.25,0.25,0.35")
        p.add_argument("--lookbacks", default="15,30,60,90,180")
        p.add_argument("--no-geo-means", action="store_true", help="variants: single windows only")
    args = ap.parse_args(argv)
    {"diagnose": diagnose, "variants": variants, "season": season, "blend": blend_and_filters}[args.cmd](args)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
