"""The project's own solar-cycle forecast: MSFC's curve anchored to the observed recent level.

Why. An MSFC issue for month M is a statistical cycle model (13-month smoothed F10.7 at
5/50/95 %) whose rows for the months just before and after its publication are themselves
forecasts; by the time it is read, the monthly means of those months are observed. When the
Sun runs above (or below) the curve -- cycle 23 and 25 rising faster than forecast, cycle 24
starting later -- the observed monthly means already depart from the curve, and the departure
persists for a while because the 13-month smoothed flux is a slowly varying (red-noise)
quantity: its autocorrelation decays over months, not days. The forecast error of the 50 %
curve at lead L is therefore partly predictable from the current departure, with a weight
that decays with lead.

The method (sfu throughout; a month is placed at its middle):

1. *Departure* D: at the date t, the anchor month m_a is the last calendar month that ended by
   t and is completely observed (it must be at most 3 months before t's month, otherwise the
   observations are stale: an error). D = mean over the ``N_ANCHOR_MONTHS`` = 3 months
   m_a-2..m_a of (observed monthly mean F10.7 - issue 50 % value of that month). Averaging
   three months (three solar rotations) reduces the 27-day rotational modulation of single
   monthly means (typically 5-15 sfu) by about sqrt(3); flare-burst days (> 400 sfu) are first
   replaced by the previous day, as everywhere else.
2. *Correction*: the forecast of the 13-month smoothed value of month m is the standard 13-month
   smoothing of a monthly level that is the *observed* monthly mean for the months <= m_a
   (they are known: the first row, month M-6, is then the observed smoothed value exactly) and
   p50(j) + g * D * exp(-(j - m_a)/tau) for the months j > m_a: an exponentially decaying
   (first-order autoregressive, i.e. Ornstein-Uhlenbeck) persistence of the departure. In
   closed form F(m) = base(m) + g * D * K(m - m_a; tau) (:func:`base_curve`,
   :func:`smoothed_decay`; K = exp(-d/tau) * sum_k w_k exp(-k/tau) for d >= 7, so the
   correction decays by exp(-1/tau) per month of lead). The gain g (< 1 expected, because D is
   a noisy estimate of the departure of the smoothed flux: regression dilution) and the decay
   constant tau are fitted by least squares
   on *past* issues only: every row (issue i, month m) with lead -6..``FIT_MAX_LEAD`` months
   whose observed 13-month smoothed value was known at t (month m+6 complete, i.e. from the
   1st of month m+7), each past issue with its own departure computed at its own publication
   date. tau is chosen on a logarithmic grid (1..240 months), g in closed form for each tau
   and clipped to [0, 1.5]. The fit uses leads up to 6 months, where the departure carries
   the signal; beyond, the fitted decay carries it on. Out of sample by construction: the forecast at t never sees an
   outcome observed after t. With fewer than ``MIN_TRAINING_ISSUES`` = 12 past issues having
   a verified row, g = 0 and the scale below is 1: the forecast is the base curve with
   MSFC's band (the description says so).
3. *Calibrated spread*: the band keeps MSFC's shape (its split sigma, wider above than below)
   and is rescaled per lead L (= month - issue month): c(L) = q90(|u|) / 1.6449 where
   u = residual / sigma_side over the verified past rows (residual of *this* corrected
   forecast with the current g and tau; sigma_side = MSFC's (p95 - p50)/1.6449 above,
   (p50 - p5)/1.6449 below, floored at 0.5 sfu) with lead within max(2, 10 % of L) months of
   L. So 90 % of the past standardised errors at that lead fell inside the rescaled 5-95 %
   band; calibrated causally (only outcomes observed before t). A lead with fewer than
   ``CAL_MIN_ROWS`` = 240 such rows (about four years of issues) is interpolated between the nearest leads that have them
   (beyond the longest verified lead: that lead's scale); none at all -> 1. c is computed
   monthly to 24 months of lead and every 6 months beyond, linear in between. New band: p95' = F + c (p95 - p50),
   p5' = max(F - c (p50 - p5), 1 sfu).
4. *Ap*: MSFC's Ap curves unchanged (the solar-cycle signal in Ap is weak and MSFC's Ap
   forecast is not the bias this method addresses); the forecast space-weather source then
   joins Ap to the observed 81-day mean exactly as for MSFC
   (:mod:`leonid_core.spaceweather.solar_forecast`).

The result is an :class:`~leonid_core.spaceweather.msfc.MsfcIssue` with the same months and
issue month as the MSFC issue it corrects (name ``anchored:<issue file>``), so the forecast
source (:class:`~leonid_core.spaceweather.solar_forecast.ForecastSpaceWeather`: join to the
81-day observed level, dispersion k*sigma, mean cycle beyond the issue) and the scoring
(:mod:`leonid_core.spaceweather.forecast_scoring`) apply to it unchanged.

Design choices measured over all 325 issues (1999-03..2026-03; an in-sample choice between
five settings, the fitted g, tau and c stay causal). (fit leads <= L, CAL_MIN_ROWS) -> 12-month
RMSE [sfu], 5-95 % coverage over all leads: (36, 40) 16.80, 0.812; (6, 40) 16.78, 0.801;
(6, 120) 16.78, 0.821; (6, 240) 16.78, 0.839 (chosen); (12, 120) 16.85, 0.820.

Causality: :func:`anchored_forecast` cuts the history at t (only days ending by t) and the
archive at t (only issues published by t, by the publication rule of
:mod:`leonid_core.spaceweather.msfc`) before anything is computed. :func:`anchored_archive`
(the scoring over all issues) builds the same row table once from the whole record and
masks it per issue date by the time each number became known; the tests check that both
give identical forecasts.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from leonid_core.spaceweather.climatology import monthly_means, replace_flare_bursts, smooth13
from leonid_core.spaceweather.msfc import MsfcArchive, MsfcIssue, publication_mjd, select_issue
from leonid_core.spaceweather.source import SpaceWeatherCoverageError
from leonid_core.timeutil import datetime64_to_mjd, mjd_to_iso

Z95 = 1.6448536269514722
N_ANCHOR_MONTHS = 3
MAX_ANCHOR_AGE_MONTHS = 3
FIT_MAX_LEAD = 6
TAU_GRID_MONTHS = np.geomspace(1.0, 240.0, 25)
GAIN_MAX = 1.5
MIN_TRAINING_ISSUES = 12
CAL_MIN_ROWS = 240
SIGMA_FLOOR_SFU = 0.5
P5_FLOOR_SFU = 1.0
METHOD_NAME = "anchored"


def _month_start_mjd(months) -> np.ndarray:
    return datetime64_to_mjd(np.asarray(months, dtype="datetime64[M]").astype("datetime64[D]"))


def _month_of(mjd: float) -> np.datetime64:
    """Calendar month containing the instant ``mjd`` (UTC)."""
    day = np.datetime64("1858-11-17") + np.timedelta64(int(np.floor(mjd)), "D")
    return day.astype("datetime64[M]")


@dataclass(frozen=True)
class ObservedMonthly:
    """Observed monthly means and 13-month smoothed F10.7 [sfu] on one consecutive month grid.

    ``monthly_sfu`` is NaN for months not completely observed, ``smoothed_sfu`` NaN where any
    of the 13 months is missing; ``through_mjd`` the end of the last observed day used.
    """

    months: np.ndarray
    monthly_sfu: np.ndarray
    smoothed_sfu: np.ndarray
    through_mjd: float

    def index(self, month) -> int:
        return int((np.datetime64(month, "M") - self.months[0]).astype(int))


def observed_monthly(history, before_mjd: float | None = None) -> ObservedMonthly:
    """Monthly means and smoothed F10.7 from the observed days of ``history`` ending by ``before_mjd``.

    Nothing after ``before_mjd`` is read (the arrays are cut first).
    """
    dates = np.asarray(history.dates, dtype="datetime64[D]")
    day_end = datetime64_to_mjd(dates + 1)
    keep = np.ones(dates.size, bool) if before_mjd is None else day_end <= before_mjd
    dates, day_end = dates[keep], day_end[keep]
    f = np.asarray(history.f107_obs, dtype=float)[keep]
    use = np.asarray(history.observed, dtype=bool)[keep] & np.isfinite(f)
    if not np.any(use):
        raise SpaceWeatherCoverageError(
            f"anchored solar forecast: no observed F10.7 day in {history.source} before "
            f"{mjd_to_iso(before_mjd) if before_mjd is not None else 'the end'}"
        )
    clean, _ = replace_flare_bursts(f[use])
    mm = monthly_means(dates[use], clean)
    months, smoothed = smooth13(mm.months, mm.mean_sfu)
    monthly = np.full(months.size, np.nan)
    monthly[(mm.months - months[0]).astype(int)] = mm.mean_sfu
    return ObservedMonthly(months, monthly, smoothed, float(day_end[use].max()))


def anchor_month(obs: ObservedMonthly, at_mjd: float, n_months: int = N_ANCHOR_MONTHS,
                 max_age_months: int | None = MAX_ANCHOR_AGE_MONTHS) -> np.datetime64:
    """The last month that ended by ``at_mjd`` with it and its ``n_months - 1`` predecessors all
    completely observed; SpaceWeatherCoverageError if that is more than ``max_age_months``
    before the month of ``at_mjd`` (None: any age -- the operational forecast, which reports
    the age of the observations itself; the correction then enters at its decayed weight)."""
    latest = _month_of(at_mjd) - 1  # the month ending at or before the 1st of at's month
    limit = np.inf if max_age_months is None else max_age_months - 1
    i_hi = min(obs.index(latest), obs.months.size - 1)
    for i in range(i_hi, -1, -1):
        if int((latest - obs.months[i]).astype(int)) > limit:
            break
        lo = i - n_months + 1
        if lo >= 0 and np.all(np.isfinite(obs.monthly_sfu[lo:i + 1])):
            return obs.months[i]
    raise SpaceWeatherCoverageError(
        f"anchored solar forecast at {mjd_to_iso(at_mjd)[:10]}: no {n_months} completely observed months "
        f"ending within {max_age_months} months before {_month_of(at_mjd)} "
        f"(observations end {mjd_to_iso(obs.through_mjd)[:10]})"
    )


def departure_sfu(issue: MsfcIssue, obs: ObservedMonthly, m_a, n_months: int = N_ANCHOR_MONTHS) -> float:
    """Mean of (observed monthly mean - issue 50 %) over the months m_a-n+1 .. m_a."""
    months = np.datetime64(m_a, "M") - np.arange(n_months)[::-1]
    j = (months - issue.months[0]).astype(int)
    if j.min() < 0 or j.max() >= issue.months.size:
        raise ValueError(f"{issue.name}: anchor months {months[0]}..{months[-1]} are outside its rows")
    io = (months - obs.months[0]).astype(int)
    vals = obs.monthly_sfu[io]
    if not np.all(np.isfinite(vals)):
        raise SpaceWeatherCoverageError(f"anchored solar forecast: months {months[0]}..{months[-1]} not all observed")
    return float(np.mean(vals - issue.f107_p50[j]))


_W13 = np.array([1.0] + [2.0] * 11 + [1.0]) / 24.0  # the standard 13-month smoothing weights
_K13 = np.arange(-6, 7)


def base_curve(issue: MsfcIssue, obs: ObservedMonthly, m_a) -> np.ndarray:
    """The 13-month smoothing, at every row month, of the monthly level known at the anchor:
    observed monthly means for months <= m_a, the issue's 50 % value after; beyond the issue's
    first and last rows the 50 % curve is continued linearly (from its two end rows), so a
    straight curve is reproduced exactly. A month <= m_a without a complete observed mean takes
    the issue's value."""
    m_a = np.datetime64(m_a, "M")
    ext = issue.months[0] - 6 + np.arange(issue.months.size + 12)
    p = np.asarray(issue.f107_p50, dtype=float)
    x = (ext - issue.months[0]).astype(int)
    n = p.size
    level = np.where(x < 0, p[0] + x * (p[1] - p[0]),
                     np.where(x >= n, p[-1] + (x - n + 1) * (p[-1] - p[-2]), p[np.clip(x, 0, n - 1)]))
    level = np.maximum(level, P5_FLOOR_SFU)
    io = (ext - obs.months[0]).astype(int)
    past = (ext <= m_a) & (io >= 0) & (io < obs.months.size)
    o = np.full(ext.size, np.nan)
    o[past] = obs.monthly_sfu[io[past]]
    level = np.where(np.isfinite(o), o, level)
    return np.lib.stride_tricks.sliding_window_view(level, 13) @ _W13


def smoothed_decay(anchor_lead, tau_months) -> np.ndarray:
    """K(d; tau) = sum_k w_k [d + k > 0] exp(-(d + k)/tau): the 13-month smoothing, at anchor lead d,
    of a monthly departure that is 1 at the anchor and decays as exp(-months/tau) after it (and
    is 0 in the observed months). Broadcasts d (...,) against tau (...)."""
    d = np.asarray(anchor_lead, dtype=float)[..., None] + _K13
    tau = np.asarray(tau_months, dtype=float)[..., None]
    return np.sum(_W13 * np.where(d > 0, np.exp(-np.maximum(d, 0.0) / tau), 0.0), axis=-1)


# ----------------------------------------------------------------------------- row table
@dataclass(frozen=True)
class AnchorTable:
    """Every row (issue, month) of a set of issues, with what each past issue knew and what happened.

    Per issue (n_issues,): ``published_mjd``, ``anchor_month`` (datetime64[M]) and ``departure_sfu``
    (NaN when its anchor months were not observed). Per row: ``issue`` (index), ``lead`` (month -
    issue month), ``anchor_lead`` (month - anchor month), ``base`` (:func:`base_curve`: the smoothing of
    the observed months and the uncorrected 50 % curve), ``sig_plus``, ``sig_minus``
    (MSFC's split sigma, floored), ``observed_sfu`` (13-month smoothed, NaN if unknown) and
    ``known_mjd`` (when that value became known: the 1st of month + 7).
    """

    issues: tuple[MsfcIssue, ...]
    published_mjd: np.ndarray
    anchor_month: np.ndarray
    departure_sfu: np.ndarray
    issue: np.ndarray
    lead: np.ndarray
    anchor_lead: np.ndarray
    base: np.ndarray
    sig_plus: np.ndarray
    sig_minus: np.ndarray
    observed_sfu: np.ndarray
    known_mjd: np.ndarray


def build_table(issues, obs: ObservedMonthly, rule: str = "next-month") -> AnchorTable:
    """The row table of ``issues`` against ``obs`` (each issue's departure at its publication date)."""
    issues = tuple(issues)
    pub = np.array([publication_mjd(i.issue_month, rule) for i in issues], dtype=float)
    anchors, deps = [], []
    cols: dict[str, list] = {k: [] for k in ("issue", "lead", "anchor_lead", "base", "sp", "sm", "obs", "known")}
    for k, iss in enumerate(issues):
        try:
            m_a = anchor_month(obs, pub[k])
            d = departure_sfu(iss, obs, m_a)
        except (SpaceWeatherCoverageError, ValueError):
            m_a, d = iss.issue_month, np.nan  # not usable as training (counted by the fit)
        base = base_curve(iss, obs, m_a) if np.isfinite(d) else np.array(iss.f107_p50, dtype=float)
        anchors.append(m_a)
        deps.append(d)
        io = (iss.months - obs.months[0]).astype(int)
        inside = (io >= 0) & (io < obs.months.size)
        val = np.full(iss.months.size, np.nan)
        val[inside] = obs.smoothed_sfu[io[inside]]
        cols["issue"].append(np.full(iss.months.size, k))
        cols["lead"].append(iss.lead_months())
        cols["anchor_lead"].append((iss.months - m_a).astype(int))
        cols["base"].append(base)
        cols["sp"].append(np.maximum((iss.f107_p95 - iss.f107_p50) / Z95, SIGMA_FLOOR_SFU))
        cols["sm"].append(np.maximum((iss.f107_p50 - iss.f107_p5) / Z95, SIGMA_FLOOR_SFU))
        cols["obs"].append(val)
        cols["known"].append(_month_start_mjd(iss.months + 7))
    cat = {k: np.concatenate(v) if v else np.zeros(0) for k, v in cols.items()}
    return AnchorTable(
        issues=issues, published_mjd=pub, anchor_month=np.array(anchors, dtype="datetime64[M]"),
        departure_sfu=np.array(deps, dtype=float), issue=cat["issue"].astype(np.int64),
        lead=cat["lead"].astype(np.int64), anchor_lead=cat["anchor_lead"].astype(np.int64), base=cat["base"],
        sig_plus=cat["sp"], sig_minus=cat["sm"], observed_sfu=cat["obs"], known_mjd=cat["known"],
    )


# ----------------------------------------------------------------------------- the causal fit
@dataclass(frozen=True)
class AnchoredFit:
    """Gain g, decay constant tau [months] and the per-lead sigma scale fitted on data known at ``at_mjd``."""

    at_mjd: float
    gain: float
    tau_months: float
    n_training_issues: int
    n_training_rows: int
    scale_leads: np.ndarray
    sigma_scale: np.ndarray
    note: str = ""

    def correction_weight(self, anchor_lead) -> np.ndarray:
        """g * K(d; tau) (:func:`smoothed_decay`): the fraction of the departure D added to the
        smoothed forecast at anchor lead d [months]."""
        return self.gain * smoothed_decay(anchor_lead, self.tau_months)

    def scale_at(self, lead) -> np.ndarray:
        """Sigma scale c(L) at row leads ``lead`` [months] (nearest tabulated lead outside the table)."""
        lead = np.asarray(lead, dtype=float)
        return np.interp(lead, self.scale_leads, self.sigma_scale)


def _verified(table: AnchorTable, at_mjd: float) -> np.ndarray:
    """Rows whose outcome was known at ``at_mjd``, of issues published by then with a departure."""
    ok_issue = (table.published_mjd <= at_mjd) & np.isfinite(table.departure_sfu)
    return ok_issue[table.issue] & (table.known_mjd <= at_mjd) & np.isfinite(table.observed_sfu)


def fit_anchored(table: AnchorTable, at_mjd: float) -> AnchoredFit:
    """Fit g, tau and the sigma scale on the rows of ``table`` verified by ``at_mjd`` (module docstring)."""
    rows = _verified(table, at_mjd)
    n_iss = int(np.unique(table.issue[rows]).size)
    max_lead = max(int(table.lead.max()) if table.lead.size else 0, 24)
    lead_grid = np.concatenate([np.arange(-6, 25), np.arange(30, max_lead + 6, 6)])  # monthly to 2 yr, then 6-monthly
    if n_iss < MIN_TRAINING_ISSUES:
        return AnchoredFit(float(at_mjd), 0.0, float(TAU_GRID_MONTHS[0]), n_iss, int(rows.sum()),
                           lead_grid.astype(float), np.ones(lead_grid.size),
                           note=f"only {n_iss} past issue(s) verified (< {MIN_TRAINING_ISSUES}): MSFC unchanged")
    err = table.observed_sfu[rows] - table.base[rows]
    dep = table.departure_sfu[table.issue[rows]]
    alead = table.anchor_lead[rows]
    lead = table.lead[rows]
    fitrows = lead <= FIT_MAX_LEAD
    kern = _kernel_table(int(alead.min()), int(alead.max()))  # (n_tau, n_d)
    x = dep[fitrows][None, :] * kern[:, alead[fitrows] - int(alead.min())]
    e = err[fitrows]
    sxx = np.einsum("ij,ij->i", x, x)
    gain = np.clip(np.where(sxx > 0, x @ e / np.where(sxx > 0, sxx, 1.0), 0.0), 0.0, GAIN_MAX)
    sse = np.sum((e[None, :] - gain[:, None] * x) ** 2, axis=1)
    best = int(np.argmin(sse))
    g, tau = float(gain[best]), float(TAU_GRID_MONTHS[best])
    resid = err - g * dep * kern[best, alead - int(alead.min())]
    side = np.where(resid >= 0, table.sig_plus[rows], table.sig_minus[rows])
    u = np.abs(resid) / side
    scale = _scale_by_lead(lead, u, lead_grid)
    return AnchoredFit(float(at_mjd), g, tau, n_iss, int(rows.sum()), lead_grid.astype(float), scale)


def _kernel_table(d_min: int, d_max: int) -> np.ndarray:
    """smoothed_decay for every tau of the grid and every integer anchor lead d_min..d_max."""
    return smoothed_decay(np.arange(d_min, d_max + 1)[None, :], TAU_GRID_MONTHS[:, None])


def _scale_by_lead(lead: np.ndarray, u: np.ndarray, lead_grid: np.ndarray) -> np.ndarray:
    """c(L) = q90(|u|)/z95 over rows within max(2, 0.1|L|) months of L; leads without enough rows are
    interpolated linearly between the nearest leads that have them (nearest beyond the ends)."""
    order = np.argsort(lead, kind="stable")
    ls, us = lead[order], u[order]
    out = np.full(lead_grid.size, np.nan)
    for k, L in enumerate(lead_grid):
        w = max(2, int(round(0.1 * abs(L))))
        a, b = np.searchsorted(ls, L - w, "left"), np.searchsorted(ls, L + w, "right")
        if b - a >= CAL_MIN_ROWS:
            out[k] = np.quantile(us[a:b], 0.90) / Z95
    good = np.isfinite(out)
    if not np.any(good):
        return np.ones(lead_grid.size)
    return np.interp(lead_grid, lead_grid[good], out[good])  # linear between, nearest beyond


# ----------------------------------------------------------------------------- the forecast
@dataclass(frozen=True)
class AnchoredForecast:
    """One anchored forecast: the corrected issue, the MSFC issue it corrects, D, m_a and the fit."""

    issue: MsfcIssue
    base: MsfcIssue
    at_mjd: float
    departure_sfu: float
    anchor_month: np.datetime64
    fit: AnchoredFit

    def describe(self) -> str:
        f = self.fit
        txt = (f"anchored forecast at {mjd_to_iso(self.at_mjd)[:10]}: {self.base.name} + {f.gain:.2f} x "
               f"D={self.departure_sfu:+.1f} sfu (months to {self.anchor_month}) x exp(-lead/{f.tau_months:.1f} mo); "
               f"fitted on {f.n_training_issues} past issues ({f.n_training_rows} verified rows)")
        return txt + (f"; {f.note}" if f.note else "")


def correct_issue(issue: MsfcIssue, obs: ObservedMonthly, departure: float, m_a, fit: AnchoredFit) -> MsfcIssue:
    """The corrected issue (module docstring, steps 2-3); same months, issue month and Ap."""
    w = fit.correction_weight((issue.months - np.datetime64(m_a, "M")).astype(int))
    p50 = base_curve(issue, obs, m_a) + w * float(departure)
    c = fit.scale_at(issue.lead_months())
    p95 = p50 + c * (issue.f107_p95 - issue.f107_p50)
    p5 = np.maximum(p50 - c * (issue.f107_p50 - issue.f107_p5), P5_FLOOR_SFU)
    return replace(issue, name=f"{METHOD_NAME}:{issue.name}", f107_p50=p50, f107_p95=p95,
                   f107_p5=np.minimum(p5, p50))


def archive_until(archive: MsfcArchive, at_mjd: float, rule: str = "next-month") -> tuple[MsfcIssue, ...]:
    """The issues published by ``at_mjd`` (nothing later is kept)."""
    pub = publication_mjd(archive.issue_months, rule) if len(archive) else np.zeros(0)
    return tuple(i for i, p in zip(archive.issues, np.atleast_1d(pub)) if p <= at_mjd)


def anchored_forecast(archive: MsfcArchive, history, at_mjd: float, rule: str = "next-month",
                      max_anchor_age_months: int | None = MAX_ANCHOR_AGE_MONTHS) -> AnchoredForecast:
    """The anchored forecast that could have been made at ``at_mjd`` (UTC MJD): the history and
    the archive are cut at that instant before anything else is computed. The anchor months
    must end within ``max_anchor_age_months`` of ``at_mjd`` (:func:`anchor_month`) and lie
    within the issue's rows (its first row is its month - 6)."""
    at_mjd = float(at_mjd)
    issues = archive_until(archive, at_mjd, rule)
    if not issues:
        raise ValueError(f"anchored solar forecast: no MSFC issue was published by {mjd_to_iso(at_mjd)}")
    obs = observed_monthly(history, before_mjd=at_mjd)
    base = select_issue(MsfcArchive(issues=issues), at_mjd, rule=rule)
    m_a = anchor_month(obs, at_mjd, max_age_months=max_anchor_age_months)
    dep = departure_sfu(base, obs, m_a)
    fit = fit_anchored(build_table(issues, obs, rule), at_mjd)
    return AnchoredForecast(correct_issue(base, obs, dep, m_a, fit), base, at_mjd, dep, m_a, fit)


def anchored_archive(archive: MsfcArchive, history, rule: str = "next-month"):
    """Every issue's anchored forecast made at its own publication date -> (MsfcArchive, [AnchoredForecast]).

    One row table from the whole record, masked per date by when each value became known
    (equal to :func:`anchored_forecast` at each date; tested). Issues whose anchor months
    were not observed at their date are left out and returned as (issue name, reason) in
    the third element.
    """
    obs = observed_monthly(history)
    table = build_table(archive.issues, obs, rule)
    out, forecasts, skipped = [], [], []
    for k, iss in enumerate(table.issues):
        at = float(table.published_mjd[k])
        if not np.isfinite(table.departure_sfu[k]):
            try:  # only to name the reason
                departure_sfu(iss, obs, anchor_month(obs, at))
                reason = "departure not computable"
            except (SpaceWeatherCoverageError, ValueError) as exc:
                reason = str(exc)
            skipped.append((iss.name, reason))
            continue
        m_a, dep = table.anchor_month[k], float(table.departure_sfu[k])
        fit = fit_anchored(table, at)
        fc = AnchoredForecast(correct_issue(iss, obs, dep, m_a, fit), iss, at, dep, m_a, fit)
        out.append(fc.issue)
        forecasts.append(fc)
    return MsfcArchive(issues=tuple(out), quirks={"issues": len(out), "skipped": len(skipped)}), forecasts, skipped


def contemporary_anchored_forecast(start, flux_k, archive, history, rule: str = "next-month", **kwargs):
    """The forecast space-weather source of the anchored method at ``start`` (date/ISO/MJD).

    ``archive`` (MsfcArchive) and ``history`` (the observed SpaceWeatherHistory) are passed in,
    as for :func:`leonid_core.spaceweather.solar_forecast.contemporary_forecast`: nothing is read here.
    """
    from leonid_core.spaceweather.solar_forecast import ForecastSpaceWeather
    from leonid_core.timeutil import to_mjd

    if archive is None or history is None:
        raise TypeError("contemporary_anchored_forecast needs the MSFC archive and the observed history (got None)")
    t0 = float(start) if isinstance(start, (float, int, np.floating, np.integer)) else float(to_mjd(start))
    fc = anchored_forecast(archive, history, t0, rule=rule)
    src = ForecastSpaceWeather(history, fc.issue, t0, flux_k, publication_rule=rule, **kwargs)
    src.anchored = fc
    return src
