"""Figure of the TLE- vs catalog-C_B comparison (whitepaper Figures 18 / 19 style).

:func:`plot_cb_comparison` draws, for the objects scored both ways: per-object CRPS of the
TLE method (x) against the catalog method (y) with the 1:1 line, the CDFs of both CRPS
distributions with their medians, the nominal-case absolute errors the same way, and the
catalog / TLE C_B per object.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from leonid_core.plotting.common import pyplot as _plt
from leonid_core.plotting.common import save_figure


def _scatter_1to1(ax, x, y, xlabel, ylabel, floor=0.1):
    x = np.maximum(np.asarray(x, float), floor)
    y = np.maximum(np.asarray(y, float), floor)
    lo, hi = min(x.min(), y.min()) / 1.5, max(x.max(), y.max()) * 1.5
    ax.loglog(x, y, "o", ms=4, alpha=0.7)
    ax.plot([lo, hi], [lo, hi], "k--", lw=1, label="1:1")
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    above = int((y > x).sum())
    ax.set_title(f"{above} of {x.size} objects above the 1:1 line", fontsize=9)
    ax.set_xlabel(xlabel + f" (values < {floor:g} d at {floor:g})")
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=8)


def _cdfs(ax, series: dict, xlabel):
    for i, (label, v) in enumerate(series.items()):
        v = np.sort(np.asarray(v, float))
        med = float(np.median(v))
        ax.step(v, np.arange(1, v.size + 1) / v.size, where="post", color=f"C{i}",
                label=f"{label}: median {med:.1f} d")
        ax.axvline(med, color=f"C{i}", ls=":", lw=1)
    ax.set_xscale("log")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("cumulative fraction of objects")
    ax.legend(fontsize=8)


def plot_cb_comparison(table, path, catalog_source: str = "discos", title: str = "") -> Path:
    """``table``: :func:`leonid_core.backtest.cb_comparison.compare_scores`'s per-object table."""
    plt = _plt()
    s = f"_{catalog_source}"
    cat = catalog_source.upper()
    fig, ax = plt.subplots(2, 2, figsize=(10, 8.5))
    _scatter_1to1(ax[0, 0], table["crps_days_tle"], table[f"crps_days{s}"], "CRPS, TLE C_B [days]",
                  f"CRPS, {cat} C_B [days]")
    _cdfs(ax[0, 1], {"TLE C_B": table["crps_days_tle"], f"{cat} C_B": table[f"crps_days{s}"]}, "CRPS [days]")
    _scatter_1to1(ax[1, 0], table["nominal_abs_error_days_tle"], table[f"nominal_abs_error_days{s}"],
                  "|nominal error|, TLE C_B [days]", f"|nominal error|, {cat} C_B [days]")
    r = np.asarray(table["cb_ratio"], float)
    ax[1, 1].hist(np.log10(r), bins=30, color="C2", alpha=0.8)
    ax[1, 1].axvline(0, color="k", ls="--", lw=1)
    ax[1, 1].set_xlabel(f"log10({cat} C_B / TLE C_B)")
    ax[1, 1].set_ylabel("objects")
    ax[1, 1].set_title(f"median ratio {np.median(r):.2f} (10-90 %: {np.quantile(r, 0.1):.2f}-"
                       f"{np.quantile(r, 0.9):.2f})", fontsize=9)
    fig.suptitle(title, fontsize=10)
    save_figure(fig, path, dpi=110)
    return Path(path)
