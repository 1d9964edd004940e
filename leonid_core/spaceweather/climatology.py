"""The 13-month smoothed mean solar cycle of F10.7 from the historical record.

Used beyond the last month of an MSFC issue (whitepaper, "Space Weather"): "the
13-month smoothed historical average cycle", dispersible "based on the historical
standard deviation of all stacked historical cycles".

Construction (all F10.7 in sfu, observed -- not 1-AU adjusted -- flux, the one
NRLMSISE-00 takes):

1. Monthly means of the observed daily F10.7; only complete months (every day
   observed and finite) are kept, incomplete ones are counted. Flare-burst days
   (daily F10.7 > 400 sfu, e.g. 938.6 sfu on 2011-03-07 in CelesTrak's file) are
   first replaced by the previous day's value, the rule
   :class:`leonid_core.spaceweather.history.HistoricalSpaceWeather` applies
   (:func:`replace_flare_bursts`).
2. The standard 13-month smoothing (:func:`smooth13`): for month m,
   ``S_m = (x_{m-6} + 2 * sum_{j=-5..5} x_{m+j} + x_{m+6}) / 24`` (half weights at
   the ends; it cancels a 12-month sinusoid exactly). Defined only where all 13
   months exist.
3. Cycle minima (:func:`find_cycle_minima`): local minima of S at least 7 years
   apart with a prominence of at least 20 sfu (scipy.signal.find_peaks on -S).
4. Stacking: every *complete* cycle (minimum to next minimum) is resampled onto a
   normalised phase grid phi = (t - t_min) / (t_next_min - t_min) in [0, 1)
   (linear interpolation in time), so all cycles are phase-aligned at both of
   their minima. The mean cycle is the mean over cycles at each phase, its
   dispersion the sample standard deviation (ddof=1) across cycles; its period
   is the mean cycle length (about 11 years). Aligning start *and* end removes the
   discontinuity a time-aligned stack has where short cycles end; the price is
   that rise times are averaged in phase rather than in years (documented caveat).

In time, the climatology is periodic: phase advances by ``dt / period_days`` and
wraps at 1 (a new cycle starts with the mean minimum value).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import find_peaks

from leonid_core.timeutil import datetime64_to_mjd, mjd_to_iso

_SMOOTH13_WEIGHTS = np.array([1.0] + [2.0] * 11 + [1.0]) / 24.0


@dataclass(frozen=True)
class MonthlyMeans:
    """Monthly means [sfu] of complete months (``months`` datetime64[M], strictly increasing)."""

    months: np.ndarray
    mean_sfu: np.ndarray
    n_incomplete_months: int


@dataclass(frozen=True)
class SolarClimatology:
    """Mean 13-month smoothed F10.7 cycle on a normalised phase grid.

    ``phase`` (n,) in [0, 1) (0 = cycle minimum); ``mean_sfu``/``std_sfu`` (n,)
    over the ``n_cycles`` stacked cycles; ``period_days`` the mean cycle length;
    ``cycle_minima_mjd`` every minimum found (mid-month MJD); ``stacked_sfu``
    (n_cycles, n) the resampled cycles; ``built_through_mjd`` the end of the last
    day of observed data used (a backtest must have this <= its start date).
    """

    phase: np.ndarray
    mean_sfu: np.ndarray
    std_sfu: np.ndarray
    period_days: float
    cycle_minima_mjd: np.ndarray
    stacked_sfu: np.ndarray
    built_through_mjd: float

    @property
    def n_cycles(self) -> int:
        return int(self.stacked_sfu.shape[0])

    @property
    def period_years(self) -> float:
        return self.period_days / 365.25

    def at_phase(self, phase) -> tuple[np.ndarray, np.ndarray]:
        """(mean, std) [sfu] at any phase (wrapped to [0, 1), periodic linear interpolation)."""
        phi = np.mod(np.asarray(phase, dtype=float), 1.0)
        xp = np.concatenate([self.phase, [1.0]])
        mean = np.interp(phi, xp, np.concatenate([self.mean_sfu, self.mean_sfu[:1]]))
        std = np.interp(phi, xp, np.concatenate([self.std_sfu, self.std_sfu[:1]]))
        return mean, std

    def describe(self) -> str:
        mins = ", ".join(mjd_to_iso(m)[:7] for m in self.cycle_minima_mjd)
        return (
            f"mean solar cycle of {self.n_cycles} stacked cycles, period {self.period_years:.2f} yr, "
            f"minima {mins}"
        )


def monthly_means(dates, f107_sfu, observed=None) -> MonthlyMeans:
    """Monthly means of daily values; a month counts only if every one of its days is observed and finite.

    ``dates`` datetime64[D] (consecutive days not required), ``f107_sfu`` (ndays,),
    ``observed`` bool (ndays,) or None (all observed).
    """
    dates = np.asarray(dates, dtype="datetime64[D]")
    f = np.asarray(f107_sfu, dtype=float)
    ok = np.isfinite(f) if observed is None else (np.asarray(observed, bool) & np.isfinite(f))
    if dates.size == 0:
        raise ValueError("monthly_means: no daily data")
    months_all = dates.astype("datetime64[M]")
    first, last = months_all.min(), months_all.max()
    n = int((last - first).astype(int)) + 1
    idx = (months_all - first).astype(int)
    n_ok = np.bincount(idx[ok], minlength=n)
    s = np.bincount(idx[ok], weights=f[ok], minlength=n)
    months = first + np.arange(n)
    days_in = ((months + 1).astype("datetime64[D]") - months.astype("datetime64[D]")).astype(int)
    complete = n_ok == days_in
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = s / n_ok
    return MonthlyMeans(months[complete], mean[complete], int(np.sum(~complete)))


def replace_flare_bursts(f107_sfu, threshold_sfu: float | None = None) -> tuple[np.ndarray, int]:
    """Replace daily F10.7 above ``threshold_sfu`` (default FLARE_BURST_SFU = 400) by the previous
    non-burst day's value; returns (cleaned copy, number replaced). NaNs are left as they are."""
    from leonid_core.spaceweather.history import FLARE_BURST_SFU

    thr = FLARE_BURST_SFU if threshold_sfu is None else float(threshold_sfu)
    f = np.array(f107_sfu, dtype=float, copy=True)
    burst = f > thr
    if not np.any(burst):
        return f, 0
    if burst[0]:
        raise ValueError(f"first daily F10.7 ({f[0]} sfu) exceeds the flare-burst threshold {thr} sfu")
    keep = np.where(burst, 0, np.arange(f.size))
    return f[np.maximum.accumulate(keep)], int(burst.sum())


def smooth13(months, values) -> tuple[np.ndarray, np.ndarray]:
    """Standard 13-month smoothing (half weights at the ends) on a consecutive monthly grid.

    Input months may have gaps; the output is on the full consecutive grid from the
    first to the last input month, NaN wherever any of the 13 months is missing.
    """
    months = np.asarray(months, dtype="datetime64[M]")
    values = np.asarray(values, dtype=float)
    if months.size == 0:
        raise ValueError("smooth13: no monthly values")
    if np.any(np.diff(months).astype(int) <= 0):
        raise ValueError("smooth13: months must be strictly increasing")
    first = months[0]
    n = int((months[-1] - first).astype(int)) + 1
    grid = np.full(n, np.nan)
    grid[(months - first).astype(int)] = values
    out = np.full(n, np.nan)
    if n >= 13:
        win = np.lib.stride_tricks.sliding_window_view(grid, 13)
        out[6:-6] = win @ _SMOOTH13_WEIGHTS  # NaN propagates where a month is missing
    return first + np.arange(n), out


def find_cycle_minima(months, smoothed_sfu, min_separation_years: float = 7.0, min_prominence_sfu: float = 20.0):
    """Months (datetime64[M]) of solar-cycle minima of a 13-month smoothed series.

    Local minima at least ``min_separation_years`` apart whose prominence is at
    least ``min_prominence_sfu`` (the series must rise by that much on both sides,
    so a minimum at the very end of the series is not reported). NaNs are ignored
    (treated as gaps: minima are searched on the finite samples).
    """
    months = np.asarray(months, dtype="datetime64[M]")
    s = np.asarray(smoothed_sfu, dtype=float)
    ok = np.isfinite(s)
    if ok.sum() < 3:
        return months[:0]
    m_ok, s_ok = months[ok], s[ok]
    peaks, _ = find_peaks(-s_ok, distance=max(1, int(round(min_separation_years * 12))), prominence=min_prominence_sfu)
    return m_ok[peaks]


def build_climatology(
    months,
    smoothed_sfu,
    n_phase: int = 240,
    built_through_mjd: float | None = None,
    min_cycles: int = 2,
) -> SolarClimatology:
    """Stack the complete cycles of a 13-month smoothed series (see module docstring).

    ``months`` consecutive datetime64[M], ``smoothed_sfu`` the smoothed values
    (NaN where undefined). Each monthly value is placed at its mid-month MJD.
    Raises ValueError if fewer than ``min_cycles`` complete cycles are found.
    """
    months = np.asarray(months, dtype="datetime64[M]")
    s = np.asarray(smoothed_sfu, dtype=float)
    minima = find_cycle_minima(months, s)
    if len(minima) < min_cycles + 1:
        raise ValueError(
            f"solar climatology: only {max(len(minima) - 1, 0)} complete cycle(s) in the record "
            f"{months[0]}..{months[-1]} (minima {list(map(str, minima))}); need {min_cycles}"
        )
    mid = _mid_mjd(months)
    min_mjd = _mid_mjd(minima)
    phase = np.arange(n_phase) / n_phase
    stacks = []
    for a, b in zip(min_mjd[:-1], min_mjd[1:]):
        seg = (mid >= a) & (mid <= b)
        if np.any(~np.isfinite(s[seg])):
            raise ValueError(f"solar climatology: gap in the smoothed record within the cycle {mjd_to_iso(a)[:7]}")
        t = a + phase * (b - a)
        stacks.append(np.interp(t, mid[seg], s[seg]))
    stacked = np.array(stacks)
    ddof = 1 if stacked.shape[0] > 1 else 0
    if built_through_mjd is None:
        built_through_mjd = float(datetime64_to_mjd((months[-1] + 1).astype("datetime64[D]")))
    return SolarClimatology(
        phase=phase,
        mean_sfu=stacked.mean(axis=0),
        std_sfu=stacked.std(axis=0, ddof=ddof),
        period_days=float(np.mean(np.diff(min_mjd))),
        cycle_minima_mjd=min_mjd,
        stacked_sfu=stacked,
        built_through_mjd=float(built_through_mjd),
    )


def observed_smoothed_f107(history, before_mjd: float | None = None):
    """(months, 13-month smoothed observed F10.7 [sfu]) from a SpaceWeatherHistory.

    Flare bursts are replaced first (:func:`replace_flare_bursts`). Only days
    that are observed and end no later than ``before_mjd`` are used, so
    nothing after a backtest start date is ever read. Returns also the MJD at the
    end of the last day used.
    """
    dates = np.asarray(history.dates, dtype="datetime64[D]")
    f = np.asarray(history.f107_obs, dtype=float)
    obs = np.asarray(history.observed, dtype=bool)
    day_end = datetime64_to_mjd(dates + 1)
    use = obs & np.isfinite(f)
    if before_mjd is not None:
        use &= day_end <= before_mjd
    if not np.any(use):
        raise ValueError("no observed F10.7 days before the requested date in the history")
    clean, _ = replace_flare_bursts(f[use])
    mm = monthly_means(dates[use], clean)
    months, smoothed = smooth13(mm.months, mm.mean_sfu)
    return months, smoothed, float(day_end[use].max())


def _mid_mjd(months) -> np.ndarray:
    months = np.asarray(months, dtype="datetime64[M]")
    start = datetime64_to_mjd(months.astype("datetime64[D]"))
    end = datetime64_to_mjd((months + 1).astype("datetime64[D]"))
    return 0.5 * (start + end)
