"""The response-fraction density correction (leonid_core.drag.response_correction): its response
table against NRLMSISE-00 itself, the propagator's altitude-aware hook (compiled path against the
exact per-stage path), the TLE-pair factors, and kappa = 0 = the seed method."""

from __future__ import annotations

import numpy as np
import pytest

from leonid_core.constants import R_EARTH_KM
from leonid_core.drag.response_correction import (
    ALT_GRID_KM,
    F_GRID_SFU,
    F_REF_SFU,
    ResponseDensityCorrection,
    response_table,
    response_term,
)
from leonid_core.drag.solar_correction import (
    CB_METHODS,
    SolarDensityCorrection,
    corrected_pairs,
    correction_for,
)
from leonid_core.dynamics.atmosphere import density_kg_m3
from leonid_core.dynamics.propagator import MeanElements, propagate
from leonid_core.spaceweather.source import ConstantSpaceWeather, MsisInputs

EPOCH = 60000.0


def test_the_response_is_nrlmsise00s_own_and_grows_with_altitude():
    tab = response_table()
    assert tab.shape == (ALT_GRID_KM.size, F_GRID_SFU.size)
    i_ref = list(F_GRID_SFU).index(F_REF_SFU)
    np.testing.assert_allclose(tab[:, i_ref], 0.0, atol=1e-12)  # S(h, F_ref) = 0
    assert np.all(np.diff(tab, axis=1) > 0)  # more flux, more density at every altitude
    slope = np.polyfit(np.log(F_GRID_SFU), tab.T, 1)[0]  # d ln rho / d ln F81 per altitude
    assert np.all(np.diff(slope) > 0)  # the scale-height effect: a stronger response higher up
    at = {h: slope[list(ALT_GRID_KM).index(h)] for h in (300.0, 450.0, 600.0)}
    assert 1.2 < at[300.0] < 1.6 and 2.0 < at[450.0] < 2.4 and 2.6 < at[600.0] < 3.1
    # one entry recomputed directly from the model: 450 km, F81 = F10.7 = 210 sfu, the same means
    lat, lon = np.linspace(-75, 75, 7), np.arange(0, 360, 45)
    days = 51544.5 + 365.25 * (np.arange(4) + 0.5) / 4
    t, la, lo = np.meshgrid(days, lat, lon, indexing="ij")

    def mean_rho(f):
        return density_kg_m3(t, la, lo, 450.0, MsisInputs(f107=f, f107a=f, ap=np.full(t.shape + (7,), 15.0))).astype(float).mean()

    s_direct = np.log(mean_rho(210.0) / mean_rho(150.0))
    assert tab[list(ALT_GRID_KM).index(450.0), list(F_GRID_SFU).index(210.0)] == pytest.approx(s_direct, rel=1e-6)
    # bilinear between the nodes, clipped outside: never extrapolated beyond the fitted 130-225 sfu
    assert response_term(210.0, 450.0) == pytest.approx(-s_direct, rel=1e-6)
    assert response_term(F_REF_SFU, [300.0, 475.0]) == pytest.approx([0.0, 0.0], abs=1e-12)
    mid = response_term(200.0, 475.0)
    corners = [response_term(f, h) for f in (190.0, 210.0) for h in (450.0, 500.0)]
    assert mid == pytest.approx(np.mean(corners), rel=1e-12)
    assert response_term(400.0, 900.0) == response_term(F_GRID_SFU[-1], ALT_GRID_KM[-1])
    assert response_term(60.0, 100.0) == response_term(F_GRID_SFU[0], ALT_GRID_KM[0])
    with pytest.raises(ValueError, match="non-finite"):
        response_term(np.nan, 400.0)
    with pytest.raises(ValueError, match="kappa"):
        ResponseDensityCorrection(1.0)


def test_kappa_zero_is_the_seed_and_the_hook_gets_the_state_altitude():
    el = MeanElements.from_perigee_apogee(400.0, 420.0, 51.6)
    sw = ConstantSpaceWeather(200.0, 10.0)
    a = propagate(el, EPOCH, 0.02, sw, density_factor=ResponseDensityCorrection(0.0), max_days=800)
    b = propagate(el, EPOCH, 0.02, sw, max_days=800)
    assert a.deorbit_mjd[0] == b.deorbit_mjd[0]

    seen = []

    class Probe(ResponseDensityCorrection):
        def __call__(self, t_mjd, drivers, alt_km):
            seen.append(np.array(alt_km, float))
            return super().__call__(t_mjd, drivers, alt_km)

    c = propagate(el, EPOCH, 0.02, sw, density_factor=Probe(0.4), max_days=800)
    alts = np.concatenate(seen)
    # the mean SMA altitude along the decay; the last step's stage states (y + h k1 for the
    # default Kutta end stage) lie up to one step's decay (<= 2 km) below the 300 km crossing
    assert 297.9 < alts.min() and alts.max() < 411.0
    assert alts.max() > 409.0 and alts.min() < 302.0
    # at F81 = 200 sfu NRLMSISE-00 over-responds: the corrected density is lower, the life longer
    assert c.deorbit_mjd[0] > b.deorbit_mjd[0]
    fac = ResponseDensityCorrection(0.4).factor(0.0, 200.0, np.array([300.0, 400.0]))
    assert fac[1] < fac[0] < 1.0  # stronger at 400 km than at 300 km
    assert ResponseDensityCorrection(0.4).factor(0.0, 120.0, 400.0) > 1.0  # below F_ref: denser


def test_compiled_path_matches_the_exact_per_stage_path():
    """The compiled NRLMSISE-00 stages take the factor at the step's start altitude (RK4 stages
    2-4) or at y + h/2 k1 and y + h k1 (the default Kutta stages: measured 1.9e-6 of the life
    from the exact path, RK4's compiled path 7.9e-5); the Python path (any other density model)
    evaluates it at every stage's own state."""
    from test_solar_correction import LinearFluxSource

    src = LinearFluxSource(f0=130.0, slope_per_day=0.25)
    el = MeanElements.from_perigee_apogee(380.0, 400.0, 97.4)
    c = ResponseDensityCorrection(0.46)

    def same_model(mjd, lat, lon, alt, drivers):  # not density_kg_m3 itself: the Python path
        return density_kg_m3(mjd, lat, lon, alt, drivers)

    fast = propagate(el, EPOCH, 0.03, src, density_factor=c, max_days=400)
    exact = propagate(el, EPOCH, 0.03, src, density_model=same_model, density_factor=c, max_days=400)
    plain = propagate(el, EPOCH, 0.03, src, max_days=400)
    life = exact.deorbit_mjd[0] - EPOCH
    assert fast.status[0] == exact.status[0] == "deorbited"
    assert abs(fast.deorbit_mjd[0] - exact.deorbit_mjd[0]) < 1e-5 * life
    assert abs(plain.deorbit_mjd[0] - exact.deorbit_mjd[0]) > 1.0  # the correction matters here


def test_pair_factors_follow_each_pairs_altitude_and_flux():
    """Constant F81: a pair's mean factor is the factor along its altitude, linear between the
    two mean SMAs (= the factor at the mid altitude to second order); with the flux rising, the
    mean over the pair's time."""
    from pathlib import Path

    from test_cb_estimation import read_3le

    from leonid_core.drag.estimation import instantaneous_cb
    from test_solar_correction import LinearFluxSource

    l1, l2 = read_3le(Path(__file__).parent / "data" / "cb" / "43155_excerpt.tle")
    sw = ConstantSpaceWeather(190.0, 10.0)
    c = ResponseDensityCorrection(0.46)
    base = instantaneous_cb(l1[:40], l2[:40], sw)
    corr = corrected_pairs(base, c, sw)
    ok = (base.pairs["reject_reason"] == "").to_numpy()
    assert ok.sum() > 10
    p = base.pairs[ok]
    mid = c.factor(0.0, 190.0, p["sma_alt_mid_km"].to_numpy())
    np.testing.assert_allclose(corr.pairs.loc[ok, "density_factor"], mid, rtol=1e-6)
    np.testing.assert_allclose(corr.pairs.loc[ok, "cb_m2_per_kg"], p["cb_m2_per_kg"] / mid, rtol=1e-6)
    # time-varying flux: the trapezoid mean of the factor over the pair (alt ~ constant here)
    src = LinearFluxSource(f0=135.0, slope_per_day=2.0)
    t1, t2 = np.array([EPOCH]), np.array([EPOCH + 10.0])
    got = c.pair_factor(t1, t2, src, np.array([420.0]), np.array([420.0]))[0]
    tt = np.linspace(EPOCH, EPOCH + 10.0, 2001)
    assert got == pytest.approx(c.factor(tt, src.f81(tt), 420.0).mean(), rel=1e-4)
    assert R_EARTH_KM + 420.0 > 0  # altitudes are a - R_E


def test_correction_for_the_three_methods():
    """``--cb-method``: seed = no correction, solar-corrected = the F81 power law exactly as before,
    response-corrected = the response fraction; a correction object must match its method."""
    assert CB_METHODS == ("seed", "solar-corrected", "response-corrected")
    assert correction_for("seed") is None
    assert correction_for("solar-corrected") == SolarDensityCorrection()
    assert correction_for("solar-corrected").beta == 0.88
    assert correction_for("response-corrected") == ResponseDensityCorrection()
    assert correction_for("response-corrected").kappa == 0.47
    assert correction_for("response-corrected", 0.3).kappa == 0.3
    own = ResponseDensityCorrection(0.2)
    assert correction_for("response-corrected", own) is own
    with pytest.raises(ValueError, match="takes a SolarDensityCorrection"):
        correction_for("solar-corrected", own)
    with pytest.raises(ValueError, match="unknown C_B method 'magic'"):
        correction_for("magic")
