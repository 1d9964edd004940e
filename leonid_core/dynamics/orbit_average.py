"""Orbit-averaged mean-element rates: the propagator's right-hand side, compiled with numba.

State per case (columns of a (6, m) array): ``[a, xi, eta, i, raan, phi]`` -- mean
semi-major axis [km], the eccentricity vector in the frame turned by the accumulated J2
apsidal angle ``phi`` (``ex + i ey = (xi + i eta) exp(i phi)``), inclination and RAAN
[rad] (see :mod:`leonid_core.dynamics.propagator`).

Forces: J2 secular rates (Brouwer/Kozai first order) and atmospheric drag
``a_d = -1/2 rho C_B |v_rel| v_rel`` (``v_rel = v - omega x r``, co-rotating atmosphere)
through the Gauss variational equations averaged over mean anomaly by Gauss-Legendre
quadrature in eccentric anomaly on [0, 2 pi] (nodes cluster at perigee).

Two ways to get the densities at the quadrature points, one set of formulas:

* :func:`quadrature_points` -> any density model -> :func:`averaged_rates`
  (tests substitute analytic atmospheres; ``density_kg_m3`` through pymsis.calculate);
* :func:`rates_nrlmsise00`: the same two functions fused around one call of pymsis's
  compiled NRLMSISE-00 routine for all cases and points of the stage
  (:func:`leonid_core.dynamics.atmosphere.native_nrlmsise00`), with no Python in between.

The element formulas below are plain arithmetic on floats or arrays; the kernels compile
them (numba, cached on disk next to this file).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import llvmlite.binding as _llvm
import numba
import numpy as np
from llvmlite import ir as _ir
from numba.core import config as _nb_config
from numba.core import types as _nb_types
from numba.extending import intrinsic

from leonid_core.constants import J2, J3, MU_EARTH_KM3_S2, R_EARTH_KM, SECONDS_PER_DAY
from leonid_core.dynamics.geodesy import bowring_geodetic, gmst_formula

_MJD_NS_PER_DAY = 86400 * 10**9
_MJD_UNIX_EPOCH = 40587  # MJD of 1970-01-01


@functools.lru_cache(maxsize=16)
def gauss_legendre_eccentric_anomaly(n: int):
    """Nodes E_k in (0, 2 pi) and weights w_k with sum(w_k) = 1 for (1/2pi) integral dE
    (read-only arrays, computed once per n)."""
    x, w = np.polynomial.legendre.leggauss(n)
    nodes, weights = np.pi * (x + 1.0), 0.5 * w
    nodes.flags.writeable = weights.flags.writeable = False
    return nodes, weights


def periodic_eccentric_anomaly(n: int):
    """Equally spaced nodes E_k = 2 pi (k + 1/2) / n with weights 1/n (the periodic trapezoid
    rule, exact for harmonics of E below n) for (1/2pi) integral dE (read-only arrays).

    For near-circular orbits (e < ``PERIODIC_MAX_E``) the drag integrand is a smooth periodic
    function of E (day/night, latitude, the J2 short-period radius): against Gauss-Legendre
    96, 12 periodic nodes give a median relative da/dt error of 4.7e-5 (p99 5.2e-4) on 2,000
    random NRLMSISE-00 states at 250-650 km, e < 0.003, Gauss-Legendre 16 7.4e-5 (8.2e-4).
    Above e ~ 0.003 the perigee density peak sharpens and Gauss-Legendre's end-clustered
    nodes win (12 periodic nodes: p99 1.2e-3, max 4e-2)."""
    nodes = 2.0 * np.pi * (np.arange(n) + 0.5) / n
    weights = np.full(n, 1.0 / n)
    nodes.flags.writeable = weights.flags.writeable = False
    return nodes, weights


#: largest eccentricity (over the cases) for the default periodic 12-node rule
PERIODIC_MAX_E = 0.003
PERIODIC_NODES = 12
#: largest eccentricity (over the cases) for the reduced periodic rule of ``NEAR_CIRCULAR_NODES``
#: (bench/quadrature_convergence.py: da/dt within 1e-3 of the dense rule at p99 for e < 0.001)
NEAR_CIRCULAR_MAX_E = 0.001
NEAR_CIRCULAR_NODES = 10


@dataclass(frozen=True)
class QuadratureConfig:
    """The orbit-average rule :func:`~leonid_core.dynamics.propagator.propagate` picks from the largest initial eccentricity of the
    cases when ``n_quadrature`` is None (:func:`default_quadrature`).

    ``near_circular_nodes`` equally spaced nodes for e < ``near_circular_max_e``, ``periodic_nodes``
    for e < ``periodic_max_e``, Gauss-Legendre above (16 for e < 0.02, 32 up to 0.06, else 48: its
    nodes cluster at perigee, where an eccentric orbit's density peaks). Measured on 26,240 real
    states of 30 objects with their observed space weather against 48 periodic nodes
    (bench/quadrature_convergence.py; |Δ da/dt| / |da/dt| median / p99 / max): e < 0.001, 12 nodes
    3.4e-5 / 2.5e-4 / 8.2e-4, 10 nodes 1.9e-4 / 1.0e-3 / 2.4e-3, 8 nodes 9.7e-4 / 4.0e-3 / 9.3e-3;
    0.001 <= e < 0.003, 12 nodes 5.6e-5 / 4.9e-4 / 1.0e-3, 10 nodes 2.6e-4 / 1.5e-3 / 2.9e-3.
    Set ``near_circular_nodes = periodic_nodes`` for one periodic rule below ``periodic_max_e``."""

    near_circular_max_e: float = NEAR_CIRCULAR_MAX_E
    near_circular_nodes: int = NEAR_CIRCULAR_NODES
    periodic_max_e: float = PERIODIC_MAX_E
    periodic_nodes: int = PERIODIC_NODES

    def __post_init__(self):
        if not 0.0 <= self.near_circular_max_e <= self.periodic_max_e:
            raise ValueError(f"need 0 <= near_circular_max_e <= periodic_max_e, got {self.near_circular_max_e!r}, "
                             f"{self.periodic_max_e!r}")
        for name in ("near_circular_nodes", "periodic_nodes"):
            v = getattr(self, name)
            if int(v) != v or v < 2:
                raise ValueError(f"{name} must be an integer >= 2, got {v!r}")


def default_quadrature(e_max: float, config: QuadratureConfig = QuadratureConfig()) -> tuple[int, bool]:
    """The orbit-average rule :func:`~leonid_core.dynamics.propagator.propagate` uses when ``n_quadrature`` is None, from the largest
    eccentricity of the cases -> (nodes, periodic) (rules: :class:`QuadratureConfig`)."""
    if e_max < config.near_circular_max_e:
        return int(config.near_circular_nodes), True
    if e_max < config.periodic_max_e:
        return int(config.periodic_nodes), True
    return (16 if e_max < 0.02 else (32 if e_max < 0.06 else 48)), False


def osculating_radius_offset_km(a_km, e, r_km, cos_i, sin_i, cos_u, sin_u):
    """First-order J2 short-period radius r_osc - r_mean [km] at radius r_km, argument of latitude u.

    The SGP4/Brouwer short-period term (Hoots & Roehrich 1980, SGP4's ``mrt``):
    ``dr = -3/4 J2 (R/p)^2 sqrt(1-e^2) (3 cos^2 i - 1) r + 1/4 J2 (R^2/p) sin^2 i cos 2u``.
    Its orbit mean is ~ +4.5 km for polar orbits: a satellite whose mean SMA (from its
    TLE) is a flies on average that much higher, i.e. through ~5-9 % less dense air
    at 400-500 km. Density is evaluated at this osculating radius so the propagator is
    consistent with TLE-derived mean elements and SGP4-derived C_B.
    """
    p = a_km * (1.0 - e * e)
    cos2u = cos_u * cos_u - sin_u * sin_u
    return (-0.75 * J2 * (R_EARTH_KM / p) ** 2 * np.sqrt(1.0 - e * e) * (3.0 * cos_i**2 - 1.0) * r_km
            + 0.25 * J2 * R_EARTH_KM**2 / p * sin_i**2 * cos2u)


def j3_eccentricity_offset(a_km, e2, inc_rad):
    """J3 long-period offset of e*sin(w) [-]: -1/2 (J3/J2) (R/p) sin i (SGP4's ``aycof``)."""
    p = a_km * (1.0 - e2)
    return -0.5 * (J3 / J2) * (R_EARTH_KM / p) * np.sin(inc_rad)


def j2_secular_rates(a_km, e, inc_rad):
    """Secular J2 rates (dRAAN/dt, dw/dt) [rad/s] for mean elements."""
    n = np.sqrt(MU_EARTH_KM3_S2 / a_km**3)
    p = a_km * (1.0 - e**2)
    k = n * J2 * (R_EARTH_KM / p) ** 2
    cos_i = np.cos(inc_rad)
    return -1.5 * k * cos_i, 0.75 * k * (5.0 * cos_i**2 - 1.0)


_jit = numba.njit(cache=True, fastmath=False)
_osc_nb = _jit(osculating_radius_offset_km)
_j3_nb = _jit(j3_eccentricity_offset)
_j2_nb = _jit(j2_secular_rates)
#: :func:`j2_secular_rates` compiled (for other compiled code)
j2_secular_rates_nb = _j2_nb
_gmst_nb = _jit(gmst_formula)
_bowring_nb = _jit(bowring_geodetic)


#: emit vzeroupper before calling the Fortran routine (compiled for plain SSE): numba's code
#: uses AVX and leaves the upper register halves dirty, and on this kind of CPU every SSE
#: instruction then pays a transition penalty -- measured 500 us instead of 27 us for a
#: 16-point NRLMSISE-00 call. Only when numba targets the host CPU and the host has AVX.
_EMIT_VZEROUPPER = (bool(_llvm.get_host_cpu_features().get("avx", False))
                    and _nb_config.CPU_NAME in (None, "", "host"))


@intrinsic
def _clear_upper_vector_state(typingctx):
    def codegen(context, builder, signature, args):
        if _EMIT_VZEROUPPER:
            fn = builder.module.declare_intrinsic("llvm.x86.avx.vzeroupper", fnty=_ir.FunctionType(_ir.VoidType(), []))
            builder.call(fn, [])
        return context.get_dummy_value()

    return _nb_types.void(), codegen


@_jit
def _orbit(y, c, short_period):
    """Orbit of case c as drag sees it: (a, inc, raan, cphi, sphi, e_mean, e, cos w, sin w)."""
    a, inc = y[0, c], y[3, c]
    cphi, sphi = np.cos(y[5, c]), np.sin(y[5, c])
    ex = cphi * y[1, c] - sphi * y[2, c]
    ey = sphi * y[1, c] + cphi * y[2, c]
    e_mean = np.sqrt(ex * ex + ey * ey)  # for the J2 secular rates
    if short_period:
        # the orbit a TLE-described satellite flies has the J3 long-period offset of the
        # eccentricity vector (SGP4's aycof term); drag acts on that orbit. The offset is
        # constant for given (a, e, i), so rates of this vector are rates of the mean one.
        ey = ey + _j3_nb(a, e_mean * e_mean, inc)
    e = np.sqrt(ex * ex + ey * ey)
    if e > 0.0:
        cw, sw = ex / e, ey / e
    else:
        cw, sw = 1.0, 0.0
    return a, inc, y[4, c], cphi, sphi, e_mean, e, cw, sw


@_jit
def _node(a, e, sqrt1me2, cw, sw, cos_e, sin_e):
    """Quadrature node: (1 - e cos E, r [km], cos nu, sin nu, cos u, sin u)."""
    one_m = 1.0 - e * cos_e
    cos_nu = (cos_e - e) / one_m
    sin_nu = sqrt1me2 * sin_e / one_m
    return one_m, a * one_m, cos_nu, sin_nu, cw * cos_nu - sw * sin_nu, sw * cos_nu + cw * sin_nu


@_jit
def _fill_points(t_mjd, y, cos_e, sin_e, short_period, lat, lon, alt):
    """Geodetic lat/lon [deg], alt [km] of every (case, node) into flat (m * nq) arrays."""
    m, nq = y.shape[1], cos_e.size
    for c in range(m):
        a, inc, raan, _, _, _, e, cw, sw = _orbit(y, c, short_period)
        sqrt1me2 = np.sqrt(1.0 - e * e)
        ci, si = np.cos(inc), np.sin(inc)
        c_o, s_o = np.cos(raan), np.sin(raan)
        th = _gmst_nb(t_mjd[c])
        cth, sth = np.cos(th), np.sin(th)
        for k in range(nq):
            _, r, _, _, cu, su = _node(a, e, sqrt1me2, cw, sw, cos_e[k], sin_e[k])
            if short_period:
                r = r + _osc_nb(a, e, r, ci, si, cu, su)
            rcu, rsu = r * cu, r * su
            x = c_o * rcu - s_o * ci * rsu
            yy = s_o * rcu + c_o * ci * rsu
            z = si * rsu
            la, lo, al = _bowring_nb(cth * x + sth * yy, cth * yy - sth * x, z)
            j = c * nq + k
            lat[j], lon[j], alt[j] = la, lo, al


@_jit
def quadrature_points(t_mjd, y, cos_e, sin_e, short_period):
    """(m,) UTC MJD, (6, m) state -> geodetic (lat [deg], lon [deg], alt [km]), each (m, nq),
    of the quadrature nodes (at the osculating radius when ``short_period``)."""
    m, nq = y.shape[1], cos_e.size
    lat, lon, alt = np.empty(m * nq), np.empty(m * nq), np.empty(m * nq)
    _fill_points(t_mjd, y, cos_e, sin_e, short_period, lat, lon, alt)
    return lat.reshape(m, nq), lon.reshape(m, nq), alt.reshape(m, nq)


@_jit
def averaged_rates(y, cb_scaled, rho, cos_e, sin_e, w, omega, short_period):
    """Orbit-averaged rates of the (6, m) state [per s] and the orbit-mean density (m,) [kg/m^3].

    ``cb_scaled`` (m,) C_B times the per-case scale [m^2/kg]; ``rho`` (m, nq) densities
    [kg/m^3] at the nodes of :func:`quadrature_points`; ``w`` weights summing to 1;
    ``omega`` rotation rate of the atmosphere [rad/s].
    """
    m, nq = y.shape[1], cos_e.size
    dy = np.empty((6, m))
    rho_mean = np.empty(m)
    for c in range(m):
        a, inc, _, cphi, sphi, e_mean, e, cw, sw = _orbit(y, c, short_period)
        e2 = e * e
        sqrt1me2 = np.sqrt(1.0 - e2)
        n = np.sqrt(MU_EARTH_KM3_S2 / a**3)  # rad/s
        p = a * (1.0 - e2)
        ci, si = np.cos(inc), np.sin(inc)
        vp = np.sqrt(MU_EARTH_KM3_S2 / p)
        s_a = s_e = s_i = s_o = s_w = s_rho = 0.0
        for k in range(nq):
            one_m, r, cos_nu, sin_nu, cu, su = _node(a, e, sqrt1me2, cw, sw, cos_e[k], sin_e[k])
            # velocity relative to the co-rotating atmosphere, RSW components [km/s]
            v_r = vp * e * sin_nu
            v_s = vp * (1.0 + e * cos_nu) - omega * r * ci
            v_w = omega * r * si * cu
            v_rel = np.sqrt(v_r * v_r + v_s * v_s + v_w * v_w)
            # -1/2 rho[kg/m^3] C_B[m^2/kg] |v|[m/s] v[m/s] = 1e3 (...) km/s^2 with v in km/s
            kk = -0.5e3 * rho[c, k] * cb_scaled[c] * v_rel  # [1/s]
            f_r, f_s, f_w = kk * v_r, kk * v_s, kk * v_w
            wq = w[k] * one_m  # averaging over mean anomaly: dM = (1 - e cos E) dE
            s_a += wq * (e * sin_nu * f_r + (p / r) * f_s)
            s_e += wq * (sin_nu * f_r + (cos_nu + cos_e[k]) * f_s)
            s_i += wq * r * cu * f_w
            s_o += wq * r * su * f_w
            s_w += wq * (-cos_nu * f_r + (1.0 + r / p) * sin_nu * f_s)
            s_rho += wq * rho[c, k]
        na = n * a
        h_fac = 1.0 / (na * a * sqrt1me2)
        da = (2.0 / (n * sqrt1me2)) * s_a
        de = (sqrt1me2 / na) * s_e
        di = h_fac * s_i
        draan_drag = h_fac * s_o / max(abs(si), 1e-9)
        e_dw_drag = (sqrt1me2 / na) * s_w - e * ci * draan_drag
        draan_j2, dw_j2 = _j2_nb(a, e_mean, inc)
        # drag part of d(ex, ey)/dt, rotated back into the frame that turns with the
        # accumulated J2 apsidal angle phi (the J2 rotation itself is carried by phi, so
        # the integrator cannot damp or amplify the eccentricity vector).
        dex = de * cw - e_dw_drag * sw
        dey = de * sw + e_dw_drag * cw
        dy[0, c] = da
        dy[1, c] = cphi * dex + sphi * dey
        dy[2, c] = cphi * dey - sphi * dex
        dy[3, c] = di
        dy[4, c] = draan_j2 + draan_drag
        dy[5, c] = dw_j2
        rho_mean[c] = s_rho
    return dy, rho_mean


@_jit
def msis_day_seconds_nb(mjd):
    """UTC MJD -> (day of year, whole UT seconds) as pymsis derives them (see
    :func:`leonid_core.dynamics.atmosphere.msis_day_seconds`)."""
    ns = np.int64(np.round(mjd * _MJD_NS_PER_DAY))
    day = ns // _MJD_NS_PER_DAY
    sec = (ns - day * _MJD_NS_PER_DAY) // 1_000_000_000
    # civil year of the day (Hinnant's days-from-civil algorithm, proleptic Gregorian)
    z = day - _MJD_UNIX_EPOCH + 719468
    era = z // 146097
    doe = z - era * 146097
    yoe = (doe - doe // 1460 + doe // 36524 - doe // 146096) // 365
    doy_mar = doe - (365 * yoe + yoe // 4 - yoe // 100)  # day of the year starting 1 March
    year = yoe + era * 400 + (1 if doy_mar >= 306 else 0)
    # days from civil (year, 1, 1)
    yj = year - 1
    era_j = yj // 400
    yoe_j = yj - era_j * 400
    doe_j = yoe_j * 365 + yoe_j // 4 - yoe_j // 100 + 306
    jan1 = era_j * 146097 + doe_j - 719468 + _MJD_UNIX_EPOCH
    return float(day - jan1 + 1), float(sec)


@_jit
def rates_nrlmsise00(msiscalc, t_mjd, y, cb_scaled, f107, f107a, ap, cos_e, sin_e, w, omega, short_period):
    """:func:`averaged_rates` with NRLMSISE-00 densities from one call of pymsis's compiled routine.

    ``msiscalc`` from :func:`leonid_core.dynamics.atmosphere.native_nrlmsise00`; ``f107``, ``f107a``
    (m,) and ``ap`` (m, 7) the drivers per case. Returns (dy, rho_mean, first_bad) where
    first_bad is the flat (case * nq + node) index of the first non-finite density, or -1.
    """
    m, nq = y.shape[1], cos_e.size
    npt = m * nq
    lat, lon, alt = np.empty(npt), np.empty(npt), np.empty(npt)
    _fill_points(t_mjd, y, cos_e, sin_e, short_period, lat, lon, alt)
    day = np.empty(npt, np.float32)
    sec = np.empty(npt, np.float32)
    f32 = np.empty(npt, np.float32)
    fa32 = np.empty(npt, np.float32)
    ap_f = np.empty((7, npt), np.float32)  # memory order of a Fortran (npt, 7) array
    for c in range(m):
        d, s = msis_day_seconds_nb(t_mjd[c])
        for k in range(nq):
            j = c * nq + k
            day[j], sec[j], f32[j], fa32[j] = d, s, f107[c], f107a[c]
            for q in range(7):
                ap_f[q, j] = ap[c, q]
    lat32, lon32, alt32 = lat.astype(np.float32), lon.astype(np.float32), alt.astype(np.float32)
    out = np.empty((11, npt), np.float32)  # Fortran (npt, 11)
    nn = np.array([npt], np.int32)
    _clear_upper_vector_state()
    msiscalc(day.ctypes.data, sec.ctypes.data, lon32.ctypes.data, lat32.ctypes.data, alt32.ctypes.data,
             f32.ctypes.data, fa32.ctypes.data, ap_f.ctypes.data, out.ctypes.data, nn.ctypes.data)
    rho = np.empty((m, nq))
    first_bad = -1
    for j in range(npt):
        v = float(out[0, j])
        if first_bad < 0 and not np.isfinite(v):
            first_bad = j
        rho[j // nq, j % nq] = v
    dy, rho_mean = averaged_rates(y, cb_scaled, rho, cos_e, sin_e, w, omega, short_period)
    return dy, rho_mean, first_bad


@_jit
def rk4_rest_nrlmsise00(msiscalc, t_mjd, y, cb_scaled, dt_days, k1, f107, f107a, ap, cos_e, sin_e, w, omega,
                        short_period):
    """Stages 2-4 of a classical RK4 step with :func:`rates_nrlmsise00` -> (new state, first_bad).

    ``dt_days`` (m,) step per case; ``k1`` (6, m) the rates at the start; drivers per case
    at the midpoint (row 0 of ``f107``, ``f107a`` (2, m) and ``ap`` (2, m, 7)) and at the
    end (row 1). ``first_bad`` >= 0 when a stage met a non-finite density.
    """
    h = dt_days * SECONDS_PER_DAY
    t_mid = t_mjd + 0.5 * dt_days
    k2, _, b2 = rates_nrlmsise00(msiscalc, t_mid, y + 0.5 * h * k1, cb_scaled, f107[0], f107a[0], ap[0],
                                 cos_e, sin_e, w, omega, short_period)
    k3, _, b3 = rates_nrlmsise00(msiscalc, t_mid, y + 0.5 * h * k2, cb_scaled, f107[0], f107a[0], ap[0],
                                 cos_e, sin_e, w, omega, short_period)
    k4, _, b4 = rates_nrlmsise00(msiscalc, t_mjd + dt_days, y + h * k3, cb_scaled, f107[1], f107a[1], ap[1],
                                 cos_e, sin_e, w, omega, short_period)
    y_new = y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return y_new, max(b2, b3, b4)


@_jit
def kutta3_rest_nrlmsise00(msiscalc, t_mjd, y, cb_mid, cb_end, dt_days, k1, f107, f107a, ap, cos_e, sin_e, w,
                           omega, short_period):
    """Stages 2-3 of Kutta's third-order rule with :func:`rates_nrlmsise00`
    -> (new state, k3, orbit-mean density of stage 3, first_bad).

    Kutta (1901): ``k2 = f(t + h/2, y + h/2 k1)``, ``k3 = f(t + h, y - h k1 + 2 h k2)``,
    ``y_new = y + h/6 (k1 + 4 k2 + k3)``: the stage times and weights of the classical RK4
    (1/6 at t, 4/6 at the midpoint, 1/6 at the end) with one midpoint evaluation instead of
    two, so the drivers and the Earth's rotation under the orbit (the orbit-mean rates vary
    by ~1 % with UT) are sampled as RK4 samples them. Arguments as :func:`rk4_rest_nrlmsise00`,
    with the scaled C_B of the midpoint stage (``cb_mid``) and of the end stage (``cb_end``).
    """
    h = dt_days * SECONDS_PER_DAY
    t_mid = t_mjd + 0.5 * dt_days
    k2, _, b2 = rates_nrlmsise00(msiscalc, t_mid, y + 0.5 * h * k1, cb_mid, f107[0], f107a[0], ap[0],
                                 cos_e, sin_e, w, omega, short_period)
    k3, rho3, b3 = rates_nrlmsise00(msiscalc, t_mjd + dt_days, y + h * (2.0 * k2 - k1), cb_end, f107[1],
                                    f107a[1], ap[1], cos_e, sin_e, w, omega, short_period)
    y_new = y + (h / 6.0) * (k1 + 4.0 * k2 + k3)
    return y_new, k3, rho3, max(b2, b3)
