"""Propulsive hold of a mean SMA altitude: Tsiolkovsky, drag make-up, hold-time scaling."""

import numpy as np
import pytest

from leonid_core.constants import MU_EARTH_KM3_S2, R_EARTH_KM
from leonid_core.dynamics.propagator import MeanElements, propagate
from leonid_core.dynamics.propulsion import G0_M_S2, Propulsion, propellant_for_delta_v_kg
from leonid_core.spaceweather.source import ConstantSpaceWeather

EPOCH = 58849.0
SW = ConstantSpaceWeather(150.0, 4.0)
RHO, CB = 1.0e-12, 0.01  # kg/m^3, m^2/kg
H_KM = 500.0
ISP = 220.0


def constant_density(mjd, lat, lon, alt, drivers):
    return np.full(np.broadcast(mjd, lat, lon, alt).shape, RHO)


def _run(prop, cb=CB, **kw):
    el = MeanElements(R_EARTH_KM + H_KM, 0.0, np.deg2rad(51.6), 0.0, 0.0)
    kw.setdefault("max_step_days", 2.0)
    return propagate(el, EPOCH, cb, SW, density_model=constant_density, omega_atm_rad_s=0.0,
                     short_period_radius=False, propulsion=prop, **kw)


def _drag_decel_m_s2(cb=CB, alt_km=H_KM):
    """Along-track drag deceleration on a circular orbit in a static atmosphere: rho C_B v^2 / 2."""
    v = np.sqrt(MU_EARTH_KM3_S2 / (R_EARTH_KM + alt_km)) * 1e3
    return 0.5 * RHO * cb * v**2


def test_hold_phase_delta_v_equals_integrated_drag_deceleration():
    days = 400.0
    prop = Propulsion(thrust_n=0.01, isp_s=ISP, wet_mass_kg=100.0, propellant_kg=10.0, hold_sma_alt_km=H_KM,
                      hold_until_mjd=EPOCH + days, cb_tracks_mass=False)
    res = _run(prop, max_days=days)
    p = res.propulsion
    assert p["hold_end_mjd"][0] == pytest.approx(EPOCH + days)
    expected = _drag_decel_m_s2() * days * 86400.0
    assert p["delta_v_m_s"][0] == pytest.approx(expected, rel=2e-3)
    # held within one step's decay below the hold altitude
    assert R_EARTH_KM + H_KM - 2.0 <= res.final_a_km[0] <= R_EARTH_KM + H_KM + 1e-9


def test_delta_v_and_mass_obey_tsiolkovsky():
    m0, mp = 100.0, 1.0
    prop = Propulsion(thrust_n=0.01, isp_s=ISP, wet_mass_kg=m0, propellant_kg=mp, hold_sma_alt_km=H_KM)
    res = _run(prop, max_days=3 * 365.25)
    p = res.propulsion
    ve = ISP * G0_M_S2
    # all propellant burnt, and the delta-v is the rocket equation's for it
    assert p["propellant_used_kg"][0] == pytest.approx(mp, rel=1e-12)
    assert p["final_mass_kg"][0] == pytest.approx(m0 - mp, rel=1e-12)
    assert p["delta_v_m_s"][0] == pytest.approx(ve * np.log(m0 / (m0 - mp)), rel=1e-9)
    # part-way through (hold_until before the propellant runs out): used = m0 (1 - exp(-dv/ve))
    part = _run(Propulsion(0.01, ISP, m0, mp, H_KM, hold_until_mjd=EPOCH + 200.0), max_days=250.0).propulsion
    assert 0 < part["propellant_used_kg"][0] < mp
    assert part["propellant_used_kg"][0] == pytest.approx(
        float(propellant_for_delta_v_kg(part["delta_v_m_s"][0], m0, ISP)), rel=1e-9)


def test_hold_time_scales_as_minus_log_of_propellant_fraction():
    """Constant drag deceleration a_d: T_hold = Isp g0 ln(m0 / (m0 - mp)) / a_d."""
    m0 = 100.0
    fractions = np.array([0.002, 0.005, 0.01])
    ends = []
    for f in fractions:
        prop = Propulsion(thrust_n=0.01, isp_s=ISP, wet_mass_kg=m0, propellant_kg=f * m0, hold_sma_alt_km=H_KM,
                          cb_tracks_mass=False)
        ends.append(_run(prop, max_days=5000.0).propulsion["hold_end_mjd"][0] - EPOCH)
    ends = np.array(ends)
    expected = ISP * G0_M_S2 * -np.log(1 - fractions) / _drag_decel_m_s2() / 86400.0
    np.testing.assert_allclose(ends, expected, rtol=5e-3)
    # not linear in mp: the ratio of the extremes follows the logarithm
    assert ends[-1] / ends[0] == pytest.approx(np.log(1 - fractions[-1]) / np.log(1 - fractions[0]), rel=2e-3)


def test_batched_cases_match_single_runs_and_free_decay_follows():
    """Per-case propulsion arrays in one batch; after the hold the case decays as a free one from H."""
    mps = np.array([0.2, 0.5])
    prop = Propulsion(thrust_n=0.01, isp_s=ISP, wet_mass_kg=100.0, propellant_kg=mps, hold_sma_alt_km=H_KM,
                      cb_tracks_mass=False)
    el = MeanElements(R_EARTH_KM + H_KM, 0.0, np.deg2rad(51.6), 0.0, 0.0)
    batch = propagate(el, EPOCH, np.full(2, CB), SW, density_model=constant_density, omega_atm_rad_s=0.0,
                      short_period_radius=False, propulsion=prop, max_step_days=2.0)
    single = _run(Propulsion(0.01, ISP, 100.0, 0.5, H_KM, cb_tracks_mass=False))
    assert batch.propulsion["hold_end_mjd"][1] == pytest.approx(single.propulsion["hold_end_mjd"][0], abs=1e-9)
    assert batch.deorbit_mjd[1] == pytest.approx(single.deorbit_mjd[0], abs=1e-9)
    # free decay from the hold altitude: sqrt(a) falls linearly at rho C_B sqrt(mu) / 2
    k = 1e3 * RHO * CB * np.sqrt(MU_EARTH_KM3_S2) / 2.0
    t_free = (np.sqrt(R_EARTH_KM + H_KM) - np.sqrt(R_EARTH_KM + 300.0)) / k / 86400.0
    free = batch.deorbit_mjd - batch.propulsion["hold_end_mjd"]
    np.testing.assert_allclose(free, t_free, rtol=2e-3)


def test_cb_tracking_mass_means_constant_drag_force():
    """C_B = Cd A / m with the mass falling: the drag force is constant, so the propellant
    burnt over a hold of T is F_drag T / (Isp g0) exactly (linear in T)."""
    m0, days = 100.0, 1000.0
    prop = Propulsion(thrust_n=0.01, isp_s=ISP, wet_mass_kg=m0, propellant_kg=20.0, hold_sma_alt_km=H_KM,
                      hold_until_mjd=EPOCH + days)
    p = _run(prop, max_days=days).propulsion
    f_drag = _drag_decel_m_s2() * m0  # N, C_B given at the wet mass
    assert p["propellant_used_kg"][0] == pytest.approx(f_drag * days * 86400 / (ISP * G0_M_S2), rel=3e-3)
    untracked = _run(Propulsion(0.01, ISP, m0, 20.0, H_KM, hold_until_mjd=EPOCH + days, cb_tracks_mass=False),
                     max_days=days).propulsion
    assert p["propellant_used_kg"][0] > untracked["propellant_used_kg"][0]


def test_thrust_limit_caps_the_delta_v_per_step():
    """A thruster weaker than the drag cannot hold: the object decays at the net deceleration."""
    m0 = 100.0
    f = 0.5 * _drag_decel_m_s2() * m0  # half the drag force
    prop = Propulsion(thrust_n=f, isp_s=ISP, wet_mass_kg=m0, propellant_kg=10.0, hold_sma_alt_km=H_KM + 50.0,
                      cb_tracks_mass=False)
    days = 100.0
    res = _run(prop, max_days=days)
    free = _run(None, max_days=days)
    # thrust-limited burn: dv = F/m dt per step (mass barely changes), so the SMA loss is about half
    drop_powered = R_EARTH_KM + H_KM - res.final_a_km[0]
    drop_free = R_EARTH_KM + H_KM - free.final_a_km[0]
    assert drop_powered == pytest.approx(0.5 * drop_free, rel=5e-3)


def test_invalid_propulsion_is_rejected():
    with pytest.raises(ValueError, match="propellant_kg"):
        Propulsion(0.01, ISP, 10.0, 10.0, H_KM)
    with pytest.raises(ValueError, match="thrust_n"):
        Propulsion(0.0, ISP, 10.0, 1.0, H_KM)
