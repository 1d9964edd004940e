"""Mission design and compliance: dispersed lifetime distributions of a given orbit from a date.

The Monte Carlo is the predictive backtest's: case 0 nominal, drag scale s ~ LogUniform(1/(1+d),
1+d) on rho C_B and a solar-flux multiple k ~ N(0, 1) per case (:mod:`leonid_core.backtest.dispersion`).
Space weather (:func:`default_forecast`): the project's default solar-cycle forecast
(:mod:`leonid_core.spaceweather.forecast_methods`, analog) from the newest MSFC issue published
by the start, joined to the observations up to the start (or their last day, if earlier; the
anchor's correction then enters decayed), the phase-continued mean solar cycle beyond the issue
(:func:`leonid_core.operations.lifetime_forecast.forecast_source`, the forecast's own rule).

* :func:`dispersed_lifetimes` -- the lifetime [years] of every case from a start date, optionally
  with a propulsive hold (:mod:`leonid_core.dynamics.propulsion`).
* :func:`lifetime_stats` -- p05/p50/p95 and P(within 5 / 25 years) of such a sample.
* :func:`compliance` -- the FCC 5-year post-mission disposal rule and the 25-year guideline
  (IADC / ISO 24113) judged on that distribution at a confidence level.
* :func:`size_propellant` -- the propellant that holds a mean SMA altitude for N years in a
  chosen fraction of the cases.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from leonid_core.backtest.dispersion import sample_cases
from leonid_core.dynamics.propagator import STATUS_DEORBITED, MeanElements, PropagationResult, propagate
from leonid_core.dynamics.propulsion import Propulsion

DAYS_PER_YEAR = 365.25
#: the drag coefficient assumed when C_B comes from a mass and an area (DISCOS / a design)
DEFAULT_CD = 2.2
#: FCC 5-year rule (47 CFR 25.114(d)(14), 2022 Second Report and Order) and the 25-year
#: guideline (IADC Space Debris Mitigation Guidelines, ISO 24113) [years after end of mission]
RULES = (("FCC 5-year post-mission disposal rule", 5.0), ("25-year guideline (IADC / ISO 24113)", 25.0))


def cb_from_mass_area(mass_kg: float, area_m2: float, cd: float = DEFAULT_CD) -> float:
    """C_B = Cd A / m [m^2/kg]."""
    if not (mass_kg > 0 and area_m2 > 0 and cd > 0):
        raise ValueError(f"C_B needs mass > 0, area > 0 and Cd > 0 (got {mass_kg} kg, {area_m2} m^2, Cd {cd})")
    return float(cd) * float(area_m2) / float(mass_kg)


def default_forecast(start_mjd: float, flux_k, history=None, archive=None, method: str = "default"):
    """The forecast space weather from ``start_mjd`` (module docstring): the project's default
    solar-cycle forecast (:mod:`leonid_core.spaceweather.forecast_methods`) from the newest MSFC
    issue published by then, joined to the last observed day before it, climatology beyond
    -> (source, method used, the AnchoredForecast or None)."""
    from leonid_core.io.msfc_files import default_archive
    from leonid_core.operations.lifetime_forecast import forecast_source

    if history is None:
        from leonid_core.io.spaceweather_files import latest_history

        history = latest_history()
    archive = default_archive() if archive is None else archive
    return forecast_source(method, start_mjd, flux_k, archive, history)


@dataclass
class LifetimeSample:
    start_mjd: float
    lifetime_years: np.ndarray  # (n_cases,), NaN: not down within max_years
    max_years: float
    space_weather: str
    result: PropagationResult

    @property
    def n_cases(self) -> int:
        return int(self.lifetime_years.size)


def dispersed_lifetimes(elements: MeanElements, start_mjd: float, cb_m2_per_kg: float, *, n_cases: int = 100,
                        dispersion: float = 0.10, seed_id: int = 0, history=None, archive=None,
                        propulsion: Propulsion | None = None, max_years: float = 30.0) -> LifetimeSample:
    """Lifetimes [years after ``start_mjd``] of ``n_cases`` dispersed cases plus the nominal."""
    cases = sample_cases(int(seed_id), "predictive", int(n_cases), float(dispersion))
    sw, _, _ = default_forecast(start_mjd, cases.flux_k, history, archive)
    res = propagate(elements, float(start_mjd), cb_m2_per_kg, sw, scale=cases.scale, case=np.arange(cases.n_cases),
                    max_days=max_years * DAYS_PER_YEAR, propulsion=propulsion)
    life = np.where(res.status == STATUS_DEORBITED, (res.deorbit_mjd - start_mjd) / DAYS_PER_YEAR, np.nan)
    return LifetimeSample(float(start_mjd), life, float(max_years),
                          sw.description, res)


def lifetime_stats(life_years: np.ndarray) -> dict:
    """``lifetime_years`` {p05, p50, p95} (None: beyond the horizon), ``p_within_5y``, ``p_within_25y``."""
    life = np.asarray(life_years, float)
    filled = np.where(np.isfinite(life), life, np.inf)
    with np.errstate(invalid="ignore"):  # between two cases beyond the horizon: inf - inf; reported as None
        q = np.quantile(filled, [0.05, 0.5, 0.95])
    return {"lifetime_years": {k: (float(v) if np.isfinite(v) else None) for k, v in zip(("p05", "p50", "p95"), q)},
            "p_within_5y": float(np.mean(filled <= 5.0)), "p_within_25y": float(np.mean(filled <= 25.0))}


def compliance(sample: LifetimeSample, confidence: float = 0.9) -> dict:
    """Per rule: P(lifetime <= limit) and the verdict at ``confidence`` (meets when P >= it)."""
    if not 0 < confidence < 1:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    filled = np.where(np.isfinite(sample.lifetime_years), sample.lifetime_years, np.inf)
    rules = []
    for name, limit in RULES:
        p = float(np.mean(filled <= limit))
        rules.append({"rule": name, "limit_years": limit, "probability": p,
                      "verdict": "meets" if p >= confidence else "does not meet"})
    return {"confidence": confidence, "rules": rules, **lifetime_stats(sample.lifetime_years)}


def size_propellant(elements: MeanElements, start_mjd: float, cb_m2_per_kg: float, *, hold_years: float,
                    confidence: float, thrust_n: float, isp_s: float, mass_kg: float, hold_sma_alt_km: float,
                    cb_tracks_mass: bool = True, n_cases: int = 100, dispersion: float = 0.10, seed_id: int = 0,
                    history=None, archive=None) -> dict:
    """Propellant [kg] that holds ``hold_sma_alt_km`` for ``hold_years`` in a ``confidence`` share of
    the dispersed cases: every case holds with propellant to spare (90 % of the wet mass) until
    start + hold_years; the answer is the ``confidence`` quantile of the propellant each burnt.
    Cases whose thrust could not keep the altitude (the hold ended by the deorbit) are counted."""
    hold_end = float(start_mjd) + hold_years * DAYS_PER_YEAR
    prop = Propulsion(thrust_n=thrust_n, isp_s=isp_s, wet_mass_kg=mass_kg, propellant_kg=0.9 * mass_kg,
                      hold_sma_alt_km=hold_sma_alt_km, hold_until_mjd=hold_end, cb_tracks_mass=cb_tracks_mass)
    s = dispersed_lifetimes(elements, start_mjd, cb_m2_per_kg, n_cases=n_cases, dispersion=dispersion,
                            seed_id=seed_id, history=history, archive=archive, propulsion=prop,
                            max_years=hold_years + 1e-3)
    p = s.result.propulsion
    held = np.isclose(p["hold_end_mjd"], hold_end, atol=1e-6, rtol=0)
    used = p["propellant_used_kg"]
    return {"hold_sma_alt_km": hold_sma_alt_km, "hold_years": hold_years, "confidence": confidence,
            "propellant_kg": float(np.quantile(used, confidence)),
            "propellant_kg_median": float(np.median(used)),
            "delta_v_m_s": float(np.quantile(p["delta_v_m_s"], confidence)),
            "n_cases": s.n_cases, "n_cases_not_held": int((~held).sum()),
            "space_weather": s.space_weather}
