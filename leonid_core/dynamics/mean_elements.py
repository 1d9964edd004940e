"""Mean orbital elements: the propagator's state and the backtest set-up's start state.

Its own module so the stages that only build elements (the C_B set-up) do not depend on
the propagator's code (their artefact code versions stay valid when the propagator changes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from leonid_core.constants import R_EARTH_KM


@dataclass(frozen=True)
class MeanElements:
    """Mean orbital elements (arrays broadcastable to the number of cases).

    ``a_km`` semi-major axis [km]; ``e`` eccentricity [-]; ``inc_rad``, ``raan_rad``,
    ``argp_rad`` inclination, RAAN and argument of perigee [rad].
    """

    a_km: np.ndarray
    e: np.ndarray
    inc_rad: np.ndarray
    raan_rad: np.ndarray
    argp_rad: np.ndarray

    @classmethod
    def from_perigee_apogee(cls, perigee_km, apogee_km, inc_deg, raan_deg=0.0, argp_deg=0.0):
        """Build from MEAN perigee/apogee altitudes above R_E = 6378.137 km and degrees."""
        rp = R_EARTH_KM + np.asarray(perigee_km, float)
        ra = R_EARTH_KM + np.asarray(apogee_km, float)
        if np.any(ra < rp):
            raise ValueError(f"apogee {apogee_km} km is below perigee {perigee_km} km")
        return cls(
            a_km=0.5 * (rp + ra),
            e=(ra - rp) / (ra + rp),
            inc_rad=np.deg2rad(inc_deg),
            raan_rad=np.deg2rad(raan_deg),
            argp_rad=np.deg2rad(argp_deg),
        )

    @property
    def sma_alt_km(self):
        return np.asarray(self.a_km) - R_EARTH_KM

    @property
    def perigee_alt_km(self):
        return np.asarray(self.a_km) * (1 - np.asarray(self.e)) - R_EARTH_KM

    @property
    def apogee_alt_km(self):
        return np.asarray(self.a_km) * (1 + np.asarray(self.e)) - R_EARTH_KM
