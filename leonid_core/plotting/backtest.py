"""Backtest figures (matplotlib, Agg backend; every function writes a PNG and returns its path).

* :func:`plot_score_histograms` -- CRPS and median-error histograms with the ensemble
  medians marked, results beyond 200 days binned in the last bar (whitepaper Figs. 10/13/15 top);
* :func:`plot_calibration` -- rank-percentile histogram and calibration ECDF with CvM (bottom);
* :func:`plot_dispersion_sweep` -- median CRPS, median error and CvM against d (Figs. 9/12/14);
* :func:`plot_lookback_study` -- CRPS/median error and calibrated d per C_B lookback (Fig. 11);
* :func:`plot_example_propagation` -- one object's dispersed SMA trajectories against its TLE
  history, with F10.7 and the orbit-mean density (Fig. 8).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from leonid_core.plotting.common import pyplot as _plt
from leonid_core.plotting.common import save_figure


def _clip_hist(ax, values, cap, color, label):
    v = np.clip(np.asarray(values, float), -cap if np.min(values) < 0 else 0, cap)
    lo = -cap if np.min(values) < 0 else 0.0
    bins = np.linspace(lo, cap, 41)
    ax.hist(v, bins=bins, color=color, alpha=0.8)
    med = float(np.median(values))
    ax.axvline(med, color="k", ls="--", lw=1)
    ax.set_title(f"{label}: median {med:.1f} d", fontsize=10)
    ax.set_xlabel(f"{label} [days] (|x| > {cap:g} binned at the edge)")
    ax.set_ylabel("objects")


def plot_score_histograms(scores, path, title: str = "", cap_days: float = 200.0) -> Path:
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
    _clip_hist(a1, scores["crps_days"], cap_days, "C0", "CRPS")
    _clip_hist(a2, scores["median_error_days"], cap_days, "C1", "median error")
    fig.suptitle(title, fontsize=10)
    save_figure(fig, path, dpi=120)
    return Path(path)


def plot_calibration(percentiles, path, cvm: float, title: str = "") -> Path:
    from leonid_core.backtest.scoring import calibration_ecdf

    plt = _plt()
    p = np.asarray(percentiles, float)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.8))
    a1.hist(p, bins=np.linspace(0, 1, 11), color="C2", alpha=0.8)
    a1.axhline(p.size / 10, color="k", ls=":", lw=1, label="uniform")
    a1.set_xlabel("rank percentile of the truth")
    a1.set_ylabel("objects")
    a1.legend(fontsize=8)
    x, y = calibration_ecdf(p)
    a2.step(np.r_[0, x, 1], np.r_[0, y, 1], where="post", color="C2", label=f"ECDF (CvM {cvm:.3f})")
    a2.plot([0, 1], [0, 1], "k:", lw=1, label="ideal")
    a2.set_xlabel("rank percentile")
    a2.set_ylabel("cumulative fraction")
    a2.legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    save_figure(fig, path, dpi=120)
    return Path(path)


def plot_dispersion_sweep(sweep, path, title: str = "") -> Path:
    """``sweep``: rows with dispersion, median_crps_days, median_error_days, cvm."""
    plt = _plt()
    d = 100 * np.asarray(sweep["dispersion"], float)
    fig, a1 = plt.subplots(figsize=(7, 4))
    a1.plot(d, sweep["median_crps_days"], "o-", color="C0", label="median CRPS [d]")
    a1.plot(d, sweep["median_error_days"], "s-", color="C1", label="median error [d]")
    a1.set_xlabel("drag dispersion d [%]")
    a1.set_ylabel("days")
    a2 = a1.twinx()
    a2.plot(d, sweep["cvm"], "^-", color="C3", label="CvM")
    a2.set_ylabel("Cramér-von Mises")
    k = int(np.argmin(np.asarray(sweep["cvm"], float)))
    a2.axvline(d[k], color="C3", ls=":", lw=1)
    h1, l1 = a1.get_legend_handles_labels()
    h2, l2 = a2.get_legend_handles_labels()
    a1.legend(h1 + h2, l1 + l2, fontsize=8, loc="upper center")
    a1.set_title(f"{title} (CvM-optimal d = {d[k]:.0f} %)", fontsize=10)
    save_figure(fig, path, dpi=120)
    return Path(path)


def plot_lookback_study(rows, path, title: str = "C_B lookback window study") -> Path:
    """``rows``: lookback label, median_crps_days, median_error_days, dispersion (calibrated)."""
    plt = _plt()
    labels = list(rows["label"])
    x = np.arange(len(labels))
    fig, a1 = plt.subplots(figsize=(7, 4))
    a1.bar(x - 0.2, rows["median_crps_days"], 0.4, color="C0", label="median CRPS [d]")
    a1.bar(x + 0.2, rows["median_error_days"], 0.4, color="C1", label="median error [d]")
    for xi, d in zip(x, rows["dispersion"]):
        a1.annotate(f"d={100 * d:.0f}%", (xi, 0), xytext=(0, -28), textcoords="offset points",
                    ha="center", fontsize=8)
    a1.set_xticks(x, labels)
    a1.set_ylabel("days")
    a1.legend(fontsize=8)
    a1.set_title(title, fontsize=10)
    save_figure(fig, path, dpi=120)
    return Path(path)


def plot_example_propagation(history: dict, tle_epoch_mjd, tle_sma_alt_km, truth_mjd: float,
                             sw_mjd, f107, path, title: str = "") -> Path:
    """``history``: propagator history dict ((rows, cases) arrays, case 0 nominal)."""
    from leonid_core.constants import R_EARTH_KM

    plt = _plt()
    t0 = float(np.nanmin(history["t_mjd"]))
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True, height_ratios=(3, 2))
    n = history["t_mjd"].shape[1]
    for k in range(1, n):
        ok = np.isfinite(history["t_mjd"][:, k])
        a1.plot(history["t_mjd"][ok, k] - t0, history["a_km"][ok, k] - R_EARTH_KM, color="C0", alpha=0.25, lw=0.8)
    ok = np.isfinite(history["t_mjd"][:, 0])
    a1.plot(history["t_mjd"][ok, 0] - t0, history["a_km"][ok, 0] - R_EARTH_KM, color="C0", lw=2, label="nominal")
    a1.plot(np.asarray(tle_epoch_mjd) - t0, tle_sma_alt_km, "k.", ms=3, label="TLE mean SMA altitude")
    a1.axvline(truth_mjd - t0, color="k", ls="--", lw=1, label="true 300 km crossing")
    a1.axhline(300, color="grey", ls=":", lw=1)
    a1.set_ylabel("mean SMA altitude [km]")
    a1.legend(fontsize=8)
    a1.set_title(title, fontsize=10)
    a2.plot(np.asarray(sw_mjd) - t0, f107, color="C1", lw=1, label="F10.7 (observed)")
    a2.set_ylabel("F10.7 [sfu]", color="C1")
    a3 = a2.twinx()
    a3.semilogy(history["t_mjd"][ok, 0] - t0, history["rho_mean_kg_m3"][ok, 0], color="C4", lw=1)
    a3.set_ylabel("orbit-mean density [kg/m³]", color="C4")
    a2.set_xlabel("days since start")
    save_figure(fig, path, dpi=120)
    return Path(path)
