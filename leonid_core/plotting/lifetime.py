"""Figures of lifetime distributions (matplotlib, Agg backend, written to files).

* :func:`plot_deorbit_distributions` -- the operational forecast: per object the
  deorbit-date distribution (5-95 % whiskers, 25-75 % box, median), the forecast date marked.
* :func:`plot_compliance` -- one object or design: the lifetime distribution after the end of
  mission (histogram and CDF) against the 5-year (FCC) and 25-year (IADC / ISO 24113) limits.
* :func:`plot_lifetime_band` -- mission design: the 5/50/95 % lifetime band against launch date,
  with the forecast F10.7 over the solar cycle on a second axis.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from leonid_core.plotting.common import pyplot as _plt
from leonid_core.plotting.common import save_figure
from leonid_core.timeutil import mjd_to_datetime64


def _dates(mjd):
    return np.asarray(mjd_to_datetime64(np.asarray(mjd, float)), dtype="datetime64[s]").astype("O")


def plot_deorbit_distributions(rows: list[dict], at_mjd: float, path) -> Path:
    """``rows``: ``{"norad_id", "deorbit_mjd": (n_cases,) array (NaN beyond the horizon)}``."""
    plt = _plt()
    n = max(len(rows), 1)
    fig, ax = plt.subplots(figsize=(8.0, 1.2 + 0.32 * n))
    for k, r in enumerate(rows):
        d = np.asarray(r["deorbit_mjd"], float)
        fin = d[np.isfinite(d)]
        if fin.size == 0:
            ax.text(_dates([at_mjd])[0], k, "  beyond the horizon", va="center", fontsize=7)
            continue
        q = np.quantile(np.where(np.isfinite(d), d, np.inf), [0.05, 0.25, 0.5, 0.75, 0.95])
        q = np.where(np.isfinite(q), q, fin.max())
        x = _dates(q)
        ax.plot([x[0], x[4]], [k, k], color="0.4", lw=1)
        ax.barh(k, x[3] - x[1], left=x[1], height=0.5, color="tab:blue", alpha=0.6)
        ax.plot([x[2], x[2]], [k - 0.3, k + 0.3], color="k", lw=1.5)
    ax.axvline(_dates([at_mjd])[0], color="tab:red", lw=1, ls="--", label="forecast date")
    ax.set_yticks(range(len(rows)), [str(r["norad_id"]) for r in rows], fontsize=7)
    ax.set_ylim(-0.8, n - 0.2)
    ax.set_xlabel("deorbit date (mean SMA altitude < 300 km): 5-95 % whiskers, 25-75 % box, median")
    ax.set_ylabel("NORAD id")
    ax.legend(loc="lower right", fontsize=7)
    path = Path(path)
    save_figure(fig, path, dpi=110)
    return path


def plot_compliance(lifetime_years: np.ndarray, path, title: str = "", limits=(5.0, 25.0)) -> Path:
    """Post-mission lifetime distribution [years] (NaN = beyond the horizon) with the limits."""
    plt = _plt()
    life = np.asarray(lifetime_years, float)
    fin = life[np.isfinite(life)]
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10, 3.8))
    if fin.size:
        ax.hist(fin, bins=min(40, max(5, fin.size // 3)), color="tab:blue", alpha=0.7)
    for lim, c in zip(limits, ("tab:orange", "tab:red")):
        ax.axvline(lim, color=c, ls="--", label=f"{lim:g} years")
        ax2.axvline(lim, color=c, ls="--")
    ax.set_xlabel("lifetime after end of mission [years]")
    ax.set_ylabel("cases")
    ax.legend(fontsize=8)
    srt = np.sort(np.where(np.isfinite(life), life, np.inf))
    cdf = np.arange(1, srt.size + 1) / max(srt.size, 1)
    ok = np.isfinite(srt)
    ax2.step(srt[ok], cdf[ok], where="post", color="tab:blue")
    ax2.set_xlabel("lifetime after end of mission [years]")
    ax2.set_ylabel("P(deorbit within)")
    ax2.set_ylim(0, 1.02)
    fig.suptitle(title, fontsize=10)
    path = Path(path)
    save_figure(fig, path, dpi=110)
    return path


def plot_lifetime_band(launch_mjd, p05, p50, p95, path, f107_mjd=None, f107_sfu=None, title: str = "") -> Path:
    """Lifetime percentiles [years] against launch date; forecast F10.7 [sfu] on a second axis."""
    plt = _plt()
    x = _dates(launch_mjd)
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.fill_between(x, p05, p95, color="tab:blue", alpha=0.25, label="5-95 %")
    ax.plot(x, p50, "o-", color="tab:blue", label="median")
    ax.set_xlabel("launch date")
    ax.set_ylabel("lifetime [years]")
    ax.legend(loc="upper left", fontsize=8)
    if f107_mjd is not None:
        ax2 = ax.twinx()
        ax2.plot(_dates(f107_mjd), f107_sfu, color="tab:orange", lw=1, label="forecast F10.7 (nominal)")
        ax2.set_ylabel("F10.7 [sfu]", color="tab:orange")
        ax2.legend(loc="upper right", fontsize=8)
    ax.set_title(title, fontsize=10)
    path = Path(path)
    save_figure(fig, path, dpi=110)
    return path
