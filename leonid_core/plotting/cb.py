"""Figures of the C_B estimation (matplotlib, Agg backend, written to files).

* :func:`plot_cb_trace` -- one object's processed trace (the whitepaper's Figure 3):
  mean SMA altitude and F10.7; drag acceleration and mean density per pair; the
  instantaneous C_B (accepted, and rejected by reason), the trailing-window filtered
  C_B, the windowed estimate with its 1-sigma band, and the BSTAR conversion.
* :func:`plot_cb_distribution` -- BSTAR vs instantaneous vs filtered C_B over a set of
  objects (the whitepaper's Figure 7), plus the BSTAR/filtered ratio.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from leonid_core.drag.estimation import InstantaneousCb
from leonid_core.drag.filtering import CbFilterConfig, estimate_cb, flag_pairs, running_cb
from leonid_core.plotting.common import pyplot, save_figure
from leonid_core.timeutil import mjd_to_datetime64

_REASON_STYLE = {
    "outlier": ("x", "tab:red"),
    "nonphysical": ("v", "tab:purple"),
    "manoeuvre": ("^", "tab:orange"),
    "manoeuvre_guard": ("^", "navajowhite"),
    "before_level_step": (".", "tab:gray"),
}


def _dates(mjd):
    return mjd_to_datetime64(np.asarray(mjd, float)).astype("datetime64[s]").astype(object)


def plot_cb_trace(
    inst: InstantaneousCb,
    path,
    *,
    space_weather=None,
    lookback_days: float = 30.0,
    at_mjd: float | None = None,
    estimate_lookback_days: float | None = 365.0,
    config: CbFilterConfig = CbFilterConfig(),
    title: str = "",
) -> Path:
    """Write the processed trace of one object to ``path`` (PNG); returns the path.

    ``lookback_days``: trailing window of the plotted filtered curve; the horizontal
    estimate is :func:`estimate_cb` at ``at_mjd`` (default: last pair) over
    ``estimate_lookback_days``. ``space_weather`` (optional): daily F10.7 curve from the
    source (else the per-pair mean F10.7 seen along the path).
    """
    path = Path(path)
    fl = flag_pairs(inst, at_mjd, config)
    est = estimate_cb(inst, at_mjd, estimate_lookback_days, config)
    sets = inst.sets
    kept = sets["status"] == ""
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(11, 10), sharex=True, gridspec_kw={"height_ratios": [1.1, 1, 1.4]})
    ax = axes[0]
    ax.plot(_dates(sets.loc[kept, "epoch_mjd"]), sets.loc[kept, "sma_alt_km"], ".-", ms=2, lw=0.8,
            color="tab:blue", label="mean SMA altitude")
    bad = ~kept & (sets["status"] != "thinned_short_interval")
    if bad.any():
        ax.plot(_dates(sets.loc[bad, "epoch_mjd"]), sets.loc[bad, "sma_alt_km"], "x", color="tab:red", ms=5,
                label=f"screened sets ({int(bad.sum())}: cross-tag / spike)")
    ax.set_ylabel("SMA altitude [km]", color="tab:blue")
    ax.legend(loc="lower left", fontsize=8)
    ax2 = ax.twinx()
    if space_weather is not None:
        lo = max(sets["epoch_mjd"].min(), space_weather.coverage_mjd[0])
        hi = min(sets["epoch_mjd"].max(), space_weather.coverage_mjd[1] - 1)
        days = np.arange(np.floor(lo), hi, 1.0) + 0.5
        if days.size:
            ax2.plot(_dates(days), space_weather.msis_inputs(days).f107, color="tab:orange", lw=0.7)
    else:
        ok = np.isfinite(fl["f107_mean_sfu"]) if "f107_mean_sfu" in fl else np.zeros(len(fl), bool)
        if np.any(ok):
            ax2.plot(_dates(fl.loc[ok, "mid_mjd"]), fl.loc[ok, "f107_mean_sfu"], color="tab:orange", lw=0.7)
    ax2.set_ylabel("F10.7 [sfu]", color="tab:orange")
    ax.set_title(title or f"object {inst.object_id}")

    ax = axes[1]
    comp = fl["reject_reason"] == ""
    if "f_drag_m_s2" in fl:
        fd = -fl.loc[comp, "f_drag_m_s2"].to_numpy()
        pos = fd > 0
        ax.semilogy(_dates(fl.loc[comp, "mid_mjd"].to_numpy()[pos]), fd[pos], ".", ms=3, color="tab:green",
                    label="drag acceleration -f (from d|L|/dt)")
        ax.set_ylabel("-f_drag [m/s^2]", color="tab:green")
        ax.legend(loc="upper left", fontsize=8)
        ax3 = ax.twinx()
        ax3.semilogy(_dates(fl.loc[comp, "mid_mjd"]), fl.loc[comp, "rho_mean_kg_m3"], "-", lw=0.8,
                     color="tab:purple")
        ax3.set_ylabel("mean density [kg/m^3]", color="tab:purple")

    ax = axes[2]
    acc = fl["filter_reason"] == ""
    ax.plot(_dates(fl.loc[acc, "mid_mjd"]), fl.loc[acc, "cb_m2_per_kg"], ".", ms=3, color="tab:blue",
            label="instantaneous C_B (accepted)")
    for reason, (mk, col) in _REASON_STYLE.items():
        m = fl["filter_reason"] == reason
        if m.any():
            ax.plot(_dates(fl.loc[m, "mid_mjd"]), fl.loc[m, "cb_m2_per_kg"], mk, ms=4, color=col,
                    label=f"rejected: {reason} ({int(m.sum())})")
    run = running_cb(fl, lookback_days, config.estimator)
    ax.plot(_dates(fl["t2_mjd"]), run, "-", color="black", lw=1.2, label=f"filtered ({lookback_days:g}-day trailing)")
    ax.plot(_dates(sets["epoch_mjd"]), sets["cb_bstar_m2_per_kg"], "-", color="tab:gray", lw=0.6,
            label="BSTAR conversion")
    if np.isfinite(est.cb_m2_per_kg):
        x = _dates([max(est.window_start_mjd, fl["t1_mjd"].min()), est.at_mjd])
        ax.plot(x, [est.cb_m2_per_kg] * 2, "-", color="tab:red", lw=2,
                label=f"estimate {est.cb_m2_per_kg:.4g} +- {est.cb_sigma_m2_per_kg:.2g} m^2/kg"
                      f"{'' if est.converged else ' (NOT converged: ' + est.reason + ')'}")
        ax.fill_between(x, [est.cb_m2_per_kg - est.cb_sigma_m2_per_kg] * 2,
                        [est.cb_m2_per_kg + est.cb_sigma_m2_per_kg] * 2, color="tab:red", alpha=0.2)
    good = fl.loc[acc, "cb_m2_per_kg"].to_numpy()
    if good.size:
        lo, hi = np.nanpercentile(good, [1, 99])
        pad = 0.3 * (hi - lo + 1e-6)
        ax.set_ylim(min(lo - pad, 0.0), hi + pad)
    ax.axhline(0.0, color="k", lw=0.4)
    ax.set_ylabel("C_B [m^2/kg]")
    ax.legend(loc="upper left", fontsize=7, ncol=2)
    ax.set_xlabel("UTC")
    save_figure(fig, path, dpi=110)
    return path


def plot_cb_distribution(cb_bstar, cb_instantaneous, cb_filtered, path, *, title: str = "") -> Path:
    """Histograms (log bins) of per-object BSTAR, instantaneous and filtered C_B [m^2/kg]
    and of the BSTAR/filtered ratio; written to ``path`` (PNG)."""
    path = Path(path)
    arrs = [np.asarray(a, float) for a in (cb_bstar, cb_instantaneous, cb_filtered)]
    pos = [a[np.isfinite(a) & (a > 0)] for a in arrs]
    allv = np.concatenate([p for p in pos if p.size]) if any(p.size for p in pos) else np.array([1e-3, 1.0])
    bins = np.logspace(np.log10(allv.min() / 1.5), np.log10(allv.max() * 1.5), 30)
    plt = pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.5))
    for p, lab, col in zip(pos, ("BSTAR conversion", "instantaneous (median)", "filtered"),
                           ("tab:gray", "tab:blue", "tab:red")):
        a1.hist(p, bins=bins, histtype="step", lw=1.6, color=col, label=f"{lab} (n={p.size}, median {np.median(p) if p.size else np.nan:.3g})")
    a1.set_xscale("log")
    a1.set_xlabel("C_B [m^2/kg]")
    a1.set_ylabel("objects")
    a1.legend(fontsize=8)
    a1.set_title(title, fontsize=9)
    b, f = arrs[0], arrs[2]
    m = np.isfinite(b) & np.isfinite(f) & (b > 0) & (f > 0)
    r = b[m] / f[m]
    if r.size:
        rb = np.logspace(np.log10(r.min() / 1.2), np.log10(r.max() * 1.2), 30)
        a2.hist(r, bins=rb, color="tab:gray")
        a2.axvline(1.0, color="k", lw=0.8)
        a2.set_xscale("log")
        a2.set_title(f"BSTAR / filtered C_B: median {np.median(r):.2f}, range {r.min():.2f}-{r.max():.2f}", fontsize=9)
    a2.set_xlabel("ratio")
    save_figure(fig, path, dpi=110)
    return path
