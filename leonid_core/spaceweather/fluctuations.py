"""Realistic day-to-day and storm-time driver fluctuations around a smooth forecast level.

Why
---
A solar-cycle forecast (:mod:`leonid_core.spaceweather.solar_forecast`) predicts a smooth LEVEL:
the 13-month smoothed F10.7 and Ap. Fed to NRLMSISE-00 as it is (daily F10.7 = F81 = the level,
every 3-hourly ap = a smooth Ap), it describes an atmosphere that never meets a solar rotation
(the 27-day modulation of F10.7 by 10-30 %), a flare or a geomagnetic storm (ap 50-400 for hours).
The mean density over fluctuating drivers differs from the density at their mean (Jensen), with
a sign set by the curvature of NRLMSISE-00 in each driver:

* F10.7 / F81: the density at a fixed altitude grows faster than linearly with the exospheric
  temperature, which rises about linearly with the flux, so the density is mildly CONVEX in the
  flux (fluctuations add drag); but the daily-flux term is small beside the F81 term, and F81
  itself hardly fluctuates;
* ap: NRLMSISE-00's geomagnetic term saturates (its g0 function of the 3-hourly ap history), so
  the density is CONCAVE in ap: storms add less than quiet days remove, and fluctuating ap of a
  given mean gives LESS drag than the smooth mean.

Measured on the 90 shared objects with the observed record against copies smoothed to the same
level (``bench/smoothing_bias.py``, bench/README.md "Smoothing bias"): smooth drivers predict the
decay EARLIER, median -3.2 % of the remaining life (-11 d; every object earlier), -2.8 % from
ap and -0.2 % from the flux. So a smooth forecast driver does NOT explain the predictive
scenario's late bias: it hides about 3 % of it.

What
----
For each Monte Carlo case the drivers are the forecast's smooth level multiplied by a
realisation of the observed relative fluctuations, block-bootstrapped from the record BEFORE
the start:

* the pool (:meth:`FluctuationPool.from_history`): every observed day whose 13-month smoothed
  F10.7 ``L`` (standard smoothing of monthly means, interpolated daily), 81-day centred F10.7
  and 13-month smoothed Ap ``L_ap`` are computed from days that ENDED BY THE START (the
  centred windows reach 6 months past a day, so the pool ends about 7 months before the start;
  nothing later is read: the history is cut at the start first). Per day the ratios
  ``r81 = F81 / L``, ``rd = F_daily / L`` (flare-burst rule applied) and per 3-hour interval
  ``rap = ap / L_ap``; blocks of ``BLOCK_DAYS`` = 27 consecutive usable days (one solar
  rotation, so the rotational modulation and multi-day storms stay intact) are the resampling
  unit, binned by their mean level L (``LEVEL_EDGES_SFU``: the fluctuation amplitude and the
  storm rate grow with activity). Each bin's ratios are normalised to mean 1, so the forecast
  level stays the expected value of every driver (the forecast's level is not changed, only
  its distribution in time);
* per case (seeded by the start instant and the case index: the same case gets the same
  realisation in every run and for every dispersion d), block j of the 27-day blocks after the
  start is a uniformly drawn pool block of the bin of that case's forecast level at the block's
  middle (the bin nearest to it when a bin has fewer than ``MIN_BLOCKS_PER_BIN`` blocks);
* NRLMSISE-00's inputs at time t (dt = t - start): ``f107a = F(t) * (1 + w (r81 - 1))``
  with F the smooth forecast's f107a (the level, or with its ``observed-window`` seam the level
  mixed with the observed days of the centred window) and w = min(dt / 81 d, 1) (at the start the
  forecast's f107a is known from the observations: its fluctuation enters as the centred window
  leaves the observed days), ``f107 = F_d(t) * rd(t - 1 d)`` (F_d the smooth forecast's previous
  day's flux; not fluctuated where that day was observed), and the 7-element ap
  history from the realised 3-hourly ap = Ap_level(t) * rap (daily Ap, the interval, 3/6/9 h
  before, the means of 12-33 h and 36-57 h before: NRLMSISE-00's definition).

``case=None`` (the nominal used by :mod:`leonid_core.spaceweather.known_at_start` for the C_B
window's 41 days past the start) stays the smooth forecast. The source keeps the forecast's
2-day step bound: an RK4 step samples the drivers at its start, middle and end, an unbiased
quadrature of the realised drag in expectation over cases (the realisations are random and
the blocks are not aligned with the steps).

Units: F10.7 in sfu, ap in ap units, times UTC MJD.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from leonid_core.spaceweather.climatology import monthly_means, replace_flare_bursts, smooth13
from leonid_core.spaceweather.source import MsisInputs, SpaceWeatherCoverageError, check_coverage
from leonid_core.timeutil import datetime64_to_mjd, mjd_to_iso

__all__ = ["BLOCK_DAYS", "DEFAULT_FLUCTUATIONS", "FLUCTUATION_CHOICES", "FluctuationPool", "FluctuatingForecast",
           "check_fluctuations", "with_fluctuations"]

BLOCK_DAYS = 27
LEVEL_EDGES_SFU = np.array([85.0, 120.0, 160.0])  # bins: < 85, 85-120, 120-160, > 160 sfu
MIN_BLOCKS_PER_BIN = 8
F81_TAPER_DAYS = 81.0
PAD_DAYS = 3  # days before the start mapped too (the 57 h ap history of the first times)
SEED = 20261219
#: the option's values: ``bootstrap`` (this module) or ``none`` (the smooth forecast, the seed's)
FLUCTUATION_CHOICES = ("bootstrap", "none")
#: the product's default (``leonid forecast``, the backtest's predictive scenario): the smooth
#: forecast, the seed's, until fluctuations improve the predictive scenario out of sample
DEFAULT_FLUCTUATIONS = "none"


def check_fluctuations(mode: str) -> str:
    """``mode`` normalised (``bootstrap`` / ``none``); ValueError naming the choices otherwise."""
    m = str(mode).strip().lower()
    if m not in FLUCTUATION_CHOICES:
        raise ValueError(f"unknown driver fluctuations {mode!r}; expected one of {', '.join(FLUCTUATION_CHOICES)}")
    return m


def _daily_smooth13(dates, values):
    """13-month smoothed monthly means of daily ``values``, interpolated linearly to every day
    (NaN where undefined)."""
    mm = monthly_means(dates, values)
    months, sm = smooth13(mm.months, mm.mean_sfu)
    mid = datetime64_to_mjd(months.astype("datetime64[D]")) + 14.5
    ok = np.isfinite(sm)
    day = datetime64_to_mjd(dates) + 0.5
    if ok.sum() < 2:
        return np.full(day.size, np.nan)
    out = np.interp(day, mid[ok], sm[ok], left=np.nan, right=np.nan)
    # only between two defined months with no undefined month between them
    idx = np.searchsorted(mid, day)
    lo, hi = np.clip(idx - 1, 0, mid.size - 1), np.clip(idx, 0, mid.size - 1)
    return np.where(ok[lo] & ok[hi], out, np.nan)


@dataclass(frozen=True)
class FluctuationPool:
    """Relative driver fluctuations of the observed record before ``through_mjd``, in 27-day blocks.

    ``r81`` (n_days,) F81 / L, ``rd`` (n_days,) daily F10.7 / L, ``rap`` (n_days, 8) ap / L_ap,
    each normalised to mean 1 within its level bin; ``block_start`` (n_blocks,) the first day
    index of each usable block, ``block_bin`` its level bin; ``through_mjd`` the end of the last
    day read."""

    r81: np.ndarray
    rd: np.ndarray
    rap: np.ndarray
    block_start: np.ndarray
    block_bin: np.ndarray
    through_mjd: float
    first_day: np.datetime64
    last_day: np.datetime64

    @classmethod
    def from_history(cls, history, start_mjd: float) -> "FluctuationPool":
        """The pool from the days of ``history`` that ended by ``start_mjd`` (nothing later is read)."""
        dates = np.asarray(history.dates, dtype="datetime64[D]")
        ends = datetime64_to_mjd(dates + 1)
        cut = int(np.searchsorted(ends, float(start_mjd), side="right"))
        if cut < 400:
            raise SpaceWeatherCoverageError(
                f"driver fluctuations: fewer than 400 days of {history.source} end by {mjd_to_iso(start_mjd)}")
        # --- from here on only the slices [:cut] exist
        dates = dates[:cut]
        valid = np.ones(cut, bool) if getattr(history, "valid", None) is None else np.asarray(history.valid, bool)[:cut]
        obs = np.asarray(history.observed, bool)[:cut] & valid
        f = np.where(obs, np.asarray(history.f107_obs, float)[:cut], np.nan)
        ap3 = np.where(obs[:, None], np.asarray(history.ap_3h, float)[:cut], np.nan)
        ok = obs & np.isfinite(f) & np.all(np.isfinite(ap3), axis=1)
        f = np.where(ok, f, np.nan)
        good = np.flatnonzero(ok)
        if good.size:
            f[good], _ = replace_flare_bursts(f[good])
        apd = np.where(ok, np.nanmean(np.where(ok[:, None], ap3, 0.0), axis=1), np.nan)
        level = _daily_smooth13(dates, f)
        level_ap = _daily_smooth13(dates, apd)
        # centred 81-day F10.7 over complete windows
        csum = np.concatenate([[0.0], np.cumsum(np.where(ok, f, 0.0))])
        cnt = np.concatenate([[0], np.cumsum(ok)])
        f81 = np.full(cut, np.nan)
        if cut > 81:
            i = np.arange(40, cut - 40)
            n = cnt[i + 41] - cnt[i - 40]
            f81[i] = np.where(n == 81, (csum[i + 41] - csum[i - 40]) / 81.0, np.nan)
        use = ok & np.isfinite(level) & np.isfinite(level_ap) & np.isfinite(f81) & (level_ap > 0)
        r81 = np.where(use, f81 / level, np.nan)
        rd = np.where(use, f / level, np.nan)
        rap = np.where(use[:, None], ap3 / level_ap[:, None], np.nan)
        # blocks: every start day whose BLOCK_DAYS days are all usable (overlapping blocks)
        run = np.concatenate([[0], np.cumsum(use)])
        starts = np.arange(0, cut - BLOCK_DAYS + 1)
        full = (run[starts + BLOCK_DAYS] - run[starts]) == BLOCK_DAYS
        starts = starts[full]
        if starts.size < MIN_BLOCKS_PER_BIN:
            raise SpaceWeatherCoverageError(
                f"driver fluctuations: only {starts.size} usable {BLOCK_DAYS}-day blocks in {history.source} "
                f"before {mjd_to_iso(start_mjd)}")
        lev_sum = np.concatenate([[0.0], np.cumsum(np.where(use, level, 0.0))])
        blk_level = (lev_sum[starts + BLOCK_DAYS] - lev_sum[starts]) / BLOCK_DAYS
        blk_bin = np.searchsorted(LEVEL_EDGES_SFU, blk_level).astype(np.int64)
        day_bin = np.searchsorted(LEVEL_EDGES_SFU, np.where(use, level, 0.0))
        for b in range(LEVEL_EDGES_SFU.size + 1):  # mean 1 per bin: the forecast level stays the mean
            m = use & (day_bin == b)
            if m.any():
                r81[m] /= np.mean(r81[m])
                rd[m] /= np.mean(rd[m])
                rap[m] /= np.mean(rap[m])
        last = int(good[-1]) if good.size else cut - 1
        return cls(r81=r81, rd=rd, rap=rap, block_start=starts.astype(np.int64), block_bin=blk_bin,
                   through_mjd=float(ends[last]), first_day=dates[0], last_day=dates[last])

    def bin_candidates(self) -> list[np.ndarray]:
        """Per level bin the pool blocks drawn for it: its own, or the nearest bin's with enough."""
        nb = LEVEL_EDGES_SFU.size + 1
        own = [self.block_start[self.block_bin == b] for b in range(nb)]
        out = []
        for b in range(nb):
            for dist in range(nb):
                cands = [own[j] for j in (b - dist, b + dist) if 0 <= j < nb and own[j].size >= MIN_BLOCKS_PER_BIN]
                if cands:
                    out.append(max(cands, key=len))
                    break
            else:  # pragma: no cover - the pool has >= MIN_BLOCKS_PER_BIN blocks in all
                out.append(self.block_start)
        return out


class FluctuatingForecast:
    """A forecast source (``base``: :class:`~leonid_core.spaceweather.solar_forecast.ForecastSpaceWeather`)
    with per-case block-bootstrapped driver fluctuations (module docstring). Every other attribute
    (``flux_k``, ``issue``, ``observed``, ``sigma``, ``f107_curve``, ...) is the base's."""

    def __init__(self, base, pool: FluctuationPool, *, seed: int = SEED):
        if pool.through_mjd > base.start_mjd + 1e-9:
            raise ValueError(f"driver fluctuations use data to {mjd_to_iso(pool.through_mjd)}, after the start "
                             f"{mjd_to_iso(base.start_mjd)}")
        self.base = base
        self.pool = pool
        self.seed = int(seed)
        self.max_step_days = base.max_step_days
        self.coverage_mjd = base.coverage_mjd
        t0 = base.start_mjd
        n_days = int(np.ceil(self.coverage_mjd[1] - t0)) + PAD_DAYS + 2
        n_blocks = n_days // BLOCK_DAYS + 1
        mid = t0 - PAD_DAYS + (np.arange(n_blocks) + 0.5) * BLOCK_DAYS
        mid = np.clip(mid, t0, self.coverage_mjd[1] - 1e-6)
        cands = pool.bin_candidates()
        n = base.n_cases
        levels = base._level(np.broadcast_to(mid, (n, n_blocks)), base.flux_k[:, None])
        bins = np.searchsorted(LEVEL_EDGES_SFU, levels)
        starts = np.empty((n, n_blocks), np.int64)
        key = int(round(t0 * 1440.0))  # the start to the minute
        for c in range(n):
            u = np.random.default_rng([self.seed, key, c]).random(n_blocks)
            for b in np.unique(bins[c]):
                m = bins[c] == b
                pool_b = cands[b]
                starts[c, m] = pool_b[np.minimum((u[m] * pool_b.size).astype(np.int64), pool_b.size - 1)]
        self._block_start = starts
        self._rap_flat = np.ascontiguousarray(pool.rap).ravel()

    def __getattr__(self, name):  # everything else is the base forecast's
        if name == "base":
            raise AttributeError(name)
        return getattr(self.base, name)

    @property
    def description(self) -> str:
        p = self.pool
        return (f"{self.base.description}; driver fluctuations block-bootstrapped ({BLOCK_DAYS}-day blocks) "
                f"from the observed record {p.first_day}..{p.last_day}")

    def _src_day(self, day_index: np.ndarray, case: np.ndarray) -> np.ndarray:
        """Pool day of start-relative day ``day_index`` (>= -PAD_DAYS) of each case."""
        i = day_index + PAD_DAYS
        j, off = np.divmod(i, BLOCK_DAYS)
        return self._block_start[case, j] + off

    def msis_inputs(self, mjd_utc, case=None) -> MsisInputs:
        base = self.base
        if case is None:
            return base.msis_inputs(mjd_utc)
        t = np.asarray(mjd_utc, dtype=float)
        check_coverage(t, self.coverage_mjd, "forecast space weather")
        k = base._case_k(case, t.shape)
        c = np.broadcast_to(np.asarray(case), t.shape)
        t0 = base.start_mjd
        dt = t - t0
        day = np.floor(dt).astype(np.int64)
        p = self.pool
        w = np.minimum(dt / F81_TAPER_DAYS, 1.0)
        # the base's f107a / previous-day flux (with its seam: the observed part of the centred window,
        # the observed last day) carry the fluctuations; a previous day that was observed does not
        f107a = base._f107a(t, k) * (1.0 + w * (p.r81[self._src_day(day, c)] - 1.0))
        f107_smooth = base._f107_prev_day(t, k)
        prev_observed = (base.seam != "level") & (t - 1.0 < base.observed.t_obs_mjd)
        f107 = np.where(prev_observed, f107_smooth, f107_smooth * p.rd[self._src_day(day - 1, c)])
        q = np.floor(dt * 8.0).astype(np.int64)  # start-relative 3-hour interval
        vals = np.empty((20,) + t.shape)
        for o in range(20):
            qo = q - o
            d, slot = np.divmod(qo, 8)
            vals[o] = self._rap_flat[self._src_day(d, c) * 8 + slot]
        d0 = self._src_day(day, c)
        daily = p.rap[d0].mean(axis=-1)
        lev_ap = base._interp(base._ap, t)
        ap = np.stack([daily, vals[0], vals[1], vals[2], vals[3], vals[4:12].mean(axis=0),
                       vals[12:20].mean(axis=0)], axis=-1) * lev_ap[..., None]
        return MsisInputs(f107=f107, f107a=f107a, ap=ap)


def with_fluctuations(source, history, mode: str = DEFAULT_FLUCTUATIONS):
    """``source`` (a forecast from its ``start_mjd``) with driver fluctuations ``mode``:
    ``bootstrap`` -> :class:`FluctuatingForecast` from the record before the start, ``none`` ->
    ``source`` unchanged (the smooth forecast)."""
    if check_fluctuations(mode) == "none":
        return source
    return FluctuatingForecast(source, FluctuationPool.from_history(history, source.start_mjd))
