"""NRLMSISE-00 via pymsis (one call per batch, same numbers as pymsis itself) and the frames."""

import numpy as np
import pymsis
import pytest

from leonid_core.dynamics import atmosphere
from leonid_core.constants import R_EARTH_KM, WGS84_FLATTENING
from leonid_core.dynamics.geodesy import ecef_to_geodetic, gmst_rad, inertial_to_geodetic
from leonid_core.spaceweather.source import ConstantSpaceWeather, MsisInputs
from leonid_core.timeutil import mjd_to_datetime64, to_mjd


def test_density_equals_pymsis_point_by_point_in_one_call(monkeypatch):
    rng = np.random.default_rng(3)
    n = 50
    mjd = to_mjd("2021-06-01") + rng.uniform(0, 30, n)
    lat, lon, alt = rng.uniform(-80, 80, n), rng.uniform(-180, 180, n), rng.uniform(150, 900, n)
    f107, f107a = rng.uniform(70, 250, n), rng.uniform(70, 200, n)
    ap = rng.uniform(0, 80, (n, 7))
    calls = []
    real = pymsis.calculate
    monkeypatch.setattr(atmosphere.pymsis, "calculate", lambda *a, **k: calls.append(1) or real(*a, **k))
    rho = atmosphere.density_kg_m3(mjd, lat, lon, alt, MsisInputs(f107, f107a, ap))
    assert len(calls) == 1  # one pymsis call for the whole batch
    for k in range(0, n, 7):  # the reference: pymsis on one point at a time
        ref = real(mjd_to_datetime64(mjd[k:k + 1]), lon[k:k + 1], lat[k:k + 1], alt[k:k + 1], f107[k:k + 1],
                   f107a[k:k + 1], ap[k:k + 1], version=0, geomagnetic_activity=-1)[0, pymsis.Variable.MASS_DENSITY]
        assert rho[k] == pytest.approx(ref, rel=1e-12)


def test_density_physics_sanity():
    sw = ConstantSpaceWeather(150.0, 10.0)
    t = np.full(4, to_mjd("2020-01-01T12:00"))
    rho = atmosphere.density_kg_m3(t, 0.0, 0.0, np.array([200.0, 300.0, 500.0, 800.0]), sw.msis_inputs(t))
    assert np.all(np.diff(np.log(rho)) < 0)  # decreases with altitude
    assert 1e-12 < rho[2] < 2e-11 and 1e-10 < rho[0] < 1e-9  # NRLMSISE-00 orders of magnitude
    lo = atmosphere.density_kg_m3(t[:1], 0.0, 0.0, 500.0, ConstantSpaceWeather(70.0, 4.0).msis_inputs(t[:1]))
    hi = atmosphere.density_kg_m3(t[:1], 0.0, 0.0, 500.0, ConstantSpaceWeather(250.0, 4.0).msis_inputs(t[:1]))
    assert hi[0] / lo[0] > 5  # solar activity drives 500 km density by an order of magnitude


def test_gmst_matches_skyfield():
    from skyfield.api import load

    ts = load.timescale(builtin=True)
    for iso in ("2000-01-01T12:00:00", "2013-11-11T00:00:00", "2024-06-30T18:30:00"):
        y, mo, d = (int(x) for x in iso[:10].split("-"))
        hh, mm, ss = (int(x) for x in iso[11:].split(":"))
        t = ts.utc(y, mo, d, hh, mm, ss)
        ours = np.rad2deg(gmst_rad(to_mjd(iso))) / 15.0
        diff = (ours - t.gmst + 12) % 24 - 12
        assert abs(diff) * 3600 < 1.0  # < 1 s of sidereal time (UT1 - UTC ignored)


def test_geodetic_round_trip_and_poles():
    f = WGS84_FLATTENING
    e2 = f * (2 - f)
    rng = np.random.default_rng(0)
    lat, lon, h = rng.uniform(-89.9, 89.9, 2000), rng.uniform(-180, 180, 2000), rng.uniform(0, 2000, 2000)
    la, lo = np.deg2rad(lat), np.deg2rad(lon)
    n = R_EARTH_KM / np.sqrt(1 - e2 * np.sin(la) ** 2)
    x, y, z = (n + h) * np.cos(la) * np.cos(lo), (n + h) * np.cos(la) * np.sin(lo), (n * (1 - e2) + h) * np.sin(la)
    glat, glon, galt = ecef_to_geodetic(x, y, z)
    assert np.max(np.abs(glat - lat)) < 1e-6 and np.max(np.abs(galt - h)) < 1e-6
    # geodetic altitude at the pole: 21.4 km more than above a sphere of the equatorial radius
    _, _, alt_pole = ecef_to_geodetic(0.0, 0.0, R_EARTH_KM + 400.0)
    assert alt_pole == pytest.approx(400.0 + R_EARTH_KM * f, abs=1e-6)
    # inertial -> geodetic rotates by GMST only
    mjd = to_mjd("2022-03-20T06:00")
    lat1, lon1, _ = inertial_to_geodetic(np.array([R_EARTH_KM + 500.0, 0.0, 0.0]), mjd)
    assert lat1 == pytest.approx(0.0, abs=1e-9)
    assert np.deg2rad(lon1) == pytest.approx(np.angle(np.exp(-1j * gmst_rad(mjd))), abs=1e-9)
