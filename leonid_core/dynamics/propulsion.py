"""Propulsive orbit control: hold a mean semi-major-axis altitude with a finite thruster.

Control law (drag make-up, applied per integration step, batched over the Monte Carlo cases)
-------------------------------------------------------------------------------------------
After each Runge-Kutta step of the free (J2 + drag) motion from ``t`` to ``t + dt`` the
controller of every case that is still *holding* (propellant left, ``t < hold_until``)
compares the new mean SMA ``a`` with the hold value ``a_H = R_E + hold_sma_alt_km``:

* ``a >= a_H``: no burn (an object launched above the hold altitude decays freely to it);
* ``a < a_H``: a tangential burn, spread along the orbit, restores ``a_H``. For continuous
  tangential thrust on a near-circular orbit the circular speed ``v_c = sqrt(mu/a)`` changes
  by exactly the applied velocity increment, so the increment needed is
  ``dv_need = sqrt(mu/a) - sqrt(mu/a_H)`` -- over a step this is the along-track drag
  deceleration integrated over the step (the drag make-up).

  The increment applied is ``dv = min(dv_need, F/m * dt_hold, Isp g0 ln(m/(m - m_prop)))``:
  limited by the thrust available over the part of the step before ``hold_until``, and by
  the propellant left. The mass then drops by Tsiolkovsky, ``m <- m exp(-dv/(Isp g0))``,
  and ``a <- mu / (sqrt(mu/a) - dv)^2``. The eccentricity is left unchanged (a tangential
  burn spread evenly along a near-circular orbit; the approximation of this law).

The hold ends when the propellant runs out (the end epoch interpolated inside the step as the
fraction of ``dv_need`` the remaining propellant could pay for), at ``hold_until``, or with
the deorbit if the thrust cannot keep up with the drag; from then the object decays freely.
So the orbit is held within one step's decay (<= ``max_dh_km`` of the propagator, 2 km by
default) below ``a_H``: a saw-tooth whose mean is slightly below the hold altitude.

Ballistic coefficient and mass
------------------------------
``C_B = Cd A / m`` grows as propellant is burnt. With ``cb_tracks_mass=True`` (the default)
the propagator's C_B (given at the wet mass) is multiplied by ``m_wet / m`` after every burn,
so the drag *force* stays the same and the deceleration rises as the mass falls;
``cb_tracks_mass=False`` keeps C_B fixed (constant drag deceleration: then the hold time is
``Isp g0 ln(m_wet / (m_wet - m_prop)) / a_drag``, i.e. scales as ``-ln(1 - m_prop/m_wet)``;
with the tracked C_B the drag force is constant and the hold time is linear in ``m_prop``).

Units: thrust [N], specific impulse [s], masses [kg], velocities [m/s] at this boundary.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from leonid_core.constants import MU_EARTH_KM3_S2, R_EARTH_KM, SECONDS_PER_DAY

#: standard gravity [m/s^2] (the Isp convention)
G0_M_S2 = 9.80665


@dataclass(frozen=True)
class Propulsion:
    """Propulsion system and hold target; every field is a float or an array over the cases.

    ``thrust_n`` [N], ``isp_s`` [s], ``wet_mass_kg`` (mass at the epoch, propellant included)
    and ``propellant_kg`` [kg]; ``hold_sma_alt_km``: the mean SMA altitude above
    R_E = 6378.137 km to hold; ``hold_until_mjd``: UTC MJD at which the hold stops
    (default: never -- until the propellant runs out).
    """

    thrust_n: float | np.ndarray
    isp_s: float | np.ndarray
    wet_mass_kg: float | np.ndarray
    propellant_kg: float | np.ndarray
    hold_sma_alt_km: float | np.ndarray
    hold_until_mjd: float | np.ndarray = np.inf
    cb_tracks_mass: bool = True

    def __post_init__(self):
        for name in ("thrust_n", "isp_s", "wet_mass_kg", "hold_sma_alt_km"):
            v = np.asarray(getattr(self, name), float)
            if np.any(~np.isfinite(v)) or np.any(v <= 0):
                raise ValueError(f"propulsion: {name} must be finite and > 0, got {getattr(self, name)!r}")
        mp = np.asarray(self.propellant_kg, float)
        if np.any(~np.isfinite(mp)) or np.any(mp < 0) or np.any(mp >= np.asarray(self.wet_mass_kg, float)):
            raise ValueError(f"propulsion: propellant_kg must be >= 0 and below the wet mass "
                             f"({self.propellant_kg!r} kg vs {self.wet_mass_kg!r} kg)")

    def controller(self, n_cases: int) -> "HoldController":
        return HoldController(self, n_cases)


class HoldController:
    """Per-case state of the hold law for one batched propagation (see the module docstring).

    The propagator calls :meth:`after_step` once per step with the active cases and
    :meth:`cb_factor` for their C_B multiplier; :meth:`result` gives the per-case totals.
    """

    def __init__(self, p: Propulsion, n_cases: int):
        bc = lambda v: np.broadcast_to(np.asarray(v, float), (n_cases,)).copy()  # noqa: E731
        self.thrust_n = bc(p.thrust_n)
        self.ve_m_s = bc(p.isp_s) * G0_M_S2
        self.wet_mass_kg = bc(p.wet_mass_kg)
        self.mass_kg = self.wet_mass_kg.copy()
        self.propellant_left_kg = bc(p.propellant_kg)
        self.hold_a_km = R_EARTH_KM + bc(p.hold_sma_alt_km)
        self.hold_until_mjd = bc(p.hold_until_mjd)
        self.cb_tracks_mass = bool(p.cb_tracks_mass)
        self.delta_v_m_s = np.zeros(n_cases)
        self.hold_end_mjd = np.full(n_cases, np.nan)
        self.holding = self.propellant_left_kg > 0

    def cb_factor(self, idx: np.ndarray) -> np.ndarray:
        """Multiplier on the wet-mass C_B of cases ``idx``: ``m_wet / m`` (or 1)."""
        if not self.cb_tracks_mass:
            return np.ones(idx.size)
        return self.wet_mass_kg[idx] / self.mass_kg[idx]

    def after_step(self, idx: np.ndarray, t0_mjd: np.ndarray, t1_mjd: np.ndarray, a_km: np.ndarray) -> np.ndarray:
        """Apply the hold burn of the step t0 -> t1 to cases ``idx`` with free-motion SMA ``a_km``;
        returns the SMA after the burn [km] (a new array)."""
        a = np.array(a_km, float)
        hold = self.holding[idx]
        # the hold ends at hold_until: cases whose step starts at or after it stop holding
        over = hold & (t0_mjd >= self.hold_until_mjd[idx])
        if over.any():
            j = idx[over]
            self.holding[j] = False
            self.hold_end_mjd[j] = self.hold_until_mjd[j]
            hold &= ~over
        burn = hold & (a < self.hold_a_km[idx])
        if burn.any():
            j = idx[burn]
            t0, t1, a0 = t0_mjd[burn], t1_mjd[burn], a[burn]
            vc = np.sqrt(MU_EARTH_KM3_S2 / a0) * 1e3  # circular speed [m/s]
            dv_need = vc - np.sqrt(MU_EARTH_KM3_S2 / self.hold_a_km[j]) * 1e3
            m = self.mass_kg[j]
            dt_hold_s = (np.minimum(t1, self.hold_until_mjd[j]) - t0) * SECONDS_PER_DAY
            dv_thrust = self.thrust_n[j] / m * dt_hold_s  # the mass falls during the step: a lower bound
            dv_prop = self.ve_m_s[j] * np.log(m / (m - self.propellant_left_kg[j]))
            dv = np.minimum(np.minimum(dv_need, dv_thrust), dv_prop)
            m_new = m * np.exp(-dv / self.ve_m_s[j])
            out = dv_prop <= np.minimum(dv_need, dv_thrust)  # the propellant runs out in this step
            p_left = self.propellant_left_kg[j]
            self.mass_kg[j] = np.where(out, m - p_left, m_new)
            self.propellant_left_kg[j] = np.where(out, 0.0, p_left - (m - m_new))
            self.delta_v_m_s[j] += dv
            a[burn] = MU_EARTH_KM3_S2 / ((vc - dv) * 1e-3) ** 2
            if out.any():
                k = j[out]
                frac = np.clip(dv[out] / np.maximum(dv_need[out], 1e-300), 0.0, 1.0)
                self.holding[k] = False
                self.hold_end_mjd[k] = t0[out] + frac * (t1[out] - t0[out])
        return a

    def result(self, deorbit_mjd: np.ndarray, final_mjd: np.ndarray) -> dict:
        """Per-case arrays: ``delta_v_m_s``, ``propellant_used_kg``, ``final_mass_kg`` and
        ``hold_end_mjd`` (propellant out / hold_until / the deorbit when the thrust could not
        keep up; NaN: still holding when the propagation ended)."""
        end = self.hold_end_mjd.copy()
        until = np.isnan(end) & self.holding & (self.hold_until_mjd <= final_mjd)
        end[until] = self.hold_until_mjd[until]
        lost = np.isnan(end) & self.holding & np.isfinite(deorbit_mjd)
        end[lost] = deorbit_mjd[lost]
        return {"delta_v_m_s": self.delta_v_m_s.copy(), "propellant_used_kg": self.wet_mass_kg - self.mass_kg,
                "final_mass_kg": self.mass_kg.copy(), "hold_end_mjd": end}


def propellant_for_delta_v_kg(delta_v_m_s, wet_mass_kg, isp_s):
    """Tsiolkovsky: propellant [kg] a wet mass [kg] burns for a velocity increment [m/s]."""
    return np.asarray(wet_mass_kg, float) * (1.0 - np.exp(-np.asarray(delta_v_m_s, float) / (np.asarray(isp_s, float) * G0_M_S2)))
