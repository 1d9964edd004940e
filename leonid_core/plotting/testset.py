"""Test-set figures (whitepaper Figures 4 / 5 style; PNG files).

* :func:`plot_sma_traces` -- every object's mean-SMA altitude over its prediction year, against
  the calendar date and against days to its 300 km crossing, plus the yearly counts of crossings;
* :func:`plot_test_set` -- object types (with the DISCOS mass/area availability when known),
  start altitude, eccentricity, inclination and truth-epoch histograms.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from leonid_core.plotting.common import pyplot as _plt
from leonid_core.plotting.common import save_figure
from leonid_core.timeutil import mjd_to_datetime64


def plot_sma_traces(traces, objects, path, title: str = "") -> Path:
    """``traces``: norad_id, epoch_mjd, days_to_truth, sma_alt_km; ``objects``: truth_epoch."""
    plt = _plt()
    from matplotlib.ticker import MaxNLocator

    fig, ax = plt.subplots(3, 1, figsize=(10, 10), gridspec_kw={"height_ratios": [3, 3, 1.4]})
    for _, t in traces.groupby("norad_id"):
        ax[0].plot(mjd_to_datetime64(t["epoch_mjd"].to_numpy(float)), t["sma_alt_km"], lw=0.7, alpha=0.7)
        ax[1].plot(t["days_to_truth"], t["sma_alt_km"], lw=0.7, alpha=0.7)
    for a in ax[:2]:
        a.axhline(300.0, color="k", ls="--", lw=1)
        a.set_ylabel("mean SMA altitude [km]")
    ax[0].set_title(f"{traces['norad_id'].nunique()} objects, start .. 300 km crossing", fontsize=9)
    ax[1].set_xlabel("days to the 300 km crossing")
    years = np.asarray(objects["truth_epoch"], dtype="datetime64[Y]").astype(int) + 1970
    edges = np.arange(years.min(), years.max() + 2) - 0.5
    ax[2].hist(years, bins=edges, color="C3", alpha=0.8)
    ax[2].xaxis.set_major_locator(MaxNLocator(integer=True))
    ax[2].set_xlabel("year of the 300 km crossing")
    ax[2].set_ylabel("objects")
    fig.suptitle(title, fontsize=10)
    save_figure(fig, path, dpi=110)
    return Path(path)


def plot_test_set(objects, path, title: str = "") -> Path:
    """``objects``: object_type, start_sma_alt_km, start_e, start_inc_deg, truth_epoch
    (optional has_discos_cb)."""
    plt = _plt()
    fig, ax = plt.subplots(2, 3, figsize=(13, 7.5))
    types = objects["object_type"].fillna("not given")
    names = sorted(types.unique())
    counts = [int((types == n).sum()) for n in names]
    ax[0, 0].bar(names, counts, color="C0", label="all")
    if "has_discos_cb" in objects:
        with_cb = [int(((types == n) & objects["has_discos_cb"].astype(bool)).sum()) for n in names]
        ax[0, 0].bar(names, with_cb, color="C1", label="with DISCOS mass & area")
        ax[0, 0].legend(fontsize=8)
    ax[0, 0].set_ylabel("objects")
    ax[0, 0].set_title("object type", fontsize=9)
    ax[0, 0].tick_params(axis="x", labelrotation=20, labelsize=8)
    _hist(ax[0, 1], objects["start_sma_alt_km"], "start mean SMA altitude [km]")
    _hist(ax[0, 2], objects["start_e"], "start eccentricity", mark=0.129, mark_label="max for 80-2000 km")
    _hist(ax[1, 0], objects["start_inc_deg"], "start inclination [deg]", mark=90.0, mark_label="polar")
    ep = np.asarray(objects["truth_epoch"], dtype="datetime64[D]").astype(float) / 365.25 + 1970.0
    _hist(ax[1, 1], ep, "epoch of the 300 km crossing [year]")
    ax[1, 1].ticklabel_format(axis="x", useOffset=False)
    rem = (np.asarray(objects["truth_epoch"], "datetime64[ns]") - np.asarray(objects["start_epoch"],
                                                                              "datetime64[ns]"))
    _hist(ax[1, 2], rem.astype("timedelta64[s]").astype(float) / 86400.0, "start to crossing [days]")
    fig.suptitle(title, fontsize=10)
    save_figure(fig, path, dpi=110)
    return Path(path)


def _hist(ax, values, xlabel, mark=None, mark_label=""):
    v = np.asarray(values, float)
    ax.hist(v, bins=min(30, max(5, v.size // 3)), color="C0", alpha=0.8)
    if mark is not None:
        ax.axvline(mark, color="k", ls="--", lw=1, label=mark_label)
        ax.legend(fontsize=8)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("objects")
