"""The compiled right-hand side: its geometry against numpy/geodesy, its in-kernel
NRLMSISE-00 call against pymsis.calculate, and the propagator's two density paths."""

from pathlib import Path

import numpy as np
import pandas as pd
import pymsis
import pytest

from leonid_core.dynamics import atmosphere
from leonid_core.dynamics import orbit_average as oa
from leonid_core.dynamics.atmosphere import density_kg_m3
from leonid_core.constants import OMEGA_EARTH_RAD_S, R_EARTH_KM
from leonid_core.dynamics.geodesy import inertial_xyz_to_geodetic
from leonid_core.dynamics.propagator import MeanElements, _Rhs, propagate
from leonid_core.spaceweather.source import ConstantSpaceWeather, MsisInputs
from leonid_core.timeutil import to_mjd


def _states(m, seed=3):
    rng = np.random.default_rng(seed)
    a = R_EARTH_KM + rng.uniform(250, 900, m)
    e = rng.uniform(0, 0.03, m)
    w = rng.uniform(0, 2 * np.pi, m)
    phi = rng.uniform(-3, 3, m)
    ex, ey = e * np.cos(w), e * np.sin(w)
    # (xi, eta) = R(-phi) (ex, ey)
    xi, eta = np.cos(phi) * ex + np.sin(phi) * ey, -np.sin(phi) * ex + np.cos(phi) * ey
    y = np.stack((a, xi, eta, rng.uniform(0.1, 3.0, m), rng.uniform(0, 2 * np.pi, m), phi))
    t = 58849.0 + rng.uniform(-3000, 3000, m)
    return t, y, rng


def _numpy_points(t, y, nq, short_period):
    """Node positions written out in numpy (the pre-compiled formulation) -> geodetic."""
    E, _ = oa.gauss_legendre_eccentric_anomaly(nq)
    a, inc, raan = y[0], y[3], y[4]
    ex = np.cos(y[5]) * y[1] - np.sin(y[5]) * y[2]
    ey = np.sin(y[5]) * y[1] + np.cos(y[5]) * y[2]
    if short_period:
        ey = ey + oa.j3_eccentricity_offset(a, ex * ex + ey * ey, inc)
    e = np.hypot(ex, ey)[:, None]
    argp = np.arctan2(ey, ex)[:, None]
    r = a[:, None] * (1 - e * np.cos(E))
    nu = 2 * np.arctan2(np.sqrt(1 + e) * np.sin(E / 2), np.sqrt(1 - e) * np.cos(E / 2))
    u = argp + nu
    ci, si = np.cos(inc)[:, None], np.sin(inc)[:, None]
    if short_period:
        r = r + oa.osculating_radius_offset_km(a[:, None], e, r, ci, si, np.cos(u), np.sin(u))
    cO, sO = np.cos(raan)[:, None], np.sin(raan)[:, None]
    x = r * (cO * np.cos(u) - sO * ci * np.sin(u))
    yy = r * (sO * np.cos(u) + cO * ci * np.sin(u))
    z = r * si * np.sin(u)
    return inertial_xyz_to_geodetic(x, yy, z, t[:, None])


@pytest.mark.parametrize("short_period", [True, False])
def test_quadrature_points_match_numpy_geodesy(short_period):
    t, y, _ = _states(40)
    nq = 16
    E, _ = oa.gauss_legendre_eccentric_anomaly(nq)
    lat, lon, alt = oa.quadrature_points(t, y, np.cos(E), np.sin(E), short_period)
    rlat, rlon, ralt = _numpy_points(t, y, nq, short_period)
    np.testing.assert_allclose(lat, rlat, atol=1e-9)
    dlon = (lon - rlon + 180.0) % 360.0 - 180.0
    np.testing.assert_allclose(dlon, 0.0, atol=1e-9)
    np.testing.assert_allclose(alt, ralt, atol=1e-8)


def test_msis_day_seconds_compiled_matches_pymsis_convention():
    rng = np.random.default_rng(7)
    mjd = np.concatenate([
        rng.uniform(to_mjd("1957-10-04"), to_mjd("2100-01-01"), 3000),
        # year and day boundaries, before and after 1970
        np.array([to_mjd(s) for s in ("1969-12-31T23:59:59.6", "1970-01-01", "2000-02-29T12:00",
                                      "2000-12-31T23:59:59", "2001-01-01", "1960-03-01", "2024-12-31T23:00")]),
    ])
    doy, sec = atmosphere.msis_day_seconds(mjd)
    got = np.array([oa.msis_day_seconds_nb(v) for v in mjd])
    np.testing.assert_array_equal(got[:, 0], doy)
    np.testing.assert_array_equal(got[:, 1], sec)


def _split_rates(t, y, cb, drivers, nq, short_period):
    E, w = oa.gauss_legendre_eccentric_anomaly(nq)
    lat, lon, alt = oa.quadrature_points(t, y, np.cos(E), np.sin(E), short_period)
    rho = density_kg_m3(t[:, None], lat, lon, alt,
                        MsisInputs(drivers.f107[:, None], drivers.f107a[:, None], drivers.ap[:, None, :]))
    return oa.averaged_rates(y, cb, np.ascontiguousarray(rho, float), np.cos(E), np.sin(E), w,
                             OMEGA_EARTH_RAD_S, short_period)


@pytest.mark.parametrize("short_period", [True, False])
def test_in_kernel_nrlmsise00_is_pymsis_bit_for_bit(short_period):
    fn = atmosphere.native_nrlmsise00()
    assert fn is not None, "compiled NRLMSISE-00 path unavailable on this machine"
    t, y, rng = _states(25)
    cb = rng.uniform(0.005, 0.1, t.size)
    drivers = MsisInputs(rng.uniform(65, 300, t.size), rng.uniform(65, 250, t.size), rng.uniform(0, 150, (t.size, 7)))
    nq = 24
    E, w = oa.gauss_legendre_eccentric_anomaly(nq)
    atmosphere.ensure_native_switches()
    dy, rho_mean, bad = oa.rates_nrlmsise00(fn, t, y, cb, drivers.f107, drivers.f107a, drivers.ap, np.cos(E),
                                            np.sin(E), w, OMEGA_EARTH_RAD_S, short_period)
    ref_dy, ref_rho = _split_rates(t, y, cb, drivers, nq, short_period)
    assert bad == -1
    np.testing.assert_array_equal(rho_mean, ref_rho)
    np.testing.assert_array_equal(dy, ref_dy)


def test_switches_restored_after_another_pymsis_caller():
    """Someone else calls pymsis with other switches: the kernel path must still use ours."""
    fn = atmosphere.native_nrlmsise00()
    t, y, rng = _states(5, seed=11)
    cb = np.full(t.size, 0.02)
    drivers = MsisInputs(np.full(t.size, 150.0), np.full(t.size, 140.0), rng.uniform(20, 200, (t.size, 7)))
    E, w = oa.gauss_legendre_eccentric_anomaly(16)
    ref_dy, _ = _split_rates(t, y, cb, drivers, 16, True)
    pymsis.calculate(np.datetime64("2020-01-01T00:00"), 0.0, 0.0, 400.0, 150.0, 150.0, [[4.0] * 7], version=0,
                     geomagnetic_activity=1, diurnal=0)
    atmosphere.ensure_native_switches()
    dy, _, _ = oa.rates_nrlmsise00(fn, t, y, cb, drivers.f107, drivers.f107a, drivers.ap, np.cos(E), np.sin(E), w,
                                   OMEGA_EARTH_RAD_S, True)
    np.testing.assert_array_equal(dy, ref_dy)


def test_propagator_density_paths_agree():
    """The fused kernel and the Python-side density call (any other density model) give
    the same propagation."""
    el = MeanElements.from_perigee_apogee(np.array([350.0, 480.0, 300.0]), np.array([370.0, 620.0, 900.0]),
                                          np.array([51.6, 97.4, 28.5]), argp_deg=[0.0, 90.0, 200.0])
    sw = ConstantSpaceWeather(160.0, 12.0)
    native = propagate(el, 58849.0, 0.02, sw, max_days=120)

    def pymsis_model(*args):  # not the default object -> the Python-side density path
        return density_kg_m3(*args)

    split = propagate(el, 58849.0, 0.02, sw, max_days=120, density_model=pymsis_model)
    assert native.n_steps == split.n_steps and native.n_density_calls == split.n_density_calls
    np.testing.assert_array_equal(native.final_a_km, split.final_a_km)
    np.testing.assert_array_equal(native.deorbit_mjd, split.deorbit_mjd)


def test_nonfinite_density_is_reported_with_position():
    """A density NRLMSISE-00 cannot give (here from a NaN driver) is a clear error naming the
    point and the drivers, in the first stage and in the compiled stages 2-4."""
    sw = ConstantSpaceWeather(float("nan"), 4.0)
    rhs = _Rhs(sw, 2, density_kg_m3, OMEGA_EARTH_RAD_S)  # 2 nodes: the Fortran prints lines per NaN point
    y = np.array([[R_EARTH_KM + 400.0], [0.001], [0.0], [0.9], [0.0], [0.0]])
    with pytest.raises(ValueError, match=r"non-finite density at alt=\d+\.\d km, lat=.*f107=nan"):
        rhs(np.array([58849.0]), y, np.array([0.02]), None)
    k1 = np.zeros((6, 1))
    with pytest.raises(ValueError, match=r"non-finite"):
        rhs.rk4_rest(np.array([58849.0]), y, np.array([0.02]), None, np.array([1.0]), k1)
    assert rhs.native is not None  # the compiled path stays on after reporting


def test_native_path_can_be_switched_off(monkeypatch, caplog):
    """LEONID_NATIVE_MSIS=0: no compiled NRLMSISE-00 routine, a warning says so, and the
    propagator gives the same result through pymsis.calculate."""
    el = MeanElements.from_perigee_apogee(400.0, 420.0, 51.6)
    sw = ConstantSpaceWeather(150.0, 10.0)
    ref = propagate(el, 58849.0, 0.02, sw, max_days=30)
    monkeypatch.setattr(atmosphere, "_native_state", {})
    monkeypatch.setenv(atmosphere.NATIVE_ENV, "0")
    with caplog.at_level("WARNING", logger="leonid_core.dynamics.atmosphere"):
        assert atmosphere.native_nrlmsise00() is None
    assert "LEONID_NATIVE_MSIS=0" in caplog.text
    off = propagate(el, 58849.0, 0.02, sw, max_days=30)
    np.testing.assert_array_equal(off.final_a_km, ref.final_a_km)


def _real_states(e_lo: float, e_hi: float):
    """Every element set of the embedded real histories (tests/data/tle) with e_lo <= e < e_hi at
    150-700 km mean SMA altitude -> (t_mjd, y (6, m)) in the propagator's state layout."""
    from leonid_core.backtest.setup import mean_elements_from_row
    from leonid_core.elements.history import parse_history_file

    root = Path(__file__).parent / "data" / "tle"
    idx = pd.read_csv(root / "index.csv")
    t, y = [], []
    for _, row in idx.iterrows():
        path = next((root / "histories").glob(f"{int(row['norad_id'])}.*"))
        df, _ = parse_history_file(path, row["format"], expected_norad_id=int(row["norad_id"]))
        df = df[df["sma_alt_km"].between(150.0, 700.0) & (df["eccentricity"] >= e_lo) & (df["eccentricity"] < e_hi)]
        for _, r in df.iterrows():
            el = mean_elements_from_row(r)
            t.append(float(r["epoch_mjd"]))
            y.append((el.a_km, el.e * np.cos(el.argp_rad), el.e * np.sin(el.argp_rad), el.inc_rad, el.raan_rad, 0.0))
    return np.array(t), np.ascontiguousarray(np.array(y).T)


@pytest.mark.parametrize("e_lo, e_hi, nodes, med_max, worst_max", [
    (0.0, 0.001, 10, 4e-4, 2e-3),  # the reduced rule (QuadratureConfig.near_circular_*)
    (0.001, 0.003, 12, 1.5e-4, 1e-3),  # the 12-node rule above it
])
def test_default_periodic_rules_match_the_dense_rule_on_real_states(e_lo, e_hi, nodes, med_max, worst_max):
    """The default rule's orbit-averaged da/dt and de/dt against 48 periodic nodes (which agree with
    Gauss-Legendre 48 to ~1e-6 here) on real element sets with their observed space weather
    (NRLMSISE-00's diurnal bulge, latitude and season through the compiled right-hand side).
    bench/quadrature_convergence.py on 26,240 states of 30 objects, e < 0.001, 10 nodes: median
    1.9e-4, max 2.4e-3 of da/dt; 0.001-0.003, 12 nodes: 5.6e-5, 1.0e-3; here (125 and 229 states,
    2026-12-21) 1.6e-4 / 7.4e-4 and 4.3e-5 / 4.4e-4. Fewer nodes are worse (the check can fail):
    6 nodes are 25-120x off in the median."""
    from leonid_core.dynamics.orbit_average import default_quadrature
    from leonid_core.dynamics.propagator import _Rhs
    from leonid_core.io.spaceweather_files import latest_history
    from leonid_core.spaceweather.history import historical_space_weather

    sw = historical_space_weather(latest_history())
    t, y = _real_states(e_lo, e_hi)
    assert t.size >= 50
    e = np.hypot(y[1], y[2])
    assert {default_quadrature(float(x)) for x in e} == {(nodes, True)}
    cb = np.full(t.size, 0.01)

    def rates(n):
        dy, _ = _Rhs(sw, n, density_kg_m3, OMEGA_EARTH_RAD_S, periodic_nodes=True)(t, y, cb, None)
        return dy[0], (y[1] * dy[1] + y[2] * dy[2]) / e

    ref_a, ref_e = rates(48)
    scale = np.abs(ref_a) / y[0]  # de/dt passes through zero: measured against |da/dt| / a
    errs = {}
    for n in (nodes, 6):
        da, de = rates(n)
        errs[n] = (np.abs(da - ref_a) / np.abs(ref_a), np.abs(de - ref_e) / scale)
    for err in errs[nodes]:
        assert np.median(err) < med_max and err.max() < worst_max
    assert np.median(errs[6][0]) > 10 * np.median(errs[nodes][0])


def test_quadrature_config_rules_and_checks():
    from leonid_core.dynamics.orbit_average import QuadratureConfig, default_quadrature

    assert default_quadrature(0.0) == (10, True) and default_quadrature(0.00099) == (10, True)
    assert default_quadrature(0.001) == (12, True) and default_quadrature(0.0029) == (12, True)
    assert default_quadrature(0.003) == (16, False) and default_quadrature(0.05) == (32, False)
    assert default_quadrature(0.1) == (48, False)
    one_rule = QuadratureConfig(near_circular_nodes=12)  # the rule before the reduced one
    assert default_quadrature(0.0005, one_rule) == (12, True)
    with pytest.raises(ValueError, match="near_circular_max_e"):
        QuadratureConfig(near_circular_max_e=0.01)
    with pytest.raises(ValueError, match="periodic_nodes"):
        QuadratureConfig(periodic_nodes=1)
