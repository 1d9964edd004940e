"""The anchored solar-cycle forecast: analytic limits, recovery of a known decay, calibration, causality, CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from leonid_core.spaceweather import anchored as an
from leonid_core.spaceweather import forecast_methods as fm
from leonid_core.spaceweather import forecast_scoring as fs
from leonid_core.spaceweather import msfc
from leonid_core.io.msfc_files import load_archive
from leonid_core.io.spaceweather_files import latest_history
from leonid_core.spaceweather.history import SpaceWeatherHistory
from leonid_core.timeutil import to_mjd
from causality_helpers import spoil_history_after, spoil_issues_after

DATA = Path(__file__).parent / "data" / "msfc"
MJD_UNIX = 40587
Z95 = an.Z95


# ---------------------------------------------------------------- synthetic worlds
def monthly_constant_history(months, level_sfu, ap=10.0):
    """Daily F10.7 constant within each month at ``level_sfu`` (so monthly means are exact)."""
    days = np.arange(months[0].astype("datetime64[D]"), (months[-1] + 1).astype("datetime64[D]"))
    idx = (days.astype("datetime64[M]") - months[0]).astype(int)
    f = np.asarray(level_sfu, dtype=float)[idx]
    n = days.size
    return SpaceWeatherHistory(
        mjd0=int(days[0].astype(np.int64)) + MJD_UNIX, dates=days, f107_obs=f, f107_adj=f, f107_obs_ctr81=f,
        f107_obs_lst81=f, ap_daily=np.full(n, ap), ap_3h=np.full((n, 8), ap), observed=np.ones(n, bool),
        source="synthetic monthly-constant",
    )


def make_issue(month, p50, p95_minus=10.0, p50_minus_p5=8.0, first_offset=-6):
    """An MsfcIssue for ``month`` whose rows start at month - 6 and carry ``p50`` (array)."""
    m = np.datetime64(month, "M")
    months = m + first_offset + np.arange(len(p50))
    p50 = np.asarray(p50, dtype=float)
    return msfc.MsfcIssue(
        name=f"{str(m).replace('-', '')}f10.txt", issue_month=m, months=months, f107_p95=p50 + p95_minus,
        f107_p50=p50, f107_p5=p50 - p50_minus_p5, ap_p95=np.full(p50.size, 20.0), ap_p50=np.full(p50.size, 12.0),
        ap_p5=np.full(p50.size, 5.0),
    )


GRID = np.arange(np.datetime64("1990-01"), np.datetime64("2030-01"))
TRUTH = 100.0 + 0.05 * np.arange(GRID.size)  # linear in month index: its 13-month smoothing is itself
ISSUE_MONTHS = np.arange(np.datetime64("1995-01"), np.datetime64("2020-01"))
N_ROWS = 67  # M-6 .. M+60


def truth_at(months):
    return TRUTH[(months - GRID[0]).astype(int)]


@pytest.fixture(scope="module")
def linear_history():
    return monthly_constant_history(GRID[GRID < np.datetime64("2021-01")], TRUTH[GRID < np.datetime64("2021-01")])


# ---------------------------------------------------------------- analytic limits
def test_a_forecast_equal_to_the_truth_stays_unchanged(linear_history):
    arch = msfc.MsfcArchive(issues=tuple(make_issue(m, truth_at(m - 6 + np.arange(N_ROWS))) for m in ISSUE_MONTHS))
    at = msfc.publication_mjd("2012-05")
    fc = an.anchored_forecast(arch, linear_history, at)
    assert fc.base.issue_month == np.datetime64("2012-05") and fc.anchor_month == np.datetime64("2012-05")
    assert fc.departure_sfu == pytest.approx(0.0, abs=1e-9)
    assert fc.fit.n_training_issues >= an.MIN_TRAINING_ISSUES
    np.testing.assert_allclose(fc.issue.f107_p50, fc.base.f107_p50, atol=1e-9)
    np.testing.assert_array_equal(fc.issue.ap_p50, fc.base.ap_p50)
    assert fc.issue.name == "anchored:" + fc.base.name and fc.issue.issue_month == fc.base.issue_month


def test_correction_decays_with_lead_as_specified():
    tau = 9.0
    d = np.arange(-10, 80)
    k = an.smoothed_decay(d, tau)
    assert np.all(k[d <= -6] == 0.0)  # a month whose whole 13-month window is observed is not corrected
    beyond = d >= 7  # the whole 13-month window after the anchor: a pure exponential in lead
    np.testing.assert_allclose(k[beyond][1:] / k[beyond][:-1], np.exp(-1.0 / tau), rtol=1e-12)
    w = np.array([1.0] + [2.0] * 11 + [1.0]) / 24.0
    np.testing.assert_allclose(k[d == 7], np.exp(-7 / tau) * np.sum(w * np.exp(-np.arange(-6, 7) / tau)))
    # rises while more of the 13-month window lies after the anchor, then only decays
    peak = int(d[np.argmax(k)])
    assert 0 <= peak <= 6
    assert np.all(np.diff(k[(d >= -6) & (d <= peak)]) > 0) and np.all(np.diff(k[d >= peak]) < 0)
    fit = an.AnchoredFit(0.0, 0.7, tau, 20, 100, np.array([-6.0, 60.0]), np.ones(2))
    np.testing.assert_allclose(fit.correction_weight(d), 0.7 * k)


def test_the_fit_recovers_a_known_gain_and_decay(linear_history):
    """Issues biased by A_M exp(-(m - M)/tau) after their month (A_M known from the months before):
    the least-squares fit over past issues finds g = 1 and the true tau, and the corrected
    forecast of a later issue is the truth at every lead."""
    tau_true = float(an.TAU_GRID_MONTHS[14])
    rng = np.random.default_rng(5)
    issues = []
    for m in ISSUE_MONTHS:
        months = m - 6 + np.arange(N_ROWS)
        a = rng.uniform(-15, 15)
        lag = (months - m).astype(int)
        bias = np.where(lag <= 0, a, a * np.exp(-np.maximum(lag, 0) / tau_true))
        issues.append(make_issue(m, truth_at(months) - bias))
    arch = msfc.MsfcArchive(issues=tuple(issues))
    fc = an.anchored_forecast(arch, linear_history, msfc.publication_mjd("2015-03"))
    assert fc.fit.gain == pytest.approx(1.0, abs=1e-9)
    assert fc.fit.tau_months == pytest.approx(tau_true, rel=1e-12)
    truth = truth_at(fc.issue.months)
    np.testing.assert_allclose(fc.issue.f107_p50[:-6], truth[:-6], atol=1e-8)
    # the last 6 rows' windows reach past the issue, where its curve is continued linearly
    np.testing.assert_allclose(fc.issue.f107_p50[-6:], truth[-6:], atol=0.01)
    assert abs(fc.departure_sfu) > 0.1


def test_band_is_calibrated_on_synthetic_errors(linear_history):
    """MSFC's band twice too narrow (errors ~ N(0, (2 sigma)^2) after the issue month): the causal
    calibration widens it so that ~90 % of later outcomes fall inside the 5-95 % band."""
    rng = np.random.default_rng(11)
    sig = 10.0 / Z95
    issues = []
    for m in ISSUE_MONTHS:
        months = m - 6 + np.arange(N_ROWS)
        eps = rng.normal(0.0, 2.0 * sig)
        issues.append(make_issue(m, truth_at(months) + np.where(months > m, eps, 0.0), 10.0, 10.0))
    arch = msfc.MsfcArchive(issues=tuple(issues))
    out, fcs, skipped = an.anchored_archive(arch, linear_history)
    assert not skipped and len(out) == len(arch)
    m_obs = an.observed_monthly(linear_history)
    table_msfc = fs.score_issues(arch, m_obs.months, m_obs.smoothed_sfu)
    table = fs.score_issues(out, m_obs.months, m_obs.smoothed_sfu)
    late = table["issue_month"] >= np.datetime64("2003-01")
    for lead in (12, 24, 48):
        sel = late & (table["lead_months"] == lead)
        assert 0.85 <= table.loc[sel, "inside_5_95"].mean() <= 0.95, lead
        sel_m = (table_msfc["issue_month"] >= np.datetime64("2003-01")) & (table_msfc["lead_months"] == lead)
        assert table_msfc.loc[sel_m, "inside_5_95"].mean() < 0.75  # the uncalibrated band is too narrow
    assert fcs[-1].fit.scale_at(24) > 1.0


# ---------------------------------------------------------------- real data: causality and consistency
@pytest.fixture(scope="module")
def real():
    return load_archive(include_cache=False), latest_history()


@pytest.mark.parametrize("at", ["2002-09-17", "2014-02-01", "2023-07-20T12:00:00"])
def test_never_sees_observations_or_issues_after_the_date(real, at):
    arch, hist = real
    t = float(to_mjd(at))
    a = an.anchored_forecast(arch, hist, t)
    b = an.anchored_forecast(spoil_issues_after(arch, t), spoil_history_after(hist, t), t)
    for name in ("f107_p5", "f107_p50", "f107_p95", "ap_p50"):
        np.testing.assert_array_equal(getattr(a.issue, name), getattr(b.issue, name))
    assert (a.fit.gain, a.fit.tau_months, a.departure_sfu) == (b.fit.gain, b.fit.tau_months, b.departure_sfu)
    assert a.base.published_mjd() <= t and a.fit.n_training_issues >= an.MIN_TRAINING_ISSUES
    # and so is the space-weather source built from it
    k = np.array([-1.0, 0.0, 1.3])
    sa = an.contemporary_anchored_forecast(t, k, archive=arch, history=hist)
    sb = an.contemporary_anchored_forecast(t, k, archive=spoil_issues_after(arch, t), history=spoil_history_after(hist, t))
    tt = t + np.linspace(0.0, 20 * 365.25, 400)
    for c in range(3):
        cc = np.full(tt.shape, c)
        np.testing.assert_array_equal(sa.f107_curve(tt, cc), sb.f107_curve(tt, cc))
    np.testing.assert_array_equal(sa.msis_inputs(tt).ap, sb.msis_inputs(tt).ap)


def test_batch_scoring_equals_the_per_date_forecast(real):
    arch, hist = real
    out, fcs, skipped = an.anchored_archive(arch, hist)
    assert len(out) == len(arch) == 325 and not skipped
    for k in (0, 30, 150, 290, 324):
        one = an.anchored_forecast(arch, hist, fcs[k].at_mjd)
        assert one.base.name == fcs[k].base.name
        np.testing.assert_allclose(one.issue.f107_p50, fcs[k].issue.f107_p50, rtol=0, atol=1e-9)
        np.testing.assert_allclose(one.issue.f107_p95, fcs[k].issue.f107_p95, rtol=0, atol=1e-9)
        np.testing.assert_allclose(one.issue.f107_p5, fcs[k].issue.f107_p5, rtol=0, atol=1e-9)
    assert fcs[0].fit.gain == 0.0 and "MSFC" in fcs[0].describe()  # no past outcomes in 1999: no correction


def test_stale_observations_are_an_error(real):
    arch, hist = real
    with pytest.raises(an.SpaceWeatherCoverageError, match="completely observed months"):
        an.anchored_forecast(arch, hist, float(to_mjd("2026-09-01")))


def test_methods_resolve_and_the_predictive_scenario_uses_the_default(real):
    from leonid_core.backtest.predict import scenario_space_weather

    arch, hist = real
    assert fm.resolve_method("default") == fm.DEFAULT_SOLAR_FORECAST == "analog"
    assert fm.parse_methods("msfc,default,analog") == ["msfc", "analog"]  # no repeats
    with pytest.raises(ValueError, match="unknown solar-cycle forecast method 'nasa'"):
        fm.resolve_method("nasa")
    t = float(to_mjd("2023-06-15"))
    k = np.zeros(2)
    d = scenario_space_weather("predictive", hist, t, k, arch)
    a = scenario_space_weather("predictive", hist, t, k, arch, solar_forecast="anchored")
    s = scenario_space_weather("predictive", hist, t, k, arch, solar_forecast="msfc")
    assert d.issue.name.startswith("analog:") and a.issue.name.startswith("anchored:")
    assert not s.issue.name.startswith(("anchored:", "analog:"))
    assert d.issue.issue_month == a.issue.issue_month == s.issue.issue_month
    # the description (in predictions, forecasts, `leonid propagate --json`) names the method used
    assert d.description.startswith(f"analog forecast (MSFC issue {s.issue.name}")
    assert a.description.startswith(f"anchored forecast (MSFC issue {s.issue.name} corrected) (50 %")
    assert s.description.startswith(f"MSFC forecast {s.issue.name} (50 %")


# ---------------------------------------------------------------- CLI
def test_cli_scores_each_method_with_the_same_columns(tmp_path, capsys):
    from flows.cli import main

    rc = main(["solar-forecast", "--score", str(tmp_path), "--method", "msfc,anchored", "--archive-dir", str(DATA)])
    assert rc == 0
    err = capsys.readouterr().err
    assert "msfc: scored" in err and "anchored: scored" in err
    a = pd.read_csv(tmp_path / "msfc_forecast_scores_by_lead.csv")
    b = pd.read_csv(tmp_path / "anchored_forecast_scores_by_lead.csv")
    cols = ["lead_months", "n_rows", "n_issues", "median_abs_error_sfu", "mean_error_sfu", "rmse_sfu",
            "p90_abs_error_sfu", "calibration_5_95", "frac_above_p95", "frac_below_p5"]
    assert list(a.columns) == cols and list(b.columns) == cols
    assert a["n_rows"].sum() == b["n_rows"].sum() > 0
    c = pd.read_csv(tmp_path / "anchored_forecast_scores_by_cycle.csv")
    assert list(c.columns) == ["cycle"] + cols and set(c["cycle"]) <= {23, 24, 25}
    assert (tmp_path / "anchored_forecast_scores.parquet").exists()


def test_cli_at_prints_the_anchored_forecast(capsys):
    from flows.cli import main

    assert main(["solar-forecast", "--at", "2010-06-15", "--json", "--archive-dir", str(DATA)]) == 0
    assert json.loads(capsys.readouterr().out)["method"] == "analog"  # the default
    assert main(["solar-forecast", "--at", "2010-06-15", "--json", "--method", "anchored", "--archive-dir", str(DATA)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["method"] == "anchored" and out["issue_file"] == "may2010f10.txt"
    assert out["anchored"]["anchor_month"] == "2010-05" and "departure_sfu" in out["anchored"]
    assert main(["solar-forecast", "--at", "2010-06-15", "--method", "sunspots", "--archive-dir", str(DATA)]) == 1
