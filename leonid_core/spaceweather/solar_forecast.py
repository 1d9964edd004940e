"""Forecast space weather for the propagator: an MSFC issue, dispersed per Monte Carlo case.

:class:`ForecastSpaceWeather` implements the
:class:`~leonid_core.spaceweather.source.SpaceWeatherSource` protocol, so it plugs
into the propagator exactly like the historical source. It is built from

* the observed history *up to the start date only* (every array is cut at the
  last observed day that ends by ``start_mjd`` before anything else is computed;
  nothing later is kept or read, so a backtest never sees the future),
* one MSFC issue (normally :func:`leonid_core.spaceweather.msfc.select_issue` at the start
  date; an issue not yet published at the start date is refused),
* ``flux_k`` (n_cases,): per-case multiples of sigma (k ~ N(0, 1) in the Monte
  Carlo; ``case=None`` in :meth:`msis_inputs` means k = 0, the nominal).

The F10.7 model, in sfu (t in UTC MJD, t_obs = end of the last observed day):

1. *Issue curve* S(t): the issue's 50 % monthly values placed at mid-month and
   interpolated daily with a PCHIP (monotone piecewise-cubic, C1, no overshoot).
2. *Join to the observations*: the last observed level A_obs = the mean of the
   observed daily F10.7 of the 27 days (``seam="observed-window"``, the default: one solar
   rotation, see below) or the 81 days (``seam="level"``) ending at t_obs. The deviation
   of the true 81-day level from S is modelled as an Ornstein-Uhlenbeck process
   with relaxation time ``relax_days`` (tau) conditioned on its value
   D0 = A_obs - S(t_obs): conditional mean D0 * exp(-(t - t_obs)/tau), conditional
   spread sigma(t) * sqrt(1 - exp(-2 (t - t_obs)/tau)). So every case starts
   exactly at the observed level and the dispersion grows to the issue's sigma.
   (Flare-burst days, daily F10.7 > 400 sfu, are first replaced by the previous
   day, the rule of :class:`leonid_core.spaceweather.history.HistoricalSpaceWeather`.)
   Default tau = 180 days, chosen (with the 81-day A_obs) on weekly start dates 1999-05..2024-12 against
   the observed centred 81-day F10.7 (CelesTrak SW-All, contemporary issues) (mean RMS over 0-365 day leads: 16.9 sfu at
   tau = 180 d, 17.2 at 90 d, 17.4 at 60 d, 17.9 for a permanent offset; the
   plain issue curve had 14.3 sfu RMS at lead 0 against 9.0 with the join).
3. *Dispersion*: sigma from the 5 %/95 % levels assuming normality, z95 = 1.6449.
   The published bands are asymmetric (median (p95 - p50)/(p50 - p5) = 1.32 over
   all 325 issues), so by default (``sigma_mode="split"``) a two-piece normal is
   used: sigma+ = (p95 - p50)/z95 for k > 0, sigma- = (p50 - p5)/z95 for k < 0;
   k = +-1.6449 then reproduces p95 and p5 exactly and the median stays p50.
   ``sigma_mode="symmetric"`` uses the whitepaper's sigma = (p95 - p5)/(2 z95)
   on both sides. Case value = mean + k * sigma_k(t) (sigma_k the side of k).
4. *Beyond the issue's last month* (t_e = its mid-month): the mean historical
   cycle (:mod:`leonid_core.spaceweather.climatology`, built only from observations
   before the start date), phase-continued: the phase at t_e is the time since
   the last cycle minimum of the series (observed 13-month smoothed F10.7 where
   known, then the issue's 50 % curve) divided by the climatology's period. The
   issue's end value and sigma are blended into the climatology with weight
   exp(-(t - t_e)/``end_blend_days``) (default 365 d): mean = clim(phi) +
   w (S_e - clim(phi_e)), sigma = w sigma_e + (1 - w) std_clim(phi), same k.
5. F10.7 is clipped to a floor of ``f107_floor_sfu`` (default 60 sfu: below the
   lowest observed 81-day average since 1957, 65.8 sfu; only unphysical low
   tails of dispersed cases are affected).

MSIS inputs, with ``seam`` (how the forecast joins the last observed days):

* ``seam="level"`` (the original join): ``f107a`` = the case value at t (the forecast is
  already smoother than an 81-day average); ``f107`` (the previous day's daily flux) = the
  case value at max(t - 1 d, t_start), because daily variability is unpredictable at these
  leads and the expected daily value is the smoothed level.
* ``seam="observed-window"`` (default, :data:`DEFAULT_SEAM`): NRLMSISE-00's ``f107a`` is the
  81-day mean CENTRED on the day, so for the first 40 days after the last observed day part of
  its window has already been observed. With D = the day of t, n_o the observed (valid) days of
  D-40..D+40 up to the last observed day, their sum Sigma_o, and n_f the days after it:
  f107a = (Sigma_o + n_f * level(t)) / (n_o + n_f); a case's dispersion enters with the weight
  n_f / (n_o + n_f), which grows from 41/81 at the seam to 1 after 40 days (from there on
  identical to ``level``). The daily ``f107`` of the previous day is observed exactly for the
  first day and persists after it: f107 = level(t - 1 d) + (F_last - level(t_start)) *
  exp(-max(t - t_obs - 1 d, 0) / ``DAILY_PERSISTENCE_DAYS``) (F_last = the last observed
  daily flux, flare rule applied). Why: the join's A_obs is a TRAILING mean, the estimate of
  the centred mean 40 days before t_obs, so the ``level`` seam lags by 40 days in a rising or
  falling phase, while the days that are known are exactly known. The join level A_obs
  (item 2) is the mean of the last 27 days for the same reason: the 81-day trailing mean is
  centred 40 days before t_obs, the 27-day mean (one solar rotation, so the rotational
  modulation still averages out) 13.5 days. Scored on the nominal drivers against the
  observed record (``python bench/forecast_seam.py --method msfc``, 2026-12-21, start dates
  every 14 days 1999-06..2025-02, 667 dates, all cycles): RMSE of f107a at 0-10 / 10-30 /
  30-60 / 60-120 / 120-365 days of lead 9.24 / 10.98 / 13.07 / 15.09 / 18.35 sfu (``level``)
  -> 7.61 / 9.68 / 12.68 / 14.85 / 18.23 (``observed-window``), bias -0.39 .. -2.54 ->
  -0.15 .. -2.48 sfu; the daily f107 at 0-10 days 21.3 -> 16.4 sfu. Ap is not changed. The
  choices were made on a prototype over the same dates: persistence 5 d (2 d: 18.8 sfu at
  0-10 days, 10 d: 16.4 but worse at 10-30 days, 27 d: 17.2); join window 27 d (41 d about
  the same, 54 d between 27 and 81; tau 90 or 365 d instead of 180 worse at some leads). The
  analog source (``--method analog --every-days 28``, 334 dates): f107a RMSE 9.41 / 11.21 /
  13.52 / 15.49 / 17.42 -> 7.70 / 9.85 / 13.05 / 15.22 / 17.34 sfu, daily f107 at 0-10 days
  21.1 -> 16.3 sfu.

Ap: the issue's 50 % Ap curve (PCHIP of the monthly values), joined from the
observed 81-day mean daily Ap at t_obs with the same exponential relaxation
(tau); after the issue's last month it relaxes to 14 with the end blend, and
Ap = 14 exactly from 2042-01-01 (whitepaper). Ap is not dispersed (the 5 % Ap
level is <= 0 in some 2009-10 issues and has no normal interpretation); it is
clipped at 0. The 7-element MSIS ``ap`` array: every element = that daily Ap
(no 3-hourly structure is predictable).

``max_step_days`` = 2: the drivers are smooth -- monthly values joined by a
PCHIP, a 180-day relaxation, a 365-day end blend -- so over 2 days the nominal
changes by < 1 sfu; only in the first days after the start do dispersed cases
open faster (like sqrt(t): 0.15 sigma in the first 2 days), and the Runge-Kutta
steps resolve that. A 1-day step would only cost run time.

Everything is precomputed on a daily grid from the start date to the horizon
(default 100 years) and evaluated by linear interpolation (error < 0.01 sfu for
curves this smooth); evaluation is vectorised over times and cases.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator

from leonid_core.spaceweather.msfc import MsfcIssue, publication_mjd
from leonid_core.spaceweather.climatology import (
    SolarClimatology,
    build_climatology,
    find_cycle_minima,
    monthly_means,
    replace_flare_bursts,
    smooth13,
)
from leonid_core.spaceweather.source import MsisInputs, SpaceWeatherCoverageError, check_coverage
from leonid_core.spaceweather.history import MIN_F107A_DAYS
from leonid_core.timeutil import datetime64_to_mjd, mjd_to_iso, to_mjd

Z95 = 1.6448536269514722  # standard normal 95th percentile
SEAMS = ("observed-window", "level")
DEFAULT_SEAM = "observed-window"
#: e-folding time [days] of the last observed daily F10.7's departure from the level (``seam``
#: "observed-window"; module docstring): 5 d, the best of 2 / 5 / 10 / 27 d over 0-30 days of lead.
DAILY_PERSISTENCE_DAYS = 5.0
HALF_WINDOW_DAYS = 40  # NRLMSISE-00's f107a: the 81 days D-40 .. D+40
#: the ``observed-window`` seam joins the level to the mean of the last 27 observed days (one solar
#: rotation: the shortest window free of the rotational modulation, centred 13.5 days before the last
#: observation instead of the 81-day mean's 40); ``level`` keeps the 81-day mean (module docstring)
JOIN_WINDOW_DAYS = 27
AP_LONG_TERM = 14.0
AP_LONG_TERM_FROM_MJD = float(datetime64_to_mjd(np.datetime64("2042-01-01")))
SIGMA_MODES = ("split", "symmetric")


def issue_sigma(issue: MsfcIssue, mode: str = "split") -> tuple[np.ndarray, np.ndarray]:
    """Per-month (sigma_plus, sigma_minus) [sfu] of an issue's F10.7 under the normal assumption.

    ``split``: ((p95 - p50)/z95, (p50 - p5)/z95); ``symmetric``: both (p95 - p5)/(2 z95).
    """
    if mode == "split":
        return (issue.f107_p95 - issue.f107_p50) / Z95, (issue.f107_p50 - issue.f107_p5) / Z95
    if mode == "symmetric":
        s = (issue.f107_p95 - issue.f107_p5) / (2.0 * Z95)
        return s, s.copy()
    raise ValueError(f"unknown sigma_mode {mode!r}; expected one of {SIGMA_MODES}")


@dataclass(frozen=True)
class ObservedState:
    """What is known at the start: last observed day end and 81-day means (F10.7 [sfu], Ap)."""

    t_obs_mjd: float
    f107_81d_sfu: float
    ap_81d: float
    smoothed_months: np.ndarray  # observed 13-month smoothed F10.7 (datetime64[M])
    smoothed_sfu: np.ndarray
    climatology: SolarClimatology | None
    n_flare_bursts: int = 0  # daily F10.7 > 400 sfu replaced by the previous day (HistoricalSpaceWeather rule)
    #: the last observed day's MJD (its start) and the daily F10.7 [sfu] of the days
    #: last_day - 80 .. last_day (flare rule applied; NaN where not observed)
    last_day_mjd: float = float("nan")
    recent_f107_sfu: np.ndarray | None = None

    def recent_mean_sfu(self, n_days: int) -> float:
        """Mean observed daily F10.7 [sfu] of the last ``n_days`` days to the last observed one
        (the available days; at most ``81 - MIN_F107A_DAYS`` of them missing, as the 81-day mean)."""
        v = self.recent_f107_sfu[-int(n_days):]
        ok = np.isfinite(v)
        if ok.sum() < int(n_days) - (81 - MIN_F107A_DAYS):
            raise SpaceWeatherCoverageError(
                f"forecast space weather: only {int(ok.sum())} of the last {int(n_days)} days before "
                f"{mjd_to_iso(self.t_obs_mjd)} are observed")
        return float(np.mean(v[ok]))


def observed_state(history, start_mjd: float, max_gap_days: float = 5.0, window_days: int = 81,
                   build_clim: bool = True) -> ObservedState:
    """Cut the history at ``start_mjd`` and summarise it (nothing after the cut is read).

    Uses only days flagged observed whose end (day + 1) is <= ``start_mjd``. Raises
    SpaceWeatherCoverageError if the last such day ends more than ``max_gap_days``
    before the start or if more than ``81 - MIN_F107A_DAYS`` (5) of the last ``window_days``
    days are missing (the 81-day means are over the available days, as in
    :class:`~leonid_core.spaceweather.history.HistoricalSpaceWeather`).
    """
    dates = np.asarray(history.dates, dtype="datetime64[D]")
    day_end = datetime64_to_mjd(dates + 1)
    known = np.nonzero(day_end <= start_mjd)[0]
    if known.size == 0:
        raise SpaceWeatherCoverageError(
            f"forecast space weather: the history ({history.source}) starts after {mjd_to_iso(start_mjd)}"
        )
    cut = int(known[-1]) + 1
    # --- from here on only the slices [:cut] exist: nothing after the start is ever read
    dates = dates[:cut]
    day_end = day_end[:cut]
    f = np.asarray(history.f107_obs, dtype=float)[:cut]
    ap = np.asarray(history.ap_daily, dtype=float)[:cut]
    obs = np.asarray(history.observed, dtype=bool)[:cut] & np.isfinite(f) & np.isfinite(ap)
    idx = np.nonzero(obs)[0]
    if idx.size == 0:
        raise SpaceWeatherCoverageError(f"forecast space weather: no observed day before {mjd_to_iso(start_mjd)}")
    last = int(idx[-1])
    t_obs = float(day_end[last])
    if start_mjd - t_obs > max_gap_days:
        raise SpaceWeatherCoverageError(
            f"forecast space weather: the last observed day in {history.source} ends {mjd_to_iso(t_obs)}, "
            f"{start_mjd - t_obs:.1f} days before the start {mjd_to_iso(start_mjd)} (max {max_gap_days} days)"
        )
    lo = last - window_days + 1
    # the 81-day means over the available days, as HistoricalSpaceWeather's f107a: at most
    # 81 - MIN_F107A_DAYS days of the window may be missing (gaps: missing or quarantined rows)
    need = max(1, window_days - (81 - MIN_F107A_DAYS))
    if lo < 0 or int(np.count_nonzero(obs[lo:last + 1])) < need:
        miss = [str(d) for d in dates[max(lo, 0):last + 1][~obs[max(lo, 0):last + 1]]]
        why = (f"the history starts {str(dates[0])}" if lo < 0 else
               f"{len(miss)} day(s) without a usable observed row ({', '.join(miss[:6])}"
               f"{', ...' if len(miss) > 6 else ''}; at most {window_days - need} allowed)")
        raise SpaceWeatherCoverageError(
            f"forecast space weather: the {window_days} days ending {str(dates[last])} in {history.source} "
            f"are not observed enough: {why}"
        )
    f_obs, n_burst = replace_flare_bursts(f[obs])
    f = f.copy()
    f[obs] = f_obs
    win = np.arange(lo, last + 1)[obs[lo:last + 1]]
    recent = np.where(obs[lo:last + 1], f[lo:last + 1], np.nan)
    mm = monthly_means(dates[obs], f_obs)
    months, smoothed = smooth13(mm.months, mm.mean_sfu)
    clim = build_climatology(months, smoothed, built_through_mjd=t_obs) if build_clim else None
    return ObservedState(
        n_flare_bursts=n_burst,
        t_obs_mjd=t_obs,
        f107_81d_sfu=float(np.mean(f[win])),
        ap_81d=float(np.mean(ap[win])),
        smoothed_months=months,
        smoothed_sfu=smoothed,
        climatology=clim,
        last_day_mjd=float(day_end[last] - 1.0),
        recent_f107_sfu=recent,
    )


class ForecastSpaceWeather:
    """MSFC-forecast space weather, batched per case (see module docstring for the model).

    Parameters: ``history`` (SpaceWeatherHistory: dates, f107_obs, ap_daily,
    observed, source), ``issue`` (MsfcIssue), ``start`` (date / ISO / MJD float),
    ``flux_k`` (n_cases,) multiples of sigma. ``climatology`` may be given (it must
    be built from data ending by the start date); by default it is built from the
    history cut at the start. ``publication_rule`` is checked against the issue
    (an issue not yet published at the start is refused), and an issue published
    more than ``max_issue_age_days`` before the start is refused as stale.
    """

    def __init__(
        self,
        history,
        issue: MsfcIssue,
        start,
        flux_k=None,
        *,
        climatology: SolarClimatology | None = None,
        sigma_mode: str = "split",
        relax_days: float = 180.0,
        end_blend_days: float = 365.0,
        f107_floor_sfu: float = 60.0,
        horizon_days: float = 36525.0,
        max_obs_gap_days: float = 5.0,
        publication_rule: str = "next-month",
        max_issue_age_days: float | None = 92.0,
        max_step_days: float = 2.0,
        seam: str = DEFAULT_SEAM,
    ):
        t0 = float(start) if isinstance(start, (float, int, np.floating, np.integer)) else float(to_mjd(start))
        pub = publication_mjd(issue.issue_month, publication_rule)
        if pub > t0:
            raise ValueError(
                f"MSFC issue {issue.name} counts as published from {mjd_to_iso(pub)} (rule {publication_rule!r}), "
                f"after the start {mjd_to_iso(t0)}: a backtest must not use it"
            )
        if max_issue_age_days is not None and t0 - pub > max_issue_age_days:
            raise ValueError(
                f"MSFC issue {issue.name} (published from {mjd_to_iso(pub)}) is {t0 - pub:.0f} days older than the "
                f"start {mjd_to_iso(t0)} (max {max_issue_age_days:g}); update the MSFC cache "
                "(leonid solar-forecast --update-cache) or choose the contemporary issue"
            )
        if sigma_mode not in SIGMA_MODES:
            raise ValueError(f"unknown sigma_mode {sigma_mode!r}; expected one of {SIGMA_MODES}")
        if seam not in SEAMS:
            raise ValueError(f"unknown seam {seam!r}; expected one of {SEAMS}")
        k = np.zeros(1) if flux_k is None else np.atleast_1d(np.asarray(flux_k, dtype=float))
        if k.ndim != 1 or not np.all(np.isfinite(k)):
            raise ValueError("flux_k must be a finite 1-D array (n_cases,)")
        if relax_days <= 0 or end_blend_days <= 0 or horizon_days <= 0:
            raise ValueError("relax_days, end_blend_days and horizon_days must be positive")
        state = observed_state(history, t0, max_gap_days=max_obs_gap_days, build_clim=climatology is None)
        clim = climatology if climatology is not None else state.climatology
        if clim.built_through_mjd > t0 + 1e-9:
            raise ValueError(
                f"the climatology uses data to {mjd_to_iso(clim.built_through_mjd)}, after the start "
                f"{mjd_to_iso(t0)}: a backtest must not see the future"
            )
        self.issue = issue
        self.start_mjd = t0
        self.flux_k = k
        self.sigma_mode = sigma_mode
        self.seam = seam
        self.relax_days = float(relax_days)
        self.end_blend_days = float(end_blend_days)
        self.f107_floor_sfu = float(f107_floor_sfu)
        self.max_step_days = float(max_step_days)
        self.coverage_mjd = (t0, t0 + float(horizon_days))
        self.climatology = clim
        self.observed = state
        self._history_source = str(history.source)
        self._build_grid(state, clim)

    # ------------------------------------------------------------------ construction
    def _build_grid(self, st: ObservedState, clim: SolarClimatology) -> None:
        iss = self.issue
        t0 = self.start_mjd
        n = int(np.ceil(self.coverage_mjd[1] - t0)) + 2
        t = t0 + np.arange(n, dtype=float)
        mid = iss.month_mid_mjd()
        t_e = float(mid[-1])
        if mid[0] > st.t_obs_mjd:
            raise ValueError(f"{iss.name}: first month {iss.first_month} starts after the last observation")
        sp, sm = issue_sigma(iss, self.sigma_mode)
        in_issue = t <= t_e
        ti = np.minimum(t, t_e)
        s_curve = PchipInterpolator(mid, iss.f107_p50)(ti)
        sig_p = np.maximum(PchipInterpolator(mid, sp)(ti), 0.0)
        sig_m = np.maximum(PchipInterpolator(mid, sm)(ti), 0.0)
        ap_curve = PchipInterpolator(mid, iss.ap_p50)(ti)

        # beyond the issue: phase-continued climatology, blended from the issue's end
        phi_e = self._phase_at_issue_end(st, clim, t_e)
        phi = phi_e + (t - t_e) / clim.period_days
        c_mean, c_std = clim.at_phase(phi)
        c_mean_e, c_std_e = clim.at_phase(phi_e)
        w_e = np.exp(-np.maximum(t - t_e, 0.0) / self.end_blend_days)
        beyond = ~in_issue
        s_curve = np.where(beyond, c_mean + w_e * (iss.f107_p50[-1] - c_mean_e), s_curve)
        sig_p = np.where(beyond, w_e * sp[-1] + (1 - w_e) * c_std, sig_p)
        sig_m = np.where(beyond, w_e * sm[-1] + (1 - w_e) * c_std, sig_m)
        ap_curve = np.where(beyond, AP_LONG_TERM + w_e * (iss.ap_p50[-1] - AP_LONG_TERM), ap_curve)

        # join to the observations at t_obs (Ornstein-Uhlenbeck conditioning)
        dt = np.maximum(t - st.t_obs_mjd, 0.0)
        decay = np.exp(-dt / self.relax_days)
        s_obs = float(PchipInterpolator(mid, iss.f107_p50)(st.t_obs_mjd))
        ap_obs = float(PchipInterpolator(mid, iss.ap_p50)(st.t_obs_mjd))
        a_obs = st.f107_81d_sfu if self.seam == "level" else st.recent_mean_sfu(JOIN_WINDOW_DAYS)
        self.join_level_sfu = a_obs
        self.join_offset_sfu = a_obs - s_obs
        mean = s_curve + self.join_offset_sfu * decay
        cond = np.sqrt(np.maximum(1.0 - decay**2, 0.0))
        ap = ap_curve + (st.ap_81d - ap_obs) * decay
        ap = np.where(t >= AP_LONG_TERM_FROM_MJD, AP_LONG_TERM, ap)

        self._t_grid0 = t0
        self._mean = mean
        self._sig_plus = sig_p * cond
        self._sig_minus = sig_m * cond
        self._ap = np.maximum(ap, 0.0)
        if self.seam == "observed-window":
            self._seam_grids(st, t)
        self.issue_end_mjd = t_e
        self.issue_end_phase = phi_e

    def _seam_grids(self, st: ObservedState, t: np.ndarray) -> None:
        """The ``observed-window`` seam (module docstring): per grid time the observed part of the
        centred 81-day window (its weight and mean) and the daily flux's persistence term."""
        n_seam = min(t.size, 2 * HALF_WINDOW_DAYS + 4)  # beyond: no window day observed, weight 1
        day = np.floor(t[:n_seam])
        # window days D-40 .. D+40 as offsets from the oldest recent day (last_day - 80)
        first = st.last_day_mjd - 2 * HALF_WINDOW_DAYS
        offs = (day[:, None] - first + np.arange(-HALF_WINDOW_DAYS, HALF_WINDOW_DAYS + 1)[None, :]).astype(int)
        inside = (offs >= 0) & (offs < st.recent_f107_sfu.size)
        vals = np.where(inside, st.recent_f107_sfu[np.clip(offs, 0, st.recent_f107_sfu.size - 1)], np.nan)
        known = np.isfinite(vals)
        n_f = np.sum(offs >= st.recent_f107_sfu.size, axis=1).astype(float)  # days after the last observed
        n_o = known.sum(axis=1).astype(float)
        w = np.ones(t.size)
        obs_part = np.zeros(t.size)
        w[:n_seam] = n_f / (n_o + n_f)
        obs_part[:n_seam] = np.where(known, vals, 0.0).sum(axis=1) / (n_o + n_f)
        self._fa_weight, self._fa_observed = w, obs_part
        f_last = float(st.recent_f107_sfu[-1])
        dt = np.maximum(t - st.t_obs_mjd - 1.0, 0.0)
        self._f_persist = (f_last - float(self._mean[0])) * np.exp(-dt / DAILY_PERSISTENCE_DAYS)

    def _phase_at_issue_end(self, st: ObservedState, clim: SolarClimatology, t_e: float) -> float:
        """Cycle phase (in [0, 1)) at the issue's last month: time since the last minimum / period."""
        ok = np.isfinite(st.smoothed_sfu)
        obs_m, obs_s = st.smoothed_months[ok], st.smoothed_sfu[ok]
        later = self.issue.months > obs_m[-1]
        months = np.concatenate([obs_m, self.issue.months[later]])
        vals = np.concatenate([obs_s, self.issue.f107_p50[later]])
        full = np.arange(months[0], months[-1] + 1)
        grid = np.full(full.size, np.nan)
        grid[(months - months[0]).astype(int)] = vals
        minima = find_cycle_minima(full, grid)
        if minima.size == 0:
            raise ValueError(f"no solar-cycle minimum found in the observed record + {self.issue.name}")
        last_min = float(datetime64_to_mjd(minima[-1].astype("datetime64[D]")) + 15.0)
        return float(np.mod((t_e - last_min) / clim.period_days, 1.0))

    # ------------------------------------------------------------------ protocol
    @property
    def n_cases(self) -> int:
        return int(self.flux_k.size)

    @property
    def description(self) -> str:
        # a method's issue is named "<method>:<MSFC issue>" (e.g. anchored:2023-11); an MSFC issue as
        # published has no prefix
        method, _, base = self.issue.name.rpartition(":")
        head = f"{method} forecast (MSFC issue {base} corrected)" if method else f"MSFC forecast {self.issue.name}"
        return (
            f"{head} (50 %, sigma {self.sigma_mode}) from {mjd_to_iso(self.start_mjd)}, "
            f"{self.n_cases} case(s); joined to observations ({self._history_source}) to "
            f"{mjd_to_iso(self.observed.t_obs_mjd)} (seam {self.seam}, joined at {self.join_level_sfu:.1f} sfu); mean cycle of {self.climatology.n_cycles} cycles after "
            f"{self.issue.last_month}"
        )

    def _interp(self, arr: np.ndarray, t: np.ndarray) -> np.ndarray:
        x = t - self._t_grid0
        i = np.clip(np.floor(x).astype(np.int64), 0, arr.size - 2)
        fr = x - i
        return arr[i] * (1.0 - fr) + arr[i + 1] * fr

    def _case_k(self, case, shape) -> np.ndarray:
        if case is None:
            return np.zeros(shape)
        c = np.asarray(case)
        if not np.issubdtype(c.dtype, np.integer):
            raise TypeError("case must be an integer array (indices into flux_k)")
        if c.size and (c.min() < 0 or c.max() >= self.n_cases):
            raise IndexError(f"case index out of range: this source has {self.n_cases} case(s)")
        return np.broadcast_to(self.flux_k[c], np.broadcast_shapes(shape, c.shape))

    def _level(self, t: np.ndarray, k: np.ndarray) -> np.ndarray:
        """Case F10.7 level [sfu]: mean + k sigma (sigma above or below), floored."""
        sig = np.where(k >= 0, self._interp(self._sig_plus, t), self._interp(self._sig_minus, t))
        return np.maximum(self._interp(self._mean, t) + k * sig, self.f107_floor_sfu)

    def f107_curve(self, mjd_utc, case=None) -> np.ndarray:
        """Case F10.7 level [sfu] at times ``mjd_utc`` (the f107a MSIS input with ``seam="level"``;
        with ``observed-window`` the f107a input mixes it with the observed days of its window)."""
        t = np.asarray(mjd_utc, dtype=float)
        check_coverage(t, self.coverage_mjd, "forecast space weather")
        return self._level(t, self._case_k(case, t.shape))

    def _f107a(self, t: np.ndarray, k: np.ndarray) -> np.ndarray:
        level = self._level(t, k)
        if self.seam == "level":
            return level
        return np.maximum(self._interp(self._fa_observed, t) + self._interp(self._fa_weight, t) * level,
                          self.f107_floor_sfu)

    def _f107_prev_day(self, t: np.ndarray, k: np.ndarray) -> np.ndarray:
        prev = self._level(np.maximum(t - 1.0, self.start_mjd), k)  # the previous day's level
        if self.seam == "level":
            return prev
        return np.maximum(prev + self._interp(self._f_persist, t), self.f107_floor_sfu)

    def msis_inputs(self, mjd_utc, case=None) -> MsisInputs:
        t = np.asarray(mjd_utc, dtype=float)
        check_coverage(t, self.coverage_mjd, "forecast space weather")
        k = self._case_k(case, t.shape)
        f107a = self._f107a(t, k)
        f107 = self._f107_prev_day(t, k)
        ap = self._interp(self._ap, t)
        shape = f107a.shape
        return MsisInputs(f107=f107, f107a=f107a, ap=np.broadcast_to(ap[..., None], shape + (7,)).copy())

    def sigma(self, mjd_utc) -> tuple[np.ndarray, np.ndarray]:
        """(sigma_plus, sigma_minus) [sfu] of the F10.7 level at times ``mjd_utc`` (after the join taper)."""
        t = np.asarray(mjd_utc, dtype=float)
        check_coverage(t, self.coverage_mjd, "forecast space weather")
        return self._interp(self._sig_plus, t), self._interp(self._sig_minus, t)


def contemporary_forecast(start, flux_k, archive, history, rule: str = "next-month", **kwargs):
    """The forecast source a backtest at ``start`` would have had: the issue published by then.

    ``archive`` (an :class:`~leonid_core.spaceweather.msfc.MsfcArchive`, e.g.
    :func:`leonid_core.io.msfc_files.default_archive`) and ``history`` (the observed
    :class:`~leonid_core.spaceweather.history.SpaceWeatherHistory`, e.g.
    :func:`leonid_core.io.spaceweather_files.latest_history`) are passed in: nothing is read here.
    """
    from leonid_core.spaceweather.msfc import select_issue

    if archive is None or history is None:
        raise TypeError("contemporary_forecast needs the MSFC archive and the observed history (got None)")
    issue = select_issue(archive, start, rule=rule)
    return ForecastSpaceWeather(history, issue, start, flux_k, publication_rule=rule, **kwargs)
