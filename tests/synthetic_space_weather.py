"""A synthetic daily space-weather record for the tests of the gap rules and the shared source."""

from __future__ import annotations

import numpy as np

from leonid_core.spaceweather.history import SpaceWeatherHistory

MJD0 = 58000  # 2017-09-04
D0 = np.datetime64("2017-09-04")


def synthetic_history(ndays: int = 200, missing=(), seed: int = 0, source: str = "synthetic") -> SpaceWeatherHistory:
    """``ndays`` observed days from 2017-09-04 with random F10.7 (70..269 sfu) and 3-hourly ap
    (0..299); the day indices in ``missing`` are invalid, each with a reason naming it."""
    rng = np.random.default_rng(seed)
    f = 70.0 + rng.integers(0, 200, ndays).astype(float)
    ap3 = rng.integers(0, 300, (ndays, 8)).astype(float)
    valid = np.ones(ndays, bool)
    valid[list(missing)] = False
    return SpaceWeatherHistory(
        mjd0=MJD0, dates=D0 + np.arange(ndays), f107_obs=f, f107_adj=f, f107_obs_ctr81=f, f107_obs_lst81=f,
        ap_daily=np.round(ap3.mean(axis=1)), ap_3h=ap3, observed=np.ones(ndays, bool), source=source,
        valid=valid, gaps={str(D0 + i): f"synthetic damage on day {i}" for i in missing})
