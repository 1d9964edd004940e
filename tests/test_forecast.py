"""Solar climatology, the MSFC forecast space-weather source, forecast scoring, figures and CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from leonid_core.spaceweather import solar_forecast as forecast

from leonid_core.spaceweather import forecast_scoring

from leonid_core.spaceweather import msfc
from leonid_core.io import msfc_files as msfc_io

from leonid_core.plotting import forecast as plotting_forecast

from leonid_core.spaceweather import climatology as sc
from leonid_core.spaceweather.solar_forecast import Z95, ForecastSpaceWeather, issue_sigma
from leonid_core.spaceweather.history import SpaceWeatherHistory
from leonid_core.spaceweather.source import SpaceWeatherCoverageError, SpaceWeatherSource
from leonid_core.timeutil import datetime64_to_mjd, to_mjd

DATA = Path(__file__).parent / "data" / "msfc"
MJD_UNIX = 40587


# ---------------------------------------------------------------- synthetic history
def synthetic_history(start="1957-10-01", end="2012-12-31", period_yr=11.0, first_min="1964-10-15", seed=3):
    """Daily F10.7 = 70 + 130 sin^2(pi phase) (+ 27-day rotation and noise), Ap = 12 + 4 sin(...)."""
    dates = np.arange(np.datetime64(start), np.datetime64(end) + 1)
    mjd = datetime64_to_mjd(dates)
    phase = (mjd - to_mjd(first_min)) / (period_yr * 365.25)
    rng = np.random.default_rng(seed)
    f = 70 + 130 * np.sin(np.pi * phase) ** 2 + 8 * np.sin(2 * np.pi * mjd / 27.0) + rng.normal(0, 3, mjd.size)
    ap = 12 + 4 * np.sin(2 * np.pi * mjd / 27.0) + rng.normal(0, 1, mjd.size).clip(-3, 3)
    return make_history(dates, f, ap)


def make_history(dates, f, ap, observed=None):
    n = dates.size
    c = np.convolve(f, np.ones(81) / 81, mode="same")
    return SpaceWeatherHistory(
        mjd0=int(dates[0].astype(np.int64)) + MJD_UNIX,
        dates=dates,
        f107_obs=f,
        f107_adj=f,
        f107_obs_ctr81=c,
        f107_obs_lst81=c,
        ap_daily=ap,
        ap_3h=np.repeat(ap[:, None], 8, axis=1),
        observed=np.ones(n, bool) if observed is None else observed,
        source="synthetic",
    )


@pytest.fixture(scope="module")
def hist():
    return synthetic_history()


@pytest.fixture(scope="module")
def may2010():
    return msfc.parse_issue(DATA / "may2010f10.txt")


T0 = to_mjd("2010-06-15")


def trailing_81(h, t0):
    """Independent reference: mean of the 81 daily values of the days before t0."""
    i = int(t0 - h.mjd0)
    return float(np.mean(h.f107_obs[i - 81 : i])), float(np.mean(h.ap_daily[i - 81 : i]))


# ---------------------------------------------------------------- smoothing and climatology
def test_smooth13_matches_the_definition_and_cancels_the_annual_cycle():
    rng = np.random.default_rng(1)
    months = np.arange(np.datetime64("2000-01"), np.datetime64("2006-01"))
    x = rng.normal(100, 20, months.size)
    m, s = sc.smooth13(months, x)
    for j in range(6, months.size - 6):  # (x[-6] + 2 sum x[-5..5] + x[6]) / 24, written out
        ref = (x[j - 6] + 2 * x[j - 5 : j + 6].sum() + x[j + 6]) / 24
        assert s[j] == pytest.approx(ref, rel=1e-12)
    assert np.all(np.isnan(s[:6])) and np.all(np.isnan(s[-6:]))
    k = np.arange(months.size)
    _, s2 = sc.smooth13(months, 150 + 40 * np.sin(2 * np.pi * k / 12 + 0.3) + 0.5 * k)
    np.testing.assert_allclose(s2[6:-6], 150 + 0.5 * k[6:-6], atol=1e-9)  # annual term gone, trend kept
    gap = np.delete(np.arange(months.size), 30)
    _, s3 = sc.smooth13(months[gap], x[gap])
    assert np.all(np.isnan(s3[24:37])) and np.isfinite(s3[23]) and np.isfinite(s3[37])


def test_monthly_means_use_complete_months_only():
    dates = np.arange(np.datetime64("2001-01-01"), np.datetime64("2001-04-01"))
    f = np.arange(dates.size, dtype=float)
    obs = np.ones(dates.size, bool)
    obs[40] = False  # a February day missing
    mm = sc.monthly_means(dates, f, obs)
    assert [str(m) for m in mm.months] == ["2001-01", "2001-03"] and mm.n_incomplete_months == 1
    assert mm.mean_sfu[0] == pytest.approx(15.0) and mm.mean_sfu[1] == pytest.approx(np.mean(f[59:90]))


def test_climatology_recovers_a_synthetic_cycle():
    """Cycles of known period and shape, amplitudes varying per cycle: period, mean and spread recovered."""
    months = np.arange(np.datetime64("1950-01"), np.datetime64("2020-01"))
    mid = msfc.month_mid_mjd(months)
    period = 10.8 * 365.25
    phase = (mid - to_mjd("1952-06-15")) / period
    cycle = np.floor(phase).astype(int)  # -1 .. 6
    amplitudes = np.array([90, 150, 110, 130, 100, 140, 120, 95])
    s = 70 + amplitudes[cycle + 1] * np.sin(np.pi * np.mod(phase, 1.0)) ** 2
    clim = sc.build_climatology(months, s, n_phase=216)
    assert clim.n_cycles == 6  # complete cycles 0..5 (1952-06 .. 2017-03)
    assert clim.period_years == pytest.approx(10.8, abs=0.1)
    used = amplitudes[1:7]
    ref = 70 + used.mean() * np.sin(np.pi * clim.phase) ** 2
    np.testing.assert_allclose(clim.mean_sfu, ref, atol=2.0)
    imax = np.argmin(np.abs(clim.phase - 0.5))
    assert clim.std_sfu[imax] == pytest.approx(np.std(used, ddof=1), rel=0.05)
    mean, _ = clim.at_phase(np.array([0.25, 1.25, -0.75]))  # periodic in phase
    assert mean[0] == pytest.approx(mean[1]) == pytest.approx(mean[2])


REFERENCE_MINIMA = ["1964-10", "1976-03", "1986-09", "1996-08", "2008-12", "2019-12"]  # SIDC sunspot minima


@pytest.fixture(scope="module")
def observed_monthly():
    df = pd.read_csv(DATA / "f107_ap_monthly_observed.csv", comment="#")
    return df["month"].to_numpy(dtype="datetime64[M]"), df["f107_obs_mean_sfu"].to_numpy()


def test_climatology_reproduces_the_historical_mean_cycle(observed_monthly):
    months, means = observed_monthly
    m, s = sc.smooth13(months, means)
    clim = sc.build_climatology(m, s)
    found = [np.datetime64(x) for x in sc.find_cycle_minima(m, s)]
    assert len(found) == len(REFERENCE_MINIMA)
    for f, r in zip(found, REFERENCE_MINIMA):
        assert abs((f - np.datetime64(r, "M")).astype(int)) <= 6  # F10.7 minima within 6 months of SIDC's
    assert 10.5 < clim.period_years < 11.5
    # independent: each complete cycle's time-mean of the smoothed record, averaged over cycles
    mid = msfc.month_mid_mjd(m)
    cycle_means = [np.nanmean(s[(mid >= a) & (mid < b)]) for a, b in zip(clim.cycle_minima_mjd[:-1], clim.cycle_minima_mjd[1:])]
    assert clim.mean_sfu.mean() == pytest.approx(np.mean(cycle_means), abs=1.0)
    assert clim.n_cycles == 5
    # extremes of the mean cycle lie within those of the cycles it was built from
    maxima = clim.stacked_sfu.max(axis=1)
    assert maxima.min() <= clim.mean_sfu.max() <= maxima.max()
    assert clim.mean_sfu[0] == pytest.approx(np.mean(clim.stacked_sfu[:, 0]))
    assert 65 < clim.mean_sfu.min() < 80 and clim.std_sfu[0] < 5  # minima are alike, maxima are not
    assert clim.std_sfu.max() > 20


def test_climatology_uses_only_data_before_the_cut(hist):
    cut = to_mjd("1999-04-01")
    clim = forecast.observed_state(hist, cut).climatology  # what a forecast starting then builds
    assert clim.built_through_mjd <= cut
    assert clim.cycle_minima_mjd.max() < cut
    later = _latest_climatology(hist)
    assert later.n_cycles > clim.n_cycles


def _latest_climatology(hist):
    """The climatology of the whole observed record (built through its last observed day)."""
    end = float(hist.mjd[hist.n_observed - 1]) + 1.0
    return forecast.observed_state(hist, end).climatology


# ---------------------------------------------------------------- sigma
def test_sigma_reproduces_the_5_95_levels(may2010):
    sp, sm = issue_sigma(may2010, "split")
    np.testing.assert_allclose(may2010.f107_p50 + Z95 * sp, may2010.f107_p95, atol=1e-9)
    np.testing.assert_allclose(may2010.f107_p50 - Z95 * sm, may2010.f107_p5, atol=1e-9)
    s, s2 = issue_sigma(may2010, "symmetric")
    np.testing.assert_allclose(2 * Z95 * s, may2010.f107_p95 - may2010.f107_p5, atol=1e-9)
    assert np.array_equal(s, s2)
    from scipy.stats import norm

    assert Z95 == pytest.approx(norm.ppf(0.95), rel=1e-12)


def test_source_reproduces_the_5_50_95_levels_far_from_the_start(hist, may2010):
    """Months >= 8 relaxation times after the start: the join has decayed, the curve is the issue's."""
    src = ForecastSpaceWeather(hist, may2010, T0, np.array([-Z95, 0.0, Z95]))
    mid = may2010.month_mid_mjd()
    sel = (mid > T0 + 8 * src.relax_days) & (mid < src.issue_end_mjd - 1)
    t = mid[sel]
    lo, med, hi = (src.f107_curve(t, np.full(t.shape, c)) for c in range(3))
    np.testing.assert_allclose(med, may2010.f107_p50[sel], atol=0.02)
    np.testing.assert_allclose(hi, may2010.f107_p95[sel], atol=0.05)
    np.testing.assert_allclose(lo, np.maximum(may2010.f107_p5[sel], 60.0), atol=0.05)
    sym = ForecastSpaceWeather(hist, may2010, T0, np.array([-Z95, Z95]), sigma_mode="symmetric")
    half = (may2010.f107_p95[sel] - may2010.f107_p5[sel]) / 2
    np.testing.assert_allclose(sym.f107_curve(t, np.ones(t.shape, int)) - med, half, atol=0.05)


# ---------------------------------------------------------------- the forecast source
def test_is_a_space_weather_source_and_batched(hist, may2010):
    k = np.array([-1.0, 0.0, 0.5, 2.0])
    src = ForecastSpaceWeather(hist, may2010, T0, k)
    assert isinstance(src, SpaceWeatherSource)
    assert 1.0 <= src.max_step_days <= 5.0 and src.coverage_mjd[0] == T0
    t = T0 + np.linspace(0, 3000, 7)
    grid_t = np.broadcast_to(t, (4, 7))
    out = src.msis_inputs(grid_t, np.arange(4)[:, None])
    assert out.f107.shape == out.f107a.shape == (4, 7) and out.ap.shape == (4, 7, 7)
    for c in range(4):  # batch == one case at a time
        one = src.msis_inputs(t, np.full(7, c))
        np.testing.assert_array_equal(out.f107a[c], one.f107a)
    assert np.all(out.ap == out.ap[..., :1])  # every ap element is the daily Ap
    nominal = src.msis_inputs(t)  # case=None -> k = 0
    np.testing.assert_array_equal(nominal.f107a, out.f107a[1])
    assert "may2010f10.txt" in src.description


def test_continuity_at_the_start(hist, may2010):
    k = np.linspace(-3, 3, 7)
    src = ForecastSpaceWeather(hist, may2010, T0, k, seam="level")
    f81, ap81 = trailing_81(hist, T0)
    cases = np.arange(k.size)
    at0 = src.f107_curve(np.full(k.size, T0), cases)
    np.testing.assert_allclose(at0, f81, atol=1e-9)  # every case starts at the observed 81-day mean
    # the default seam: the level starts at the mean of the last 27 observed days (one rotation)
    i = int(T0 - hist.mjd0)
    win = ForecastSpaceWeather(hist, may2010, T0, k)
    np.testing.assert_allclose(win.f107_curve(np.full(k.size, T0), cases), hist.f107_obs[i - 27:i].mean(), atol=1e-9)
    assert src.msis_inputs(np.array([T0])).ap[0, 0] == pytest.approx(ap81, abs=1e-9)
    # continuous: the nominal moves slowly, the spread opens like sqrt(dt) (conditioned OU process)
    step = src.f107_curve(np.full(k.size, T0 + 0.01), cases) - at0
    assert np.max(np.abs(step)) < 0.3
    assert abs(src.f107_curve(np.array([T0 + 0.5]), np.array([3]))[0] - at0[3]) < 0.05
    far = src.f107_curve(np.full(k.size, T0 + 3 * 365.0), cases)
    assert np.ptp(far) > 20  # and the dispersion has opened up


def test_dispersion_is_monotone_in_k(hist, may2010):
    k = np.sort(np.random.default_rng(5).normal(size=25))
    src = ForecastSpaceWeather(hist, may2010, T0, k)
    t = T0 + np.linspace(1, 40 * 365.25, 400)
    vals = src.f107_curve(np.broadcast_to(t, (k.size, t.size)), np.arange(k.size)[:, None])
    d = np.diff(vals, axis=0)
    assert np.all(d >= 0)
    above = vals[:-1] > src.f107_floor_sfu + 1e-9
    assert np.all(d[above] > 0)


def test_never_reads_the_observations_after_the_start(hist, may2010):
    k = np.array([-1.0, 0.0, 1.0])
    i = int(T0 - hist.mjd0)  # first day not yet complete at T0
    f = hist.f107_obs.copy()
    ap = hist.ap_daily.copy()
    f[i:] = 1e4
    ap[i:] = np.nan
    observed = np.arange(hist.ndays) < i + 5  # even 'observed' flags after the start are ignored
    spoiled = make_history(hist.dates, f, ap, observed=observed)
    a = ForecastSpaceWeather(hist, may2010, T0, k)
    b = ForecastSpaceWeather(spoiled, may2010, T0, k)
    t = T0 + np.linspace(0, 60 * 365.25, 500)
    for c in range(3):
        np.testing.assert_array_equal(a.f107_curve(t, np.full(t.shape, c)), b.f107_curve(t, np.full(t.shape, c)))
    np.testing.assert_array_equal(a.msis_inputs(t).ap, b.msis_inputs(t).ap)
    for c in range(3):  # the seam's observed window and daily persistence too
        ia, ib = a.msis_inputs(t, np.full(t.shape, c)), b.msis_inputs(t, np.full(t.shape, c))
        np.testing.assert_array_equal(ia.f107a, ib.f107a)
        np.testing.assert_array_equal(ia.f107, ib.f107)
    assert a.climatology.built_through_mjd <= T0


def test_observed_window_seam(hist, may2010):
    """f107a is NRLMSISE-00's centred 81-day mean: for 40 days part of its window is observed
    (those days exactly, the level for the rest); the previous day's flux is observed on the first
    day and its departure from the level decays over DAILY_PERSISTENCE_DAYS; from 41 days on the
    inputs are the level's, as with seam="level"."""
    k = np.array([-1.5, 0.0, 2.0])
    src = ForecastSpaceWeather(hist, may2010, T0, k)
    lvl = ForecastSpaceWeather(hist, may2010, T0, k, seam="level")
    assert src.seam == forecast.DEFAULT_SEAM == "observed-window"
    i = int(T0 - hist.mjd0)  # first day not observed at T0 (T0 is 00:00 UTC)
    f = hist.f107_obs
    for j in (0, 1, 7, 20, 39, 40):
        t = np.full(k.size, T0 + j)  # a grid node: day i + j exactly
        n_obs = 40 - j
        want = (f[i + j - 40:i].sum() + (81 - n_obs) * src.f107_curve(t, np.arange(k.size))) / 81
        np.testing.assert_allclose(src.msis_inputs(t, np.arange(k.size)).f107a, want, rtol=1e-9)
    far = T0 + np.array([41.0, 45.3, 400.0, 3000.0])
    for c in range(k.size):  # no window day observed any more: the level, as with seam="level"
        cc = np.full(far.shape, c)
        np.testing.assert_allclose(src.msis_inputs(far, cc).f107a, src.f107_curve(far, cc), rtol=1e-12)
        np.testing.assert_allclose(lvl.msis_inputs(far, cc).f107a, lvl.f107_curve(far, cc), rtol=1e-12)
    # the previous day's flux: observed exactly on the first day, for every case
    first = src.msis_inputs(np.full(k.size, T0 + 0.3), np.arange(k.size)).f107
    np.testing.assert_allclose(first, f[i - 1], atol=1e-6)
    gap = f[i - 1] - src.f107_curve(np.array([T0]))[0]
    t = T0 + 1.0 + np.array([0.0, 5.0, 10.0, 200.0])
    extra = src.msis_inputs(t).f107 - src.f107_curve(t - 1.0)
    np.testing.assert_allclose(extra, gap * np.exp(-(t - T0 - 1.0) / forecast.DAILY_PERSISTENCE_DAYS), rtol=1e-6,
                               atol=1e-9)
    with pytest.raises(ValueError, match="unknown seam"):
        ForecastSpaceWeather(hist, may2010, T0, k, seam="centred")


def test_refuses_future_or_stale_issues_and_stale_observations(hist, may2010):
    with pytest.raises(ValueError, match="counts as published from 2010-06-01.*after the start"):
        ForecastSpaceWeather(hist, may2010, to_mjd("2010-05-20"))
    with pytest.raises(ValueError, match="days older than the start"):
        ForecastSpaceWeather(hist, may2010, to_mjd("2011-01-15"))
    short = make_history(hist.dates[: int(T0 - hist.mjd0) - 10], hist.f107_obs[: int(T0 - hist.mjd0) - 10],
                         hist.ap_daily[: int(T0 - hist.mjd0) - 10])
    with pytest.raises(SpaceWeatherCoverageError, match="days before the start 2010-06-15"):
        ForecastSpaceWeather(short, may2010, T0)
    late_clim = _latest_climatology(hist)
    with pytest.raises(ValueError, match="must not see the future"):
        ForecastSpaceWeather(hist, may2010, T0, climatology=late_clim)


def test_coverage_errors_are_named(hist, may2010):
    src = ForecastSpaceWeather(hist, may2010, T0, np.zeros(2), horizon_days=3650)
    with pytest.raises(SpaceWeatherCoverageError, match="no space weather for 2010-06-14"):
        src.msis_inputs(np.array([T0 - 0.5]))
    with pytest.raises(SpaceWeatherCoverageError, match="coverage is 2010-06-15"):
        src.msis_inputs(np.array([T0 + 3650.0]))
    with pytest.raises(SpaceWeatherCoverageError):
        src.msis_inputs(np.array([np.nan]))
    with pytest.raises(IndexError, match="2 case"):
        src.msis_inputs(np.array([T0 + 1]), np.array([2]))
    with pytest.raises(TypeError):
        src.msis_inputs(np.array([T0 + 1]), np.array([0.5]))


def test_beyond_the_issue_climatology_and_ap(hist, may2010):
    src = ForecastSpaceWeather(hist, may2010, T0, np.array([0.0, 1.0]))
    te = src.issue_end_mjd
    near = src.f107_curve(te + np.array([-1.0, 1.0]), np.zeros(2, int))
    assert abs(near[1] - near[0]) < 1.0  # smooth join at the issue's end
    t = te + 20 * src.end_blend_days + np.linspace(0, 3 * src.climatology.period_days, 50)
    mean, std = src.climatology.at_phase(src.issue_end_phase + (t - te) / src.climatology.period_days)
    np.testing.assert_allclose(src.f107_curve(t, np.zeros(t.shape, int)), np.maximum(mean, 60), atol=0.01)
    np.testing.assert_allclose(src.f107_curve(t, np.ones(t.shape, int)), np.maximum(mean + std, 60), atol=0.01)
    ap = src.msis_inputs(np.array([to_mjd("2041-12-31"), to_mjd("2042-01-01"), to_mjd("2060-06-01")])).ap[:, 0]
    assert np.all(ap[1:] == 14.0)
    assert src.msis_inputs(np.array([te + 20 * 365.0])).ap[0, 0] == pytest.approx(14.0, abs=1e-6)


def test_floor_and_previous_day_flux(hist, may2010):
    src = ForecastSpaceWeather(hist, may2010, T0, np.array([-20.0, 0.0]), seam="level")
    t = T0 + np.linspace(0, 20000, 300)
    low = src.f107_curve(t, np.zeros(t.shape, int))
    assert np.all(low >= 60.0) and np.any(low == 60.0)
    tt = T0 + np.array([0.0, 0.4, 1.0, 37.2, 1234.5])
    out = src.msis_inputs(tt, np.ones(tt.shape, int))
    np.testing.assert_allclose(out.f107, src.f107_curve(np.maximum(tt - 1, T0), np.ones(tt.shape, int)))
    np.testing.assert_allclose(out.f107a, src.f107_curve(tt, np.ones(tt.shape, int)))


def test_contemporary_forecast_with_a_given_archive(hist):
    arch = msfc_io.load_archive([DATA])
    src = forecast.contemporary_forecast("2010-06-15", np.zeros(1), archive=arch, history=hist)
    assert src.issue.name == "may2010f10.txt"


# ---------------------------------------------------------------- scoring
def test_scoring_against_known_truth(may2010, tmp_path):
    arch = msfc.MsfcArchive(issues=(may2010,))
    months = np.arange(np.datetime64("2009-01"), np.datetime64("2013-01"))
    obs = np.full(months.size, np.nan)
    pos = (may2010.months - months[0]).astype(int)
    ok = (pos >= 0) & (pos < months.size)
    obs[pos[ok]] = may2010.f107_p50[ok]
    obs[pos[ok][::3]] = may2010.f107_p95[ok][::3] + 1.0  # every third row above the 95 % level
    obs[pos[ok][1]] = np.nan  # one month without an observed smoothed value
    table = forecast_scoring.score_issues(arch, months, obs)
    assert len(table) == ok.sum() - 1
    above = table["above_p95"].to_numpy()
    np.testing.assert_allclose(table.loc[~above, "error_sfu"], 0.0)
    np.testing.assert_allclose(table.loc[above, "error_sfu"], -(table.loc[above, "f107_p95"] - table.loc[above, "f107_p50"] + 1))
    assert not table.loc[above, "inside_5_95"].any() and table.loc[~above, "inside_5_95"].all()
    assert np.all(table.loc[above, "z"] > Z95)
    summ = forecast_scoring.summarise_by_lead(table)
    assert summ["n_rows"].sum() == len(table)
    assert summ.loc[summ["lead_months"] == -6, "calibration_5_95"].item() == 0.0  # row 0 is above p95
    assert table["lead_months"].min() == -6
    for name in ("t.csv", "t.parquet"):
        p = forecast_scoring.write_table(summ, tmp_path / name)
        back = pd.read_csv(p) if name.endswith("csv") else pd.read_parquet(p)
        np.testing.assert_allclose(back["median_abs_error_sfu"], summ["median_abs_error_sfu"])
    with pytest.raises(ValueError, match="unsupported"):
        forecast_scoring.write_table(summ, tmp_path / "t.xlsx")


def test_scoring_real_issues_with_the_real_record(observed_monthly):
    months, means = observed_monthly
    m, s = sc.smooth13(months, means)
    arch = msfc_io.load_archive(include_cache=False)
    table = forecast_scoring.score_issues(arch, m, s)
    summ = forecast_scoring.summarise_by_lead(table).set_index("lead_months")
    # the first row (month M-6) is nearly known when issued; errors grow with lead
    assert summ.loc[-6, "median_abs_error_sfu"] < 2.0
    assert summ.loc[12, "median_abs_error_sfu"] > summ.loc[0, "median_abs_error_sfu"]
    assert 0.6 < summ.loc[12, "calibration_5_95"] <= 1.0


# ---------------------------------------------------------------- figures and CLI
def test_figures_are_written(tmp_path, may2010):
    arch = msfc_io.load_archive([DATA])
    dates = np.arange(np.datetime64("2009-01-01"), np.datetime64("2012-01-01"))
    p = plotting_forecast.plot_msfc_archive(arch, tmp_path / "f6.png", dates, 80 + 0 * dates.astype(float))
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 20_000
    table = forecast_scoring.score_issues(arch, *sc.smooth13(*_monthly(dates)))
    q = plotting_forecast.plot_forecast_scores(forecast_scoring.summarise_by_lead(table), tmp_path / "s.png")
    assert q.read_bytes()[:4] == b"\x89PNG"


def _monthly(dates):
    mm = sc.monthly_means(dates, 90 + 10 * np.sin(np.arange(dates.size) / 200.0))
    return mm.months, mm.mean_sfu


def test_cli_solar_forecast_json(capsys, may2010):
    from flows.cli import main

    rc = main(["solar-forecast", "--at", "2010-06-15", "--json", "--archive-dir", str(DATA), "--method", "msfc"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["issue_month"] == "2010-05" and out["issue_file"] == "may2010f10.txt" and out["method"] == "msfc"
    assert [r["month"] for r in out["next_months"]] == [str(np.datetime64("2010-07") + i) for i in range(12)]
    i0 = int((np.datetime64("2010-07") - may2010.months[0]).astype(int))
    assert [r["f107_p50_sfu"] for r in out["next_months"]] == list(may2010.f107_p50[i0 : i0 + 12])
    rc = main(["solar-forecast", "--at", "2001-01-01", "--archive-dir", str(DATA)])
    assert rc == 0 and "nov2001f10.txt" not in capsys.readouterr().out  # nov 2001 not yet published
    assert main(["solar-forecast", "--at", "1999-01-01", "--archive-dir", str(DATA)]) == 1
