"""``analog``: the anchored MSFC forecast averaged with the phase-analog regression on the observed record.

Why. The anchored forecast (:mod:`leonid_core.spaceweather.anchored`) is MSFC's statistical
cycle model corrected by the recent departure; its 12-month error comes from multi-year
amplitude and timing misses (cycle 23's second peak, cycle 24's late start, cycle 25's fast
rise). The phase-analog regression (:mod:`leonid_core.spaceweather.phase_analog`) forecasts
from what earlier cycles did at the same phase and level, with no MSFC input: its errors are
different, partly independent ones, and it has a past before the first MSFC issue. Averaging
two forecasts with comparable but imperfectly correlated errors lowers the error of either
(Bates and Granger 1969); with only a few cycles to weigh them by, equal weights are the robust
choice (the forecast-combination puzzle: fitted weights rarely beat them out of sample), so the
weight is fixed, not fitted.

The forecast at date t (sfu; L = row month - issue month):

1. The anchored forecast A of the newest MSFC issue published by t (its causal fit at t).
2. The phase-analog smoothed forecast K from the same anchor month m_a (the last completely
   observed month), from the observed record before t.
3. p50 = A + w(L) (K - A), w(L) = ``WEIGHT`` = 1/2 for L <= ``FULL_WEIGHT_LEADS`` = 24 months,
   falling linearly to 0 at ``ZERO_WEIGHT_LEADS`` = 36 months, and 0 where K is undefined (no
   training record: before 1967; beyond its 48-month horizon). Beyond 2-3 years the analog
   regression has no skill (its pre-1999 backcasts and the scored issues alike: at 36 months it
   is worse than the mean cycle that MSFC's long rows follow), so the taper hands the long rows
   back to MSFC's curve; the taper's two leads are an in-sample choice on the scored issues
   (the 12-month score does not depend on it).
4. Band: the two members disagree by K - A, and how far the truth falls from their combination
   grows with that disagreement (a two-member ensemble's spread-skill relation), which MSFC's band
   does not know about: near a solar minimum MSFC's band is a few sfu wide while the analog
   member may already forecast the next rise. So each side's sigma is the MSFC side sigma
   (split normal) and the members' weighted spread added in quadrature,
   sigma'_side = c(L) sqrt(sigma_side^2 + s^2), s = sqrt(w(L) (1 - w(L))) |K - A| (the weighted
   standard deviation of the two members about p50; 0 where K is undefined or w = 0, so beyond
   ``ZERO_WEIGHT_LEADS`` it is MSFC's band rescaled, as anchored's). c(L) = q90(|u|)/1.6449 of
   the standardised residuals u = residual / sqrt(sigma_side^2 + s^2) of this forecast over the
   past issues whose outcomes were observed by t
   (:func:`leonid_core.spaceweather.anchored._scale_by_lead`: same windows, the same
   ``CAL_MIN_ROWS`` and interpolation as anchored). Each past issue's analog member is the one
   made at its own anchor month; its anchored member uses the current gain and decay (as the
   anchored band does), so every residual is of an outcome observed before t. With fewer rows
   than ``CAL_MIN_ROWS`` at a lead, c(L) is interpolated; none at all: c = 1. The spread has no
   free parameter (it is the members' own standard deviation); c(L) rescales it causally.
5. Ap: MSFC's curves unchanged, as anchored.

Scores (``python bench/solar_forecast_scores.py --out DIR``, i.e. ``leonid solar-forecast --score
DIR --method msfc,anchored,analog``, 2026-12-21, all 325 issues each at its publication date, CSSI
record observed to 2026-03-15): RMSE at 6 / 12 / 18 / 24 months 12.1 / 14.4 / 17.3 / 21.6 sfu
against MSFC's 14.4 / 17.0 / 19.7 / 22.9 (12 months: 0.848x; anchored 16.8), 5-95 % coverage
0.92 / 0.91 / 0.89 / 0.88 (MSFC 0.90 / 0.86 / 0.83 / 0.85); by cycle 23 / 24 / 25 at 12 months:
15.8 / 12.4 / 15.7 sfu against MSFC's 19.6 / 12.2 / 20.4. The two members' 12-month errors
correlate +0.61 (each alone 16.8 and 15.6 sfu). Before the spread term (the band MSFC's rescaled,
floored at anchored's) the coverage was 0.91 / 0.89 / 0.83 / 0.78: the analog member forecasts
the next rise while MSFC's band near a minimum is a few sfu wide (2005-2006, 2017-2019).
Weights fitted on the verified past before each date instead of 1/2 (least squares per lead,
with or without shrinkage to 1/2 and forgetting; inverse-MSE weights) scored no better at any
lead 6-24 and worse at 12-24 (12 months: 14.5-15.7 sfu against 14.4; ``python
bench/analog_weights.py``, 2026-12-21), so the weight stays fixed.

Causality: :func:`analog_forecast` cuts the archive and the history at t before anything is
computed; :func:`analog_archive` computes every issue from the whole record masked by when each
value became known; tests check both are the same and that spoiling everything after t changes
nothing.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from leonid_core.spaceweather import anchored as an
from leonid_core.spaceweather.msfc import MsfcArchive, MsfcIssue, select_issue
from leonid_core.spaceweather.phase_analog import PhaseAnalog
from leonid_core.timeutil import mjd_to_iso

METHOD_NAME = "analog"
WEIGHT = 0.5
FULL_WEIGHT_LEADS = 24
ZERO_WEIGHT_LEADS = 36


def analog_weight(lead_months) -> np.ndarray:
    """w(L): ``WEIGHT`` to ``FULL_WEIGHT_LEADS`` months of lead, linear to 0 at ``ZERO_WEIGHT_LEADS``."""
    lead = np.asarray(lead_months, dtype=float)
    ramp = np.clip((ZERO_WEIGHT_LEADS - lead) / (ZERO_WEIGHT_LEADS - FULL_WEIGHT_LEADS), 0.0, 1.0)
    return WEIGHT * ramp


@dataclass(frozen=True)
class AnalogForecast:
    """One analog forecast: the combined issue, the MSFC issue, both members' 50 % rows, the scale."""

    issue: MsfcIssue
    base: MsfcIssue
    at_mjd: float
    anchored: an.AnchoredForecast
    analog_sfu: np.ndarray  # the phase-analog smoothed forecast per row (NaN where undefined)
    n_calibration_rows: int
    note: str = ""

    def describe(self) -> str:
        j = int(np.argmin(np.abs(self.base.lead_months() - 12)))
        k = self.analog_sfu[j]
        return (f"analog forecast at {mjd_to_iso(self.at_mjd)[:10]} from {self.base.name}: at 12 months "
                f"anchored {self.anchored.issue.f107_p50[j]:.1f}, phase analog "
                f"{'undefined' if not np.isfinite(k) else f'{k:.1f}'} sfu, combined {self.issue.f107_p50[j]:.1f} sfu; "
                f"band calibrated on {self.n_calibration_rows} verified rows" + (f"; {self.note}" if self.note else ""))


def _analog_rows(table: an.AnchorTable, pa: PhaseAnalog) -> np.ndarray:
    """The phase-analog forecast of every row of ``table`` from its issue's anchor month (NaN: none)."""
    out = np.full(table.issue.size, np.nan)
    for k, iss in enumerate(table.issues):
        if not np.isfinite(table.departure_sfu[k]):
            continue
        rows = np.flatnonzero(table.issue == k)
        out[rows] = pa.smoothed(pa.index(table.anchor_month[k]), iss.months)
    return out


def _combine(anchored_p50, analog_sfu, lead) -> np.ndarray:
    w = np.where(np.isfinite(analog_sfu), analog_weight(lead), 0.0)
    return anchored_p50 + w * np.where(np.isfinite(analog_sfu), analog_sfu - anchored_p50, 0.0)


def member_spread_sfu(anchored_p50, analog_sfu, lead) -> np.ndarray:
    """s = sqrt(w(L) (1 - w(L))) |K - A| [sfu]: the weighted standard deviation of the two members
    about their combination (module docstring, 4); 0 where the analog member K is undefined."""
    have = np.isfinite(analog_sfu)
    w = np.where(have, analog_weight(lead), 0.0)
    return np.sqrt(w * (1.0 - w)) * np.abs(np.where(have, analog_sfu - anchored_p50, 0.0))


def _calibration(table: an.AnchorTable, fit: an.AnchoredFit, analog_rows: np.ndarray, at_mjd: float):
    """(lead grid, c(L), rows used): the band scale from the verified rows at ``at_mjd`` (module docstring, 4)."""
    rows = an._verified(table, at_mjd)
    max_lead = max(int(table.lead.max()) if table.lead.size else 0, 24)
    grid = np.concatenate([np.arange(-6, 25), np.arange(30, max_lead + 6, 6)]).astype(float)
    if not np.any(rows):
        return grid, np.ones(grid.size), 0
    alead = table.anchor_lead[rows]
    anch = table.base[rows] + fit.gain * table.departure_sfu[table.issue[rows]] * an.smoothed_decay(
        alead, fit.tau_months)
    p50 = _combine(anch, analog_rows[rows], table.lead[rows])
    spread = member_spread_sfu(anch, analog_rows[rows], table.lead[rows])
    resid = table.observed_sfu[rows] - p50
    side = np.where(resid >= 0, table.sig_plus[rows], table.sig_minus[rows])
    u = np.abs(resid) / np.sqrt(side ** 2 + spread ** 2)
    return grid, an._scale_by_lead(table.lead[rows], u, grid), int(rows.sum())


def _make(fc: an.AnchoredForecast, analog_sfu: np.ndarray, grid, scale, n_cal: int, note: str = "") -> AnalogForecast:
    iss = fc.base
    lead = iss.lead_months()
    p50 = _combine(fc.issue.f107_p50, analog_sfu, lead)
    zs = an.Z95 * member_spread_sfu(fc.issue.f107_p50, analog_sfu, lead)
    c = np.interp(lead, grid, scale)
    p95 = p50 + c * np.hypot(iss.f107_p95 - iss.f107_p50, zs)
    p5 = np.minimum(np.maximum(p50 - c * np.hypot(iss.f107_p50 - iss.f107_p5, zs), an.P5_FLOOR_SFU), p50)
    out = replace(iss, name=f"{METHOD_NAME}:{iss.name}", f107_p50=p50, f107_p95=p95, f107_p5=p5)
    if not np.any(np.isfinite(analog_sfu)):
        note = (note + "; " if note else "") + "no phase-analog forecast (record too short): anchored curve"
    return AnalogForecast(out, iss, fc.at_mjd, fc, analog_sfu, n_cal, note)


def analog_forecast(archive: MsfcArchive, history, at_mjd: float, rule: str = "next-month",
                    max_anchor_age_months: int | None = an.MAX_ANCHOR_AGE_MONTHS) -> AnalogForecast:
    """The analog forecast that could have been made at ``at_mjd`` (UTC MJD): archive and history
    are cut at that instant first (as :func:`leonid_core.spaceweather.anchored.anchored_forecast`)."""
    at_mjd = float(at_mjd)
    issues = an.archive_until(archive, at_mjd, rule)
    if not issues:
        raise ValueError(f"analog solar forecast: no MSFC issue was published by {mjd_to_iso(at_mjd)}")
    obs = an.observed_monthly(history, before_mjd=at_mjd)
    base = select_issue(MsfcArchive(issues=issues), at_mjd, rule=rule)
    m_a = an.anchor_month(obs, at_mjd, max_age_months=max_anchor_age_months)
    dep = an.departure_sfu(base, obs, m_a)
    table = an.build_table(issues, obs, rule)
    fit = an.fit_anchored(table, at_mjd)
    fc = an.AnchoredForecast(an.correct_issue(base, obs, dep, m_a, fit), base, at_mjd, dep, m_a, fit)
    pa = PhaseAnalog.from_observed(obs)
    grid, scale, n_cal = _calibration(table, fit, _analog_rows(table, pa), at_mjd)
    return _make(fc, pa.smoothed(pa.index(m_a), base.months), grid, scale, n_cal, fit.note)


def analog_archive(archive: MsfcArchive, history, rule: str = "next-month"):
    """Every issue's analog forecast made at its own publication date -> (MsfcArchive, [AnalogForecast],
    [(issue name, reason)] left out), from one row table masked per date (equal to :func:`analog_forecast`)."""
    obs = an.observed_monthly(history)
    table = an.build_table(archive.issues, obs, rule)
    pa = PhaseAnalog.from_observed(obs)
    rows_k = _analog_rows(table, pa)
    out, forecasts, skipped = [], [], []
    for k, iss in enumerate(table.issues):
        at = float(table.published_mjd[k])
        if not np.isfinite(table.departure_sfu[k]):
            skipped.append((iss.name, "anchor months not observed at its publication date"))
            continue
        m_a, dep = table.anchor_month[k], float(table.departure_sfu[k])
        fit = an.fit_anchored(table, at)
        fc = an.AnchoredForecast(an.correct_issue(iss, obs, dep, m_a, fit), iss, at, dep, m_a, fit)
        grid, scale, n_cal = _calibration(table, fit, rows_k, at)
        af = _make(fc, rows_k[table.issue == k], grid, scale, n_cal, fit.note)
        out.append(af.issue)
        forecasts.append(af)
    return MsfcArchive(issues=tuple(out), quirks={"issues": len(out), "skipped": len(skipped)}), forecasts, skipped


def contemporary_analog_forecast(start, flux_k, archive, history, rule: str = "next-month", **kwargs):
    """The forecast space-weather source of the analog method at ``start`` (date/ISO/MJD); ``archive``
    and ``history`` passed in (nothing is read here). Its ``anchored`` attribute is the
    AnchoredForecast member, ``analog`` the AnalogForecast."""
    from leonid_core.spaceweather.solar_forecast import ForecastSpaceWeather
    from leonid_core.timeutil import to_mjd

    if archive is None or history is None:
        raise TypeError("contemporary_analog_forecast needs the MSFC archive and the observed history (got None)")
    t0 = float(start) if isinstance(start, (float, int, np.floating, np.integer)) else float(to_mjd(start))
    fc = analog_forecast(archive, history, t0, rule=rule)
    src = ForecastSpaceWeather(history, fc.issue, t0, flux_k, publication_rule=rule, **kwargs)
    src.anchored = fc.anchored
    src.analog = fc
    return src
