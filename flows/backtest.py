"""The backtest flow: scenarios x dispersion sweeps over a histories directory, incrementally.

ingest -> cb (set-up) -> for each scenario and dispersion: propagate -> score, then the run's
outputs (OUTDIR: predictions.parquet, scores.parquet, summary.json, exclusions.csv, figures, table2.md).
Every stage step is a cached artefact, so changing the dispersion recomputes only
propagation and scoring, and adding an object computes only that object. What is reported
(chosen d, Table 2, the lookback study, the example object, the summary) is decided by
:mod:`leonid_core.backtest.run_report`; scenarios and defaults come from
:mod:`leonid_core.backtest.scenarios` (the CLI and the deployments use the same).
"""

from __future__ import annotations

from typing import Literal

from prefect import flow

from flows.backtest_impl import OUTPUTS_KEY, REPORT_KEY, backtest, check_parameters  # noqa: F401 - this module's API
from flows.parameters import SolarForecast, described
from flows.runtime import PrefectExecutor, default_task_runner
from leonid_core.backtest import scenarios as S
from leonid_core.backtest.scenarios import RefreshStage, ScenarioChoice
from leonid_core.drag.solar_correction import DEFAULT_CB_METHOD


@flow(name="leonid-backtest", task_runner=default_task_runner())
@described(
    histories="Histories directory on the machine running the flow: index.csv (norad_id, decay_date, format, "
              "...) plus histories/NORAD_ID.tle|.csv|.json. Empty: the embedded real sample of six decayed "
              "objects.",
    out="Output directory (created): predictions.parquet, scores.parquet, summary.json, table2.md, figures. "
        "Empty: ARTEFACTS/runs/backtest-YYYYMMDDTHHMMSSZ/ in the artefact store (UTC start time; named in the "
        "logs and the backtest-outputs artifact).",
    scenarios="perfect (observed space weather, C_B from the final year), historical (observed space weather, "
              "C_B from the lookback window), predictive (MSFC forecast, C_B from the lookback window), or all.",
    dispersions="Drag dispersion d as FRACTIONS (0.25 = 25 %). Empty: auto, the d calibrated per C_B method "
                "and scenario (leonid_core.backtest.scenarios.AUTO_DISPERSION; solar-corrected: perfect 5 %, "
                "historical 25 %, predictive 25 %), as the CLI's --dispersion auto. One value: that d for "
                "every scenario. Several: a sweep; each scenario is reported at its CvM-optimal d.",
    cases="Dispersed Monte Carlo cases per object (the nominal case comes on top), 20 by default.",
    predictive_cases="Dispersed cases for the predictive scenario (100, as the whitepaper).",
    norad_ids="Only these NORAD ids (each must be in index.csv). Empty: every indexed object.",
    figures="Draw the figures (score histograms, calibration, sweep, example propagation).",
    lookback_study="C_B lookback windows [days], e.g. [7, 30, 365]: the historical scenario with each window "
                   "over the dispersion sweep (whitepaper Figure 11). Needs two or more dispersions.",
    cb_source="tle (C_B estimated from the element sets) or discos (2.2 xSectAvg / mass from the DISCOS table "
              "of discos, the same for every scenario; objects without mass/area excluded).",
    discos="DISCOS object table (Parquet/CSV: satno, mass [kg], xSectAvg [m^2]) on the machine running the "
           "flow; needed for cb_source discos and compare_cb_sources.",
    compare_cb_sources="Run both C_B sources over the same set-ups and write the comparison report "
                       "(cb_comparison.json/.parquet, SCENARIO_cb_comparison.png, Table 2 rows).",
    cb_method="solar-corrected (C_B estimated and propagated against NRLMSISE-00 times the solar-activity "
              "density correction, a power law in F81; the default), response-corrected (the response-fraction "
              "form of the correction: a fraction of NRLMSISE-00's own F81 response at the altitude) or seed "
              "(the whitepaper's method).",
    refresh="Stages to recompute even where cached artefacts exist: ingest, cb, propagate, score (their tasks "
            "run with Prefect's refresh_cache); forecast, the forecast's stage, is accepted like every stage "
            "name and logged as having nothing to recompute in a backtest.")
def backtest_flow(histories: str = "", out: str = "", scenarios: list[ScenarioChoice] = ["all"],  # noqa: B006
                  dispersions: list[float] = [], cases: int = S.DEFAULT_CASES,  # noqa: B006
                  predictive_cases: int = S.DEFAULT_PREDICTIVE_CASES,
                  lookback_days: float = S.DEFAULT_LOOKBACK_DAYS, lead_days: float = S.DEFAULT_LEAD_DAYS,
                  n_boot: int = S.DEFAULT_N_BOOT, norad_ids: list[int] = [], artefacts: str = "",  # noqa: B006
                  space_weather_file: str = "", figures: bool = True,
                  lookback_study: list[float] = [], refresh: list[RefreshStage] = [],  # noqa: B006
                  cb_source: Literal["tle", "discos"] = "tle", discos: str = "",
                  compare_cb_sources: bool = False, solar_forecast: SolarForecast = "default",
                  cb_method: Literal["solar-corrected", "response-corrected", "seed"] = DEFAULT_CB_METHOD,
                  driver_fluctuations: Literal["none", "bootstrap"] = "none") -> dict:
    """Backtest lifetime predictions against decayed objects (the whitepaper's validation)."""
    return backtest(PrefectExecutor(), histories, out, scenarios, dispersions, cases, predictive_cases,
                    lookback_days, lead_days, n_boot, norad_ids, artefacts, space_weather_file, figures,
                    lookback_study, refresh, cb_source, discos, compare_cb_sources, solar_forecast,
                    cb_method, driver_fluctuations)
