"""Earth-fixed frames and geodetic coordinates (vectorised).

The inertial frame here is the true-of-date equator/equinox frame (TEME for SGP4
output is treated the same way); the Earth-fixed frame is obtained by a single
rotation by the Greenwich mean sidereal angle. Precession/nutation/polar motion
are ignored: they move a point by well under 1 km, which is irrelevant for
atmospheric density.
"""

from __future__ import annotations

import numpy as np

from leonid_core.constants import R_EARTH_KM, WGS84_FLATTENING

_E2 = WGS84_FLATTENING * (2.0 - WGS84_FLATTENING)  # first eccentricity squared
_B_KM = R_EARTH_KM * (1.0 - WGS84_FLATTENING)
_EP2 = _E2 / (1.0 - _E2)  # second eccentricity squared


def gmst_rad(mjd_ut1) -> np.ndarray:
    """Greenwich mean sidereal angle [rad] (IAU-82), UT1 ~ UTC MJD in."""
    return gmst_formula(np.asarray(mjd_ut1, dtype=float))


def gmst_formula(mjd_ut1):
    """The IAU-82 expression of :func:`gmst_rad` on floats or float arrays (no conversion;
    also compiled by numba for :mod:`leonid_core.dynamics.orbit_average`)."""
    tut = (mjd_ut1 - 51544.5) / 36525.0
    seconds = (
        67310.54841
        + (876600.0 * 3600.0 + 8640184.812866) * tut
        + 0.093104 * tut**2
        - 6.2e-6 * tut**3
    )
    return np.mod(np.deg2rad(seconds / 240.0), 2.0 * np.pi)


def inertial_to_geodetic(r_km, mjd_utc):
    """Inertial position(s) [km] (..., 3) at UTC MJD (broadcastable to ...) ->
    geodetic (lat_deg, lon_deg, alt_km) on WGS-84."""
    r_km = np.asarray(r_km, dtype=float)
    return inertial_xyz_to_geodetic(r_km[..., 0], r_km[..., 1], r_km[..., 2], mjd_utc)


def inertial_xyz_to_geodetic(x_km, y_km, z_km, mjd_utc):
    """As :func:`inertial_to_geodetic` with the three components as separate arrays."""
    theta = gmst_rad(mjd_utc)
    c, s = np.cos(theta), np.sin(theta)
    return ecef_to_geodetic(c * x_km + s * y_km, c * y_km - s * x_km, z_km)


def ecef_to_geodetic(x_km, y_km, z_km):
    """Earth-fixed Cartesian [km] -> (geodetic lat [deg], lon [deg], alt above WGS-84 [km]).

    Bowring's closed form (1976) with one iteration: latitude error < 1e-9 rad and
    altitude error < 1 mm between the surface and 2000 km (checked in the tests
    against a converged fixed-point solution).
    """
    x_km, y_km, z_km = (np.asarray(v, dtype=float) for v in (x_km, y_km, z_km))
    return bowring_geodetic(x_km, y_km, z_km)


def bowring_geodetic(x_km, y_km, z_km):
    """The formula of :func:`ecef_to_geodetic` on floats or float arrays (no conversion;
    also compiled by numba for :mod:`leonid_core.dynamics.orbit_average`)."""
    p = np.hypot(x_km, y_km)
    lon = np.arctan2(y_km, x_km)
    beta = np.arctan2(z_km * R_EARTH_KM, p * _B_KM)  # parametric latitude guess
    sb, cb = np.sin(beta), np.cos(beta)
    lat = np.arctan2(z_km + _EP2 * _B_KM * sb**3, p - _E2 * R_EARTH_KM * cb**3)
    sl, cl = np.sin(lat), np.cos(lat)
    n = R_EARTH_KM / np.sqrt(1.0 - _E2 * sl**2)
    # altitude formula valid at all latitudes
    alt = p * cl + z_km * sl - R_EARTH_KM**2 / n
    return np.rad2deg(lat), np.rad2deg(lon), alt
