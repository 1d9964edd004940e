"""Gap-aware space weather (issue 12): a damaged or missing row costs that day only.

* the rules where NRLMSISE-00's inputs meet a gap: the previous day's F10.7, the 81-day
  centred mean (over the available days when at least MIN_F107A_DAYS of 81 are there, else an
  error naming the window), the 57 h of 3-hourly ap (never filled in);
* a query that needs a missing day raises naming the date, never returns NaN;
* the C_B estimator rejects the TLE pairs that need a missing day, not the object;
* the forecast's trailing 81-day means follow the same rule;
* a backtest whose propagations stay clear of the damaged day gives identical predictions,
  one that needs it is an exclusion naming the day.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from leonid_core.spaceweather.history import (
    MIN_F107A_DAYS,
    HistoricalSpaceWeather,
    SpaceWeatherGapError,
)
from leonid_core.spaceweather.source import SpaceWeatherCoverageError

from synthetic_space_weather import D0, MJD0
from synthetic_space_weather import synthetic_history as history


def test_invalid_days_hold_nan_and_a_reason():
    h = history(missing=[100])
    assert np.isnan(h.f107_obs[100]) and np.isnan(h.ap_3h[100]).all() and np.isnan(h.ap_daily[100])
    assert h.gap_reason(D0 + 100) == "synthetic damage on day 100" and list(h.missing_dates) == [D0 + 100]
    # non-finite drivers make a day unusable even when it is not marked
    f = history().f107_obs.copy()
    f[120] = np.nan
    from dataclasses import replace

    g = replace(history(), f107_obs=f)
    assert not g.valid[120] and g.gap_reason(D0 + 120) == "non-finite F10.7 or ap value"


def test_previous_day_f107_needs_that_day():
    src = HistoricalSpaceWeather(history(missing=[100]))
    with pytest.raises(SpaceWeatherGapError, match=r"no usable space weather for 2017-12-13T12:00:00Z "
                                                   r"\(day 2017-12-13\): it needs the ap history"):
        src.msis_inputs(np.array([MJD0 + 100.5]))
    with pytest.raises(SpaceWeatherGapError, match=r"2017-12-14T01:00:00Z.*it needs the previous day's F10.7 "
                                                   r"\(2017-12-13: synthetic damage on day 100\)"):
        src.msis_inputs(np.array([MJD0 + 101 + 1 / 24]))


def test_ap_history_reaches_57_hours_back_and_no_further():
    src = HistoricalSpaceWeather(history(missing=[100]))
    ref = HistoricalSpaceWeather(history())
    # interval k needs k-19 .. k: the first interval clear of day 100 is k = 8*101 + 19 (day 103, 00-03 UT... ap of
    # intervals back to 8*100+7+1): 57 h after the end of day 100 is day 103 09:00
    last_bad = MJD0 + 101 + 19 / 8 - 1e-6  # day 103, 02:59:59.9
    first_ok = MJD0 + 101 + 19 / 8 + 1e-6
    with pytest.raises(SpaceWeatherGapError, match="it needs the ap history of the last 57 h"):
        src.msis_inputs(np.array([last_bad]))
    got, want = src.msis_inputs(np.array([first_ok])), ref.msis_inputs(np.array([first_ok]))
    np.testing.assert_array_equal(got.ap, want.ap)
    np.testing.assert_array_equal(got.f107, want.f107)
    assert not src.usable(np.array([last_bad]))[0] and src.usable(np.array([first_ok]))[0]


def test_f107a_is_the_mean_of_the_available_days_with_enough_of_them():
    n_missing = 81 - MIN_F107A_DAYS
    missing = list(range(100, 100 + n_missing))
    h = history(missing=missing)
    src = HistoricalSpaceWeather(h, flare_burst_sfu=None)
    full = history()
    # day 60: window 20..100 holds day 100 (missing): mean of the 80 others
    t = np.array([MJD0 + 60.5])
    w = np.r_[20:100]
    assert src.msis_inputs(t).f107a[0] == pytest.approx(full.f107_obs[w].mean(), rel=1e-12)
    # day 110: window 70..150 holds all n_missing missing days: still usable (exactly the minimum)
    t = np.array([MJD0 + 110.5])
    keep = np.setdiff1d(np.r_[70:151], missing)
    assert keep.size == MIN_F107A_DAYS
    assert src.msis_inputs(t + 3).f107a[0] == pytest.approx(full.f107_obs[np.setdiff1d(np.r_[73:154], missing)].mean())
    # one more missing day: windows holding all of them are an error naming the window
    h2 = history(missing=missing + [100 + n_missing])
    src2 = HistoricalSpaceWeather(h2, flare_burst_sfu=None)
    msg = (rf"it needs the 81-day F10.7 window 2017-11-24 .. 2018-02-12, which has {MIN_F107A_DAYS - 1} of 81 days "
           rf"\(at least {MIN_F107A_DAYS} needed; missing 2017-12-13, 2017-12-14, ")
    with pytest.raises(SpaceWeatherGapError, match=msg):
        src2.msis_inputs(np.array([MJD0 + 121.5]))  # day 121 needs its own ap only from days 119..121 (valid)
    # the windows that do not reach the gap are the ones of the undamaged history, bit for bit
    far = np.array([MJD0 + 45.5, MJD0 + 190.0 - 41])
    got, want = src2.msis_inputs(far), HistoricalSpaceWeather(full, flare_burst_sfu=None).msis_inputs(far)
    np.testing.assert_array_equal(got.f107a, want.f107a)


def test_unusable_between_marks_intervals_that_touch_a_gap():
    src = HistoricalSpaceWeather(history(missing=[100]))
    t1 = np.array([MJD0 + 90.0, MJD0 + 99.0, MJD0 + 104.0, MJD0 + 98.0])
    t2 = np.array([MJD0 + 99.9, MJD0 + 100.2, MJD0 + 110.0, MJD0 + 106.0])
    assert list(src.unusable_between(t1, t2)) == [False, True, False, True]
    assert not HistoricalSpaceWeather(history()).unusable_between(t1, t2).any()


def test_cb_pairs_needing_a_missing_day_are_rejected_not_the_object():
    """The C_B estimator drops the TLE pairs whose interval needs a quarantined day
    (``space_weather_gap``); every other pair is computed exactly as without the gap."""
    from leonid_core.drag.estimation import REASON_SPACE_WEATHER_GAP, instantaneous_cb
    from leonid_core.elements.history import parse_history_file
    from leonid_core.io.spaceweather_files import latest_history
    from leonid_core.io.tle_store import embedded_sample_dir

    df, _ = parse_history_file(embedded_sample_dir() / "histories" / "4814.tle", "3le", expected_norad_id=4814)
    df = df[(df["epoch"] >= "2022-10-01") & (df["epoch"] < "2023-05-01")]
    full = latest_history().observed_only()
    day = np.datetime64("2023-02-01")
    valid = full.valid.copy()
    valid[full.index_of(day)] = False
    from dataclasses import replace

    gappy = replace(full, valid=valid, gaps={str(day): "test damage"})
    a = instantaneous_cb(df["line1"], df["line2"], HistoricalSpaceWeather(full), object_id="4814")
    b = instantaneous_cb(df["line1"], df["line2"], HistoricalSpaceWeather(gappy), object_id="4814")
    hit = b.pairs["reject_reason"] == REASON_SPACE_WEATHER_GAP
    assert 1 <= hit.sum() <= 6 and b.counts[REASON_SPACE_WEATHER_GAP] == hit.sum()
    d = float((day - np.datetime64("1858-11-17")).astype(int))
    touched = (b.pairs["t1_mjd"] < d + 1 + 57 / 24 + 40) & (b.pairs["t2_mjd"] + 0.1 >= d - 40)
    assert touched[hit].all()  # only pairs near the day
    clear = (b.pairs["reject_reason"] == "") & (a.pairs["reject_reason"] == "")
    assert clear.sum() == (a.pairs["reject_reason"] == "").sum() - hit.sum()
    far = clear & ((b.pairs["t2_mjd"] < d - 41) | (b.pairs["t1_mjd"] > d + 42))
    assert far.sum() > 10
    np.testing.assert_array_equal(a.pairs.loc[far, "cb_m2_per_kg"], b.pairs.loc[far, "cb_m2_per_kg"])


def test_forecast_trailing_81_day_means_follow_the_same_rule():
    from leonid_core.spaceweather.solar_forecast import observed_state

    full = history(ndays=400)
    start = MJD0 + 300.0
    n_missing = 81 - MIN_F107A_DAYS
    missing = list(range(250, 250 + n_missing))
    st = observed_state(history(ndays=400, missing=missing), start, build_clim=False)
    keep = np.setdiff1d(np.r_[219:300], missing)
    assert st.f107_81d_sfu == pytest.approx(full.f107_obs[keep].mean())
    with pytest.raises(SpaceWeatherCoverageError, match=rf"{n_missing + 1} day\(s\) without a usable observed row "
                                                        rf"\(2018-05-12, .*at most {n_missing} allowed\)"):
        observed_state(history(ndays=400, missing=missing + [260]), start, build_clim=False)


def _two_objects(tmp_path):
    from leonid_core.io.tle_store import embedded_sample_dir

    src = embedded_sample_dir()
    dst = tmp_path / "hist"
    (dst / "histories").mkdir(parents=True)
    idx = pd.read_csv(src / "index.csv")
    idx[idx["norad_id"].isin([4814, 40354])].to_csv(dst / "index.csv", index=False)
    for nid in (4814, 40354):
        shutil.copy(src / "histories" / f"{nid}.tle", dst / "histories")
    return dst


def _damaged_copy(src: Path, dst: Path, day: str) -> int:
    """``src`` (fixed-width) with F10.7_obs of ``day`` set to 5 sfu; returns the line number."""
    lines = src.read_text().splitlines(keepends=True)
    i = next(k for k, ln in enumerate(lines) if ln.startswith(day.replace("-", " ")))
    lines[i] = lines[i][:112] + "   5.0" + lines[i][118:]
    dst.write_text("".join(lines))
    return i + 1


@pytest.mark.slow
def test_backtest_clear_of_the_damaged_day_is_identical_and_one_needing_it_is_an_exclusion(tmp_path):
    """Two real objects; the space-weather row of 2024-07-15 damaged (F10.7 5 sfu). 4814
    (prediction year 2023-04 .. 2024-04, predictions to 2024-04-23) never needs that day: its
    predictions are identical to a run on the undamaged file. 40354 (2023-10 .. 2024-09)
    propagates through it: an exclusion naming the day, file and line; the run completes."""
    from flows.backtest import backtest
    from flows.runtime import DirectExecutor
    from leonid_core.io.spaceweather_files import space_weather_file

    hist = _two_objects(tmp_path)
    clean = tmp_path / "clean.txt"
    shutil.copy(space_weather_file(), clean)
    if clean.read_text().find("\n2024 07 15") < 0:
        pytest.skip("space-weather file does not reach 2024-07-15")
    bad = tmp_path / "bad.txt"
    line = _damaged_copy(clean, bad, "2024-07-15")
    runs = {}
    for name, f in (("clean", clean), ("bad", bad)):
        s = backtest(DirectExecutor(), histories=str(hist), out=str(tmp_path / name), scenarios=["historical"],
                     dispersions=[0.1], cases=2, n_boot=10, artefacts=str(tmp_path / "art"), figures=False,
                     space_weather_file=str(f))
        runs[name] = (s, pd.read_parquet(tmp_path / name / "predictions.parquet"))
    (s_clean, p_clean), (s_bad, p_bad) = runs["clean"], runs["bad"]
    assert s_clean["n_excluded"] == 0 and set(p_clean["norad_id"]) == {4814, 40354}
    (ex,) = s_bad["excluded"]
    assert ex["norad_id"] == 40354 and ex["stage"] == "propagate"
    assert "no usable space weather for 2024-07-15" in ex["reason"]
    assert f"bad.txt:{line}: sw_range: field F10.7_obs: 5 sfu outside the plausible" in ex["reason"]
    assert set(p_bad["norad_id"]) == {4814}
    a = p_clean[p_clean["norad_id"] == 4814].reset_index(drop=True)
    pd.testing.assert_frame_equal(a, p_bad.reset_index(drop=True), check_exact=True)
    assert s_bad["stages"]["cb"]["computed"] == 2  # the damaged file is another input: nothing reused


def test_drivers_known_at_a_start_keep_an_observed_gap_a_gap():
    """The predictive set-up's drivers (observed to the start, the forecast after) never fill a
    missing observed day with forecast values: it stays a gap with its reason."""
    from leonid_core.spaceweather.known_at_start import known_at_start_history
    from leonid_core.spaceweather.source import ConstantSpaceWeather

    h = history(ndays=200, missing=[150])
    k = known_at_start_history(h, ConstantSpaceWeather(150.0, 4.0), MJD0 + 160.0)
    assert not k.valid[150] and k.gap_reason(D0 + 150) == "synthetic damage on day 150"
    assert k.valid[:150].all() and k.valid[151:].all() and k.ndays == 160 + 42 + 1
    with pytest.raises(SpaceWeatherGapError, match=r"day 2018-02-01\): it needs the ap history.*synthetic damage on day 150"):
        HistoricalSpaceWeather(k).msis_inputs(np.array([MJD0 + 150.5]))
