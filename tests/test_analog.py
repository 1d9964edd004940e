"""The ``analog`` solar-cycle forecast: the phase-analog regression against known records, causality
(the observed record or the archive cut or spoiled after the date changes nothing), the band, and the
method selectable everywhere."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from leonid_core.io.msfc_files import load_archive
from leonid_core.io.spaceweather_files import latest_history
from leonid_core.spaceweather import analog as al
from leonid_core.spaceweather import anchored as an
from leonid_core.spaceweather import forecast_methods as fm
from leonid_core.spaceweather import msfc
from leonid_core.spaceweather import phase_analog as pa
from leonid_core.timeutil import to_mjd
from causality_helpers import spoil_history_after, spoil_issues_after

DATA = Path(__file__).parent / "data" / "msfc"
W13 = np.array([1.0] + [2.0] * 11 + [1.0]) / 24.0


def smooth13(x):
    """The standard 13-month smoothing; NaN where the window is not complete."""
    x = np.asarray(x, float)
    out = np.full(x.size, np.nan)
    out[6:-6] = np.lib.stride_tricks.sliding_window_view(x, 13) @ W13
    return out


def periodic_cycle(n_months, period=132, lo=70.0, hi=200.0):
    """A strictly periodic, asymmetric cycle (fast rise, slow decline) of monthly means [sfu]."""
    ph = (np.arange(n_months) % period) / period
    shape = np.where(ph < 0.35, np.sin(0.5 * np.pi * ph / 0.35), np.cos(0.5 * np.pi * (ph - 0.35) / 0.65)) ** 2
    return lo + (hi - lo) * shape


# ---------------------------------------------------------------- the regression against known records
def test_a_constant_record_is_forecast_constant():
    x = np.full(300, 95.0)
    reg = pa.PhaseAnalog("1960-01", x, smooth13(x))
    lev = reg.levels(250)
    np.testing.assert_allclose(lev, 95.0, rtol=0, atol=1e-12)
    months = np.datetime64("1960-01") + 250 + np.arange(-12, 30)
    np.testing.assert_allclose(reg.smoothed(250, months), 95.0, rtol=0, atol=1e-12)


def test_a_periodic_cycle_is_forecast_from_its_earlier_cycles():
    """Five earlier cycles of the same shape: the regression on (phase, level) must reproduce the next
    months of the sixth, rising or declining, to within the kernel's smoothing (a few sfu of 130)."""
    n = 6 * 132 + 60
    x = periodic_cycle(n)
    reg = pa.PhaseAnalog("1957-10", x, smooth13(x))
    for a in (5 * 132 + 20, 5 * 132 + 80):  # rising (20 months past the minimum), declining
        lev = reg.levels(a)
        truth = x[a + 1:a + 1 + pa.HORIZON_MONTHS]
        ok = np.isfinite(lev) & (np.arange(lev.size) < truth.size)
        assert ok[:24].all()
        err = lev[ok][:24] - truth[ok[:truth.size]][:24]
        assert np.max(np.abs(err)) < 4.0, (a, np.max(np.abs(err)))
        # and the change is the record's, not persistence: the level moves by tens of sfu in 2 years
        assert abs(truth[23] - reg.level[a]) > 20.0


def test_phase_is_months_since_the_lowest_known_smoothed_value():
    x = periodic_cycle(400) - 0.02 * np.arange(400)  # each minimum a little lower than the one before
    s = smooth13(x)
    ph = pa.phase_months(s)
    m_min = 200 + int(np.nanargmin(s[200:330]))  # the smoothed minimum near the third cycle's start
    assert ph[m_min + 40] == 40 and ph[m_min + 6] == 6
    # before month min + 6 is observed the minimum's smoothed value is not known: the lowest known
    # value is then the newest one of the decline, 6 months back (it is below the previous minimum)
    assert ph[m_min + 5] == 6
    # earlier in the decline the previous cycle's minimum is the lowest known: months since it
    prev = 68 + int(np.nanargmin(s[68:200]))
    assert ph[m_min - 20] == m_min - 20 - prev


def test_too_short_a_record_gives_no_forecast():
    x = periodic_cycle(pa.MIN_TRAINING_MONTHS)
    reg = pa.PhaseAnalog("1990-01", x, smooth13(x))
    assert reg.levels(x.size - 1) is None
    assert np.all(np.isnan(reg.smoothed(x.size - 1, np.datetime64("1990-01") + np.arange(x.size + 12))))


def test_the_record_after_the_anchor_is_never_read():
    """Property: for random anchors a and random cuts c >= a, the regression built from the monthly
    record cut after month c (its smoothed values recomputed from the cut record, as the forecast does)
    gives the identical forecast from a -- and spoiling every month after a changes nothing either."""
    rng = np.random.default_rng(11)
    x = periodic_cycle(900) + rng.normal(0.0, 8.0, 900)
    x[rng.choice(900, 15, replace=False)] = np.nan  # missing months
    full = pa.PhaseAnalog("1957-10", x, smooth13(x))
    months = np.datetime64("1957-10") + np.arange(900 + 60)
    for _ in range(60):
        a = int(rng.integers(pa.MIN_TRAINING_MONTHS + 20, 880))
        c = int(rng.integers(a, 900))
        xc = x[:c + 1]
        cut = pa.PhaseAnalog("1957-10", xc, smooth13(xc))
        spoiled_x = x.copy()
        spoiled_x[a + 1:] = 1e3
        spoiled = pa.PhaseAnalog("1957-10", spoiled_x, smooth13(spoiled_x))
        ref = full.smoothed(a, months)
        for other in (cut, spoiled):
            np.testing.assert_array_equal(other.smoothed(a, months), ref)
            la, lb = full.levels(a), other.levels(a)
            assert (la is None) == (lb is None)
            if la is not None:
                np.testing.assert_array_equal(la, lb)


def test_smoothed_rows_of_observed_months_are_the_observed_smoothed_values():
    rng = np.random.default_rng(3)
    x = periodic_cycle(600) + rng.normal(0.0, 5.0, 600)
    reg = pa.PhaseAnalog("1957-10", x, smooth13(x))
    a = 500
    months = np.datetime64("1957-10") + np.arange(a - 12, a - 5)  # windows inside the observed months
    np.testing.assert_allclose(reg.smoothed(a, months), smooth13(x)[a - 12:a - 5], rtol=0, atol=1e-9)


# ---------------------------------------------------------------- combination and band
def test_weight_is_one_half_to_two_years_then_tapers_to_zero():
    w = al.analog_weight([0, 12, 24, 30, 36, 60])
    np.testing.assert_allclose(w, [0.5, 0.5, 0.5, 0.25, 0.0, 0.0])


@pytest.fixture(scope="module")
def real():
    return load_archive(include_cache=False), latest_history()


def _assert_same(a, b):
    for name in ("f107_p5", "f107_p50", "f107_p95", "ap_p50"):
        np.testing.assert_array_equal(getattr(a.issue, name), getattr(b.issue, name))
    np.testing.assert_array_equal(a.analog_sfu, b.analog_sfu)
    assert a.n_calibration_rows == b.n_calibration_rows


@pytest.mark.parametrize("at", ["2002-09-17", "2014-02-01", "2023-07-20T12:00:00"])
def test_never_sees_observations_or_issues_after_the_date(real, at):
    arch, hist = real
    t = float(to_mjd(at))
    a = al.analog_forecast(arch, hist, t)
    _assert_same(a, al.analog_forecast(spoil_issues_after(arch, t), spoil_history_after(hist, t), t))
    assert a.base.published_mjd() <= t and np.isfinite(a.analog_sfu).any()
    k = np.array([-1.0, 0.0, 1.3])
    sa = al.contemporary_analog_forecast(t, k, archive=arch, history=hist)
    sb = al.contemporary_analog_forecast(t, k, archive=spoil_issues_after(arch, t), history=spoil_history_after(hist, t))
    tt = t + np.linspace(0.0, 20 * 365.25, 400)
    for c in range(3):
        cc = np.full(tt.shape, c)
        np.testing.assert_array_equal(sa.f107_curve(tt, cc), sb.f107_curve(tt, cc))
    np.testing.assert_array_equal(sa.msis_inputs(tt).ap, sb.msis_inputs(tt).ap)


@pytest.mark.slow
def test_never_sees_the_future_at_random_dates(real):
    """Property (as the MSFC-selection test): random instants 2000-2026 and instants just at a
    publication; the forecast from the record cut at the date equals the one from the record spoiled after it."""
    arch, hist = real
    rng = np.random.default_rng(5)
    pub = msfc.publication_mjd(arch.issue_months)
    days = np.concatenate([rng.uniform(to_mjd("2000-06-01"), to_mjd("2026-03-01"), 12), pub[[40, 200, 300]]])
    for t in days:
        a = al.analog_forecast(arch, hist, float(t))
        _assert_same(a, al.analog_forecast(spoil_issues_after(arch, t), spoil_history_after(hist, t), float(t)))


def test_batch_scoring_equals_the_per_date_forecast(real):
    arch, hist = real
    out, fcs, skipped = al.analog_archive(arch, hist)
    assert len(out) == len(arch) == 325 and not skipped
    for k in (0, 150, 324):
        one = al.analog_forecast(arch, hist, fcs[k].at_mjd)
        assert one.base.name == fcs[k].base.name
        for name in ("f107_p50", "f107_p95", "f107_p5"):
            np.testing.assert_allclose(getattr(one.issue, name), getattr(fcs[k].issue, name), rtol=0, atol=1e-9)
    # the band: ordered, MSFC's upper half-width and the members' spread in quadrature times one
    # scale per lead, and the 50 % the stated combination
    spread_mattered = False
    for f in fcs[::25]:
        i, b = f.issue, f.base
        assert np.all(i.f107_p5 <= i.f107_p50) and np.all(i.f107_p50 <= i.f107_p95)
        lead = i.lead_months()
        s = al.member_spread_sfu(f.anchored.issue.f107_p50, f.analog_sfu, lead)
        half = np.hypot(b.f107_p95 - b.f107_p50, an.Z95 * s)
        c = (i.f107_p95 - i.f107_p50) / half
        for L in np.unique(lead):  # one c per lead
            np.testing.assert_allclose(c[lead == L], c[lead == L][0], rtol=1e-9)
        np.testing.assert_array_equal(s[lead >= al.ZERO_WEIGHT_LEADS], 0.0)
        spread_mattered |= bool(np.any(an.Z95 * s > b.f107_p95 - b.f107_p50))
        w = np.where(np.isfinite(f.analog_sfu), al.analog_weight(lead), 0.0)
        expect = f.anchored.issue.f107_p50 + w * np.nan_to_num(f.analog_sfu - f.anchored.issue.f107_p50)
        np.testing.assert_allclose(i.f107_p50, expect, rtol=0, atol=1e-9)
        np.testing.assert_allclose(i.f107_p50[lead >= al.ZERO_WEIGHT_LEADS],
                                   f.anchored.issue.f107_p50[lead >= al.ZERO_WEIGHT_LEADS], rtol=0, atol=0)
    assert spread_mattered  # somewhere the members' disagreement is wider than MSFC's band


def test_member_spread_is_the_weighted_standard_deviation_of_the_two_members():
    a = np.array([100.0, 100.0, 100.0, 100.0, 100.0])
    k = np.array([120.0, 80.0, np.nan, 120.0, 120.0])
    lead = np.array([12, 12, 12, 30, 40])
    s = al.member_spread_sfu(a, k, lead)
    w = al.analog_weight(lead)
    p50 = a + w * np.nan_to_num(k - a)
    expect = np.sqrt(w * (k - p50) ** 2 + (1 - w) * (a - p50) ** 2)  # weighted std about the combination
    np.testing.assert_allclose(s[[0, 1, 3]], expect[[0, 1, 3]], rtol=1e-12)
    np.testing.assert_allclose(s[:2], 10.0, rtol=1e-12)
    assert s[2] == 0.0 and s[4] == 0.0  # no analog member; beyond the taper


def test_without_an_observed_past_it_is_the_anchored_forecast(real):
    """A record starting in 1996 has under ten years of training anchors in 2001: no analog member,
    so the forecast is anchored's 50 % curve (the band still calibrated on its verified rows)."""
    arch, hist = real
    early = hist.dates < np.datetime64("1996-01-01")
    short = replace(hist, f107_obs=np.where(early, np.nan, hist.f107_obs))  # nothing observed before 1996
    t = float(to_mjd("2001-06-15"))
    f = al.analog_forecast(arch, short, t)
    assert not np.isfinite(f.analog_sfu).any() and "no phase-analog forecast" in f.describe()
    np.testing.assert_array_equal(f.issue.f107_p50, f.anchored.issue.f107_p50)


@pytest.mark.slow
def test_scored_band_holds_about_90_percent_at_12_months(real):
    from leonid_core.spaceweather import forecast_scoring as fs

    arch, hist = real
    out, _, _ = al.analog_archive(arch, hist)
    _, summary = fs.score_archive(out, hist)
    r = summary.set_index("lead_months").loc[12]
    assert 0.85 <= r["calibration_5_95"] <= 0.95
    _, s_m = fs.score_archive(arch, hist)
    assert r["rmse_sfu"] < s_m.set_index("lead_months").loc[12, "rmse_sfu"]


# ---------------------------------------------------------------- selectable
def test_analog_is_selectable_in_the_scenario_and_the_forecast(real):
    from leonid_core.backtest.predict import scenario_space_weather
    from leonid_core.operations.lifetime_forecast import forecast_source

    arch, hist = real
    assert fm.resolve_method("analog") == "analog" and "analog" in fm.METHOD_CHOICES
    assert fm.parse_methods("msfc,analog") == ["msfc", "analog"]
    t = float(to_mjd("2023-06-15"))
    k = np.zeros(2)
    s = scenario_space_weather("predictive", hist, t, k, arch, solar_forecast="analog")
    assert s.issue.name.startswith("analog:") and s.description.startswith("analog forecast (MSFC issue")
    src, method, fc = forecast_source("analog", t, k, arch, hist)
    assert method == "analog" and isinstance(fc, al.AnalogForecast)
    np.testing.assert_array_equal(src.issue.f107_p50, s.issue.f107_p50)


def test_cli_scores_and_prints_the_analog_forecast(tmp_path, capsys):
    import json

    from flows.cli import main

    assert main(["solar-forecast", "--score", str(tmp_path), "--method", "analog", "--archive-dir", str(DATA)]) == 0
    assert "analog: scored" in capsys.readouterr().err
    a = pd.read_csv(tmp_path / "analog_forecast_scores_by_lead.csv")
    assert {"lead_months", "rmse_sfu", "calibration_5_95"} <= set(a.columns) and len(a)
    assert main(["solar-forecast", "--at", "2010-06-15", "--json", "--method", "analog", "--archive-dir", str(DATA)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["method"] == "analog" and out["issue_file"] == "may2010f10.txt"
    assert out["analog"]["phase_analog_sfu_at_lead_12"] > 0 and "anchor_month" in out["anchored"]


def test_the_flow_parameters_accept_every_method():
    import typing

    from flows.parameters import SolarForecast

    assert set(typing.get_args(SolarForecast)) == set(fm.METHOD_CHOICES)
