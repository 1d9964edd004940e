"""The space-weather source protocol consumed by the atmosphere and the propagator.

A *source* turns times into the NRLMSISE-00 driver inputs. Every source (constant
conditions, the observed history, an MSFC forecast with per-case dispersion)
implements :class:`SpaceWeatherSource`, so the propagator never knows which kind
it is given.

NRLMSISE-00 inputs, exactly as the model defines them:

* ``f107``  -- daily F10.7 of the *previous* day [sfu]
* ``f107a`` -- 81-day average of F10.7 centred on the day [sfu]
* ``ap``    -- (..., 7) array: daily Ap; 3-hour ap for the current time; for
  3, 6 and 9 hours before; the average of the eight 3-hour ap from 12 to 33 hours
  before; the average of the eight from 36 to 57 hours before.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from leonid_core.timeutil import mjd_to_iso
from leonid_core.errors import LeonidError


class SpaceWeatherCoverageError(LeonidError, ValueError):
    """A requested time lies outside the data a space-weather source covers."""


@dataclass(frozen=True)
class MsisInputs:
    """NRLMSISE-00 drivers for a set of times (see module docstring)."""

    f107: np.ndarray  # shape S [sfu]
    f107a: np.ndarray  # shape S [sfu]
    ap: np.ndarray  # shape S + (7,)


@runtime_checkable
class SpaceWeatherSource(Protocol):
    """What the propagator needs from space weather.

    ``msis_inputs(mjd_utc, case=None)``: ``mjd_utc`` is a float array of UTC MJD
    (any shape S). ``case`` is ``None`` or an integer array broadcastable to S that
    selects a per-case realisation for dispersed sources (ignored by sources that
    have a single realisation). Raises :class:`SpaceWeatherCoverageError` for any
    time outside coverage -- never a silent fallback.

    ``max_step_days``: the time resolution of the drivers; the propagator never
    takes a step longer than this (1 day for daily data, larger for smooth forecasts).

    ``coverage_mjd``: (first, last) MJD for which inputs can be produced.
    """

    max_step_days: float
    coverage_mjd: tuple[float, float]
    description: str

    def msis_inputs(self, mjd_utc: np.ndarray, case: np.ndarray | None = None) -> MsisInputs: ...


def check_coverage(mjd_utc: np.ndarray, coverage_mjd: tuple[float, float], what: str) -> None:
    """Raise SpaceWeatherCoverageError naming the first offending date and the coverage."""
    mjd_utc = np.asarray(mjd_utc, dtype=float)
    lo, hi = coverage_mjd
    bad = (mjd_utc < lo) | (mjd_utc >= hi) | ~np.isfinite(mjd_utc)
    if np.any(bad):
        first = mjd_utc[bad].flat[0]
        when = mjd_to_iso(first) if np.isfinite(first) else str(first)
        raise SpaceWeatherCoverageError(
            f"{what}: no space weather for {when}; coverage is "
            f"{mjd_to_iso(lo)} .. {mjd_to_iso(hi)} (exclusive)"
        )


@dataclass(frozen=True)
class ConstantSpaceWeather:
    """Constant conditions (tests and the Orekit benchmark), e.g. F10.7 = 180, Ap = 4.

    f107 = f107a = ``f107_sfu`` and every ap element = ``ap``. Covers all time.
    """

    f107_sfu: float = 150.0
    ap: float = 4.0
    max_step_days: float = 30.0
    coverage_mjd: tuple[float, float] = (-np.inf, np.inf)

    @property
    def description(self) -> str:
        return f"constant F10.7={self.f107_sfu:g} sfu, Ap={self.ap:g}"

    def msis_inputs(self, mjd_utc, case=None) -> MsisInputs:
        mjd_utc = np.asarray(mjd_utc, dtype=float)
        if np.any(~np.isfinite(mjd_utc)):
            raise SpaceWeatherCoverageError("constant space weather: non-finite time requested")
        shape = mjd_utc.shape
        f = np.full(shape, float(self.f107_sfu))
        return MsisInputs(f107=f, f107a=f.copy(), ap=np.full(shape + (7,), float(self.ap)))
