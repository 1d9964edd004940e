"""Semianalytic mean-element lifetime propagator: J2 secular motion + orbit-averaged drag.

State per case: mean semi-major axis ``a`` [km], inclination ``i`` and right ascension
of the ascending node ``raan`` [rad], and the eccentricity vector
``(ex, ey) = e (cos w, sin w)`` (non-singular through circularisation) carried as
``(xi, eta)`` in a frame that turns with the accumulated J2 apsidal angle ``phi``
(also a state): ``ex + i ey = (xi + i eta) exp(i phi)``. J2 then only drives ``phi``
and ``raan`` linearly, so the Runge-Kutta steps cannot damp the eccentricity.

Forces
------
* J2, secular part only (Brouwer/Kozai first order): ``dRAAN/dt = -3/2 n J2 (R/p)^2 cos i``,
  ``dw/dt = 3/4 n J2 (R/p)^2 (5 cos^2 i - 1)``; ``a, e, i`` have no secular J2 rate.
* Atmospheric drag ``a_d = -1/2 rho C_B s |v_rel| v_rel`` with ``C_B = Cd A / m`` [m^2/kg],
  a per-case multiplicative scale ``s`` on ``rho C_B`` (the Monte Carlo dispersion), and
  ``v_rel = v - omega_E x r`` (the atmosphere co-rotates with the Earth). Its effect on
  the mean elements is the Gauss variational equations averaged over one orbit
  (over mean anomaly) by Gauss-Legendre quadrature in eccentric anomaly on
  ``[0, 2 pi]``: the nodes cluster at the interval ends, i.e. at perigee, where the
  density of an eccentric orbit peaks.
* Density: NRLMSISE-00 (pymsis) at the geodetic position of every quadrature point at
  the stage time, with the space weather at that time, so day/night, latitude and
  seasonal structure enter. All cases and all quadrature points of one Runge-Kutta
  stage go to NRLMSISE-00 in ONE call: pymsis's compiled routine called from the
  compiled right-hand side (:mod:`leonid_core.dynamics.orbit_average`, bit-identical to
  ``pymsis.calculate``), or ``density_model`` called from Python for other models.

Integration
-----------
Kutta's third-order rule with its end stage reused as the next step's first stage by default
(``scheme="kutta3-reuse"``): the stage times and weights of the classical RK4 -- 1/6 at the
step's start, 4/6 at its midpoint, 1/6 at its end, which is how the daily drivers and the
Earth's rotation under the orbit (the orbit-mean rates vary by ~1 % with UT, so the stage
times matter) are sampled -- with 2 NRLMSISE-00 evaluations per step instead of RK4's 4. The
reused stage is evaluated at ``y - h k1 + 2 h k2``, O(h^2) from the step's result, so the
scheme is formally second order (on the smooth test problem of ``tests/test_integration_schemes.py``
its error at the default step is 1.9e-4 km after 200 days, kutta3's 1.8e-4); at the
driver-limited steps used (1 day with daily drivers, <= 2 days with the forecast) it moved the
cold historical backtest's predictions by a median 0.004 d (max 0.084 d) against RK4, 1.55x
cheaper per object (bench/README.md, cost per object). ``scheme="kutta3"`` (3 evaluations per
step, third order) and ``"rk4"`` (4, fourth order) are kept.
Per-case step ``dt = max_dh_km / |da/dt|`` (the step is
conditioned on the rate of altitude decay), at most ``max_angle_rad`` of J2 turning of the
geometry, bounded by ``[min_step_days, max_step_days]``
and by the space-weather source's own time resolution (``source.max_step_days``:
1 day for daily historical drivers). Each case stops when its mean SMA altitude
``a - R_E`` falls below ``threshold_km`` (the crossing time linearly interpolated inside
the step), or when ``max_days`` have elapsed (status ``max_duration``), or -- only when
``stop_at_coverage_end=True`` -- when the space-weather source's coverage ends (status
``coverage_end``); otherwise leaving coverage raises ``SpaceWeatherCoverageError``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np

from leonid_core.dynamics.atmosphere import density_kg_m3, ensure_native_switches, native_nrlmsise00
from leonid_core.constants import DEORBIT_ALTITUDE_KM, OMEGA_EARTH_RAD_S, R_EARTH_KM, SECONDS_PER_DAY
from leonid_core.dynamics.orbit_average import (
    averaged_rates,
    QuadratureConfig,
    default_quadrature,
    gauss_legendre_eccentric_anomaly,
    kutta3_rest_nrlmsise00,
    periodic_eccentric_anomaly,
    j2_secular_rates_nb,
    quadrature_points,
    rates_nrlmsise00,
    rk4_rest_nrlmsise00,
)
from leonid_core.dynamics.mean_elements import MeanElements  # noqa: F401 - part of this module's API
from leonid_core.spaceweather.source import SpaceWeatherCoverageError, SpaceWeatherSource

STATUS_DEORBITED = "deorbited"
STATUS_MAX_DURATION = "max_duration"
STATUS_COVERAGE_END = "coverage_end"

#: mean motion of the Sun in right ascension [rad/s]
_SUN_RATE_RAD_S = 2.0 * np.pi / (365.2422 * SECONDS_PER_DAY)

_COVERAGE_EPS_DAYS = 1.0e-6

#: integration schemes (:func:`propagate` ``scheme``)
SCHEMES = ("rk4", "kutta3", "kutta3-reuse")

_HISTORY_KEYS = ("t_mjd", "a_km", "e", "inc_rad", "raan_rad", "argp_rad", "rho_mean_kg_m3")


@dataclass
class PropagationResult:
    """Per-case outcome (arrays of length n_cases).

    ``deorbit_mjd``: UTC MJD of the threshold crossing, NaN when not reached.
    ``status``: ``deorbited`` | ``max_duration`` | ``coverage_end``.
    ``final_*``: elements at the end of each case (at the crossing for deorbited cases).
    ``history``: when requested, dict of (n_rows, n_cases) arrays (NaN-padded after a
    case ends): ``t_mjd, a_km, e, inc_rad, raan_rad, argp_rad, rho_mean_kg_m3``
    (the last: orbit-averaged density at that state).
    """

    deorbit_mjd: np.ndarray
    status: np.ndarray
    final_mjd: np.ndarray
    final_a_km: np.ndarray
    final_e: np.ndarray
    final_inc_rad: np.ndarray
    final_raan_rad: np.ndarray
    final_argp_rad: np.ndarray
    n_steps: int
    n_density_calls: int
    history: dict | None = field(default=None)
    #: with ``propulsion``: per-case ``delta_v_m_s``, ``propellant_used_kg``, ``final_mass_kg``,
    #: ``hold_end_mjd`` (:meth:`leonid_core.dynamics.propulsion.HoldController.result`)
    propulsion: dict | None = field(default=None)

    @property
    def lifetime_days(self) -> np.ndarray:
        return self.deorbit_mjd - self.epoch_mjd

    epoch_mjd: float = float("nan")


class _Rhs:
    """Orbit-averaged mean-element rates for a batch of cases (see :mod:`.orbit_average`).

    With the default NRLMSISE-00 density model the rates come from the compiled kernel
    that calls pymsis's Fortran routine once per stage for all cases and points; any
    other density model (analytic test atmospheres) is called from Python between the
    compiled geometry and the compiled averaging, also once per stage.
    """

    def __init__(self, space_weather: SpaceWeatherSource, n_quadrature: int, density_model, omega_atm_rad_s,
                 short_period_radius: bool = True, density_factor=None, periodic_nodes: bool = False,
                 scheme: str = "rk4"):
        if scheme not in SCHEMES:
            raise ValueError(f"unknown integration scheme {scheme!r}; expected one of {SCHEMES}")
        self.scheme = scheme
        self.short_period_radius = bool(short_period_radius)
        self.density_factor = density_factor
        self.sw = space_weather
        self.density = density_model
        self.omega = float(omega_atm_rad_s)
        rule = periodic_eccentric_anomaly if periodic_nodes else gauss_legendre_eccentric_anomaly
        self.E, self.w = rule(n_quadrature)
        self.cosE, self.sinE = np.cos(self.E), np.sin(self.E)
        self.native = native_nrlmsise00() if density_model is density_kg_m3 else None
        self.n_density_calls = 0

    def _factor(self, t_mjd, drivers, y):
        """The ``density_factor`` hook at ``t_mjd``; a hook with ``uses_altitude = True`` also gets
        the mean SMA altitude ``a - R_E`` [km] of the state ``y`` (for the compiled RK4 stages 2-4
        the step's start state: within a step the SMA falls by <= 2 km; for the compiled Kutta
        stages y + h/2 k1 and y + h k1)."""
        if getattr(self.density_factor, "uses_altitude", False):
            return self.density_factor(t_mjd, drivers, np.asarray(y)[0] - R_EARTH_KM)
        return self.density_factor(t_mjd, drivers)

    def __call__(self, t_mjd, y, cb_scaled, case):
        """t_mjd (m,), y (6, m) state, cb_scaled (m,) [m^2/kg]
        -> (dy/dt [per s], orbit-mean density [kg/m^3])."""
        t_mjd = np.ascontiguousarray(t_mjd, dtype=float)
        y = np.ascontiguousarray(y, dtype=float)
        cb_scaled = np.ascontiguousarray(cb_scaled, dtype=float)
        m = t_mjd.size
        drivers = self.sw.msis_inputs(t_mjd, case)
        self.n_density_calls += 1
        fac = None
        if self.density_factor is not None:  # drag is linear in rho * C_B: scale C_B by the factor
            fac = np.broadcast_to(np.asarray(self._factor(t_mjd, drivers, y), float), (m,))
            cb_scaled = np.ascontiguousarray(cb_scaled * fac)
        if self.native is not None:
            ensure_native_switches()
            f107, f107a, ap = _driver_arrays(drivers, (m,))
            dy, rho_mean, bad = rates_nrlmsise00(self.native, t_mjd, y, cb_scaled, f107, f107a, ap, self.cosE,
                                                 self.sinE, self.w, self.omega, self.short_period_radius)
            if bad >= 0:
                c, k = divmod(int(bad), self.cosE.size)
                lat, lon, alt = quadrature_points(t_mjd, y, self.cosE, self.sinE, self.short_period_radius)
                raise ValueError(
                    f"NRLMSISE-00 returned a non-finite density at alt={alt[c, k]:.1f} km, lat={lat[c, k]:.2f}, "
                    f"lon={lon[c, k]:.2f}, f107={f107[c]}, f107a={f107a[c]}, ap={ap[c]} (MJD {t_mjd[c]:.5f})"
                )
            return dy, (rho_mean if fac is None else rho_mean * fac)
        lat, lon, alt = quadrature_points(t_mjd, y, self.cosE, self.sinE, self.short_period_radius)
        drivers_b = type(drivers)(
            f107=np.asarray(drivers.f107)[:, None],
            f107a=np.asarray(drivers.f107a)[:, None],
            ap=np.asarray(drivers.ap)[:, None, :],
        )
        rho = self.density(t_mjd[:, None], lat, lon, alt, drivers_b)  # kg/m^3
        rho = np.ascontiguousarray(np.broadcast_to(np.asarray(rho, float), lat.shape))
        if fac is not None:  # the recorded density is the corrected one (cb_scaled carries fac)
            dy, rho_mean = averaged_rates(y, cb_scaled, rho, self.cosE, self.sinE, self.w, self.omega,
                                          self.short_period_radius)
            return dy, rho_mean * fac
        return averaged_rates(y, cb_scaled, rho, self.cosE, self.sinE, self.w, self.omega,
                              self.short_period_radius)

    def _mid_end_drivers(self, t_mjd, dt_days, case, n_stages):
        """One driver lookup at a step's midpoint and end for the compiled stages after k1 ->
        (contiguous t_mjd, drivers, (f107, f107a, ap) each (2, m)); counts ``n_stages`` density calls."""
        t_mjd = np.ascontiguousarray(t_mjd, dtype=float)
        drivers = self.sw.msis_inputs(np.stack((t_mjd + 0.5 * dt_days, t_mjd + dt_days)), case)
        self.n_density_calls += n_stages
        ensure_native_switches()
        return t_mjd, drivers, _driver_arrays(drivers, (2, t_mjd.size))

    def _mid_end_factors(self, t_mjd, dt_days, drivers, f107, f107a, ap, states):
        """The density factor at the midpoint and the end of a step, each (m,), with the states
        ``states`` = (midpoint state, end state) given to an altitude-aware hook."""
        m = t_mjd.size
        return [np.broadcast_to(np.asarray(self._factor(
            t_mjd + frac * dt_days, type(drivers)(f107=f107[j], f107a=f107a[j], ap=ap[j]), state), float), (m,))
            for j, frac, state in ((0, 0.5, states[0]), (1, 1.0, states[1]))]

    def rk4_rest(self, t_mjd, y, cb_scaled, case, dt_days, k1):
        """Stages 2-4 of a classical RK4 step of dt_days (k1 given) -> the new (6, m) state."""
        if self.native is None:
            return self._rk4_rest_stagewise(t_mjd, y, cb_scaled, case, dt_days, k1)
        # one driver lookup for the midpoint (stages 2 and 3) and the end (stage 4)
        t_mjd, drivers, (f107, f107a, ap) = self._mid_end_drivers(t_mjd, dt_days, case, n_stages=3)
        if self.density_factor is not None:
            # the compiled stages 2-4 share one C_B, so they share one factor: (4 f_mid + f_end) / 5
            # gives the stages' RK4-weighted factor mean of the exact per-stage factors (k1 has
            # f(t)), i.e. no first-order bias; the factor follows the 81-day mean F10.7 and the
            # season, smooth within a (<= 1 day) step (tested against the exact per-stage path)
            fac = self._mid_end_factors(t_mjd, dt_days, drivers, f107, f107a, ap, (y, y))
            cb_scaled = cb_scaled * (0.8 * fac[0] + 0.2 * fac[1])
        y_new, bad = rk4_rest_nrlmsise00(self.native, t_mjd, np.ascontiguousarray(y, dtype=float),
                                         np.ascontiguousarray(cb_scaled, dtype=float), dt_days, k1,
                                         f107, f107a, ap, self.cosE, self.sinE, self.w, self.omega,
                                         self.short_period_radius)
        if bad >= 0:
            # the failing stage again, one stage at a time, raises with the point and drivers
            self._rk4_rest_stagewise(t_mjd, y, cb_scaled, case, dt_days, k1)
            raise ValueError("NRLMSISE-00 returned a non-finite density")  # pragma: no cover
        return y_new

    def step_rest(self, t_mjd, y, cb_scaled, case, dt_days, k1):
        """The stages after k1 of one step of ``self.scheme`` -> (new state, k_end, rho_end):
        for ``kutta3*`` the end stage's rates and orbit-mean density (``kutta3-reuse`` takes
        them as the next step's k1), None for ``rk4``."""
        if self.scheme == "rk4":
            return self.rk4_rest(t_mjd, y, cb_scaled, case, dt_days, k1), None, None
        if self.native is None:
            h = dt_days * SECONDS_PER_DAY
            k2, _ = self(t_mjd + 0.5 * dt_days, y + 0.5 * h * k1, cb_scaled, case)
            k3, rho3 = self(t_mjd + dt_days, y + h * (2.0 * k2 - k1), cb_scaled, case)
            return y + (h / 6.0) * (k1 + 4.0 * k2 + k3), k3, rho3
        t_mjd, drivers, (f107, f107a, ap) = self._mid_end_drivers(t_mjd, dt_days, case, n_stages=2)
        cb_mid = cb_end = np.ascontiguousarray(cb_scaled, dtype=float)
        fac_end = None
        if self.density_factor is not None:
            # each stage with its own factor, at its own time and drivers; an altitude-aware hook
            # gets the midpoint stage's state y + h/2 k1 and, for the end stage (whose state needs
            # k2, inside the kernel), y + h k1 (its SMA to O(h^2) of a <= 2 km step)
            h = dt_days * SECONDS_PER_DAY
            fac_mid, fac_end = self._mid_end_factors(t_mjd, dt_days, drivers, f107, f107a, ap,
                                                     (y + 0.5 * h * k1, y + h * k1))
            cb_mid = np.ascontiguousarray(cb_scaled * fac_mid)
            cb_end = np.ascontiguousarray(cb_scaled * fac_end)
        y_new, k3, rho3, bad = kutta3_rest_nrlmsise00(
            self.native, t_mjd, np.ascontiguousarray(y, dtype=float), cb_mid, cb_end, dt_days, k1, f107, f107a, ap,
            self.cosE, self.sinE, self.w, self.omega, self.short_period_radius)
        if bad >= 0:
            # the stages again through the checked single-stage path, which raises with the point
            h = dt_days * SECONDS_PER_DAY
            k2, _ = self(t_mjd + 0.5 * dt_days, y + 0.5 * h * k1, cb_scaled, case)
            self(t_mjd + dt_days, y + h * (2.0 * k2 - k1), cb_scaled, case)
            raise ValueError("NRLMSISE-00 returned a non-finite density")  # pragma: no cover
        return y_new, k3, (rho3 if fac_end is None else rho3 * fac_end)

    def _rk4_rest_stagewise(self, t_mjd, y, cb_scaled, case, dt_days, k1):
        h = dt_days * SECONDS_PER_DAY
        k2, _ = self(t_mjd + 0.5 * dt_days, y + 0.5 * h * k1, cb_scaled, case)
        k3, _ = self(t_mjd + 0.5 * dt_days, y + 0.5 * h * k2, cb_scaled, case)
        k4, _ = self(t_mjd + dt_days, y + h * k3, cb_scaled, case)
        return y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def _driver_arrays(drivers, shape):
    """(f107, f107a, ap) of a source's MsisInputs as C-contiguous float arrays of shape
    ``shape``, ``shape`` and ``shape + (7,)`` (broadcast only when a source returns less)."""
    out = []
    for v, shp in ((drivers.f107, shape), (drivers.f107a, shape), (drivers.ap, shape + (7,))):
        v = np.asarray(v, dtype=float)
        if v.shape != shp:
            v = np.broadcast_to(v, shp)
        out.append(np.ascontiguousarray(v))
    return out


@numba.njit(cache=True)
def _step_days(k1, y, t_mjd, max_dh_km, max_angle_rad, min_step_days, step_cap_days, t_end_mjd, t_limit_mjd):
    """Per-case RK step [days]: at most ``max_dh_km`` of mean SMA decay and ``max_angle_rad``
    of J2 turning of the geometry (perigee latitude, orbit plane vs Sun), within
    [min_step_days, step_cap_days], ending no later than t_end_mjd and t_limit_mjd."""
    m = t_mjd.size
    dt = np.empty(m)
    for c in range(m):
        dadt_km_day = abs(k1[0, c]) * SECONDS_PER_DAY
        dt_decay = max_dh_km / max(dadt_km_day, 1e-30)
        draan, dargp = j2_secular_rates_nb(y[0, c], np.hypot(y[1, c], y[2, c]), y[3, c])  # |(xi,eta)| = e
        turn = max(abs(dargp), abs(draan - _SUN_RATE_RAD_S)) * SECONDS_PER_DAY
        dt_turn = max_angle_rad / max(turn, 1e-30)
        d = min(max(min(dt_decay, dt_turn), min_step_days), step_cap_days)
        dt[c] = min(d, t_end_mjd - t_mjd[c], t_limit_mjd - t_mjd[c])
    return dt


def propagate(
    elements: MeanElements,
    epoch_mjd: float,
    cb_m2_per_kg,
    space_weather: SpaceWeatherSource,
    *,
    scale=1.0,
    case=None,
    threshold_km: float = DEORBIT_ALTITUDE_KM,
    max_days: float = 50 * 365.25,
    n_quadrature: int | None = None,
    max_dh_km: float = 2.0,
    max_angle_rad: float = 1.0,
    max_step_days: float = 30.0,
    min_step_days: float = 1.0e-3,
    stop_at_coverage_end: bool = False,
    record_history: bool = False,
    density_model=density_kg_m3,
    omega_atm_rad_s: float = OMEGA_EARTH_RAD_S,
    short_period_radius: bool = True,
    propulsion=None,
    density_factor=None,
    scheme: str = "kutta3-reuse",
    quadrature: QuadratureConfig = QuadratureConfig(),
) -> PropagationResult:
    """Propagate N cases of mean elements until the mean SMA altitude crosses ``threshold_km``.

    Parameters
    ----------
    elements : MeanElements
        Initial mean elements; arrays broadcast to N cases.
    epoch_mjd : float
        UTC MJD of the initial elements (shared by all cases).
    cb_m2_per_kg : float or (N,) array
        Ballistic coefficient C_B = Cd A / m [m^2/kg].
    space_weather : SpaceWeatherSource
        Driver source; ``case`` (below) is passed through to it per case.
    scale : float or (N,) array
        Multiplicative scale on rho * C_B per case (Monte Carlo drag dispersion).
    case : None or (N,) int array
        Space-weather realisation index per case (for dispersed forecast sources).
    threshold_km : float
        Deorbit threshold on the mean SMA altitude a - 6378.137 km.
    max_days : float
        Maximum propagation duration [days]; cases still above the threshold end with
        status ``max_duration``.
    n_quadrature : int, optional
        Gauss-Legendre points per orbit; default: the rule of ``quadrature`` from the cases'
        largest initial e (:class:`~leonid_core.dynamics.orbit_average.QuadratureConfig`: 10
        equally spaced (periodic trapezoid) points for e < 0.001, 12 for e < 0.003 (as accurate
        for near-circular orbits,
        :func:`~leonid_core.dynamics.orbit_average.periodic_eccentric_anomaly`), else
        Gauss-Legendre 16 for e < 0.02, 32 up to 0.06, else 48).
    max_dh_km : float
        Largest mean SMA decrease allowed per step (step-size control).
    max_angle_rad : float
        Largest J2 turning of the drag geometry per step: argument of perigee, and orbit
        plane against the Sun (step-size control). Binds only for smooth sources (constant
        conditions): daily drivers cap the step at 1 day first. 1.0 rad (with 2 km) keeps
        the lifetime within 0.07 % of a converged run (0.1 rad, 0.25 km) on five test
        orbits (``bench/step_convergence.py``).
    max_step_days, min_step_days : float
        Bounds on the step [days] (the source's ``max_step_days`` also bounds it).
    stop_at_coverage_end : bool
        End cases at the end of the source's coverage (status ``coverage_end``) instead
        of raising SpaceWeatherCoverageError.
    record_history : bool
        Return the element history per case.
    density_model : callable
        ``(mjd_utc, lat_deg, lon_deg, alt_km, drivers) -> rho [kg/m^3]``; NRLMSISE-00 by
        default (tests substitute analytic atmospheres).
    omega_atm_rad_s : float
        Rotation rate of the atmosphere [rad/s]; the Earth's by default (co-rotation).
    short_period_radius : bool
        Evaluate drag on the orbit a TLE-described satellite actually flies: the mean
        radius plus the J2 short-period term (:func:`osculating_radius_offset_km`) and the
        eccentricity vector with the J3 long-period offset (:func:`j3_eccentricity_offset`),
        the two SGP4 periodic terms that move the orbit-mean altitude (checked against
        python-sgp4 in the tests). ``False`` samples the mean orbit itself (as DSST's
        averaged drag does; used for the like-for-like Orekit comparison).
    propulsion : leonid_core.dynamics.propulsion.Propulsion, optional
        Hold a mean SMA altitude with a finite thruster until the propellant runs out or
        its end date, then decay freely (control law: :mod:`leonid_core.dynamics.propulsion`);
        ``cb_m2_per_kg`` is then the C_B at the wet mass.
    density_factor : callable, optional
        ``(t_mjd, MsisInputs) -> multiplier`` of the density, per case, from the stage's time
        and drivers (a density-model correction that depends on the atmosphere's state, e.g.
        :class:`leonid_core.drag.solar_correction.SolarDensityCorrection`); None = 1. A hook
        with the attribute ``uses_altitude = True`` is called ``(t_mjd, MsisInputs, alt_km)``
        with the state's mean SMA altitude ``a - R_E`` [km] (e.g.
        :class:`leonid_core.drag.response_correction.ResponseDensityCorrection`).
    quadrature : QuadratureConfig
        The default orbit-average rule's eccentricity bounds and node counts (used when
        ``n_quadrature`` is None).
    scheme : str
        ``kutta3-reuse`` (default): Kutta's third-order rule with the end stage of a step
        reused as the next step's first stage (2 density evaluations per step, formally second
        order: that stage's state differs from the step's result by O(h^2); the recorded
        history's ``rho_mean_kg_m3`` of a step is then that stage's density); ``kutta3``:
        Kutta's rule (3 per step at the classical RK4's stage times and weights, third order);
        ``rk4``: the classical RK4 (4 per step). With ``propulsion`` the end stage is not
        reused (the controller moves the state after a step).
    """
    sizes = [np.size(v) for v in (elements.a_km, elements.e, elements.inc_rad, elements.raan_rad,
                                  elements.argp_rad, cb_m2_per_kg, scale)]
    if case is not None:
        sizes.append(np.size(case))
    n_cases = max(sizes)
    bc = lambda v: np.broadcast_to(np.asarray(v, float), (n_cases,)).copy()  # noqa: E731
    a0 = bc(elements.a_km)
    e0 = bc(elements.e)
    argp0 = bc(elements.argp_rad)
    y = np.stack((a0, e0 * np.cos(argp0), e0 * np.sin(argp0), bc(elements.inc_rad), bc(elements.raan_rad),
                  np.zeros(n_cases)))
    cb_scaled = bc(cb_m2_per_kg) * bc(scale)
    case_idx = None if case is None else np.broadcast_to(np.asarray(case, int), (n_cases,)).copy()

    if np.any(~np.isfinite(y)) or np.any(e0 < 0) or np.any(e0 >= 1):
        raise ValueError("initial elements must be finite with 0 <= e < 1")
    if np.any(a0 * (1 - e0) < R_EARTH_KM):
        raise ValueError("initial perigee is below the Earth's surface")
    if np.any(cb_scaled < 0) or np.any(~np.isfinite(cb_scaled)):
        raise ValueError("C_B * scale must be finite and >= 0")
    periodic = False
    if n_quadrature is None:
        n_quadrature, periodic = default_quadrature(float(np.max(e0)), quadrature)

    control = None if propulsion is None else propulsion.controller(n_cases)
    rhs = _Rhs(space_weather, n_quadrature, density_model, omega_atm_rad_s, short_period_radius, density_factor,
               periodic_nodes=periodic, scheme=scheme)
    reuse = scheme == "kutta3-reuse" and propulsion is None  # the controller moves the state after a step
    src_step = float(getattr(space_weather, "max_step_days", np.inf))
    step_cap_days = min(max_step_days, src_step, max_days)
    cov_lo, cov_hi = getattr(space_weather, "coverage_mjd", (-np.inf, np.inf))
    t_end = epoch_mjd + max_days
    # coverage is end-exclusive: with stop_at_coverage_end, stop just short of it (1e-6 day = 0.09 s)
    dt_limit_mjd = cov_hi - _COVERAGE_EPS_DAYS if stop_at_coverage_end else np.inf

    t = np.full(n_cases, float(epoch_mjd))
    deorbit = np.full(n_cases, np.nan)
    status = np.full(n_cases, STATUS_MAX_DURATION, dtype=object)
    final_t = np.full(n_cases, np.nan)
    final_y = np.full((6, n_cases), np.nan)
    active = np.arange(n_cases)

    thr_a = R_EARTH_KM + threshold_km
    already = y[0] <= thr_a
    if np.any(already):
        deorbit[already] = epoch_mjd
        status[already] = STATUS_DEORBITED
        final_t[already] = epoch_mjd
        final_y[:, already] = y[:, already]
        active = active[~already]

    hist_rows: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
    n_steps = 0
    # the active cases' time, state, C_B and realisation, filtered as cases end
    ta, ya, cba = t[active], y[:, active], cb_scaled[active]
    ca = None if case_idx is None else case_idx[active]
    k_next = rho_next = None  # the end stage of the last step, for kutta3-reuse
    while active.size:
        # stop cases that reached the end of the space-weather coverage (opt-in)
        if stop_at_coverage_end:
            at_end = ta >= cov_hi - 2 * _COVERAGE_EPS_DAYS
            if at_end.any():
                idx = active[at_end]
                status[idx] = STATUS_COVERAGE_END
                final_t[idx] = ta[at_end]
                final_y[:, idx] = ya[:, at_end]
                keep = ~at_end
                active, ta, ya, cba = active[keep], ta[keep], ya[:, keep], cba[keep]
                ca = None if ca is None else ca[keep]
                k_next = rho_next = None
                continue
        if k_next is None:
            k1, rho_mean = rhs(ta, ya, cba, ca)
        else:
            k1, rho_mean = k_next, rho_next
        if record_history:
            hist_rows.append((active.copy(), ta.copy(), ya.copy(), rho_mean))
        dt = _step_days(k1, ya, ta, max_dh_km, max_angle_rad, min_step_days, step_cap_days, t_end, dt_limit_mjd)
        y_new, k_end, rho_end = rhs.step_rest(ta, ya, cba, ca, dt, k1)
        if reuse:
            k_next, rho_next = k_end, rho_end
        t_new = ta + dt
        n_steps += 1
        if control is not None:
            y_new[0] = control.after_step(active, ta, t_new, y_new[0])

        if not np.isfinite(y_new).all():
            bad = ~np.isfinite(y_new).all(axis=0)
            raise FloatingPointError(
                f"propagation diverged for case(s) {active[bad][:5].tolist()} at MJD {ta[bad][0]:.4f}"
            )
        crossed = y_new[0] <= thr_a
        done_time = t_new >= t_end - 1e-9
        ended = crossed | done_time
        if ended.any():
            if crossed.any():
                frac = (ya[0, crossed] - thr_a) / (ya[0, crossed] - y_new[0, crossed])
                tc = ta[crossed] + frac * dt[crossed]
                idx = active[crossed]
                deorbit[idx] = tc
                status[idx] = STATUS_DEORBITED
                final_t[idx] = tc
                final_y[:, idx] = ya[:, crossed] + frac * (y_new[:, crossed] - ya[:, crossed])
            fin = done_time & ~crossed
            if fin.any():
                idx = active[fin]
                final_t[idx] = t_new[fin]
                final_y[:, idx] = y_new[:, fin]
            keep = ~ended
            active, t_new, y_new, cba = active[keep], t_new[keep], y_new[:, keep], cba[keep]
            ca = None if ca is None else ca[keep]
            if reuse:
                k_next, rho_next = np.ascontiguousarray(k_next[:, keep]), rho_next[keep]
        if control is not None:
            cba = cb_scaled[active] * control.cb_factor(active)
        ta, ya = t_new, y_new

    history = None
    if record_history:
        history = _assemble_history(hist_rows, n_cases, final_t, final_y, rhs, cb_scaled, case_idx)
    _, ex, ey = _state_to_elements(final_y)
    return PropagationResult(
        deorbit_mjd=deorbit,
        status=status.astype(str),
        final_mjd=final_t,
        final_a_km=final_y[0],
        final_e=np.hypot(ex, ey),
        final_inc_rad=final_y[3],
        final_raan_rad=np.mod(final_y[4], 2 * np.pi),
        final_argp_rad=np.mod(np.arctan2(ey, ex), 2 * np.pi),
        n_steps=n_steps,
        n_density_calls=rhs.n_density_calls,
        history=history,
        epoch_mjd=float(epoch_mjd),
        propulsion=None if control is None else control.result(deorbit, final_t),
    )


def _state_to_elements(y):
    """State rows [a, xi, eta, i, raan, phi] -> (a, ex, ey): (ex, ey) = R(phi) (xi, eta)."""
    c, s = np.cos(y[5]), np.sin(y[5])
    return y[0], c * y[1] - s * y[2], s * y[1] + c * y[2]


def _assemble_history(rows, n_cases, final_t, final_y, rhs, cb_scaled, case_idx):
    """Stack per-step rows into NaN-padded (n_rows, n_cases) arrays, final state appended."""
    counts = np.zeros(n_cases, int)
    for idx, *_ in rows:
        counts[idx] += 1
    n_rows = int(counts.max(initial=0)) + 1
    out = {k: np.full((n_rows, n_cases), np.nan) for k in _HISTORY_KEYS}
    pos = np.zeros(n_cases, int)

    def put(idx, t, y, rho):
        r = pos[idx]
        out["t_mjd"][r, idx] = t
        _, ex, ey = _state_to_elements(y)
        out["a_km"][r, idx] = y[0]
        out["e"][r, idx] = np.hypot(ex, ey)
        out["inc_rad"][r, idx] = y[3]
        out["raan_rad"][r, idx] = np.mod(y[4], 2 * np.pi)
        out["argp_rad"][r, idx] = np.mod(np.arctan2(ey, ex), 2 * np.pi)
        out["rho_mean_kg_m3"][r, idx] = rho
        pos[idx] += 1

    for idx, t, y, rho in rows:
        put(idx, t, y, rho)
    ok = np.flatnonzero(np.isfinite(final_t))
    if ok.size:
        try:
            _, rho_f = rhs(final_t[ok], final_y[:, ok], cb_scaled[ok], None if case_idx is None else case_idx[ok])
        except SpaceWeatherCoverageError:
            rho_f = np.full(ok.size, np.nan)
        put(ok, final_t[ok], final_y[:, ok], rho_f)
    return out
