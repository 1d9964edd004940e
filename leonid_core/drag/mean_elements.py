"""Mean elements of TLE element sets as SGP4 reads them (WGS-72), the BSTAR conversion, and
the SGP4 geometry the C_B estimate (:mod:`leonid_core.drag.estimation`) samples.

BSTAR conversion (:func:`bstar_to_cb_m2_per_kg`): SGP4's fitted drag term,
``C_B = 2 B* / (R rho0)`` with ``R = 6375.135`` and ``rho0 = 2.461e-5`` (B* in 1/earth-radii);
see the estimation module's docstring for the units.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from sgp4.api import WGS72, Satrec

from leonid_core.constants import R_EARTH_KM

#: Earth radius used by the BSTAR definition [km]
BSTAR_EARTH_RADIUS_KM = 6375.135
#: Reference density of the BSTAR definition [kg/m^2 per km of radius] (= 2.461e-8 kg/m^3)
BSTAR_RHO0_KG_M2_PER_KM = 2.461e-5
#: JD of the SGP4 "epoch" origin (1949-12-31 00:00 UT)
_JD_SGP4_EPOCH0 = 2433281.5
JD_MJD0 = 2400000.5


def bstar_to_cb_m2_per_kg(bstar_per_earth_radii) -> np.ndarray:
    """TLE BSTAR [1/earth-radii] -> C_B [m^2/kg]: ``C_B = 2 B* / (R rho0)``.

    ``R = 6375.135 km`` and ``rho0 = 2.461e-5 kg/m^2/km`` (see module doc), so
    ``R rho0 = 0.15689 kg/m^2`` and B* = 1e-4 /ER gives 1.2748e-3 m^2/kg.
    """
    b = np.asarray(bstar_per_earth_radii, dtype=float)
    return 2.0 * b / (BSTAR_EARTH_RADIUS_KM * BSTAR_RHO0_KG_M2_PER_KM)


def read_satrecs(line1, line2, object_id: str) -> list[Satrec]:
    """SGP4 records of TLE lines; ValueError naming the object and element set for an
    unreadable set, an SGP4 initialisation error or a deep-space orbit."""
    out = []
    for k, (l1, l2) in enumerate(zip(line1, line2)):
        try:
            s = Satrec.twoline2rv(str(l1), str(l2))
        except Exception as exc:  # sgp4 raises ValueError with varying messages
            raise ValueError(f"{object_id}: element set {k} could not be read by SGP4: {exc}") from exc
        if s.error != 0:
            raise ValueError(f"{object_id}: element set {k}: SGP4 initialisation error code {s.error}")
        if s.method != "n":
            raise ValueError(
                f"{object_id}: element set {k} is a deep-space (period >= 225 min) orbit; "
                "C_B estimation is implemented for near-Earth (LEO) element sets only"
            )
        out.append(s)
    return out



def mean_element_table(sats) -> pd.DataFrame:
    """Mean elements of SGP4 records (WGS-72 constants), one row each.

    Columns: ``epoch_mjd`` (UTC MJD), ``a_km`` (un-Kozai'd mean SMA = SGP4's ``a``),
    ``sma_alt_km`` (a - 6378.137), ``e``, ``inc_deg``, ``raan_deg``, ``argp_deg``,
    ``nodedot_deg_day`` (SGP4 secular node rate), ``bstar_per_earth_radii``,
    ``cb_bstar_m2_per_kg``, ``h_mean_m2_s`` (= sqrt(mu a (1-e^2)), m^2/s).
    """
    n = len(sats)
    g = np.array(
        [
            (s.jdsatepoch - JD_MJD0 + s.jdsatepochF, s.a * s.radiusearthkm, s.ecco, s.inclo, s.nodeo,
             s.argpo, s.nodedot, s.bstar, s.mu)
            for s in sats
        ],
        dtype=float,
    ).reshape(n, 9)
    a_km, e = g[:, 1], g[:, 2]
    h = np.sqrt(g[:, 8] * a_km * (1.0 - e**2)) * 1.0e6  # km^2/s -> m^2/s
    return pd.DataFrame(
        {
            "epoch_mjd": g[:, 0],
            "a_km": a_km,
            "sma_alt_km": a_km - R_EARTH_KM,
            "e": e,
            "inc_deg": np.rad2deg(g[:, 3]),
            "raan_deg": np.rad2deg(g[:, 4]),
            "argp_deg": np.rad2deg(g[:, 5]),
            "nodedot_deg_day": np.rad2deg(g[:, 6]) * 1440.0,
            "bstar_per_earth_radii": g[:, 7],
            "cb_bstar_m2_per_kg": bstar_to_cb_m2_per_kg(g[:, 7]),
            "h_mean_m2_s": h,
        }
    )


def _plane_normals(inc_deg, raan_deg):
    i, o = np.deg2rad(inc_deg), np.deg2rad(raan_deg)
    return np.stack((np.sin(i) * np.sin(o), -np.sin(i) * np.cos(o), np.cos(i)), axis=-1)


def plane_angle_deg(inc1_deg, raan1_deg, nodedot1_deg_day, dt_days, inc2_deg, raan2_deg) -> np.ndarray:
    """Angle [deg] between the mean orbital plane of set 1 carried to the epoch of set 2
    (RAAN advanced at SGP4's secular node rate over ``dt_days``, may be negative) and
    the mean plane of set 2."""
    n1 = _plane_normals(inc1_deg, np.asarray(raan1_deg) + np.asarray(nodedot1_deg_day) * dt_days)
    n2 = _plane_normals(inc2_deg, raan2_deg)
    c = np.clip(np.sum(n1 * n2, axis=-1), -1.0, 1.0)
    # arccos is ill-conditioned near 0: use the cross-product norm
    s = np.linalg.norm(np.cross(n1, n2), axis=-1)
    return np.rad2deg(np.arctan2(s, c))


def sma_chord_residual_km(t_mjd: np.ndarray, a_km: np.ndarray) -> np.ndarray:
    """Residual of each mean SMA from the straight line through its two neighbours in
    time (interior points), or from the extrapolation of its two nearest neighbours on
    the one available side (first/last point). NaN when fewer than 3 points."""
    t, a = np.asarray(t_mjd, float), np.asarray(a_km, float)
    n = t.size
    r = np.full(n, np.nan)
    if n < 3:
        return r
    t0, t1, t2 = t[:-2], t[1:-1], t[2:]
    w = np.where(t2 > t0, (t1 - t0) / np.where(t2 > t0, t2 - t0, 1.0), 0.5)
    r[1:-1] = a[1:-1] - (a[:-2] + w * (a[2:] - a[:-2]))

    def extrap(tq, ta, tb, aa, ab):
        return aa + (ab - aa) * (tq - ta) / (tb - ta) if tb != ta else aa

    r[0] = a[0] - extrap(t[0], t[1], t[2], a[1], a[2])
    r[-1] = a[-1] - extrap(t[-1], t[-3], t[-2], a[-3], a[-2])
    return r



def zero_drag_satrec(s: Satrec) -> Satrec:
    """Copy of an SGP4 record with BSTAR, ndot, nddot set to 0 (pure gravity geometry)."""
    z = Satrec()
    z.sgp4init(
        WGS72, "i", s.satnum, s.jdsatepoch + s.jdsatepochF - _JD_SGP4_EPOCH0,
        0.0, 0.0, 0.0, s.ecco, s.argpo, s.inclo, s.mo, s.no_kozai, s.nodeo,
    )
    return z


def mean_kepler_states(s: Satrec, tsince_min: np.ndarray):
    """States [km, km/s] on the Keplerian ellipse of the MEAN elements (a = SGP4's
    Brouwer a, e, i) with SGP4's secular rates of M, omega and RAAN -- no short-period
    terms. This is the geometry a mean-element propagator evaluates its density on."""
    a = s.a * s.radiusearthkm
    e = s.ecco
    m = s.mo + s.mdot * tsince_min
    w = s.argpo + s.argpdot * tsince_min
    o = s.nodeo + s.nodedot * tsince_min
    big_e = m.copy()
    for _ in range(8):  # Newton on Kepler's equation (e < 0.2 here)
        big_e -= (big_e - e * np.sin(big_e) - m) / (1.0 - e * np.cos(big_e))
    nu = 2.0 * np.arctan2(np.sqrt(1 + e) * np.sin(big_e / 2), np.sqrt(1 - e) * np.cos(big_e / 2))
    p = a * (1.0 - e * e)
    rr = p / (1.0 + e * np.cos(nu))
    vp = np.sqrt(s.mu / p)
    pq = np.stack((rr * np.cos(nu), rr * np.sin(nu)), axis=-1)
    vq = np.stack((-vp * np.sin(nu), vp * (e + np.cos(nu))), axis=-1)
    ci, si = np.cos(s.inclo), np.sin(s.inclo)
    co, so, cw, sw = np.cos(o), np.sin(o), np.cos(w), np.sin(w)
    px = np.stack((co * cw - so * sw * ci, so * cw + co * sw * ci, sw * si), axis=-1)
    qx = np.stack((-co * sw - so * cw * ci, -so * sw + co * cw * ci, cw * si), axis=-1)
    return pq[:, :1] * px + pq[:, 1:] * qx, vq[:, :1] * px + vq[:, 1:] * qx


def osculating_h_m2_s(s: Satrec) -> float:
    """|r x v| [m^2/s] of the SGP4 osculating state at the element set's own epoch."""
    err, r, v = s.sgp4(s.jdsatepoch, s.jdsatepochF)
    if err != 0:
        return np.nan
    return float(np.linalg.norm(np.cross(r, v))) * 1.0e6
