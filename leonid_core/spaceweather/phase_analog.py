"""Phase-analog regression: the solar cycle forecast from its own observed record, by cycle phase.

Why. McNish and Lincoln (1949) forecast the smoothed activity of the coming months as the mean
cycle's change at the current phase plus a regression on the current departure from the mean
cycle. Its two ingredients -- where the cycle is (months since its minimum) and how high it is
(the current level) -- carry most of what the record says about the next year or two: a cycle
18 months past a minimum at 90 sfu rises, one 60 months past a minimum at 170 sfu declines,
and the size of the change follows the level (the Waldmeier effect: high cycles rise fast).
Instead of a mean cycle with a linear correction, this is the nonparametric form: a kernel
(Nadaraya-Watson) regression of the *change* of the monthly mean F10.7 over the next j months
on (phase, level), over every earlier month of the observed record (F10.7 since 1957-10: cycles
19-25). It needs no MSFC issue, so it has a past to learn from before the first MSFC issue
(1999-03), where the MSFC-trained corrections have none.

The regression (sfu, months; ``obs`` an :class:`~leonid_core.spaceweather.anchored.ObservedMonthly`):

* *Level* L(a) = mean of the ``LEVEL_MONTHS`` = 6 observed monthly means a-5..a (NaN if any is
  missing): six months average out most of the 27-day rotational modulation.
* *Phase* tau(a) = a - (the month of the lowest 13-month smoothed value known at a, within the
  last ``PHASE_WINDOW_MONTHS`` = 156 months): the smoothed value of month m is known once month
  m+6 is observed, so the search covers months a-162..a-6 (fewer at the start of the record).
  Through most of a cycle this is the months since its minimum; late in the decline, once the
  smoothed value falls below the previous minimum, the lowest known value is the latest one
  (tau = 6) until the new minimum is passed, and the regression then learns the approach to
  the minimum from earlier cycles' at the same level.
* *Forecast* of the monthly mean of month a+j (j = 1..``HORIZON_MONTHS``):
  L(a) + sum_t w_t (x(t+j) - L(t)) / sum_t w_t over the earlier anchor months t whose features
  are defined and whose month t+j was observed by a (t + j <= a), with
  w_t = exp(-((tau(t)-tau(a))/h_tau)^2/2 - ((L(t)-L(a))/h_L)^2/2), h_tau = ``BW_PHASE_MONTHS``
  = 2 months, h_L = ``BW_LEVEL_SFU`` = 10 sfu. At least ``MIN_TRAINING_MONTHS`` = 120 training
  anchors (ten years of record) are required, else no forecast (None).
* *Smoothed forecast* of month m: the standard 13-month smoothing of the observed monthly means
  up to a and the forecast monthly means after, so the rows whose window is observed are the
  observed smoothed values exactly.

Choices made out of sample by time. The bandwidths, the level length and the additive form were
chosen on rolling-origin backcasts over the anchors 1970-01..1997-09 (each forecast only from the
record before it; all outcomes known before the first MSFC issue was published on 1999-04-01), so
none of the 325 scored issues took part. Re-measured 2026-12-19 with ``python
bench/phase_analog_backcast.py`` (333 anchors), RMSE [sfu] at leads 6 / 12 / 18 / 24 months:
(h_tau, h_L) = (2 months, 10 sfu), the setting used: 17.4 / 25.0 / 32.7 / 41.4; over the grid
h_tau in {1, 2, 4} months x h_L in {5, 10, 20} sfu the 12-month RMSE spans 24.8 (1, 5) .. 26.6
(4, 10), the 6-month 17.4 .. 18.0: the surface is flat within about 1 sfu near the chosen point,
which ties for the best at 6 months and is within 1 % of the best at 12. An earlier pass on the same backcasts
also tried a multiplicative form around 62 sfu, the smoothed Ap at the phase's minimum as a third
feature (the geomagnetic precursor of Ohl / Feynman / Thompson) and the months since the maximum;
none did better, so none is used (those three were not re-measured here).

On the scored issues (1999-2026, each at its publication date) the regression alone has a 12-month
RMSE of 15.6 sfu (anchored 16.8, MSFC 17.0) and errors correlated +0.61 with anchored's
(:mod:`leonid_core.spaceweather.analog` combines the two).

Causality: everything at anchor a is computed from the monthly means of months <= a, so an
observed record cut at any date after month a gives the same forecast (tested).
"""

from __future__ import annotations

import numpy as np

LEVEL_MONTHS = 6
PHASE_WINDOW_MONTHS = 156
BW_PHASE_MONTHS = 2.0
BW_LEVEL_SFU = 10.0
HORIZON_MONTHS = 48
MIN_TRAINING_MONTHS = 120
_W13 = np.array([1.0] + [2.0] * 11 + [1.0]) / 24.0


def level_sfu(monthly_sfu) -> np.ndarray:
    """L(a) [sfu]: mean of the ``LEVEL_MONTHS`` monthly means ending at each month (NaN if one is missing)."""
    x = np.asarray(monthly_sfu, dtype=float)
    out = np.full(x.size, np.nan)
    if x.size >= LEVEL_MONTHS:
        out[LEVEL_MONTHS - 1:] = np.lib.stride_tricks.sliding_window_view(x, LEVEL_MONTHS).mean(axis=1)
    return out


def phase_months(smoothed_sfu) -> np.ndarray:
    """tau(a) [months]: months from the lowest smoothed value known at a (months a-162..a-6) to a;
    NaN where none of them is known."""
    s = np.asarray(smoothed_sfu, dtype=float)
    n = s.size
    out = np.full(n, np.nan)
    for a in range(6, n):
        hi = a - 6
        lo = max(0, hi - PHASE_WINDOW_MONTHS)
        w = s[lo:hi + 1]
        ok = np.isfinite(w)
        if np.any(ok):
            out[a] = a - (lo + int(np.argmin(np.where(ok, w, np.inf))))
    return out


class PhaseAnalog:
    """The regression on one observed monthly record (months <= ``through`` are used for anchors <= it).

    ``monthly_sfu`` and ``smoothed_sfu`` on one consecutive month grid starting at ``first_month``
    (NaN where not observed). :meth:`levels` and :meth:`smoothed` forecast from an anchor index.
    """

    def __init__(self, first_month, monthly_sfu, smoothed_sfu):
        self.first_month = np.datetime64(first_month, "M")
        self.x = np.asarray(monthly_sfu, dtype=float)
        self.level = level_sfu(self.x)
        self.phase = phase_months(smoothed_sfu)
        self._cache: dict[int, np.ndarray | None] = {}
        # per anchor t: whether its features are defined, and the change x(t+j) - L(t), j = 1..HORIZON
        # (0 where not observed, ``_have`` False); levels(a) reads only the entries with t + j <= a
        n = self.x.size
        self._feat = np.isfinite(self.level) & np.isfinite(self.phase)
        idx = np.arange(n)[:, None] + np.arange(1, HORIZON_MONTHS + 1)[None, :]
        val = np.where(idx < n, self.x[np.minimum(idx, n - 1)], np.nan) - self.level[:, None]
        self._have = np.isfinite(val)
        self._val = np.where(self._have, val, 0.0)

    @classmethod
    def from_observed(cls, obs) -> "PhaseAnalog":
        """From an :class:`~leonid_core.spaceweather.anchored.ObservedMonthly`."""
        return cls(obs.months[0], obs.monthly_sfu, obs.smoothed_sfu)

    def index(self, month) -> int:
        return int((np.datetime64(month, "M") - self.first_month).astype(int))

    def levels(self, a: int) -> np.ndarray | None:
        """Forecast monthly means [sfu] of months a+1..a+HORIZON_MONTHS from anchor index ``a``
        (module docstring); None when the anchor's features are undefined or fewer than
        ``MIN_TRAINING_MONTHS`` earlier anchors have them. NaN for a month no training anchor reaches."""
        a = int(a)
        if a in self._cache:
            return self._cache[a]
        out = None
        if 0 <= a < self.x.size and self._feat[a]:
            t = np.flatnonzero(self._feat[:a])
            if t.size >= MIN_TRAINING_MONTHS:
                w = np.exp(-0.5 * (((self.phase[t] - self.phase[a]) / BW_PHASE_MONTHS) ** 2
                                   + ((self.level[t] - self.level[a]) / BW_LEVEL_SFU) ** 2))
                j = np.arange(1, HORIZON_MONTHS + 1)
                known = self._have[t] & (t[:, None] + j[None, :] <= a)  # observed by month a
                ww = np.where(known, w[:, None], 0.0)
                den = ww.sum(axis=0)
                with np.errstate(invalid="ignore", divide="ignore"):
                    change = np.where(den > 0, (ww * self._val[t]).sum(axis=0) / den, np.nan)
                out = self.level[a] + change
        self._cache[a] = out
        return out

    def smoothed(self, a: int, months) -> np.ndarray:
        """Forecast 13-month smoothed F10.7 [sfu] of ``months`` (datetime64[M]) from anchor index ``a``:
        the smoothing of the observed monthly means to a (a missing one takes the level L(a)) and
        the forecast ones after; NaN beyond the horizon or where no forecast exists."""
        months = np.asarray(months, dtype="datetime64[M]")
        out = np.full(months.size, np.nan)
        lev = self.levels(a)
        if lev is None:
            return out
        lo = a - 18  # months a-18 .. a+HORIZON
        past = self.x[max(lo, 0):a + 1]
        past = np.concatenate([np.full(max(0, -lo), np.nan), past])
        past = np.where(np.isfinite(past), past, self.level[a])
        series = np.concatenate([past, lev])
        sm = np.convolve(series, _W13, mode="valid")  # (symmetric weights) centred on months a-12 .. a+HORIZON-6
        k = (months - self.first_month).astype(int) - (a - 12)
        ok = (k >= 0) & (k < sm.size)
        out[ok] = sm[k[ok]]
        return out
