"""Driver fluctuations around the forecast level (leonid_core.spaceweather.fluctuations): causal,
reproducible per case, level-preserving, realistic, and the smooth forecast one option away."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="module")
def parts():
    from leonid_core.io.msfc_files import default_archive
    from leonid_core.io.spaceweather_files import latest_history
    from leonid_core.timeutil import to_mjd

    return latest_history(), default_archive(), float(to_mjd("2014-03-10T06:00:00"))


def _forecast(hist, arch, start, k):
    from leonid_core.spaceweather.forecast_methods import contemporary_source

    return contemporary_source("default", start, flux_k=np.asarray(k, float), archive=arch, history=hist)


def _grid(start, n_cases, days=365.0):
    t = start + np.arange(0.0, days, 0.125)
    return np.broadcast_to(t, (n_cases, t.size)), np.broadcast_to(np.arange(n_cases)[:, None], (n_cases, t.size))


def test_none_is_the_smooth_forecast_and_unknown_modes_are_refused(parts):
    from leonid_core.spaceweather.fluctuations import with_fluctuations

    hist, arch, start = parts
    fc = _forecast(hist, arch, start, [0.0, 1.0])
    assert with_fluctuations(fc, hist, "none") is fc
    with pytest.raises(ValueError, match="unknown driver fluctuations"):
        with_fluctuations(fc, hist, "gaussian")


def test_nominal_without_case_stays_smooth_and_attributes_are_the_forecasts(parts):
    from leonid_core.spaceweather.fluctuations import with_fluctuations

    hist, arch, start = parts
    fc = _forecast(hist, arch, start, [0.0, -1.0, 1.0])
    fl = with_fluctuations(fc, hist, "bootstrap")
    t = start + np.arange(0, 100, 0.5)
    a, b = fl.msis_inputs(t), fc.msis_inputs(t)
    np.testing.assert_array_equal(a.f107a, b.f107a)
    np.testing.assert_array_equal(a.ap, b.ap)
    assert fl.n_cases == 3 and fl.issue is fc.issue and fl.coverage_mjd == fc.coverage_mjd
    assert fl.max_step_days == fc.max_step_days
    assert "block-bootstrapped" in fl.description


def test_realisations_are_reproducible_per_case_and_differ_between_cases(parts):
    from leonid_core.spaceweather.fluctuations import with_fluctuations

    hist, arch, start = parts
    a = with_fluctuations(_forecast(hist, arch, start, [0.0, 0.0, 0.5]), hist, "bootstrap")
    b = with_fluctuations(_forecast(hist, arch, start, [0.0, 0.0, 0.5]), hist, "bootstrap")
    T, C = _grid(start, 3, 200.0)
    da, db = a.msis_inputs(T, C), b.msis_inputs(T, C)
    np.testing.assert_array_equal(da.f107, db.f107)
    np.testing.assert_array_equal(da.ap, db.ap)
    assert not np.allclose(da.ap[0], da.ap[1])  # same level (k = 0), different weather
    # one case evaluated alone gives what it gives in the batch
    one = a.msis_inputs(T[1], np.ones(T.shape[1], np.int64))
    np.testing.assert_array_equal(one.f107a, da.f107a[1])
    np.testing.assert_array_equal(one.ap, da.ap[1])


def test_fluctuations_keep_the_forecast_level_and_look_like_the_record(parts):
    """Over cases and a year the drivers average to the forecast's level (to ~2-4 %: the
    realisations are random), their day-to-day F10.7 scatter and ap storms are those of the
    observed record, and the first day's F81 equals the smooth level (the observed 81-day mean)."""
    from leonid_core.spaceweather.fluctuations import with_fluctuations

    hist, arch, start = parts
    k = np.zeros(40)
    fc = _forecast(hist, arch, start, k)
    fl = with_fluctuations(fc, hist, "bootstrap")
    T, C = _grid(start, k.size)
    d, s = fl.msis_inputs(T, C), fc.msis_inputs(T, C)
    assert abs(np.mean(d.f107a / s.f107a) - 1) < 0.02
    assert abs(np.mean(d.f107 / s.f107) - 1) < 0.02
    assert abs(np.mean(d.ap[..., 1]) / np.mean(s.ap[..., 1]) - 1) < 0.08
    np.testing.assert_allclose(d.f107a[:, 0], s.f107a[:, 0])
    # the record around 2013 (the same activity): daily F10.7 / F81 scatter ~0.1-0.2, storms ap > 100
    rel = np.std(d.f107 / d.f107a)
    assert 0.05 < rel < 0.3
    assert np.max(d.ap[..., 1]) > 100 and np.median(d.ap[..., 1]) < np.mean(d.ap[..., 1])
    # the ap history is NRLMSISE-00's: element 2 is element 1 three hours before (times the
    # smooth Ap level at t, which moves by < 0.2 % in 3 hours)
    np.testing.assert_allclose(d.ap[:, 24:, 2], d.ap[:, 23:-1, 1], rtol=2e-3)


def test_fluctuations_lower_the_mean_density_as_the_record_does(parts):
    """Physics: NRLMSISE-00's density is concave in ap (its geomagnetic term saturates), so the
    observed, storm-structured drivers give LESS mean density at 450 km than their smooth mean
    (bench/smoothing_bias.py on the 90 shared objects: smooth drivers decay 3.2 % of the remaining
    life earlier, 2.8 % from ap); the bootstrapped drivers reproduce that sign."""
    import pymsis

    from leonid_core.spaceweather.fluctuations import with_fluctuations

    hist, arch, start = parts
    k = np.zeros(12)
    fc = _forecast(hist, arch, start, k)
    fl = with_fluctuations(fc, hist, "bootstrap")
    T, C = _grid(start, k.size, 365.0)
    d, s = fl.msis_inputs(T, C), fc.msis_inputs(T, C)
    dates = np.datetime64("1858-11-17T00:00") + (T[0] * 86400).astype("timedelta64[s]")
    rho_f = np.mean([pymsis.calculate(dates, 0.0, 0.0, 450.0, f107s=d.f107[c], f107as=d.f107a[c], aps=d.ap[c],
                                      version=0)[..., 0].mean() for c in range(k.size)])
    rho_s = np.mean([pymsis.calculate(dates, 0.0, 0.0, 450.0, f107s=s.f107[c], f107as=s.f107a[c], aps=s.ap[c],
                                      version=0)[..., 0].mean() for c in range(k.size)])
    assert 0.0 < rho_s / rho_f - 1.0 < 0.08


def test_pool_and_realisations_ignore_everything_after_the_start(parts):
    """Garbage in the record from the start day on changes nothing: the pool is cut at the start."""
    from test_known_at_start import spoiled

    from leonid_core.spaceweather.fluctuations import FluctuationPool, with_fluctuations

    hist, arch, start = parts
    bad = spoiled(hist, start, seed=9)
    pa, pb = FluctuationPool.from_history(hist, start), FluctuationPool.from_history(bad, start)
    assert pa.through_mjd <= start
    np.testing.assert_array_equal(pa.block_start, pb.block_start)
    a = with_fluctuations(_forecast(hist, arch, start, [0.0, 1.0]), hist, "bootstrap")
    b = with_fluctuations(_forecast(bad, arch, start, [0.0, 1.0]), bad, "bootstrap")
    T, C = _grid(start, 2, 60.0)
    np.testing.assert_array_equal(a.msis_inputs(T, C).ap, b.msis_inputs(T, C).ap)
    np.testing.assert_array_equal(a.msis_inputs(T, C).f107, b.msis_inputs(T, C).f107)
    with pytest.raises(ValueError, match="after the start"):
        from leonid_core.spaceweather.fluctuations import FluctuatingForecast

        FluctuatingForecast(_forecast(hist, arch, start, [0.0]), FluctuationPool.from_history(hist, start + 400.0))
