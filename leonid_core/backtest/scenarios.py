"""The backtest's scenarios, stages and defaults -- defined once.

The CLI (``leonid backtest`` / ``leonid stage``), the flows (their typed parameters) and
the deployments (``deployments/prefect.yaml`` names no dispersion: the flow defaults
apply) all read these, so a run started from the Prefect UI and one started from a
terminal use the same d, the same case counts and the same stage names.

``AUTO_DISPERSION`` is data: the drag dispersion d (a FRACTION: 0.05 = 5 %) that
``--dispersion auto`` / ``dispersions=[]`` uses per C_B method and scenario; a recalibration
changes it here and nowhere else.
"""

from __future__ import annotations

from typing import Literal, get_args

#: scenario name -> what it means (space weather; C_B)
Scenario = Literal["perfect", "historical", "predictive"]
#: a scenario or ``all`` (= every scenario), as the CLI and the flow parameters accept it
ScenarioChoice = Literal["perfect", "historical", "predictive", "all"]
SCENARIOS: tuple[str, ...] = get_args(Scenario)
SCENARIO_DESCRIPTIONS = {
    "perfect": "observed space weather, C_B from the final year (start .. truth)",
    "historical": "observed space weather, C_B from the lookback window before the start",
    "predictive": ("solar-cycle forecast made at the start (dispersed by k sigma), C_B from the lookback window "
                   "with the space weather as known at the start"),
}
#: human headings (reports, artifacts)
SCENARIO_TITLES = {"perfect": "Perfect knowledge", "historical": "Historical conditions",
                   "predictive": "Fully predictive"}

#: ``--dispersion auto`` / ``dispersions=[]``: the drag dispersion d [a FRACTION] per C_B method
#: and scenario, chosen by the Cramer-von Mises score of the rank percentiles on the 90 backtested
#: shared objects, out of sample (the correction's exponent fitted without the object, 5-fold by
#: object; bench/accuracy/table2_oos.py and table2_collect.py, README "Accuracy beyond the seed"):
#: perfect (2026-12-19, 21 cases, sweep 0-20 %): seed 5 % (CvM 1.443), solar-corrected 2 % (2.131;
#: at the former 5 %: 3.090); historical (2026-12-15, sweep 0-50 %): seed 35 % (0.408),
#: solar-corrected 25 % (0.408); predictive (2026-12-19, the default solar-cycle forecast and the
#: C_B as known at the start, 21 cases, sweep 10/25/40 %): seed 40 % (1.000; at 25 %: 1.176),
#: solar-corrected 40 % (0.935; at 25 %: 1.293). Re-swept to 55 % on 2026-12-21 (seed 1.140,
#: solar-corrected 1.142): 40 % is an interior optimum. response-corrected, its own sweeps
#: (2026-12-21, bench/accuracy/response_table2.py, kappa fitted without the object, 5-fold by
#: object; bench/accuracy/README.md section 7): perfect 2 % (CvM 1.617; 4 %: 2.552), historical
#: 25 % (0.304; 20 %: 0.381, 30 %: 0.409), predictive 40 % (0.829; 25 %: 1.218, 55 %: 1.030;
#: with the anchored forecast, the default when swept; the 55 % points above too).
#: Predictive re-swept with the ``analog`` default forecast (2026-12-21 18:46 UTC, 90 objects, 20
#: cases, d 10/25/40/55 %; ``table2_oos.py --scenarios predictive --methods seed|kfold
#: --predictive-cases 20 --predictive-d 0.1,0.25,0.4,0.55 --solar-forecast analog``,
#: bench/accuracy/results/solar_default/analog_dsweep/): seed 25 % (CvM 0.649; 10 %: 0.808,
#: 40 %: 0.714, 55 %: 0.915) -- the seed row's predictive d moves from 40 % to 25 %; solar-corrected
#: 40 % (0.687; 25 %: 0.890, 55 %: 0.903) -- unchanged. response-corrected's predictive d is from
#: the anchored sweep (not re-swept).
AUTO_DISPERSION: dict[str, dict[str, float]] = {
    "solar-corrected": {"perfect": 0.02, "historical": 0.25, "predictive": 0.40},
    "seed": {"perfect": 0.05, "historical": 0.35, "predictive": 0.25},
    "response-corrected": {"perfect": 0.02, "historical": 0.25, "predictive": 0.40},
}
#: where AUTO_DISPERSION comes from (shown in reports next to an auto d)
AUTO_DISPERSION_SOURCE = "CvM-calibrated on the shared decayed objects (leonid_core.backtest.scenarios)"


def auto_dispersion(scenario: str, cb_method: str | None = None) -> float:
    """The ``auto`` d of a scenario for a C_B method (default: the default method)."""
    if cb_method is None:
        from leonid_core.drag.solar_correction import DEFAULT_CB_METHOD

        cb_method = DEFAULT_CB_METHOD
    if cb_method not in AUTO_DISPERSION:
        raise ValueError(f"unknown C_B method {cb_method!r}; expected one of {', '.join(AUTO_DISPERSION)}")
    if scenario not in SCENARIOS:
        raise ValueError(f"unknown scenario {scenario!r}; expected one of {SCENARIOS}")
    return float(AUTO_DISPERSION[cb_method][scenario])


#: dispersed Monte Carlo cases per object (case 0, the nominal, comes on top)
DEFAULT_CASES = 20
#: the predictive scenario's dispersed cases (the whitepaper uses 100)
DEFAULT_PREDICTIVE_CASES = 100
#: bootstrap resamples per object for the score uncertainties
DEFAULT_N_BOOT = 100
#: C_B lookback window before the start for historical / predictive [days]
DEFAULT_LOOKBACK_DAYS = 30.0
#: backtest start = truth - lead [days]
DEFAULT_LEAD_DAYS = 365.0

#: dispersed cases of an operational forecast (``leonid forecast``, the forecast flow)
DEFAULT_FORECAST_CASES = 100
#: drag dispersion d of an operational forecast: ``auto`` = the predictive scenario's auto d
#: (:data:`AUTO_DISPERSION`) for the forecast's C_B method, so a forecast and the backtest scenario
#: it mirrors (solar-cycle forecast from the date, C_B as known at the date) use one calibrated d;
#: a number (a fraction) overrides it. Until 2026-12-19 the forecast kept 0.25 while the predictive
#: re-sweep moved to 0.40; measured at 2024-01-01 (README "Operational forecast at 2024-01-01").
DEFAULT_FORECAST_DISPERSION = "auto"
#: C_B method of an operational forecast: ``seed`` (plain NRLMSISE-00). Measured at 2024-01-01 on
#: the shared set (d 0.25, anchored solar forecast, 50 cases): seed 81.1 % of true crossings inside
#: p05..p95, median |p50 - truth| 26.6 % of the remaining life; solar-corrected 63.2 % and 25.6 %:
#: its F10.7 exponent cancels part of the density's response to the dispersed solar flux, so the
#: forecast's band is too narrow for an operational forecast (the backtest default stays
#: solar-corrected, where it is calibrated out of sample at the 1-year start).
DEFAULT_FORECAST_CB_METHOD = "seed"

#: the cached stages of a backtest, in order
Stage = Literal["ingest", "cb", "propagate", "score"]
STAGES: tuple[str, ...] = get_args(Stage)
#: every cached stage name ``--refresh`` / the flows' ``refresh`` parameter accept (one vocabulary
#: for the CLI, the UI and every flow; a stage a run does not have is logged, not an error)
RefreshStage = Literal["ingest", "cb", "propagate", "score", "forecast"]
REFRESH_STAGES: tuple[str, ...] = get_args(RefreshStage)
STAGE_TITLES = {"ingest": "TLE ingest", "cb": "C_B set-up", "propagate": "Monte Carlo propagation",
                "score": "Scoring"}


def forecast_dispersion(dispersion: float | str, cb_method: str) -> float:
    """The d [fraction] of an operational forecast: ``"auto"`` (or ``""``) -> the predictive
    scenario's auto d for ``cb_method``; a number (or numeric string) -> itself, checked in [0, 10)."""
    if isinstance(dispersion, str) and dispersion.strip().lower() in ("auto", ""):
        return auto_dispersion("predictive", cb_method)
    try:
        d = float(dispersion)
    except (TypeError, ValueError):
        raise ValueError(f"dispersion must be 'auto' or a fraction (0.25 = 25 %), got {dispersion!r}") from None
    if not 0.0 <= d < 10.0:
        raise ValueError(f"dispersion must be a fraction in [0, 10), got {d:g}")
    return d


def resolve_scenarios(names) -> list[str]:
    """``["all"]`` -> every scenario; else the names, checked, in the order given, without
    repeats. Raises ValueError naming the unknown ones."""
    if isinstance(names, str):
        names = [s.strip() for s in names.split(",") if s.strip()]
    names = list(names)
    if not names:
        raise ValueError(f"no scenario given; choose from {', '.join(get_args(ScenarioChoice))}")
    bad = [s for s in names if s not in get_args(ScenarioChoice)]
    if bad:
        raise ValueError(f"unknown scenario(s) {', '.join(map(repr, bad))}; "
                         f"choose from {', '.join(get_args(ScenarioChoice))}")
    if "all" in names:
        return list(SCENARIOS)
    return list(dict.fromkeys(names))


def dispersions_for(scenario: str, dispersions, cb_method: str | None = None) -> tuple[list[float], str]:
    """The dispersion values of ``scenario`` and how they were chosen.

    ``dispersions`` empty / None -> ``[auto_dispersion(scenario, cb_method)]``, ``"auto"``; one
    value -> ``"given"``; several -> ``"sweep"`` (the CvM-optimal one is reported).
    """
    ds = [float(d) for d in (dispersions or [])]
    if not ds:
        return [auto_dispersion(scenario, cb_method)], "auto"
    return ds, ("given" if len(ds) == 1 else "sweep")


def cases_for(scenario: str, cases: int = DEFAULT_CASES,
              predictive_cases: int | None = DEFAULT_PREDICTIVE_CASES) -> int:
    """Dispersed cases of ``scenario``: ``predictive_cases`` for predictive (when given), else ``cases``."""
    if scenario == "predictive" and predictive_cases:
        return int(predictive_cases)
    return int(cases)
