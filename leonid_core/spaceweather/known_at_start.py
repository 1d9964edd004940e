"""Space weather as known at a start date: observed to the start, the forecast after it.

Why
---
NRLMSISE-00's 81-day F10.7 input is a CENTRED average (days D-40 .. D+40). A TLE pair that
ends at the start date of a prediction, evaluated with the observed record
(:class:`~leonid_core.spaceweather.history.HistoricalSpaceWeather`), therefore sees up to 40
days of F10.7 observed AFTER the start. In the perfect and historical scenarios that is by
definition (their space weather over the prediction is the observed one); in the predictive
scenario and an operational forecast it is a look-ahead. This module builds the drivers as a
forecaster knew them at the start:

* every UTC day that ENDED by ``start_mjd`` keeps its observed values (F10.7, daily Ap, the
  eight 3-hourly ap); a day without a usable observed row stays a gap (never filled);
* every later day -- the start day itself, any gap after the last observed day, and the 41
  days the centred window needs beyond the start -- takes the forecast's nominal (case 0)
  values: daily F10.7 = the forecast F10.7 level (its ``f107_curve`` where the source has one:
  with the ``observed-window`` seam of :mod:`leonid_core.spaceweather.solar_forecast` its f107a
  already mixes in the observed days of the centred window, which the recomputed 81-day mean
  below counts itself; otherwise its f107a), every 3-hourly ap of the day = the forecast
  Ap, both evaluated at the day's midpoint (or at the start when that is later); 3-hour
  intervals of the start day that ended by the start keep their observed ap;
* NRLMSISE-00's inputs are then formed by the very same rules as from an observed record
  (previous day's F10.7, 81-day centred mean recomputed from the daily values, the 7-element ap
  history, the flare-burst rule) -- so the F81 window of a late pair mixes observed days and
  forecast days, and nothing observed after the start is read.

The forecast is any :class:`~leonid_core.spaceweather.source.SpaceWeatherSource` whose coverage
starts at the start (the predictive scenario's own solar-cycle forecast,
:mod:`leonid_core.spaceweather.solar_forecast`); only its nominal drivers (``case=None``) are
used. Units: F10.7 in sfu, ap/Ap in ap units; times UTC MJD.
"""

from __future__ import annotations

import numpy as np

from leonid_core.spaceweather.history import HistoricalSpaceWeather, SpaceWeatherHistory
from leonid_core.timeutil import mjd_to_iso

__all__ = ["known_at_start_history", "known_at_start_source", "CENTRED_REACH_DAYS"]

#: days past the start the 81-day centred F10.7 of a sample before the start can reach (40),
#: plus the one day of the sample's own day: pairs ending earlier than start - this are unaffected
CENTRED_REACH_DAYS = 41.0


def known_at_start_history(history: SpaceWeatherHistory, forecast, start_mjd: float,
                           extra_days: int = 42) -> SpaceWeatherHistory:
    """The daily record as known at ``start_mjd``: observed days that ended by then, the
    ``forecast``'s nominal values on every later day up to ``extra_days`` past the start day
    (a gap between the last observed day and the start is filled by the forecast too). Raises
    ValueError when no observed day precedes the start."""
    h = history.observed_only()
    t0 = float(start_mjd)
    d_start = int(np.floor(t0))  # MJD of the start day; days < d_start ended by the start
    n_known = int(min(h.ndays, max(d_start - h.mjd0, 0)))
    if n_known == 0:
        raise ValueError(f"{h.source}: no observed day before the start {mjd_to_iso(t0)[:10]}")
    n = max(d_start - h.mjd0, 0) + int(extra_days) + 1
    day_mjd = h.mjd0 + np.arange(n, dtype=float)
    later = np.arange(n) >= n_known
    # forecast at each later day's midpoint (at the start when the midpoint precedes it)
    t_day = np.maximum(day_mjd[later] + 0.5, t0)
    level = getattr(forecast, "f107_curve", None)
    f107 = np.empty(n)
    f107[:n_known] = h.f107_obs[:n_known]
    f107[later] = np.asarray(level(t_day) if level is not None else forecast.msis_inputs(t_day).f107a, float)
    ap3 = np.empty((n, 8))
    ap3[:n_known] = h.ap_3h[:n_known]
    # 3-hourly: forecast Ap at each interval's midpoint, observed for intervals of the start
    # day that ended by the start (only when that day is in the observed record)
    t_int = day_mjd[later][:, None] + (np.arange(8) + 0.5)[None, :] / 8.0
    fa = forecast.msis_inputs(np.maximum(t_int, t0)).ap[..., 0]
    ap3[later] = fa
    i_start = d_start - h.mjd0
    if n_known <= i_start < h.ndays:
        ended = (np.arange(8) + 1) / 8.0 <= t0 - d_start + 1e-12
        ap3[i_start, ended] = h.ap_3h[i_start, ended]
    ap_daily = np.empty(n)
    ap_daily[:n_known] = h.ap_daily[:n_known]
    ap_daily[later] = ap3[later].mean(axis=1)
    dates = h.dates[0] + np.arange(n).astype("timedelta64[D]")
    last_known = h.dates[n_known - 1]
    desc = getattr(forecast, "description", type(forecast).__name__)
    return SpaceWeatherHistory(
        mjd0=h.mjd0, dates=dates, f107_obs=f107, f107_adj=f107.copy(), f107_obs_ctr81=np.full(n, np.nan),
        f107_obs_lst81=np.full(n, np.nan), ap_daily=ap_daily, ap_3h=ap3, observed=np.ones(n, bool),
        # a missing or quarantined observed day stays a gap (with its reason), never forecast-filled
        valid=np.concatenate([h.valid[:n_known], np.ones(n - n_known, bool)]), gaps=dict(h.gaps),
        source=(f"{h.source.split(' [')[0]} as known at {mjd_to_iso(t0)[:16]}: observed to {last_known}, "
                f"then the nominal of {desc}"),
    )


def known_at_start_source(history: SpaceWeatherHistory, forecast, start_mjd: float) -> HistoricalSpaceWeather:
    """NRLMSISE-00 drivers as known at ``start_mjd`` (module docstring), for times up to the start."""
    return HistoricalSpaceWeather(known_at_start_history(history, forecast, start_mjd))
