"""Spoilers for the causality property tests of the solar-cycle forecasts.

A forecast made at instant ``t`` may read only the observations of the days that ended by ``t``
and the MSFC issues published by ``t``. The tests build it twice, from the real record and
from a record whose later part is replaced by absurd values, and require identical results.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from leonid_core.spaceweather import msfc

MJD_UNIX = 40587.0  # MJD of 1970-01-01


def spoil_history_after(hist, t_mjd: float):
    """``hist`` with every day that ends after ``t_mjd`` spoiled: F10.7 tripled plus 50 sfu,
    Ap missing, and the day marked observed (so a reader that ignores the date would use it)."""
    day_end = (hist.dates + 1).astype("datetime64[D]").astype(np.int64) + MJD_UNIX
    after = day_end > t_mjd
    f = hist.f107_obs.copy()
    ap = hist.ap_daily.copy()
    f[after] = f[after] * 3.0 + 50.0
    ap[after] = np.nan
    obs = hist.observed.copy()
    obs[after] = True
    return replace(hist, f107_obs=f, ap_daily=ap, observed=obs)


def spoil_issues_after(arch, t_mjd: float):
    """``arch`` with every issue published after ``t_mjd`` replaced by an absurd one (300 sfu
    at every month): an issue not yet published must not change the forecast."""
    keep = [i for i in arch if i.published_mjd() <= t_mjd]
    later = []
    for i in arch:
        if i.published_mjd() > t_mjd:
            p = np.full(i.months.size, 300.0)
            later.append(replace(i, f107_p50=p, f107_p95=p + 10.0, f107_p5=p - 8.0))
    return msfc.MsfcArchive(issues=tuple(keep + later))
