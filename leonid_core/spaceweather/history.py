"""Space-weather history: the daily record container and the historical NRLMSISE-00 source.

:class:`SpaceWeatherHistory` holds the daily records of a CelesTrak/CSSI file (parsed by
:mod:`leonid_core.spaceweather.celestrak_format`; which file is chosen by
:mod:`leonid_core.io.spaceweather_files`); :class:`HistoricalSpaceWeather` turns one into
NRLMSISE-00 drivers. Nothing here reads a file: callers pass the history in.

Gaps: a day whose row is missing or was quarantined by the parser is kept in the consecutive
daily grid with ``valid`` False and NaN values (``SpaceWeatherHistory.gaps`` says why). The
NRLMSISE-00 source never reads such a day: a query that needs one raises
:class:`SpaceWeatherGapError` naming the date -- never a NaN density, never a quiet-sun value.

Units: F10.7 in solar flux units (sfu, 1e-22 W m^-2 Hz^-1); ap and Ap in the dimensionless
ap-unit scale (~2 nT). Days are UTC calendar days.
"""

from __future__ import annotations

import hashlib
import threading
from collections import OrderedDict
from dataclasses import dataclass, field, replace

import numpy as np

from leonid_core.spaceweather.source import MsisInputs, SpaceWeatherCoverageError, check_coverage
from leonid_core.timeutil import mjd_to_iso

__all__ = [
    "SpaceWeatherHistory",
    "SpaceWeatherReport",
    "HistoricalSpaceWeather",
    "historical_space_weather",
    "history_fingerprint",
    "SpaceWeatherCoverageError",
    "SpaceWeatherGapError",
    "FLARE_BURST_SFU",
    "MIN_F107A_DAYS",
]

MJD_OF_UNIX_EPOCH = 40587  # MJD of 1970-01-01 (numpy datetime64 day 0)

#: Observed daily F10.7 above this [sfu] is treated as flare-contaminated by
#: :class:`HistoricalSpaceWeather` (the threshold pymsis uses; see there).
FLARE_BURST_SFU = 400.0

#: The 81-day centred F10.7 average of a day is the mean over the *available* days of its
#: window when at least this many of the 81 are present; with fewer it is an error naming the
#: window. 76 (up to 5 missing days): on the 1957-2026 observed record (24,923 windows,
#: ``python bench/spaceweather_gaps.py``) 5 missing days move a window's mean by 0.2 % (median)
#: / 1.2 % (99th percentile) when scattered and 0.4 % / 2.4 % as one block; 9 missing days in a
#: block would move it by 4.1 % at the 99th percentile (11.6 % at most).
MIN_F107A_DAYS = 76


class SpaceWeatherGapError(SpaceWeatherCoverageError):
    """A requested time needs a day that the space-weather file lacks (a missing or
    quarantined row); the message names the date and why it is unusable."""


@dataclass(frozen=True)
class SpaceWeatherReport:
    """What a parser did with a space-weather file's rows.

    ``n_read = n_ok + n_duplicates + n_quarantined + n_skipped_other`` over the data rows:
    ``n_ok`` daily rows kept, ``n_duplicates`` identical repeats of a kept row, ``n_quarantined``
    rows rejected (``quarantine``: file, line, code, reason), ``n_skipped_other`` monthly rows
    (not daily history). ``notes``: file-level remarks that cost no row (e.g. a
    ``NUM_<SECTION>_POINTS`` count that disagrees with the section).
    """

    n_read: int = 0
    n_ok: int = 0
    n_duplicates: int = 0
    n_quarantined: int = 0
    n_skipped_other: int = 0
    quarantine: tuple = ()
    notes: tuple = ()

    def reason_counts(self) -> dict[str, int]:
        from collections import Counter

        return dict(Counter(e.code for e in self.quarantine).most_common())

    def to_dict(self, max_entries: int | None = 50) -> dict:
        from dataclasses import asdict

        q = self.quarantine if max_entries is None else self.quarantine[:max_entries]
        return {"n_read": self.n_read, "n_ok": self.n_ok, "n_duplicates": self.n_duplicates,
                "n_quarantined": self.n_quarantined, "n_skipped_other": self.n_skipped_other,
                "quarantine_by_code": self.reason_counts(), "quarantine": [asdict(e) for e in q],
                "quarantine_truncated": len(q) < len(self.quarantine), "notes": list(self.notes)}


# ----------------------------------------------------------------------------------------
# The history container
# ----------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SpaceWeatherHistory:
    """Daily space-weather records, one row per consecutive UTC day.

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
    * ``valid`` -- False for a day without a usable row (missing from the file or quarantined),
      and for any day whose F10.7, Ap or ap is not finite; its values are NaN. Default: every
      day with finite drivers.
    * ``gaps`` -- ``{"YYYY-MM-DD": why}`` for every invalid day (file, lines, quarantine reason).
    * ``report`` -- the parser's :class:`SpaceWeatherReport` (None for histories built in code).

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
    valid: np.ndarray | None = None
    gaps: dict = field(default_factory=dict)
    report: SpaceWeatherReport | None = None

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
        valid = np.ones(n, bool) if self.valid is None else np.asarray(self.valid, dtype=bool)
        if valid.shape != (n,):
            raise ValueError(f"{self.source}: valid has shape {valid.shape}, expected ({n},)")
        # a day whose drivers are not all finite is unusable whatever it is marked
        gaps = dict(self.gaps)
        drivers_ok = np.isfinite(fields["f107_obs"]) & np.isfinite(fields["ap_daily"]) & np.isfinite(ap_3h).all(axis=1)
        for d in dates[valid & ~drivers_ok]:
            gaps.setdefault(str(d), "non-finite F10.7 or ap value")
        valid = valid & drivers_ok
        values = ("f107_obs", "f107_adj", "f107_obs_ctr81", "f107_obs_lst81", "ap_daily")
        for k in values:  # an unusable day holds no number anyone could read by mistake
            fields[k] = np.where(valid, fields[k], np.nan)
        fields["ap_3h"] = np.where(valid[:, None], ap_3h, np.nan)
        fields["valid"] = valid
        gaps = {str(d): gaps.get(str(d), "no usable row") for d in dates[~valid]}
        object.__setattr__(self, "gaps", gaps)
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
    def missing_dates(self) -> np.ndarray:
        """Days (datetime64[D]) without a usable row (see ``gaps`` for why)."""
        return self.dates[~self.valid]

    def gap_reason(self, day) -> str:
        """Why ``day`` is unusable (KeyError-free: '' for a valid or uncovered day)."""
        return self.gaps.get(str(np.datetime64(day, "D")), "")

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
            valid=self.valid[:n],
            gaps={d: r for d, r in self.gaps.items() if np.datetime64(d, "D") <= self.dates[n - 1]},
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
      40 observed days' windows with predictions. Each window is summed on its own (81 values
      in a fixed order), so a day's f107a depends on its window's values only.
    * ``ap`` (7,): [0] daily Ap of day D; [1] ap of interval k; [2], [3], [4] ap of intervals
      k-1, k-2, k-3 (3, 6, 9 h before); [5] mean of ap over intervals k-11 .. k-4 (the eight
      from 12 to 33 h before); [6] mean over k-19 .. k-12 (36 to 57 h before). Built on the
      flattened 3-hourly series with cumulative sums (the NRLMSISE-00 definition, identical to
      pymsis ``utils.get_f107_ap``).

    Gaps (days with ``history.valid`` False: missing or quarantined rows), the rule at each input:

    * ``f107``: day D-1 must be valid;
    * ``f107a``: the mean over the valid days of D-40 .. D+40 when at least
      :data:`MIN_F107A_DAYS` (76) of the 81 are valid, else unusable (the error names the window);
    * ``ap``: every one of the 20 3-hour intervals k-19 .. k (57 h back) and the daily Ap of
      day D must lie on valid days -- NRLMSISE-00's ap history is never filled in.

    A time that needs an unusable input raises :class:`SpaceWeatherGapError` naming the date,
    which input needed it and why the day is unusable (the file, line and quarantine reason).
    :meth:`usable` / :meth:`unusable_between` tell callers in advance (e.g. the C_B estimator
    rejects the TLE pairs whose interval touches a gap instead of failing the object).

    Flare-burst rule: an observed daily F10.7 above ``flare_burst_sfu`` (default 400 sfu, the
    threshold pymsis uses) is a flare-contaminated measurement, not an EUV level; it is
    replaced, before both f107 and f107a are formed, by the previous valid uncontaminated day's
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
        valid = np.array(h.valid, dtype=bool)  # its own copy: made read-only below
        self._valid = valid
        self._has_gaps = not bool(valid.all())

        f107 = np.where(valid, np.asarray(h.f107_obs, dtype=float), 0.0)  # 0: never read (masked)
        if flare_burst_sfu is not None:
            burst = valid & (f107 > float(flare_burst_sfu))
            first = int(np.argmax(valid))
            if burst[first]:
                raise ValueError(
                    f"{h.source}: first day {h.dates[first]} exceeds the flare-burst threshold "
                    f"{flare_burst_sfu} sfu and has no previous day to replace it"
                )
            keep = np.where(burst | ~valid, 0, np.arange(n))
            keep[:first + 1] = first
            f107 = np.where(valid, f107[np.maximum.accumulate(keep)], 0.0)
            self.flare_burst_dates = h.dates[burst]
        else:
            self.flare_burst_dates = h.dates[:0]
        self.f107_clean = np.where(valid, f107, np.nan)
        self.f107_clean.setflags(write=False)

        w = 2 * _HALF_WINDOW_DAYS + 1
        m = n - w + 1
        total = np.zeros(m)
        count = np.zeros(m)
        vf = valid.astype(float)
        for j in range(w):  # each window summed on its own, in a fixed order
            total += f107[j:j + m]
            count += vf[j:j + m]
        f107a = np.full(n, np.nan)
        with np.errstate(invalid="ignore", divide="ignore"):
            f107a[_HALF_WINDOW_DAYS:n - _HALF_WINDOW_DAYS] = np.where(count >= MIN_F107A_DAYS, total / count, np.nan)
        self._f107a = f107a
        self._f107a_count = np.concatenate([np.zeros(_HALF_WINDOW_DAYS), count, np.zeros(_HALF_WINDOW_DAYS)])
        self._f107_prev = np.concatenate([[np.nan], np.where(valid, f107, np.nan)[:-1]])
        # The 7-element ap array for every 3-hour interval k of the history, from the flattened
        # 3-hourly series and its cumulative sum (rows k < 19 lack the 57 h look-back: NaN;
        # they are never reached because coverage starts at day 40). Unusable days count 0 in
        # the sums (exact for the integer ap) and make every interval that reaches them unusable.
        ap3 = np.where(valid[:, None], np.asarray(h.ap_3h, dtype=float), 0.0).ravel()
        cs = np.concatenate([[0.0], np.cumsum(ap3)])  # cs[j] = sum(ap3[:j]), exact for integers
        k = np.arange(19, ap3.size)
        table = np.full((ap3.size, 7), np.nan)
        table[k, 0] = np.where(valid, np.asarray(h.ap_daily, dtype=float), 0.0)[k >> 3]
        for lag in range(4):
            table[k, 1 + lag] = ap3[k - lag]
        table[k, 5] = (cs[k - 3] - cs[k - 11]) / 8.0  # intervals k-11 .. k-4
        table[k, 6] = (cs[k - 11] - cs[k - 19]) / 8.0  # intervals k-19 .. k-12
        # usable[k]: every input of interval k exists (f107 of D-1, f107a of D, ap of k-19 .. k)
        bad3 = np.concatenate([[0], np.cumsum(np.repeat(~valid, 8))])
        ap_ok = np.zeros(ap3.size, bool)
        ap_ok[k] = bad3[k + 1] - bad3[k - 19] == 0
        day = np.arange(ap3.size) >> 3
        self._usable = ap_ok & np.isfinite(self._f107_prev[day]) & np.isfinite(f107a[day])
        self._usable_cs = np.concatenate([[0], np.cumsum(~self._usable)])
        table[~self._usable] = np.nan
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
        # read-only after construction (queries return new arrays), so one instance can be
        # shared by the tasks and threads of a process (historical_space_weather)
        for a in (self._f107a, self._f107a_count, self._f107_prev, self._usable, self._usable_cs,
                  self._ap_table, self._valid):
            a.setflags(write=False)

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
        gaps = self.history.missing_dates
        gap = (f"; {gaps.size} day(s) without a usable row ({', '.join(str(d) for d in gaps[:5])}"
               f"{', ...' if gaps.size > 5 else ''}): times that need them are errors" if gaps.size else "")
        return (
            f"historical space weather from {self.history.source} ({rows}); NRLMSISE-00 inputs "
            f"cover {mjd_to_iso(lo)} .. {mjd_to_iso(hi)} (exclusive){flare}{gap}"
        )

    def _interval(self, t: np.ndarray) -> np.ndarray:
        k = np.floor((t - self._mjd0) * 8.0 + _BOUNDARY_EPS).astype(np.int64)
        return np.minimum(k, self._kmax)

    def usable(self, mjd_utc) -> np.ndarray:
        """True where :meth:`msis_inputs` can answer (inside coverage, no gap needed)."""
        t = np.asarray(mjd_utc, dtype=float)
        lo, hi = self.coverage_mjd
        inside = (t >= lo) & (t < hi)
        out = np.zeros(t.shape, bool)
        out[inside] = self._usable[self._interval(t[inside])]
        return out

    def unusable_between(self, t1_mjd, t2_mjd) -> np.ndarray:
        """True for each interval [t1, t2] (UTC MJD, inside coverage) that contains a time
        whose inputs need an unusable day (vectorised; False everywhere without gaps)."""
        t1 = np.asarray(t1_mjd, dtype=float)
        t2 = np.asarray(t2_mjd, dtype=float)
        if not self._has_gaps:
            return np.zeros(np.broadcast(t1, t2).shape, bool)
        lo, hi = self.coverage_mjd
        k1 = self._interval(np.clip(t1, lo, hi))
        k2 = self._interval(np.clip(t2, lo, hi))
        return self._usable_cs[np.maximum(k1, k2) + 1] - self._usable_cs[np.minimum(k1, k2)] > 0

    def _gap_error(self, t: float, k: int) -> SpaceWeatherGapError:
        h = self.history
        d = k >> 3
        day = h.dates[d]

        def why(i):
            return f"{h.dates[i]}: {h.gap_reason(h.dates[i])}"

        if not np.isfinite(self._f107_prev[d]):
            need = f"the previous day's F10.7 ({why(d - 1)})"
        elif not np.isfinite(self._f107a[d]):
            lo, hi = d - _HALF_WINDOW_DAYS, d + _HALF_WINDOW_DAYS
            miss = [str(x) for x in h.dates[lo:hi + 1][~self._valid[lo:hi + 1]]]
            need = (f"the 81-day F10.7 window {h.dates[lo]} .. {h.dates[hi]}, which has "
                    f"{int(self._f107a_count[d])} of 81 days (at least {MIN_F107A_DAYS} needed; missing "
                    f"{', '.join(miss[:6])}{', ...' if len(miss) > 6 else ''}; {why(lo + int(np.argmin(self._valid[lo:hi + 1])))})")
        else:
            first = int(np.argmin(self._valid[max(0, (k - 19) >> 3):d + 1])) + max(0, (k - 19) >> 3)
            need = f"the ap history of the last 57 h ({why(first)})"
        return SpaceWeatherGapError(
            f"{self._what}: no usable space weather for {mjd_to_iso(t)} (day {day}): it needs {need}")

    def msis_inputs(self, mjd_utc, case=None) -> MsisInputs:
        """NRLMSISE-00 inputs at UTC MJD times of any shape S (see class docstring).

        Returns f107 [sfu] (S), f107a [sfu] (S), ap (S + (7,)). Vectorised; raises
        SpaceWeatherCoverageError for any time outside ``coverage_mjd`` and
        SpaceWeatherGapError for a time that needs a missing or quarantined day.
        """
        t = np.asarray(mjd_utc, dtype=float)
        check_coverage(t, self.coverage_mjd, self._what)
        k = self._interval(t)
        if self._has_gaps:
            ok = self._usable[k]
            if not ok.all():
                i = np.flatnonzero(~ok.ravel())[0]
                raise self._gap_error(float(t.ravel()[i]), int(k.ravel()[i]))
        d = k >> 3
        return MsisInputs(
            f107=self._f107_prev[d],
            f107a=self._f107a[d],
            ap=np.take(self._ap_table, k, axis=0),
        )


# ----------------------------------------------------------------------------------------
# One HistoricalSpaceWeather per history content, shared by the tasks of a process
# ----------------------------------------------------------------------------------------

#: shared sources kept per process (a run uses one or two space-weather files)
_SHARED_MAX = 4
_shared: OrderedDict = OrderedDict()
_shared_lock = threading.Lock()


def history_fingerprint(history: SpaceWeatherHistory) -> str:
    """Content fingerprint of a history (blake2b of every field a source reads: the daily
    arrays, ``mjd0``, ``source`` and ``gaps``); computed once per history object (its arrays are
    read-only) and equal for equal content, e.g. the copies a Dask worker unpickles."""
    fp = history.__dict__.get("_content_fingerprint")
    if fp is None:
        m = hashlib.blake2b(digest_size=20)
        m.update(f"{history.mjd0}|{history.source}|{sorted(history.gaps.items())}".encode())
        for name in ("dates", "f107_obs", "f107_adj", "f107_obs_ctr81", "f107_obs_lst81", "ap_daily", "ap_3h",
                     "observed", "valid"):
            a = np.ascontiguousarray(getattr(history, name))
            m.update(f"|{name}:{a.dtype.str}:{a.shape}|".encode())
            m.update(a.tobytes())
        fp = m.hexdigest()
        object.__setattr__(history, "_content_fingerprint", fp)  # a cache, not a field (frozen dataclass)
    return fp


def historical_space_weather(history: SpaceWeatherHistory, *, observed_only: bool = True,
                             flare_burst_sfu: float | None = FLARE_BURST_SFU) -> HistoricalSpaceWeather:
    """:class:`HistoricalSpaceWeather` of ``history``, built once per content and settings
    and shared: the tables (81-day F10.7 means, the 7-element ap history of every 3-hour
    interval) took ~35-45 ms per construction, once per task before. Every instance is
    read-only after construction (``msis_inputs`` returns new arrays; its tables are
    non-writeable), so sharing it between tasks and threads gives the same numbers as a
    fresh one (tested)."""
    if not isinstance(history, SpaceWeatherHistory):
        return HistoricalSpaceWeather(history, observed_only=observed_only, flare_burst_sfu=flare_burst_sfu)
    key = (history_fingerprint(history), bool(observed_only),
           None if flare_burst_sfu is None else float(flare_burst_sfu))
    with _shared_lock:
        sw = _shared.get(key)
        if sw is not None:
            _shared.move_to_end(key)
            return sw
    sw = HistoricalSpaceWeather(history, observed_only=observed_only, flare_burst_sfu=flare_burst_sfu)
    with _shared_lock:
        sw = _shared.setdefault(key, sw)
        _shared.move_to_end(key)
        while len(_shared) > _SHARED_MAX:
            _shared.popitem(last=False)
    return sw
