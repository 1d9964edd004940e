"""Ground truth (300 km crossing) and start-state selection, on synthetic and real TLE histories."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from leonid_core.backtest import truth as T

DATA = Path(__file__).parent / "data" / "truth"


def exp_atmosphere_history(td=60000.0, H=50.0, b=250.0, days=200.0, step=3.0, t_end=None):
    """Altitudes of the exponential-atmosphere decay law h = H ln(td - t) + b, sampled every step."""
    t = np.arange(td - days, (td - 0.5) if t_end is None else t_end, step)
    return t, H * np.log(td - t) + b


# ---------------------------------------------------------------- interpolated
def test_linear_interpolation_between_bracketing_sets():
    t = np.array([0.0, 2.0, 4.0, 6.0, 8.0]) + 60000.0
    h = np.array([320.0, 310.0, 304.0, 296.0, 280.0])
    r = T.find_truth(t, h)
    assert r.method == "interpolated"
    assert (r.i_above, r.i_below) == (2, 3)
    assert r.truth_mjd == pytest.approx(60004.0 + 2.0 * (4.0 / 8.0))
    # exactly at the threshold counts as above; the crossing is after it
    r2 = T.find_truth(t, np.array([320.0, 310.0, 300.0, 296.0, 280.0]))
    assert r2.truth_mjd == pytest.approx(60004.0)


def test_persistence_ignores_isolated_points():
    t = 60000.0 + np.arange(12) * 2.0
    h = np.array([340, 335, 290, 330, 325, 318, 310, 304, 296, 410, 280, 260], float)
    #              stray below ^                    stray above (cross-tag) ^
    r = T.find_truth(t, h)
    assert r.method == "interpolated"
    assert (r.i_above, r.i_below) == (7, 8)
    assert r.truth_mjd == pytest.approx(t[7] + 2.0 * 4.0 / 8.0)
    assert r.n_ignored_above == 1 and r.n_ignored_below == 1
    # a persistent return above the threshold (two sets) makes the earlier dip not final
    h2 = h.copy()
    h2[10] = 305.0  # sets 9 and 10 above -> counted run; then 260 below
    r2 = T.find_truth(t, h2)
    assert (r2.i_above, r2.i_below) == (10, 11)
    # with persist=1 every crossing counts: the last one is after the stray
    r3 = T.find_truth(t, h, persist=1)
    assert (r3.i_above, r3.i_below) == (9, 10)


def test_threshold_parameter_and_errors():
    t = 60000.0 + np.arange(5.0)
    h = np.array([420.0, 410.0, 400.0, 390.0, 380.0])
    assert T.find_truth(t, h, threshold_km=395.0).truth_mjd == pytest.approx(60002.5)
    with pytest.raises(ValueError, match="NORAD 7: every element set is below"):
        T.find_truth(t, h - 200, label="NORAD 7")
    with pytest.raises(ValueError, match="not ascending"):
        T.find_truth(t[::-1], h)
    with pytest.raises(ValueError, match="differ in length"):
        T.find_truth(t, h[:-1])
    with pytest.raises(ValueError, match="non-finite"):
        T.find_truth(t, np.array([420.0, np.nan, 400.0, 390.0, 380.0]))


# ---------------------------------------------------------------- fallback
def test_fallback_recovers_exponential_atmosphere_crossing():
    td, H, b = 60000.0, 50.0, 250.0
    t, h = exp_atmosphere_history(td, H, b, t_end=td - 8.0)  # stops above 300 km
    assert h[-1] > 300.0
    with pytest.raises(ValueError, match="needs the re-entry epoch"):
        T.find_truth(t, h)
    r = T.find_truth(t, h, decay_mjd=td)
    exact = td - np.exp((300.0 - b) / H)
    assert r.method == "decay_date_fallback"
    assert r.scale_height_fitted and r.scale_height_km == pytest.approx(H, rel=1e-9)
    assert r.truth_mjd == pytest.approx(exact, abs=1e-6)
    assert t[-1] <= r.truth_mjd <= td and not r.clamped
    assert r.n_fit_points >= T.DEFAULT_MIN_FIT_POINTS


def test_fallback_unphysical_tail_uses_default_scale_height():
    td = 60000.0
    t = td - np.array([30.0, 20.0, 10.0])
    h = np.array([330.0, 335.0, 340.0])  # rising: not an atmospheric decay
    r = T.find_truth(t, h, decay_mjd=td)
    assert not r.scale_height_fitted and r.scale_height_km == T.DEFAULT_SCALE_HEIGHT_KM
    H = T.DEFAULT_SCALE_HEIGHT_KM
    assert r.truth_mjd == pytest.approx(td - 10.0 * np.exp(-40.0 / H))
    with pytest.raises(ValueError, match="not after the last element set"):
        T.find_truth(t, h, decay_mjd=t[-1] - 1.0)


def test_decay_date_to_mjd_is_midday():
    assert T.decay_date_to_mjd("2024-08-19") == 60541.5
    assert T.decay_date_to_mjd(np.datetime64("2000-01-01")) == 51544.5


# ---------------------------------------------------------------- real histories
def load(nid):
    d = pd.read_csv(DATA / f"{nid}.csv")
    return d.epoch_mjd.to_numpy(), d.sma_alt_km.to_numpy()


def test_real_history_interpolated_39770():
    t, h = load(39770)
    r = T.find_truth(t, h, T.decay_date_to_mjd("2024-08-12"), label="NORAD 39770")
    assert r.method == "interpolated" and r.i_below == len(t) - 1
    ia, ib = r.i_above, r.i_below
    assert h[ia] >= 300.0 > h[ib]
    expected = t[ia] + (h[ia] - 300.0) / (h[ia] - h[ib]) * (t[ib] - t[ia])
    assert r.truth_mjd == pytest.approx(expected)
    assert t[ia] < r.truth_mjd < t[ib] < T.decay_date_to_mjd("2024-08-12")
    # start state: the element set at or before truth - 365 d, within one TLE gap
    i, off = T.start_state_index(t, r.truth_mjd)
    assert t[i] <= r.truth_mjd - 365.0 < t[i + 1]
    assert 0.0 <= off < t[i + 1] - t[i] and off < 10.0
    assert off == pytest.approx(r.truth_mjd - 365.0 - t[i])


def test_real_history_fallback_45857():
    t, h = load(45857)
    td = T.decay_date_to_mjd("2024-08-19")
    r = T.find_truth(t, h, td, label="NORAD 45857")
    assert r.method == "decay_date_fallback"
    assert h[-1] > 300.0
    assert t[-1] < r.truth_mjd < td and not r.clamped
    assert r.scale_height_fitted and 30.0 < r.scale_height_km < 90.0
    # the decay from 342 km at ~4.5 km/day is not faster than linear extrapolation predicts
    linear = t[-1] + (h[-1] - 300.0) / ((h[-2] - h[-1]) / (t[-1] - t[-2]))
    assert r.truth_mjd < linear + 1.0


def test_fallback_against_interpolated_truth_on_real_tails():
    """Cut every real history above 300 km and compare the fallback with the interpolated crossing."""
    tails = pd.read_csv(DATA / "tails.csv")
    err0, err1 = [], []
    for nid, g in tails.groupby("norad_id"):
        t, h = g.epoch_mjd.to_numpy(), g.sma_alt_km.to_numpy()
        td = T.decay_date_to_mjd(g.decay_date.iloc[0])
        ref = T.find_truth(t, h, td, label=f"NORAD {nid}")
        assert ref.method == "interpolated"
        k = ref.i_above + 1  # drop every set below 300 km: last set 300-330 km
        f0 = T.find_truth(t[:k], h[:k], td)
        assert f0.method == "decay_date_fallback"
        err0.append(f0.truth_mjd - ref.truth_mjd)
        f1 = T.find_truth(t[: k - 1], h[: k - 1], td)  # one more set dropped: last ~310-350 km
        err1.append(f1.truth_mjd - ref.truth_mjd)
    err0, err1 = np.abs(err0), np.abs(err1)
    assert len(err0) == 94
    # measured: median 0.32 / 0.72 d, 90th percentile 1.1 / 1.9 d, max 2.3 / 3.5 d
    assert np.median(err0) < 0.6 and np.percentile(err0, 90) < 1.5 and err0.max() < 3.0
    assert np.median(err1) < 1.0 and np.percentile(err1, 90) < 2.5 and err1.max() < 4.5
    # the naive "truth = decay date" would be ~2 weeks off
    naive = [T.decay_date_to_mjd(g.decay_date.iloc[0]) - T.find_truth(g.epoch_mjd.to_numpy(), g.sma_alt_km.to_numpy()).truth_mjd
             for _, g in tails.groupby("norad_id")]
    assert np.median(naive) > 7.0


# ---------------------------------------------------------------- start state
def test_start_state_index_synthetic():
    t = 60000.0 + np.array([0.0, 3.0, 7.0, 10.0, 400.0])
    i, off = T.start_state_index(t, 60000.0 + 372.0)  # target 60007
    assert (i, off) == (2, 0.0)
    i, off = T.start_state_index(t, 60000.0 + 374.5)  # target 60009.5
    assert i == 2 and off == pytest.approx(2.5)
    i, off = T.start_state_index(t, 60000.0 + 40.0, lead_days=30.0)
    assert i == 3 and off == pytest.approx(0.0)
    with pytest.raises(ValueError, match="no element set at or before"):
        T.start_state_index(t, 60000.0 + 364.0)
    with pytest.raises(ValueError, match="not ascending"):
        T.start_state_index(t[::-1], 60400.0)
