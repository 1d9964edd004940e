"""The solar-activity density correction (cb-method solar-corrected): analytic limits of the
propagator hook, consistency between C_B estimation and propagation, and causality."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from leonid_core.constants import MU_EARTH_KM3_S2, R_EARTH_KM
from leonid_core.drag.solar_correction import (
    CB_METHODS,
    CB_METHOD_SEED,
    SolarDensityCorrection,
    corrected_pairs,
    correction_for,
)
from leonid_core.dynamics.atmosphere import density_kg_m3
from leonid_core.dynamics.propagator import MeanElements, propagate
from leonid_core.spaceweather.source import ConstantSpaceWeather, MsisInputs

EPOCH = 60000.0  # 2023-02-25


class LinearFluxSource:
    """F81 rising linearly in time (F10.7 = F81, Ap 10): a smooth, known activity change."""

    max_step_days = 1.0
    description = "linear F81"
    coverage_mjd = (-np.inf, np.inf)

    def __init__(self, f0=120.0, slope_per_day=0.2, t0=EPOCH):
        self.f0, self.g, self.t0 = f0, slope_per_day, t0

    def f81(self, t):
        return self.f0 + self.g * (np.asarray(t, float) - self.t0)

    def msis_inputs(self, mjd, case=None):
        f = self.f81(mjd)
        return MsisInputs(f107=f, f107a=f, ap=np.full(np.shape(f) + (7,), 10.0))


def test_factor_limits_and_clipping():
    c = SolarDensityCorrection.from_coefficients((0.5, 0, 0, 0, 0))
    assert c.factor(EPOCH, 150.0) == pytest.approx(1.0)  # F_ref
    assert c.factor(EPOCH, 150.0 * 1.21) == pytest.approx(1.21 ** -0.5, rel=1e-12)
    assert c.factor(EPOCH, 20.0) == c.factor(EPOCH, c.f_min_sfu)  # no extrapolation beyond the fit range
    assert c.factor(EPOCH, 400.0) == c.factor(EPOCH, c.f_max_sfu)
    zero = SolarDensityCorrection.from_coefficients((0, 0, 0, 0, 0))
    np.testing.assert_array_equal(zero.factor(EPOCH, [80.0, 200.0]), [1.0, 1.0])
    # seasonal terms: one year period, phase from J2000 (MJD 51544.5)
    s = SolarDensityCorrection.from_coefficients((0, 0.1, 0, -0.05, 0))
    assert s.factor(51544.5, 150.0) == pytest.approx(np.exp(0.05))
    assert s.factor(51544.5 + 365.25 / 2, 150.0) == pytest.approx(np.exp(-0.15))
    assert s.factor(51544.5 + 3 * 365.25, 150.0) == pytest.approx(np.exp(0.05))
    assert correction_for(CB_METHOD_SEED) is None
    with pytest.raises(ValueError, match="unknown C_B method"):
        correction_for("magic")
    with pytest.raises(ValueError, match="non-finite"):
        c.factor(EPOCH, [np.nan])


def test_factor_without_seasonal_terms_is_the_full_design_bit_for_bit():
    """The fast path (no seasonal terms: only -beta ln(F81/F_ref)) against the dot product with
    the full design of design_terms, on every broadcast the propagator and the pairs use."""
    from leonid_core.drag.solar_correction import design_terms

    rng = np.random.default_rng(7)
    for c in (SolarDensityCorrection(), SolarDensityCorrection.from_coefficients((0.5, 0, 0, 0, 0))):
        assert not any(c.coefficients[1:])
        for shape in ((1,), (21,), (2, 21), (400,)):
            f = rng.uniform(40.0, 320.0, shape)  # across both clip limits
            t = rng.uniform(36000.0, 62000.0, shape)
            full = np.exp(design_terms(t, f, c) @ np.asarray(c.coefficients))
            np.testing.assert_array_equal(c.factor(t, f), full)
        assert c.factor(np.array([EPOCH, EPOCH + 1.0]), 150.0).shape == (2,)
        assert c.factor(EPOCH, np.array([100.0, 200.0])).shape == (2,)
    seasonal = SolarDensityCorrection.from_coefficients((0.88, 0.02, 0, 0, 0))  # takes the full design
    assert seasonal.factor(51544.5, 150.0) == pytest.approx(np.exp(0.02), rel=1e-14)


def test_constant_activity_correction_equals_scaled_cb():
    """Constant drivers: rho x f is the same drag as C_B x f (drag is linear in rho C_B)."""
    el = MeanElements.from_perigee_apogee(420.0, 440.0, 51.6)
    sw = ConstantSpaceWeather(180.0, 8.0)
    c = SolarDensityCorrection.from_coefficients((0.8, 0, 0, 0, 0))
    f = float(c.factor(EPOCH, 180.0))
    a = propagate(el, EPOCH, 0.02, sw, density_factor=c, max_days=800)
    b = propagate(el, EPOCH, 0.02 * f, sw, max_days=800)
    assert a.status[0] == "deorbited"
    assert a.deorbit_mjd[0] == pytest.approx(b.deorbit_mjd[0], abs=1e-9)


def test_circular_decay_with_time_varying_correction_matches_analytic():
    """Constant density rho0, static atmosphere, factor f(t) = (F(t)/F_ref)^-beta with F linear
    in t: sqrt(a) falls by k * integral f dt; beta = 1 integrates to a logarithm."""
    rho, cb, beta = 2.0e-12, 0.02, 1.0
    src = LinearFluxSource(f0=100.0, slope_per_day=0.1)
    c = SolarDensityCorrection.from_coefficients((beta, 0, 0, 0, 0), f_min_sfu=1.0, f_max_sfu=1e4)
    a0 = R_EARTH_KM + 400.0
    el = MeanElements(a0, 0.0, np.deg2rad(51.6), 0.0, 0.0)

    def const(mjd, lat, lon, alt, drivers):
        return np.full(np.broadcast(mjd, lat, lon, alt).shape, rho)

    days = 100.0
    res = propagate(el, EPOCH, cb, src, max_days=days, density_model=const, omega_atm_rad_s=0.0,
                    short_period_radius=False, density_factor=c)
    k = 1e3 * rho * cb * np.sqrt(MU_EARTH_KM3_S2) / 2.0  # d sqrt(a)/dt at f = 1 [km^0.5/s]
    integral_s = c.f_ref_sfu / src.g * np.log(src.f81(EPOCH + days) / src.f0) * 86400.0
    a_exact = (np.sqrt(a0) - k * integral_s) ** 2
    assert res.final_a_km[0] == pytest.approx(a_exact, abs=2e-4)
    # and it is not the uncorrected answer
    assert abs(res.final_a_km[0] - (np.sqrt(a0) - k * days * 86400) ** 2) > 1.0


def test_native_midpoint_factor_matches_exact_stagewise_path():
    """The compiled NRLMSISE-00 path gives stages 2-4 one factor, (4 f_mid + f_end) / 5; the
    Python path (a density model with the factor inside) applies it exactly at every stage."""
    src = LinearFluxSource(f0=110.0, slope_per_day=0.25)
    c = SolarDensityCorrection.from_coefficients((0.7, 0.1, 0.05, -0.1, 0.03))
    el = MeanElements.from_perigee_apogee(380.0, 400.0, 97.4)

    def corrected(mjd, lat, lon, alt, drivers):
        return density_kg_m3(mjd, lat, lon, alt, drivers) * c.factor(mjd, drivers.f107a)

    fast = propagate(el, EPOCH, 0.03, src, density_factor=c, max_days=400)
    exact = propagate(el, EPOCH, 0.03, src, density_model=corrected, max_days=400)
    plain = propagate(el, EPOCH, 0.03, src, max_days=400)
    life = exact.deorbit_mjd[0] - EPOCH
    assert fast.status[0] == exact.status[0] == "deorbited"
    assert abs(fast.deorbit_mjd[0] - exact.deorbit_mjd[0]) < 1e-4 * life
    assert abs(plain.deorbit_mjd[0] - exact.deorbit_mjd[0]) > 1.0  # the correction matters here


def test_corrected_pairs_match_an_exactly_corrected_density(tmp_path):
    """The pair factor (time mean of the factor over the pair) against instantaneous C_B
    recomputed with the factor applied at every density sample: same windowed C_B to 0.1 %."""
    from pathlib import Path

    from test_cb_estimation import read_3le

    from leonid_core.drag.estimation import instantaneous_cb
    from leonid_core.drag.filtering import estimate_cb

    l1, l2 = read_3le(Path(__file__).parent / "data" / "cb" / "43155_excerpt.tle")
    l1, l2 = l1[:60], l2[:60]
    src = LinearFluxSource(f0=120.0, slope_per_day=1.0)  # a steep rise: 1 sfu/day
    c = SolarDensityCorrection.from_coefficients((0.8, 0.1, 0.05, -0.1, 0.03))

    def corrected(mjd, lat, lon, alt, drivers):
        return density_kg_m3(mjd, lat, lon, alt, drivers) * c.factor(mjd, drivers.f107a)

    base = instantaneous_cb(l1, l2, src)
    exact = instantaneous_cb(l1, l2, src, density_model=corrected)
    approx = corrected_pairs(base, c, src)
    ok = base.pairs["reject_reason"] == ""
    assert ok.sum() > 20
    rel = (approx.pairs.loc[ok, "cb_m2_per_kg"] / exact.pairs.loc[ok, "cb_m2_per_kg"] - 1).abs()
    # a long pair sees the density rise with F while the factor falls (their covariance):
    # worst pair 0.7 % at this 1 sfu/day rise, typical 1e-4
    assert rel.max() < 1e-2 and rel.median() < 2e-4
    e1, e2 = estimate_cb(approx), estimate_cb(exact)
    assert e1.cb_m2_per_kg == pytest.approx(e2.cb_m2_per_kg, rel=1e-3)
    # the correction moved it (F rose by ~60 sfu over the excerpt)
    assert abs(estimate_cb(base).cb_m2_per_kg / e1.cb_m2_per_kg - 1) > 0.02


def test_seed_method_is_beta_zero():
    """beta = 0 reproduces the seed method exactly (same pair table values, same propagation)."""
    el = MeanElements.from_perigee_apogee(400.0, 420.0, 51.6)
    src = LinearFluxSource()
    a = propagate(el, EPOCH, 0.02, src, density_factor=SolarDensityCorrection.from_coefficients((0, 0, 0, 0, 0)),
                  max_days=500)
    b = propagate(el, EPOCH, 0.02, src, max_days=500)
    assert a.deorbit_mjd[0] == b.deorbit_mjd[0]


@pytest.fixture(scope="module")
def sample_setup():
    """A real embedded object (AALTO-1) set up as the backtest does."""
    from leonid_core.io.tle_store import embedded_sample_dir
    from leonid_core.backtest.setup import prepare_object
    from leonid_core.elements.history import parse_history_file
    from leonid_core.io.spaceweather_files import latest_history
    from leonid_core.spaceweather.history import HistoricalSpaceWeather

    hist = latest_history()
    path = embedded_sample_dir() / "histories" / "42775.tle"
    table, _ = parse_history_file(path, "3le", expected_norad_id=42775)
    table = table.sort_values("epoch_mjd").reset_index(drop=True)
    setup = prepare_object(42775, table, None, HistoricalSpaceWeather(hist))
    return setup, table, hist


def test_no_information_after_the_start_is_used(sample_setup):
    """Every element set after the start replaced by garbage (SMA and plane perturbed): the
    historical and predictive predictions of both C_B methods are identical. The space weather
    after the start is mutated too for the predictive scenario (here beyond the 40 days the
    NRLMSISE-00 81-day centred F10.7 reaches; all of it from the start on:
    tests/test_known_at_start.py)."""
    from test_cb_estimation import edit_line2

    from leonid_core.backtest.predict import ObjectExcluded, predict_object
    from leonid_core.drag.estimation import instantaneous_cb
    from leonid_core.io.msfc_files import default_archive
    from leonid_core.spaceweather.history import HistoricalSpaceWeather

    setup, table, hist = sample_setup
    after = table["epoch_mjd"].to_numpy() > setup.start_mjd
    rng = np.random.default_rng(1)
    l2 = table["line2"].tolist()
    for k in np.flatnonzero(after):  # mean motion +-1 %, inclination shifted: another orbit
        l2[k] = edit_line2(l2[k], inc_deg=float(l2[k][8:16]) + 0.3,
                           n_rev_day=float(l2[k][52:63]) * (1 + 0.01 * rng.standard_normal()))
    sw = HistoricalSpaceWeather(hist)
    mutated = dataclasses.replace(setup, inst_to_truth=instantaneous_cb(table["line1"].tolist(), l2, sw))
    hist_m = dataclasses.replace(hist, f107_obs=np.where(hist.mjd > setup.start_mjd + 41, 300.0, hist.f107_obs))
    for method in CB_METHODS:  # seed, and the solar correction in both forms
        for scenario, h2 in (("historical", hist), ("predictive", hist_m)):
            arch = default_archive() if scenario == "predictive" else None
            a = predict_object(setup, scenario, 0.2, 4, hist, cb_method=method, archive=arch).predictions
            b = predict_object(mutated, scenario, 0.2, 4, h2, cb_method=method, archive=arch).predictions
            np.testing.assert_array_equal(a["predicted_mjd"], b["predicted_mjd"])
            assert a["cb_m2_per_kg"].iat[0] == b["cb_m2_per_kg"].iat[0]
    # the mutation is real: the perfect scenario (which reads the final year) cannot use it
    pa = predict_object(setup, "perfect", 0.0, 0, hist).predictions
    with pytest.raises(ObjectExcluded, match="did not converge"):
        predict_object(mutated, "perfect", 0.0, 0, hist)
    assert len(pa) == 1


def test_methods_differ_on_a_real_object(sample_setup):
    from leonid_core.backtest.predict import predict_object

    setup, _, hist = sample_setup
    s = predict_object(setup, "historical", 0.0, 0, hist, cb_method="seed").predictions
    c = predict_object(setup, "historical", 0.0, 0, hist, cb_method="solar-corrected",
                       coefficients=(0.8, 0.1, 0, 0, 0)).predictions
    assert s["predicted_mjd"].iat[0] != c["predicted_mjd"].iat[0]


def test_auto_dispersion_is_one_table_per_method_and_scenario():
    from flows.commands._args import dispersions
    from leonid_core.backtest.dispersion import AUTO_DISPERSION, SCENARIOS, auto_dispersion
    from leonid_core.drag.solar_correction import CB_METHODS

    assert dispersions("auto") == []  # the flow then asks auto_dispersion per scenario and C_B method
    assert set(AUTO_DISPERSION) == set(CB_METHODS)
    for m in CB_METHODS:
        for s in SCENARIOS:
            assert auto_dispersion(s, m) == AUTO_DISPERSION[m][s] > 0
    assert auto_dispersion("historical", "solar-corrected") == 0.25
    assert auto_dispersion("historical", "seed") == 0.35
    with pytest.raises(ValueError, match="C_B method"):
        auto_dispersion("historical", "magic")
