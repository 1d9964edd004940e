"""Causality of the predictive scenario's C_B: its window's densities use the space weather as
known at the start (observed to the start, the scenario's forecast after it), never the
NRLMSISE-00 centred 81-day F10.7 of observations made after the start."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from leonid_core.drag.solar_correction import CB_METHODS


@pytest.fixture(scope="module")
def real_object():
    """A real embedded object (AALTO-1), its table, the observed record and its set-up."""
    from leonid_core.backtest.setup import prepare_object
    from leonid_core.elements.history import parse_history_file
    from leonid_core.io.spaceweather_files import latest_history
    from leonid_core.io.tle_store import embedded_sample_dir
    from leonid_core.spaceweather.history import HistoricalSpaceWeather

    hist = latest_history()
    table, _ = parse_history_file(embedded_sample_dir() / "histories" / "42775.tle", "3le", expected_norad_id=42775)
    table = table.sort_values("epoch_mjd").reset_index(drop=True)
    return table, hist, prepare_object(42775, table, None, HistoricalSpaceWeather(hist))


def spoiled(hist, from_mjd: float, seed: int = 3):
    """The record with everything not yet known at ``from_mjd`` replaced by garbage (F10.7 70-350
    sfu, ap 0-300): the daily F10.7 and Ap of its day (not complete then) and of every later day,
    and every 3-hour ap interval that ends after it."""
    rng = np.random.default_rng(seed)
    late = hist.mjd >= np.floor(from_mjd)
    n = int(late.sum())
    f = np.array(hist.f107_obs)
    f[late] = rng.uniform(70.0, 350.0, n)
    ap3 = np.array(hist.ap_3h)
    interval_end = hist.mjd[:, None] + (np.arange(8) + 1)[None, :] / 8.0
    after = interval_end > from_mjd
    ap3[after] = rng.integers(0, 300, int(after.sum()))
    apd = np.array(hist.ap_daily)
    apd[late] = rng.uniform(0.0, 300.0, n)
    return dataclasses.replace(hist, f107_obs=f, f107_adj=f.copy(), ap_3h=ap3, ap_daily=apd)


def test_known_at_start_history_is_observed_before_and_forecast_after(real_object):
    from leonid_core.io.msfc_files import default_archive
    from leonid_core.spaceweather.forecast_methods import contemporary_source
    from leonid_core.spaceweather.known_at_start import known_at_start_history

    _, hist, setup = real_object
    start = setup.start_mjd
    fc = contemporary_source("default", start, archive=default_archive(), history=hist)
    k = known_at_start_history(hist, fc, start)
    d0 = int(np.floor(start)) - hist.mjd0
    np.testing.assert_array_equal(k.f107_obs[:d0], hist.f107_obs[:d0])
    np.testing.assert_array_equal(k.ap_3h[:d0], hist.ap_3h[:d0])
    assert k.ndays == d0 + 43
    # after: the forecast's nominal level (f107_curve: its f107a mixes in the observed days of the
    # centred window, which the recomputed 81-day mean counts itself) and Ap at each day's midpoint
    t = np.maximum(hist.mjd0 + np.arange(d0, k.ndays) + 0.5, start)
    np.testing.assert_allclose(k.f107_obs[d0:], fc.f107_curve(t))
    assert not np.allclose(k.f107_obs[d0 + 1:], hist.f107_obs[d0 + 1:k.ndays])  # not the observations
    # the 3-hour intervals of the start day that ended by the start stay observed
    ended = (np.arange(8) + 1) / 8.0 <= start - np.floor(start)
    np.testing.assert_array_equal(k.ap_3h[d0, ended], hist.ap_3h[d0, ended])


def test_recompute_pairs_with_the_same_drivers_is_the_identity(real_object):
    from leonid_core.drag.estimation import recompute_pairs
    from leonid_core.spaceweather.history import HistoricalSpaceWeather

    _, hist, setup = real_object
    inst = setup.inst_to_start
    again = recompute_pairs(inst, HistoricalSpaceWeather(hist), setup.start_mjd - 60.0)
    n = int((inst.pairs["t2_mjd"] > setup.start_mjd - 60.0).sum())
    assert n >= 3
    pd.testing.assert_frame_equal(again.pairs, inst.pairs)


def test_predictive_cb_and_predictions_ignore_space_weather_after_the_start(real_object):
    """All space weather from the start day on replaced by garbage -- in the set-up AND in the
    predictive run -- gives the identical predictive C_B and predictions, for every C_B method (the
    seed, the F81 power law of solar-corrected, the response fraction of response-corrected) and
    both solar-cycle forecasts, smooth or with driver fluctuations
    bootstrapped from the record before the start (leonid_core.spaceweather.fluctuations). The
    historical scenario (observed space weather by definition) does change: the garbage reaches
    its window through the centred 81-day F10.7."""
    from leonid_core.backtest.predict import predict_object
    from leonid_core.backtest.setup import prepare_object
    from leonid_core.io.msfc_files import default_archive
    from leonid_core.spaceweather.history import HistoricalSpaceWeather

    table, hist, setup = real_object
    bad = spoiled(hist, setup.start_mjd)
    setup_bad = prepare_object(42775, table, None, HistoricalSpaceWeather(bad))
    arch = default_archive()
    assert set(CB_METHODS) == {"seed", "solar-corrected", "response-corrected"}
    for method in CB_METHODS:
        for fc, fl in (("msfc", "none"), ("default", "none"), ("default", "bootstrap")):
            a = predict_object(setup, "predictive", 0.2, 4, hist, archive=arch, cb_method=method, solar_forecast=fc,
                               fluctuations=fl)
            b = predict_object(setup_bad, "predictive", 0.2, 4, bad, archive=arch, cb_method=method,
                               solar_forecast=fc, fluctuations=fl)
            assert a.cb.cb_m2_per_kg == b.cb.cb_m2_per_kg
            np.testing.assert_array_equal(a.predictions["predicted_mjd"], b.predictions["predicted_mjd"])
        ha = predict_object(setup, "historical", 0.0, 0, hist, cb_method=method)
        hb = predict_object(setup_bad, "historical", 0.0, 0, hist, cb_method=method)
        assert ha.cb.cb_m2_per_kg != hb.cb.cb_m2_per_kg


def test_predictive_cb_differs_from_the_centred_average_cb(real_object):
    """The fix is real: with the true record, the predictive C_B (known at the start) is not the
    historical one (the centred average over observations after the start)."""
    from leonid_core.backtest.predict import predict_object
    from leonid_core.io.msfc_files import default_archive

    _, hist, setup = real_object
    p = predict_object(setup, "predictive", 0.0, 0, hist, archive=default_archive(), cb_method="seed")
    h = predict_object(setup, "historical", 0.0, 0, hist, cb_method="seed")
    assert p.cb.cb_m2_per_kg != h.cb.cb_m2_per_kg
    assert abs(p.cb.cb_m2_per_kg / h.cb.cb_m2_per_kg - 1) < 0.2


def test_predictive_cb_requires_the_known_drivers(real_object):
    from leonid_core.backtest.predict import cb_for_scenario

    with pytest.raises(ValueError, match="as known at the start"):
        cb_for_scenario(real_object[2], "predictive")


def test_forecast_cb_ignores_space_weather_after_its_start(real_object):
    """leonid forecast at a date inside the record: the C_B and the deorbit dates do not change
    when everything observed from the last element set's day on is garbage."""
    from leonid_core.io.msfc_files import default_archive
    from leonid_core.operations.lifetime_forecast import forecast_object

    table, hist, setup = real_object
    at = setup.start_mjd + 0.3
    start = float(table.loc[table["epoch_mjd"] <= at, "epoch_mjd"].iloc[-1])
    bad = spoiled(hist, start, seed=5)
    arch = default_archive()
    for method in CB_METHODS:
        a = forecast_object(42775, table, at, hist, archive=arch, n_dispersed=3, cb_method=method)
        b = forecast_object(42775, table, at, bad, archive=arch, n_dispersed=3, cb_method=method)
        assert a.cb_m2_per_kg == b.cb_m2_per_kg
        np.testing.assert_array_equal(a.deorbit_mjd, b.deorbit_mjd)
