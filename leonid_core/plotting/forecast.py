"""Figures for the MSFC solar-cycle forecasts (matplotlib, Agg backend, written to files).

* :func:`plot_msfc_archive` -- like the whitepaper's Figure 6: every MSFC issue's
  50 % F10.7 curve coloured by issue date with its +-1 sigma band shaded (split
  normal: p50 + sigma+ and p50 - sigma-, see :func:`leonid_core.spaceweather.solar_forecast.issue_sigma`),
  the observed 81-day centred average F10.7 overlaid in black.
* :func:`plot_forecast_scores` -- error and calibration of the issues by lead time
  (:func:`leonid_core.spaceweather.forecast_scoring.summarise_by_lead`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from leonid_core.spaceweather.solar_forecast import issue_sigma
from leonid_core.spaceweather.msfc import MsfcArchive
from leonid_core.plotting.common import pyplot as _plt
from leonid_core.plotting.common import save_figure


def _year(dt64) -> np.ndarray:
    d = np.asarray(dt64).astype("datetime64[D]").astype(float)  # days since 1970-01-01
    return 1970.0 + d / 365.2425


def plot_msfc_archive(
    archive: MsfcArchive,
    path,
    obs_dates=None,
    obs_f107_81d_sfu=None,
    sigma_mode: str = "split",
    band_alpha: float = 0.035,
    title: str | None = None,
) -> Path:
    """Figure-6-style plot of all issues (+-1 sigma) with the observed 81-day F10.7; writes a PNG."""
    plt = _plt()
    import matplotlib
    from matplotlib import cm, colors

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    issues = list(archive)
    t_issue = _year(np.array([i.issue_month for i in issues], dtype="datetime64[M]"))
    norm = colors.Normalize(vmin=t_issue.min(), vmax=t_issue.max())
    cmap = matplotlib.colormaps["viridis"]
    fig, ax = plt.subplots(figsize=(13, 6.5), dpi=110)
    for iss, ty in zip(issues, t_issue):
        x = _year(iss.months.astype("datetime64[D]") + 14)
        sp, sm = issue_sigma(iss, sigma_mode)
        c = cmap(norm(ty))
        ax.fill_between(x, iss.f107_p50 - sm, iss.f107_p50 + sp, color=c, alpha=band_alpha, lw=0)
        ax.plot(x, iss.f107_p50, color=c, lw=0.6, alpha=0.8)
    if obs_dates is not None and obs_f107_81d_sfu is not None:
        od = np.asarray(obs_dates, dtype="datetime64[D]")
        ov = np.asarray(obs_f107_81d_sfu, dtype=float)
        ax.plot(_year(od), ov, color="black", lw=1.2, label="observed F10.7, 81-day centred average")
        ax.legend(loc="upper right")
    sm_ = cm.ScalarMappable(norm=norm, cmap=cmap)
    sm_.set_array([])
    cb = fig.colorbar(sm_, ax=ax, pad=0.01)
    cb.set_label("MSFC issue date")
    ax.set_xlabel("year")
    ax.set_ylabel("F10.7 [sfu]")
    ax.set_title(
        title
        or f"All {len(issues)} NASA MSFC solar-cycle forecasts ({issues[0].issue_month}..{issues[-1].issue_month}): "
        f"13-month smoothed 50 % with +-1 sigma ({sigma_mode})"
    )
    ax.grid(alpha=0.3)
    x_lo = _year(issues[0].months[0].astype("datetime64[D]"))
    x_hi = _year(issues[-1].months[-1].astype("datetime64[D]"))
    ax.set_xlim(x_lo - 1, x_hi + 0.5)
    ax.set_ylim(50, None)
    save_figure(fig, path)
    return path


def plot_forecast_scores(summary, path, max_lead_months: int | None = 180) -> Path:
    """Median |error|, RMSE and bias (top) and 5-95 % calibration (bottom) vs lead time; writes a PNG."""
    plt = _plt()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    s = summary if max_lead_months is None else summary[summary["lead_months"] <= max_lead_months]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(10, 7.5), dpi=110, sharex=True)
    a1.plot(s["lead_months"], s["median_abs_error_sfu"], label="median |error|")
    a1.plot(s["lead_months"], s["rmse_sfu"], label="RMSE")
    a1.plot(s["lead_months"], s["mean_error_sfu"], label="bias (forecast - observed)")
    a1.axhline(0, color="grey", lw=0.8)
    a1.set_ylabel("13-month smoothed F10.7 error [sfu]")
    a1.legend()
    a1.grid(alpha=0.3)
    a2.plot(s["lead_months"], s["calibration_5_95"], label="observed within 5-95 %")
    a2.plot(s["lead_months"], s["frac_above_p95"], label="above 95 %")
    a2.plot(s["lead_months"], s["frac_below_p5"], label="below 5 %")
    a2.axhline(0.9, color="k", ls="--", lw=0.8, label="calibrated: 0.90")
    a2.axhline(0.05, color="grey", ls=":", lw=0.8)
    a2.set_ylim(0, 1)
    a2.set_xlabel("lead time [months after issue month]")
    a2.set_ylabel("fraction of issues")
    a2.legend(loc="center left")
    a2.grid(alpha=0.3)
    n_issues = int(s["n_issues"].max()) if len(s) else 0
    a1.set_title(f"MSFC solar-cycle forecast scores vs observed 13-month smoothed F10.7 (up to {n_issues} issues)")
    save_figure(fig, path)
    return path
