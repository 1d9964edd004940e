"""The propagator's integration schemes (``propagate(scheme=...)``) against physics.

Every scheme: exact drag-free J2 motion, the analytic constant-density decay, its convergence
order on a smooth problem, and the stage times and weights of the classical RK4 (the daily
drivers and the UT dependence of the orbit-mean density are sampled as RK4 samples them).
"""

import numpy as np
import pytest

from leonid_core.constants import MU_EARTH_KM3_S2, R_EARTH_KM
from leonid_core.dynamics.orbit_average import j2_secular_rates
from leonid_core.dynamics.propagator import SCHEMES, MeanElements, propagate
from leonid_core.spaceweather.source import ConstantSpaceWeather

EPOCH = 58849.0  # 2020-01-01T00:00Z
SW = ConstantSpaceWeather(150.0, 10.0)


def constant_density(rho):
    return lambda mjd, lat, lon, alt, drivers: np.full(np.broadcast(mjd, lat, lon, alt).shape, rho)


def exponential_density(rho0, h0_km, scale_height_km):
    return lambda mjd, lat, lon, alt, drivers: rho0 * np.exp(-(np.asarray(alt) - h0_km) / scale_height_km)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_drag_free_motion_is_exact(scheme):
    el = MeanElements.from_perigee_apogee(500.0, 900.0, 51.5, raan_deg=10.0, argp_deg=20.0)
    res = propagate(el, EPOCH, 0.0, SW, max_days=60.0, scheme=scheme)
    assert res.final_a_km[0] == pytest.approx(el.a_km, abs=1e-9)
    assert res.final_e[0] == pytest.approx(el.e, rel=1e-9)
    draan, dargp = j2_secular_rates(float(el.a_km), float(el.e), float(el.inc_rad))
    t = 60.0 * 86400
    assert np.angle(np.exp(1j * (res.final_raan_rad[0] - np.deg2rad(10.0) - draan * t))) == pytest.approx(0, abs=1e-9)
    assert np.angle(np.exp(1j * (res.final_argp_rad[0] - np.deg2rad(20.0) - dargp * t))) == pytest.approx(0, abs=1e-7)


@pytest.mark.parametrize("scheme", SCHEMES)
def test_constant_density_decay_matches_the_closed_form(scheme):
    """da/dt = -rho C_B sqrt(mu a) (static atmosphere, circular): sqrt(a) falls linearly."""
    rho, cb = 2.0e-12, 0.02
    a0 = R_EARTH_KM + 400.0
    el = MeanElements(a0, 0.0, np.deg2rad(51.6), 0.0, 0.0)
    k = 1e3 * rho * cb * np.sqrt(MU_EARTH_KM3_S2) / 2.0  # d sqrt(a)/dt [km^0.5/s]
    res = propagate(el, EPOCH, cb, SW, density_model=constant_density(rho), omega_atm_rad_s=0.0,
                    short_period_radius=False, scheme=scheme)
    t_cross = (np.sqrt(a0) - np.sqrt(R_EARTH_KM + 300.0)) / k / 86400
    assert res.status[0] == "deorbited"
    assert res.deorbit_mjd[0] - EPOCH == pytest.approx(t_cross, abs=1e-3)  # of ~190 days


@pytest.mark.parametrize("scheme, low, high", [("rk4", 12.0, 24.0), ("kutta3", 6.5, 12.0)])
def test_convergence_order_on_a_smooth_problem(scheme, low, high):
    """Exponential atmosphere, eccentric orbit: halving the step divides the error by ~2^p
    (RK4: p = 4, measured 16.1-16.5; Kutta's rule: p = 3, measured 8.8-9.7), against RK4 at
    1/32 of the default step."""
    errors = _errors(scheme, (1.0, 0.5, 0.25, 0.125))
    assert errors[0] > 1e-7
    ratios = errors[:-1] / errors[1:]
    assert np.all((ratios > low) & (ratios < high)), ratios


def test_reusing_the_end_stage_converges():
    """``kutta3-reuse`` takes the end stage (at y - h k1 + 2 h k2, O(h^2) from the step's
    result) as the next first stage: its error falls with the step (measured 1.9e-4 km at the
    default step, 5e-6 km at 1/8 of it, after 200 days and ~70 km of decay)."""
    errors = _errors("kutta3-reuse", (1.0, 0.125))
    assert errors[1] < errors[0] / 10.0 and errors[0] < 1e-3


def _errors(scheme, factors):
    el = MeanElements.from_perigee_apogee(300.0, 900.0, 51.5)
    model = exponential_density(2e-11, 300.0, 50.0)

    def final(f, sch):
        return propagate(el, EPOCH, 0.02, SW, max_days=200, max_dh_km=8.0 * f, max_angle_rad=1.0 * f,
                         density_model=model, max_step_days=100.0, scheme=sch).final_a_km[0]

    ref = final(1.0 / 32.0, "rk4")
    return np.array([abs(final(f, scheme) - ref) for f in factors])


def test_stage_times_and_weights_are_rk4s():
    """A density that varies with UT only, rho0 (1 + 0.5 cos 2 pi UT), 1-day steps from 00:00:
    the classical RK4 sees the factor 1/3 (1 + 0.5) + 2/3 (1 - 0.5) = 5/6 of rho0 per step
    (stages at 00:00, 12:00, 12:00, 24:00) -- and so does Kutta's rule (00:00, 12:00, 24:00;
    1/6, 4/6, 1/6). Not vacuous: the true daily mean is rho0, a midpoint rule would give 1/2."""
    rho0, cb, days = 2.0e-12, 0.02, 20.0

    def model(mjd, lat, lon, alt, drivers):
        return np.broadcast_to(rho0 * (1.0 + 0.5 * np.cos(2 * np.pi * np.asarray(mjd))),
                               np.broadcast(mjd, lat, lon, alt).shape)

    el = MeanElements(R_EARTH_KM + 400.0, 0.0, np.deg2rad(51.6), 0.0, 0.0)
    decay = {}
    for scheme in (*SCHEMES, "mean"):
        dm = constant_density(rho0) if scheme == "mean" else model
        r = propagate(el, EPOCH, cb, SW, max_days=days, density_model=dm, omega_atm_rad_s=0.0,
                      short_period_radius=False, max_step_days=1.0, scheme="rk4" if scheme == "mean" else scheme)
        decay[scheme] = float(el.a_km) - r.final_a_km[0]
    for scheme in SCHEMES:
        assert decay[scheme] / decay["mean"] == pytest.approx(5.0 / 6.0, rel=2e-4), scheme


def test_nonfinite_density_in_the_compiled_kutta_stages_is_reported_with_position():
    from leonid_core.constants import OMEGA_EARTH_RAD_S
    from leonid_core.dynamics.atmosphere import density_kg_m3
    from leonid_core.dynamics.propagator import _Rhs

    rhs = _Rhs(ConstantSpaceWeather(float("nan"), 4.0), 2, density_kg_m3, OMEGA_EARTH_RAD_S, scheme="kutta3")
    y = np.array([[R_EARTH_KM + 400.0], [0.001], [0.0], [0.9], [0.0], [0.0]])
    with pytest.raises(ValueError, match=r"non-finite density at alt=\d+\.\d km, lat=.*f107=nan"):
        rhs.step_rest(np.array([58849.0]), y, np.array([0.02]), None, np.array([1.0]), np.zeros((6, 1)))
    with pytest.raises(ValueError, match="unknown integration scheme 'rk2'"):
        propagate(MeanElements.from_perigee_apogee(400.0, 420.0, 51.6), EPOCH, 0.02, SW, scheme="rk2")
