"""Atmospheric mass density from NRLMSISE-00 (pymsis, ``version=0``).

One entry point, :func:`density_kg_m3`: points in, densities out, one pymsis call
per batch (never one call per point). Space-weather drivers come from a
:class:`~leonid_core.spaceweather.source.MsisInputs` (see that module for the
NRLMSISE-00 definitions); they are broadcast against the points.

For compiled kernels (:mod:`leonid_core.dynamics.orbit_average`), :func:`native_nrlmsise00`
hands out pymsis's own compiled NRLMSISE-00 routine (the one ``pymsis.calculate``
calls) with the model switches set exactly as :func:`density_kg_m3` sets them, after
checking once per process that it returns bit-identical densities.
"""

from __future__ import annotations

import ctypes
import logging
import os

import numpy as np
import pymsis
from pymsis import msis00f as _msis00f  # the f2py extension pymsis.calculate uses for version 0

from leonid_core.spaceweather.source import MsisInputs
from leonid_core.timeutil import mjd_to_datetime64

#: NRLMSISE-00
MSIS_VERSION = 0
#: model switches: storm-time ap mode (the 7-element ap history is used)
MSIS_SWITCHES = {"geomagnetic_activity": -1}

_log = logging.getLogger(__name__)
#: set to 0 to keep compiled kernels off pymsis's Fortran routine (they then use density_kg_m3)
NATIVE_ENV = "LEONID_NATIVE_MSIS"


def density_kg_m3(mjd_utc, lat_deg, lon_deg, alt_km, drivers: MsisInputs) -> np.ndarray:
    """Total mass density [kg/m^3] at geodetic points.

    Parameters
    ----------
    mjd_utc, lat_deg, lon_deg, alt_km : array_like, broadcastable to a common shape S
        UTC MJD, geodetic latitude/longitude [deg] and altitude [km] (WGS-84).
    drivers : MsisInputs
        ``f107``/``f107a`` broadcastable to S, ``ap`` broadcastable to S + (7,).

    Storm-time ap mode (``geomagnetic_activity=-1``) is used, so the full
    7-element ap history matters, as NRLMSISE-00 defines it.
    """
    mjd_utc, lat_deg, lon_deg, alt_km = np.broadcast_arrays(
        np.asarray(mjd_utc, float), np.asarray(lat_deg, float),
        np.asarray(lon_deg, float), np.asarray(alt_km, float),
    )
    shape = mjd_utc.shape
    n = mjd_utc.size
    if n == 0:
        return np.zeros(shape)
    f107 = np.broadcast_to(np.asarray(drivers.f107, float), shape).reshape(n)
    f107a = np.broadcast_to(np.asarray(drivers.f107a, float), shape).reshape(n)
    ap = np.broadcast_to(np.asarray(drivers.ap, float), shape + (7,)).reshape(n, 7)
    out = pymsis.calculate(
        mjd_to_datetime64(mjd_utc.reshape(n)),
        lon_deg.reshape(n),
        lat_deg.reshape(n),
        alt_km.reshape(n),
        f107,
        f107a,
        ap,
        version=MSIS_VERSION,
        **MSIS_SWITCHES,
    )
    rho = out[..., pymsis.Variable.MASS_DENSITY].reshape(shape)
    if not np.all(np.isfinite(rho)):
        bad = np.flatnonzero(~np.isfinite(rho.reshape(n)))[0]
        raise ValueError(
            f"NRLMSISE-00 returned a non-finite density at alt={alt_km.reshape(n)[bad]:.1f} km, "
            f"lat={lat_deg.reshape(n)[bad]:.2f}, lon={lon_deg.reshape(n)[bad]:.2f}, "
            f"f107={f107[bad]}, f107a={f107a[bad]}, ap={ap[bad]}"
        )
    return rho


# ----------------------------------------------------------------------------------------
# pymsis's compiled routine for compiled kernels

_NATIVE_ARGS = 10  # pymsiscalc(day, utsec, lon, lat, z, sflux, sfluxavg, ap, output, n)
_native_state: dict = {}


def _options() -> list:
    return pymsis.msis.create_options(**MSIS_SWITCHES)


def ensure_native_switches() -> None:
    """Make sure NRLMSISE-00's switches are ours (another caller may have changed them).

    pymsis keeps the switches in the Fortran module and re-initialises them only when a
    call brings different options; one tiny :func:`density_kg_m3` call restores ours.
    """
    if getattr(_msis00f, "_last_used_options", None) != _native_state.get("options"):
        _probe_density()


def _probe_points(n: int = 8):
    rng = np.random.default_rng(12345)
    mjd = 58849.0 + rng.uniform(0, 400, n)
    lat = rng.uniform(-80, 80, n)
    lon = rng.uniform(-180, 180, n)
    alt = rng.uniform(150, 900, n)
    f107 = rng.uniform(70, 250, n)
    f107a = rng.uniform(70, 250, n)
    ap = rng.uniform(0, 80, (n, 7))
    return mjd, lat, lon, alt, f107, f107a, ap


def _probe_density():
    from leonid_core.spaceweather.source import MsisInputs

    mjd, lat, lon, alt, f107, f107a, ap = _probe_points()
    return density_kg_m3(mjd, lat, lon, alt, MsisInputs(f107=f107, f107a=f107a, ap=ap))


def msis_day_seconds(mjd_utc):
    """UTC MJD -> (day of year 1..366, whole seconds of the day) exactly as pymsis.calculate
    derives them from the datetime64 that :func:`density_kg_m3` passes it."""
    t = mjd_to_datetime64(np.asarray(mjd_utc, float))
    day = t.astype("datetime64[D]")
    doy = (day - t.astype("datetime64[Y]")).astype(float) + 1.0
    sec = (t.astype("datetime64[s]") - day).astype(float)
    return doy, sec


def native_nrlmsise00():
    """pymsis's compiled NRLMSISE-00 routine as a ctypes function, or None.

    The routine is ``pymsiscalc(day, utsec, lon, lat, alt, f107, f107a, ap, out, n)``, every
    argument a pointer: float32 arrays of length n (day of year, UT seconds, geodetic
    lon/lat [deg], geodetic altitude [km], F10.7 of the previous day, 81-day F10.7 [sfu]),
    ``ap`` float32 Fortran-ordered (n, 7), ``out`` float32 Fortran-ordered (n, 11) with
    mass density [kg/m^3] in column 0, ``n`` int32. The first call in a process checks
    that it reproduces :func:`density_kg_m3` bit for bit on random points; if the symbol is
    missing, the check fails, or ``LEONID_NATIVE_MSIS=0``, None is returned (callers then
    use :func:`density_kg_m3`) and a warning says why. Callers hold the GIL while calling
    and call :func:`ensure_native_switches` first.
    """
    if "fn" in _native_state:
        return _native_state["fn"]
    fn = None
    why = None
    if os.environ.get(NATIVE_ENV, "1").strip() in ("0", "false", "no", "off"):
        why = f"{NATIVE_ENV}=0"
    else:
        try:
            lib = ctypes.CDLL(_msis00f.__file__)
            addr = ctypes.cast(lib.pymsiscalc_, ctypes.c_void_p).value
            fn = ctypes.CFUNCTYPE(None, *([ctypes.c_void_p] * _NATIVE_ARGS))(addr)
        except (OSError, AttributeError) as exc:
            why = f"pymsis {pymsis.__version__} has no usable pymsiscalc symbol ({exc})"
        if fn is not None:
            ref = _probe_density()  # also sets our switches in the Fortran module
            _native_state["options"] = _options()
            got = _call_native_from_python(fn, *_probe_points())
            if not np.array_equal(got, ref):
                why = (f"pymsis {pymsis.__version__}: its compiled routine differs from pymsis.calculate "
                       f"(max rel. {np.max(np.abs(got / ref - 1)):.2e})")
                fn = None
    if why:
        _log.warning("compiled NRLMSISE-00 path off (%s); using pymsis.calculate", why)
    _native_state["fn"] = fn
    return fn


def _call_native_from_python(fn, mjd, lat, lon, alt, f107, f107a, ap):
    n = len(mjd)
    doy, sec = msis_day_seconds(mjd)
    bufs = [np.ascontiguousarray(v, dtype=np.float32) for v in (doy, sec, lon, lat, alt, f107, f107a)]
    ap_f = np.asfortranarray(np.asarray(ap, dtype=np.float32))
    out = np.zeros((n, 11), dtype=np.float32, order="F")
    nn = np.array([n], dtype=np.int32)
    fn(*(b.ctypes.data for b in bufs), ap_f.ctypes.data, out.ctypes.data, nn.ctypes.data)
    return out[:, 0].astype(float)
