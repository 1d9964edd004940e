"""Physics tests of the semianalytic propagator: analytic limits, not snapshots."""

import numpy as np
import pytest

from leonid_core.constants import J2, MU_EARTH_KM3_S2, OMEGA_EARTH_RAD_S, R_EARTH_KM
from leonid_core.dynamics.orbit_average import j2_secular_rates
from leonid_core.dynamics.propagator import MeanElements, propagate
from leonid_core.spaceweather.source import (
    ConstantSpaceWeather,
    SpaceWeatherCoverageError,
    check_coverage,
)

EPOCH = 58849.0  # 2020-01-01
SW = ConstantSpaceWeather(180.0, 4.0)


def constant_density(rho_kg_m3):
    def model(mjd, lat, lon, alt, drivers):
        return np.full(np.broadcast(mjd, lat, lon, alt).shape, rho_kg_m3)

    return model


def exponential_density(rho0, h0_km, scale_height_km):
    def model(mjd, lat, lon, alt, drivers):
        return rho0 * np.exp(-(np.asarray(alt) - h0_km) / scale_height_km)

    return model


def test_j2_rates_match_independent_physics():
    # sun-synchronous: 700 km circular at 98.19 deg precesses ~ +0.9856 deg/day
    draan, _ = j2_secular_rates(R_EARTH_KM + 700.0, 0.0, np.deg2rad(98.19))
    assert np.rad2deg(draan) * 86400 == pytest.approx(0.9856, abs=0.003)
    # critical inclination: no apsidal motion
    _, dw = j2_secular_rates(7000.0, 0.01, np.arccos(np.sqrt(1 / 5)))
    assert abs(dw) < 1e-15


def test_drag_free_conserves_a_e_i_and_follows_j2_rates():
    el = MeanElements.from_perigee_apogee(500.0, 900.0, 51.5, raan_deg=10.0, argp_deg=20.0)
    days = 60.0
    res = propagate(el, EPOCH, 0.0, SW, max_days=days)
    assert res.status[0] == "max_duration"
    assert res.final_a_km[0] == pytest.approx(el.a_km, abs=1e-9)
    assert res.final_e[0] == pytest.approx(el.e, rel=1e-6)
    assert res.final_inc_rad[0] == pytest.approx(el.inc_rad, abs=1e-12)
    a, e, i = float(el.a_km), float(el.e), float(el.inc_rad)
    n = np.sqrt(MU_EARTH_KM3_S2 / a**3)
    p = a * (1 - e**2)
    draan = -1.5 * n * J2 * (R_EARTH_KM / p) ** 2 * np.cos(i)
    dargp = 0.75 * n * J2 * (R_EARTH_KM / p) ** 2 * (5 * np.cos(i) ** 2 - 1)
    t = days * 86400
    exp_raan = np.mod(np.deg2rad(10.0) + draan * t, 2 * np.pi)
    exp_argp = np.mod(np.deg2rad(20.0) + dargp * t, 2 * np.pi)
    assert np.angle(np.exp(1j * (res.final_raan_rad[0] - exp_raan))) == pytest.approx(0, abs=1e-7)
    assert np.angle(np.exp(1j * (res.final_argp_rad[0] - exp_argp))) == pytest.approx(0, abs=1e-5)


@pytest.mark.parametrize("inc_deg", [51.6, 97.0])
def test_circular_decay_in_constant_density_static_atmosphere(inc_deg):
    """da/dt = -rho C_B sqrt(mu a)  =>  sqrt(a) falls linearly; check a(t) and the crossing."""
    rho, cb = 2.0e-12, 0.02
    a0 = R_EARTH_KM + 400.0
    el = MeanElements(a0, 0.0, np.deg2rad(inc_deg), 0.0, 0.0)
    k = 1e3 * rho * cb * np.sqrt(MU_EARTH_KM3_S2) / 2.0  # d sqrt(a)/dt [km^0.5/s]
    days = 100.0
    res = propagate(el, EPOCH, cb, SW, max_days=days, density_model=constant_density(rho),
                    omega_atm_rad_s=0.0, short_period_radius=False)
    a_exact = (np.sqrt(a0) - k * days * 86400) ** 2
    assert res.final_a_km[0] == pytest.approx(a_exact, abs=1e-6)
    assert res.final_e[0] < 1e-12
    # time to reach 300 km
    t_cross = (np.sqrt(a0) - np.sqrt(R_EARTH_KM + 300.0)) / k / 86400
    res = propagate(el, EPOCH, cb, SW, density_model=constant_density(rho), omega_atm_rad_s=0.0,
                    short_period_radius=False)
    assert res.status[0] == "deorbited"
    assert res.deorbit_mjd[0] - EPOCH == pytest.approx(t_cross, abs=1e-3)


@pytest.mark.parametrize("inc_deg, sign", [(0.0, -1.0), (180.0, +1.0)])
def test_corotating_atmosphere_equatorial_limit(inc_deg, sign):
    """Equatorial circular orbit: v_rel = v -/+ omega r exactly, da/dt = -rho C_B sqrt(mu a)(1 -/+ omega/n)^2."""
    rho, cb = 1.0e-12, 0.03
    a0 = R_EARTH_KM + 450.0
    el = MeanElements(a0, 0.0, np.deg2rad(inc_deg), 0.0, 0.0)
    dt_days = 1.0
    res = propagate(el, EPOCH, cb, SW, max_days=dt_days, density_model=constant_density(rho),
                    short_period_radius=False)
    n = np.sqrt(MU_EARTH_KM3_S2 / a0**3)
    dadt = -1e3 * rho * cb * np.sqrt(MU_EARTH_KM3_S2 * a0) * (1 + sign * OMEGA_EARTH_RAD_S / n) ** 2
    assert (res.final_a_km[0] - a0) / (dt_days * 86400) == pytest.approx(dadt, rel=1e-4)


def test_eccentric_orbit_circularises_with_nearly_fixed_perigee():
    """King-Hele: in an exponential atmosphere (scale height H) the apogee falls while the
    perigee distance drops only by about (H/2) ln(e0/e) (high-eccentricity phase)."""
    el = MeanElements.from_perigee_apogee(250.0, 1500.0, 65.0)
    model = exponential_density(5e-11, 250.0, 45.0)
    res = propagate(el, EPOCH, 0.01, SW, density_model=model, record_history=True, max_days=3000,
                    short_period_radius=False)
    h = res.history
    a, e = h["a_km"][:, 0], h["e"][:, 0]
    ok = np.isfinite(a)
    perigee = a[ok] * (1 - e[ok]) - R_EARTH_KM
    apogee = a[ok] * (1 + e[ok]) - R_EARTH_KM
    assert res.status[0] == "deorbited"
    assert np.all(np.diff(e[ok]) <= 1e-12)  # monotone circularisation
    assert apogee[0] - apogee[-1] > 1000.0
    king_hele = 0.5 * 45.0 * np.log(e[ok][0] / e[ok][-1])
    assert perigee[0] - perigee[-1] == pytest.approx(king_hele, rel=0.25)
    assert apogee[0] - apogee[-1] > 20 * (perigee[0] - perigee[-1])


def test_batch_of_identical_cases_equals_single_case():
    el = MeanElements.from_perigee_apogee(480.0, 620.0, 51.5)
    single = propagate(el, EPOCH, 0.033, SW, max_days=120)
    batch = propagate(el, EPOCH, 0.033, SW, max_days=120, scale=np.ones(7))
    np.testing.assert_allclose(batch.final_a_km, single.final_a_km[0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(batch.final_e, single.final_e[0], rtol=0, atol=1e-12)
    assert batch.n_density_calls == single.n_density_calls  # one pymsis call per stage, not per case


def test_scale_is_equivalent_to_cb():
    el = MeanElements.from_perigee_apogee(400.0, 420.0, 40.0)
    r1 = propagate(el, EPOCH, np.array([0.02, 0.04]), SW, max_days=60)
    r2 = propagate(el, EPOCH, 0.02, SW, max_days=60, scale=np.array([1.0, 2.0]))
    np.testing.assert_allclose(r1.final_a_km, r2.final_a_km, atol=1e-9)
    assert r1.final_a_km[1] < r1.final_a_km[0]


def test_step_halving_converges_at_rk4_order():
    """Smooth problem (exponential atmosphere): halving the step cuts the error ~16x (RK4)."""
    el = MeanElements.from_perigee_apogee(300.0, 900.0, 51.5)
    model = exponential_density(2e-11, 300.0, 50.0)
    finals = []
    for f in (4.0, 2.0, 1.0):
        r = propagate(el, EPOCH, 0.02, SW, max_days=200, max_dh_km=8.0 * f, max_angle_rad=1.0 * f,
                      density_model=model, max_step_days=100.0, scheme="rk4")
        finals.append(r.final_a_km[0])
    d1, d2 = abs(finals[0] - finals[1]), abs(finals[1] - finals[2])
    assert d1 > 0 and d2 < d1 / 6.0


def test_default_steps_are_converged_with_msis():
    el = MeanElements.from_perigee_apogee(480.0, 620.0, 51.5)
    default = propagate(el, EPOCH, 0.033, SW, max_days=365).final_a_km[0]
    refined = propagate(el, EPOCH, 0.033, SW, max_days=365, max_dh_km=0.5, max_angle_rad=0.15).final_a_km[0]
    assert abs(default - refined) < 0.1  # km, after ~47 km of decay


def test_time_reversal_drag_free():
    el = MeanElements.from_perigee_apogee(600.0, 800.0, 28.5, 30.0, 40.0)
    fwd = propagate(el, EPOCH, 0.0, SW, max_days=20)
    back_el = MeanElements(fwd.final_a_km, fwd.final_e, fwd.final_inc_rad, fwd.final_raan_rad,
                           fwd.final_argp_rad)
    # integrating the drag-free J2 motion back by negating the rates == rotating back
    draan, dargp = j2_secular_rates(fwd.final_a_km, fwd.final_e, fwd.final_inc_rad)
    t = 20 * 86400
    assert np.mod(back_el.raan_rad - draan * t - np.deg2rad(30.0) + np.pi, 2 * np.pi) - np.pi == pytest.approx(0, abs=1e-7)
    assert np.mod(back_el.argp_rad - dargp * t - np.deg2rad(40.0) + np.pi, 2 * np.pi) - np.pi == pytest.approx(0, abs=1e-5)


def test_msis_density_decay_is_plausible_and_history_recorded():
    el = MeanElements.from_perigee_apogee(480.0, 620.0, 51.5)
    r = propagate(el, EPOCH, 0.033, SW, max_days=365, record_history=True)
    drop = 550.0 - (r.final_a_km[0] - R_EARTH_KM)
    assert 20.0 < drop < 120.0  # tens of km per year at F10.7 = 180 for C_B = 0.033
    h = r.history
    assert np.nanmax(h["t_mjd"]) == pytest.approx(EPOCH + 365)
    rho = h["rho_mean_kg_m3"][:, 0]
    assert np.all(rho[np.isfinite(rho)] > 1e-14) and np.all(rho[np.isfinite(rho)] < 1e-11)


class _FiniteSource:
    max_step_days = 1.0
    description = "finite"

    def __init__(self, lo, hi):
        self.coverage_mjd = (lo, hi)
        self.inner = ConstantSpaceWeather(150.0, 10.0)

    def msis_inputs(self, mjd, case=None):
        check_coverage(mjd, self.coverage_mjd, "test source")
        return self.inner.msis_inputs(mjd)


def test_leaving_space_weather_coverage_raises_or_stops_when_asked():
    el = MeanElements.from_perigee_apogee(500.0, 520.0, 51.5)
    src = _FiniteSource(EPOCH - 10, EPOCH + 30)
    with pytest.raises(SpaceWeatherCoverageError, match="coverage"):
        propagate(el, EPOCH, 0.02, src, max_days=365)
    r = propagate(el, EPOCH, 0.02, src, max_days=365, stop_at_coverage_end=True)
    assert r.status[0] == "coverage_end"
    assert np.isnan(r.deorbit_mjd[0])
    assert r.final_mjd[0] == pytest.approx(EPOCH + 30, abs=1e-5)


def test_already_below_threshold_and_bad_input():
    el = MeanElements.from_perigee_apogee(280.0, 290.0, 51.5)
    r = propagate(el, EPOCH, 0.02, SW)
    assert r.status[0] == "deorbited" and r.deorbit_mjd[0] == EPOCH
    with pytest.raises(ValueError, match="apogee"):
        MeanElements.from_perigee_apogee(500.0, 400.0, 51.5)
    with pytest.raises(ValueError, match="C_B"):
        propagate(MeanElements.from_perigee_apogee(500.0, 600.0, 51.5), EPOCH, -1.0, SW)


def test_osculating_radius_matches_sgp4_orbit_mean():
    """The density is sampled at mean radius + J2 short-period term; its orbit mean must equal
    python-sgp4's time-averaged osculating radius for the same element set (Vallado SGP4)."""
    from sgp4.api import WGS72, Satrec

    from leonid_core.dynamics.orbit_average import (
        gauss_legendre_eccentric_anomaly,
        j3_eccentricity_offset,
        osculating_radius_offset_km,
    )
    from leonid_core.elements.tle import parse_tle_file

    from pathlib import Path
    data = Path(__file__).parent / "data" / "tle" / "histories"  # real element sets
    checked = 0
    for path in sorted(data.glob("*.tle")):
        df, _ = parse_tle_file(path, fmt="auto")
        for k in (0, len(df) // 2, len(df) - 1):
            row = df.iloc[k]
            tle = Satrec.twoline2rv(row["line1"], row["line2"], WGS72)
            sat = Satrec()  # same elements without SGP4's drag terms (pure geometry)
            sat.sgp4init(WGS72, "i", tle.satnum, tle.jdsatepoch + tle.jdsatepochF - 2433281.5, 0.0, 0.0,
                         0.0, tle.ecco, tle.argpo, tle.inclo, tle.mo, tle.no_kozai, tle.nodeo)
            period_days = 2 * np.pi / sat.no_kozai / 1440.0
            tt = np.linspace(0.0, period_days, 720, endpoint=False)
            err, r, _ = sat.sgp4_array(np.full(tt.size, sat.jdsatepoch), sat.jdsatepochF + tt)
            assert not err.any()
            r_sgp4 = np.linalg.norm(r, axis=1).mean()
            a, e = float(row["sma_km"]), float(row["eccentricity"])
            inc, argp = np.deg2rad(row["inclination_deg"]), np.deg2rad(row["argp_deg"])
            # eccentricity vector with the J3 long-period offset, as the propagator uses
            ex, ey = e * np.cos(argp), e * np.sin(argp) + j3_eccentricity_offset(a, e * e, inc)
            e, argp = np.hypot(ex, ey), np.arctan2(ey, ex)
            E, w = gauss_legendre_eccentric_anomaly(64)
            rr = a * (1 - e * np.cos(E))
            nu = np.arctan2(np.sqrt(1 - e * e) * np.sin(E), np.cos(E) - e)
            u = argp + nu
            ro = rr + osculating_radius_offset_km(a, e, rr, np.cos(inc), np.sin(inc), np.cos(u), np.sin(u))
            r_model = np.sum(w * (1 - e * np.cos(E)) * ro)
            # 0.1 km: the remaining SGP4 short-period terms (e, w) of eccentric orbits
            assert r_model == pytest.approx(r_sgp4, abs=0.1), path.name
            assert abs(r_sgp4 - a) > 0.5  # the effect is real (km-level), not vacuous
            checked += 1
    assert checked >= 6


def test_periodic_rule_for_near_circular_orbits_matches_converged_quadrature():
    """The default 12-node periodic rule (e < 0.003) against Gauss-Legendre 64: the same decay
    in NRLMSISE-00 with real daily space weather to well within the step-size error, and exact
    for harmonics of E below 12 (it is the trapezoid rule of a periodic integrand)."""
    from leonid_core.dynamics.orbit_average import PERIODIC_NODES, periodic_eccentric_anomaly
    from leonid_core.io.spaceweather_files import latest_history
    from leonid_core.spaceweather.history import HistoricalSpaceWeather

    E, w = periodic_eccentric_anomaly(PERIODIC_NODES)
    for k in range(1, PERIODIC_NODES):
        assert abs(np.sum(w * np.cos(k * E))) < 1e-14 and abs(np.sum(w * np.sin(k * E))) < 1e-14
    assert abs(np.sum(w * np.cos(PERIODIC_NODES * E)) + 1.0) < 1e-12  # aliasing starts at n (not vacuous)
    sw = HistoricalSpaceWeather(latest_history())
    el = MeanElements.from_perigee_apogee(395.0, 410.0, 51.6)  # e = 0.0011
    t0 = 58850.0  # 2020-01-06
    default = propagate(el, t0, 0.02, sw, max_days=2000.0)
    assert default.status[0] == "deorbited"
    ref = propagate(el, t0, 0.02, sw, max_days=2000.0, n_quadrature=64)
    gl16 = propagate(el, t0, 0.02, sw, max_days=2000.0, n_quadrature=16)
    life = default.deorbit_mjd[0] - t0
    assert abs(default.deorbit_mjd[0] - ref.deorbit_mjd[0]) < 2e-4 * life  # GL16 (the former default):
    assert abs(gl16.deorbit_mjd[0] - ref.deorbit_mjd[0]) < 2e-4 * life  # the same bound
