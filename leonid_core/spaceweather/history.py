"""Space-weather history: the daily record container and the historical NRLMSISE-00 source.

:class:`SpaceWeatherHistory` holds the daily records of a CelesTrak/CSSI file (parsed by
:mod:`leonid_core.spaceweather.celestrak_format`; which file is chosen by
:mod:`leonid_core.io.spaceweather_files`); :class:`HistoricalSpaceWeather` turns one into
NRLMSISE-00 drivers. Nothing here reads a file: callers pass the history in.

Units: F10.7 in solar flux units (sfu, 1e-22 W m^-2 Hz^-1); ap and Ap in the dimensionless
ap-unit scale (~2 nT). Days are UTC calendar days.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from leonid_core.spaceweather.source import MsisInputs, SpaceWeatherCoverageError, check_coverage
from leonid_core.timeutil import mjd_to_iso

__all__ = [
    "SpaceWeatherHistory",
    "HistoricalSpaceWeather",
    "SpaceWeatherCoverageError",
    "FLARE_BURST_SFU",
]

MJD_OF_UNIX_EPOCH = 40587  # MJD of 1970-01-01 (numpy datetime64 day 0)

#: Observed daily F10.7 above this [sfu] is treated as flare-contaminated by
#: :class:`HistoricalSpaceWeather` (the threshold pymsis uses; see there).
FLARE_BURST_SFU = 400.0


# ----------------------------------------------------------------------------------------
# The history container
# ----------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SpaceWeatherHistory:
    """Daily space-weather records, one row per consecutive UTC day (no gaps).

    Fields (``ndays`` rows):

    * ``mjd0`` -- MJD of the first day at 00:00 UTC (int).
    * ``dates`` -- ``datetime64[D]``, consecutive days starting at ``mjd0``.
    * ``f107_obs`` / ``f107_adj`` -- observed (at Earth) / adjusted (to 1 AU) daily F10.7 [sfu].
    * ``f107_obs_ctr81`` / ``f107_obs_lst81`` -- the file's 81-day centred / trailing averages of
      observed F10.7 [sfu] (as published; for the last 40 observed days the centred value
      blends in predictions, see :class:`HistoricalSpaceWeather` for the rule used).
    * ``ap_daily`` -- daily Ap; ``ap_3h`` -- (ndays, 8) 3-hourly ap, 00-03 UT first.
    * ``observed`` -- True for observed rows, False for daily-predicted rows; observed rows
      always precede predicted ones.
    * ``source`` -- file path, layout, observed span and what was excluded.

    Arrays are read-only (histories are cached and shared).
    """

    mjd0: int
    dates: np.ndarray
    f107_obs: np.ndarray
    f107_adj: np.ndarray
    f107_obs_ctr81: np.ndarray
    f107_obs_lst81: np.ndarray
    ap_daily: np.ndarray
    ap_3h: np.ndarray
    observed: np.ndarray
    source: str

    def __post_init__(self) -> None:
        dates = np.asarray(self.dates, dtype="datetime64[D]")
        n = dates.shape[0]
        if dates.ndim != 1 or n == 0:
            raise ValueError(f"{self.source}: space-weather history needs at least one day")
        steps = np.diff(dates.astype(np.int64))
        if np.any(steps != 1):
            i = int(np.nonzero(steps != 1)[0][0])
            raise ValueError(
                f"{self.source}: daily series not consecutive: {dates[i + 1]} follows {dates[i]}"
            )
        if int(dates[0].astype(np.int64)) + MJD_OF_UNIX_EPOCH != int(self.mjd0):
            raise ValueError(f"{self.source}: mjd0={self.mjd0} does not match first date {dates[0]}")
        fields = {"dates": dates}
        for name in ("f107_obs", "f107_adj", "f107_obs_ctr81", "f107_obs_lst81", "ap_daily"):
            arr = np.asarray(getattr(self, name), dtype=float)
            if arr.shape != (n,):
                raise ValueError(f"{self.source}: {name} has shape {arr.shape}, expected ({n},)")
            fields[name] = arr
        ap_3h = np.asarray(self.ap_3h, dtype=float)
        if ap_3h.shape != (n, 8):
            raise ValueError(f"{self.source}: ap_3h has shape {ap_3h.shape}, expected ({n}, 8)")
        fields["ap_3h"] = ap_3h
        observed = np.asarray(self.observed, dtype=bool)
        if observed.shape != (n,):
            raise ValueError(f"{self.source}: observed has shape {observed.shape}, expected ({n},)")
        if np.any(np.diff(observed.astype(np.int8)) > 0):
            raise ValueError(f"{self.source}: observed rows must precede all predicted rows")
        fields["observed"] = observed
        for name, arr in fields.items():
            arr = np.array(arr, copy=True)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "mjd0", int(self.mjd0))

    @property
    def ndays(self) -> int:
        """Number of daily rows."""
        return int(self.dates.shape[0])

    @property
    def mjd(self) -> np.ndarray:
        """MJD (float) of 00:00 UTC of each row's day."""
        return self.mjd0 + np.arange(self.ndays, dtype=float)

    @property
    def n_observed(self) -> int:
        """Number of observed rows (they are the first ``n_observed`` rows)."""
        return int(np.count_nonzero(self.observed))

    @property
    def last_observed_date(self) -> np.datetime64:
        """Day (datetime64[D]) of the last observed row; ValueError if there is none."""
        n = self.n_observed
        if n == 0:
            raise ValueError(f"{self.source}: no observed rows")
        return self.dates[n - 1]

    def observed_only(self) -> SpaceWeatherHistory:
        """A copy truncated to the observed rows (predicted rows are not history)."""
        n = self.n_observed
        if n == 0:
            raise ValueError(f"{self.source}: no observed rows")
        if n == self.ndays:
            return self
        return replace(
            self,
            dates=self.dates[:n],
            f107_obs=self.f107_obs[:n],
            f107_adj=self.f107_adj[:n],
            f107_obs_ctr81=self.f107_obs_ctr81[:n],
            f107_obs_lst81=self.f107_obs_lst81[:n],
            ap_daily=self.ap_daily[:n],
            ap_3h=self.ap_3h[:n],
            observed=self.observed[:n],
            source=f"{self.source} [observed rows only]",
        )

    def index_of(self, day) -> int:
        """Row index of a calendar day (datetime64/ISO string); ValueError if not covered."""
        d = np.datetime64(day, "D")
        i = int((d - self.dates[0]).astype(np.int64))
        if not 0 <= i < self.ndays:
            raise ValueError(
                f"{self.source}: {d} not in file coverage {self.dates[0]} .. {self.dates[-1]}"
            )
        return i


# ----------------------------------------------------------------------------------------
# The historical NRLMSISE-00 source
# ----------------------------------------------------------------------------------------

_HALF_WINDOW_DAYS = 40  # 81-day centred window = day +- 40
# times within 1e-9 of a 3-hour interval (~11 microseconds) of a boundary count as on it,
# so MJDs produced by float conversions of exact boundary times land in the later interval
_BOUNDARY_EPS = 1e-9


class HistoricalSpaceWeather:
    """NRLMSISE-00 drivers from a daily space-weather history (implements SpaceWeatherSource).

    For a UTC time t in day D and 3-hour interval k (k = floor(8 (t - mjd0)), day D = k // 8):

    * ``f107``  = observed F10.7 of day D-1 [sfu]. NRLMSISE-00 (and pymsis, whose
      ``utils.get_f107_ap`` applies the same rule) expects the **observed** flux at Earth, not
      the flux adjusted to 1 AU.
    * ``f107a`` = mean of the observed F10.7 over days D-40 .. D+40 (81-day centred average)
      [sfu], **recomputed** from the daily observed values rather than taken from the file's
      Ctr81 column: CelesTrak's column equals this mean to its 0.1 sfu rounding, but the
      AGI/CSSI file's column deviates by up to ~3 sfu in 2025-26 and both files fill the last
      40 observed days' windows with predictions.
    * ``ap`` (7,): [0] daily Ap of day D; [1] ap of interval k; [2], [3], [4] ap of intervals
      k-1, k-2, k-3 (3, 6, 9 h before); [5] mean of ap over intervals k-11 .. k-4 (the eight
      from 12 to 33 h before); [6] mean over k-19 .. k-12 (36 to 57 h before). Built on the
      flattened 3-hourly series with cumulative sums (the NRLMSISE-00 definition, identical to
      pymsis ``utils.get_f107_ap``).

    Flare-burst rule: an observed daily F10.7 above ``flare_burst_sfu`` (default 400 sfu, the
    threshold pymsis uses) is a flare-contaminated measurement, not an EUV level; it is
    replaced, before both f107 and f107a are formed, by the previous uncontaminated day's
    value (the correction AGI/CSSI applied to the same days in its file; CelesTrak's files keep
    the raw values, e.g. 938.6 sfu on 2011-03-07). The count is in ``description``.
    ``flare_burst_sfu=None`` disables it.

    Coverage (``coverage_mjd``, end exclusive): from day 40 to the end of the last day whose
    81-day window lies inside the used rows -- i.e. [mjd0 + 40, mjd0 + n - 40). The 40-day
    start also covers the look-back for the previous day's F10.7 and the 57 h of ap. With
    ``observed_only=True`` (default) the used rows are the observed ones, so the last 40
    observed days are *not* covered (their centred window needs the future); with
    ``observed_only=False`` the daily-predicted rows are used as data too (only for
    forecasting experiments: predicted rows are not history). Times outside coverage raise
    :class:`SpaceWeatherCoverageError` naming the date and the coverage.

    ``max_step_days = 1.0`` (daily drivers). ``case`` is ignored (one realisation).
    """

    max_step_days: float = 1.0

    def __init__(
        self,
        history: SpaceWeatherHistory,
        *,
        observed_only: bool = True,
        flare_burst_sfu: float | None = FLARE_BURST_SFU,
    ):
        if not isinstance(history, SpaceWeatherHistory):
            raise TypeError(
                "HistoricalSpaceWeather needs a SpaceWeatherHistory (e.g. from "
                "leonid_core.io.spaceweather_files.latest_history() or "
                f"leonid_core.spaceweather.celestrak_format.load_space_weather(path)), not {type(history).__name__}"
            )
        h = history.observed_only() if observed_only else history
        n = h.ndays
        if n < 2 * _HALF_WINDOW_DAYS + 1:
            raise ValueError(
                f"{h.source}: {n} usable days; the 81-day centred F10.7 average needs at least 81"
            )
        self.history = h
        self.observed_only = bool(observed_only)
        self.flare_burst_sfu = flare_burst_sfu

        f107 = np.array(h.f107_obs, dtype=float)
        if flare_burst_sfu is not None:
            burst = f107 > float(flare_burst_sfu)
            if burst[0]:
                raise ValueError(
                    f"{h.source}: first day {h.dates[0]} exceeds the flare-burst threshold "
                    f"{flare_burst_sfu} sfu and has no previous day to replace it"
                )
            keep = np.where(burst, 0, np.arange(n))
            f107 = f107[np.maximum.accumulate(keep)]
            self.flare_burst_dates = h.dates[burst]
        else:
            self.flare_burst_dates = h.dates[:0]
        self.f107_clean = f107
        self.f107_clean.setflags(write=False)

        cs = np.concatenate([[0.0], np.cumsum(f107)])
        w = 2 * _HALF_WINDOW_DAYS + 1
        f107a = np.full(n, np.nan)
        f107a[_HALF_WINDOW_DAYS : n - _HALF_WINDOW_DAYS] = (cs[w:] - cs[:-w]) / w
        self._f107a = f107a
        self._f107_prev = np.concatenate([[np.nan], f107[:-1]])
        # The 7-element ap array for every 3-hour interval k of the history, from the flattened
        # 3-hourly series and its cumulative sum (rows k < 19 lack the 57 h look-back: NaN;
        # they are never reached because coverage starts at day 40).
        ap3 = np.asarray(h.ap_3h, dtype=float).ravel()
        cs = np.concatenate([[0.0], np.cumsum(ap3)])  # cs[j] = sum(ap3[:j]), exact for integers
        k = np.arange(19, ap3.size)
        table = np.full((ap3.size, 7), np.nan)
        table[k, 0] = np.asarray(h.ap_daily, dtype=float)[k >> 3]
        for lag in range(4):
            table[k, 1 + lag] = ap3[k - lag]
        table[k, 5] = (cs[k - 3] - cs[k - 11]) / 8.0  # intervals k-11 .. k-4
        table[k, 6] = (cs[k - 11] - cs[k - 19]) / 8.0  # intervals k-19 .. k-12
        self._ap_table = table
        self._mjd0 = float(h.mjd0)
        rows = "observed" if observed_only else "daily"
        self._what = (
            f"historical space weather ({rows} rows {h.dates[0]}..{h.dates[-1]} of "
            f"{history.source.split(' [')[0]}; the 81-day centred F10.7 needs 40 days either side)"
        )
        self._kmax = 8 * n - 1
        self.coverage_mjd = (
            float(h.mjd0 + _HALF_WINDOW_DAYS),
            float(h.mjd0 + n - _HALF_WINDOW_DAYS),
        )

    @property
    def description(self) -> str:
        lo, hi = self.coverage_mjd
        rows = "observed rows" if self.observed_only else "observed + daily-predicted rows"
        flare = (
            f"; {len(self.flare_burst_dates)} flare-burst F10.7 day(s) > {self.flare_burst_sfu:g} sfu "
            "replaced by the previous day"
            if self.flare_burst_sfu is not None
            else "; no flare-burst correction"
        )
        return (
            f"historical space weather from {self.history.source} ({rows}); NRLMSISE-00 inputs "
            f"cover {mjd_to_iso(lo)} .. {mjd_to_iso(hi)} (exclusive){flare}"
        )

    def msis_inputs(self, mjd_utc, case=None) -> MsisInputs:
        """NRLMSISE-00 inputs at UTC MJD times of any shape S (see class docstring).

        Returns f107 [sfu] (S), f107a [sfu] (S), ap (S + (7,)). Vectorised; raises
        SpaceWeatherCoverageError for any time outside ``coverage_mjd``.
        """
        t = np.asarray(mjd_utc, dtype=float)
        check_coverage(t, self.coverage_mjd, self._what)
        k = np.floor((t - self._mjd0) * 8.0 + _BOUNDARY_EPS).astype(np.int64)
        k = np.minimum(k, self._kmax)
        d = k >> 3
        return MsisInputs(
            f107=self._f107_prev[d],
            f107a=self._f107a[d],
            ap=np.take(self._ap_table, k, axis=0),
        )
