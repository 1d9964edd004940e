"""The backtest's executor-level implementation (:func:`backtest`) and its parameter checks,
without Prefect: importing this module does not import it, so ``leonid backtest --no-prefect`` and
its worker processes do not pay Prefect's import (~1.1 CPU s per process, bench/README.md, cost per
object). The Prefect flow around it is :func:`flows.backtest.backtest_flow`; what the stages do is
described in :mod:`flows.backtest`.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from flows import stages
from leonid_core.backtest import run_report as rr
from leonid_core.backtest import scenarios as S
from leonid_core.backtest.cb_source import CB_SOURCES
from leonid_core.drag.solar_correction import CB_METHODS, DEFAULT_CB_METHOD, correction_for
from leonid_core.errors import UsageError
from leonid_core.spaceweather.forecast_methods import METHOD_CHOICES, resolve_method
from leonid_core.store.steps import RunCounter
from leonid_core.io.spaceweather_files import space_weather_rows
from tasks import backtest_tasks as bt
from tasks import report_tasks as rep
from tasks.cb_comparison_tasks import comparison_table2, run_name, write_cb_comparisons
from tasks.testset_tasks import write_test_set

REPORT_KEY = "backtest-report"
OUTPUTS_KEY = "backtest-outputs"


def check_parameters(histories: str, scenarios, dispersions, cases: int, predictive_cases: int,
                     lookback_days: float, lead_days: float, n_boot: int, lookback_study,
                     space_weather_file: str, cb_source: str = "tle", discos: str = "",
                     compare_cb_sources: bool = False, solar_forecast: str = "default",
                     cb_method: str = DEFAULT_CB_METHOD, driver_fluctuations: str = "none") -> list[str]:
    """Validate a backtest's parameters before anything runs (runs triggered from the UI
    are not checked by the CLI); returns the resolved scenarios. Raises UsageError."""
    try:
        names = S.resolve_scenarios(scenarios)
    except ValueError as exc:
        raise UsageError(f"scenarios: {exc}") from None
    for name, v, lo in (("cases", cases, 1), ("predictive_cases", predictive_cases, 1), ("n_boot", n_boot, 1)):
        if int(v) != v or v < lo:
            raise UsageError(f"{name} must be an integer >= {lo}, got {v!r}")
    for name, v in (("lookback_days", lookback_days), ("lead_days", lead_days)):
        if not (math.isfinite(v) and v > 0):
            raise UsageError(f"{name} must be a finite number of days > 0, got {v!r}")
    bad = [d for d in dispersions or [] if not (math.isfinite(d) and 0 <= d < 10)]
    if bad:
        raise UsageError(f"dispersions are fractions in [0, 10) (0.25 = 25 %), got {bad[0]!r}")
    if lookback_study and len(dispersions or []) < 2:
        raise UsageError("lookback_study needs a dispersion sweep (two or more dispersions)")
    bad = [x for x in lookback_study or [] if not (math.isfinite(x) and x > 0)]
    if bad:
        raise UsageError(f"lookback_study windows must be > 0 days, got {bad[0]!r}")
    if histories:
        p = Path(histories)
        if not (p / "index.csv").is_file():
            raise UsageError(f"histories {histories}: no index.csv there (a histories directory holds "
                             "index.csv and histories/<norad_id>.tle|.csv|.json)")
    if space_weather_file and not Path(space_weather_file).is_file():
        raise UsageError(f"space_weather_file {space_weather_file}: no such file")
    if solar_forecast not in METHOD_CHOICES:
        raise UsageError(f"solar_forecast {solar_forecast!r}: choose from {', '.join(METHOD_CHOICES)}")
    if cb_method not in CB_METHODS:
        raise UsageError(f"cb_method {cb_method!r}: choose from {', '.join(CB_METHODS)}")
    from leonid_core.spaceweather.fluctuations import FLUCTUATION_CHOICES

    if driver_fluctuations not in FLUCTUATION_CHOICES:
        raise UsageError(f"driver_fluctuations {driver_fluctuations!r}: choose from {', '.join(FLUCTUATION_CHOICES)}")
    if cb_source not in CB_SOURCES:
        raise UsageError(f"cb_source {cb_source!r}: choose from {', '.join(CB_SOURCES)}")
    if (cb_source != "tle" or compare_cb_sources) and not discos:
        raise UsageError("cb_source discos and compare_cb_sources need discos (a DISCOS object table)")
    if discos and not Path(discos).is_file():
        raise UsageError(f"discos {discos}: no such file")
    return names




def backtest(executor, histories: str = "", out: str = "", scenarios=("all",), dispersions=(),
             cases: int = S.DEFAULT_CASES, predictive_cases: int = S.DEFAULT_PREDICTIVE_CASES,
             lookback_days: float = S.DEFAULT_LOOKBACK_DAYS, lead_days: float = S.DEFAULT_LEAD_DAYS,
             n_boot: int = S.DEFAULT_N_BOOT, norad_ids=(), artefacts: str = "", space_weather_file: str = "",
             figures: bool = True, lookback_study=(), refresh=(), cb_source: str = "tle", discos: str = "",
             compare_cb_sources: bool = False, solar_forecast: str = "default",
             cb_method: str = DEFAULT_CB_METHOD, driver_fluctuations: str = "none") -> dict:
    """Run the backtest on ``executor``; returns the run summary (also OUT/summary.json).
    Parameters as :func:`flows.backtest.backtest_flow`; empty strings / lists mean the documented default."""
    t0 = time.perf_counter()
    names = check_parameters(histories, scenarios, dispersions, cases, predictive_cases, lookback_days,
                             lead_days, n_boot, lookback_study, space_weather_file, cb_source, discos,
                             compare_cb_sources, solar_forecast, cb_method, driver_fluctuations)
    store = stages.open_store(artefacts or None, refresh, runs=S.STAGES, what="a backtest")
    hist_dir = str(Path(histories or stages.embedded_sample_dir()).resolve())
    out = str(Path(out).resolve()) if out else str(
        stages.default_runs_dir(store) / time.strftime("backtest-%Y%m%dT%H%M%SZ", time.gmtime()))
    parameters = rr.run_parameters(
        histories=hist_dir, out=out, scenarios=names, dispersions=dispersions, cases=cases,
        predictive_cases=predictive_cases, lookback_days=lookback_days, lead_days=lead_days, n_boot=n_boot,
        norad_ids=norad_ids, lookback_study=lookback_study, refresh=refresh, figures=figures,
        cb_source="tle,discos" if compare_cb_sources else cb_source, discos=discos,
        solar_forecast=resolve_method(solar_forecast), cb_method=cb_method,
        driver_fluctuations=driver_fluctuations)
    log = executor.logger()
    log.info("backtest: outputs go to %s (report artifact %r when done)", out, REPORT_KEY)
    if executor.uses_prefect:
        from tasks.artefact_tasks import publish_markdown

        publish_markdown(f"# Backtest outputs\n\nOutput folder: `{out}`\n\nReport artifact: `{REPORT_KEY}` "
                         "(written when the run completes)\n", key=OUTPUTS_KEY,
                         description="Where this backtest run writes its outputs")
    counter = RunCounter(S.STAGES)
    sw_params = bt.space_weather_params(space_weather_file or None)
    sw_rows = space_weather_rows(sw_params["space_weather_file"])
    if sw_rows["n_quarantined"] or sw_rows["missing_days"]:
        log.warning("backtest: space weather %s: %d rows quarantined, %d days without a usable row (%s); "
                    "objects whose runs need them are excluded naming the day", sw_params["space_weather_file"],
                    sw_rows["n_quarantined"], len(sw_rows["missing_days"]), ", ".join(sw_rows["missing_days"][:5]))
    ingested = stages.ingest_stage(executor, store, counter, hist_dir, list(norad_ids) or None)
    cb_keys = stages.cb_stage(executor, store, counter, ingested, lead_days, sw_params)
    log.info("backtest: %d objects ingested, %d set up", len(ingested), len(cb_keys))
    sources = list(CB_SOURCES) if compare_cb_sources else [cb_source]
    catalog, discos_summary = (stages.discos_cb_stage(counter, cb_keys, discos) if "discos" in sources
                               else ({}, None))
    plan = {s: S.dispersions_for(s, dispersions, cb_method) for s in names}
    n_points = (sum(len(ds) for ds, _ in plan.values()) * len(sources)
                + len(lookback_study) * len(dispersions))
    stages.expect(executor, "propagate", n_points * len(cb_keys))
    stages.expect(executor, "score", n_points)
    runs: dict[str, dict] = {}
    for src in sources:
        for scenario, (ds, choice) in plan.items():
            n = S.cases_for(scenario, cases, predictive_cases)
            name = run_name(scenario, src, len(sources) > 1)
            runs[name] = {"scenario": scenario, "cb_source": src, "choice": choice, "entries": []}
            for d in ds:
                pk = stages.propagate_stage(executor, store, counter, cb_keys, scenario, float(d), n, lookback_days,
                                            sw_params, catalog_cb=catalog, cb_source=src,
                                            solar_forecast=solar_forecast, cb_method=cb_method,
                                            driver_fluctuations=driver_fluctuations)
                sk = stages.score_stage(executor, store, counter, pk, scenario, float(d), n_boot, cb_source=src)
                runs[name]["entries"].append({"dispersion": float(d), "score_key": sk, "propagate_keys": pk,
                                              "cases": n, "cb_source": src})
                log.info("backtest: %s d=%g (%s, C_B %s): %d objects scored", scenario, d, choice, src, len(pk))

    study_runs = []  # the C_B lookback study (whitepaper Figure 11): historical, each window over the sweep
    for lb in lookback_study:
        entries = []
        for d in dispersions:
            pk = stages.propagate_stage(executor, store, counter, cb_keys, "historical", float(d), int(cases),
                                        float(lb), sw_params, cb_method=cb_method,
                                        label=f"historical lookback {lb:g} d, d={d:g}")
            sk = stages.score_stage(executor, store, counter, pk, "historical", float(d), n_boot,
                                    label=f"lookback{lb:g}:{d:g}")
            entries.append({"dispersion": float(d), "score_key": sk})
        study_runs.append({"lookback_days": float(lb), "entries": entries})

    outputs = rep.write_backtest_outputs(store, out, runs, figures=figures, cb_keys=cb_keys, cb_method=cb_method)
    per = outputs["per_scenario"]
    if figures and per:
        rep.write_example_figure(store, per, cb_keys, sw_params, Path(out), lookback_days, catalog,
                                 solar_forecast, cb_method, driver_fluctuations)
    test_set = write_test_set(store, out, ingested, cb_keys, catalog, figures=figures)
    table2, comparison = rr.table2_rows(per), []
    if compare_cb_sources:
        comparison = write_cb_comparisons(store, out, names, per, n_boot=n_boot, figures=figures)
        table2 = comparison_table2(table2, comparison, per)
        rep.write_table2(out, table2, cb_method)
    study = rep.write_lookback_study(store, out, study_runs, figures=figures)
    summary = rr.run_summary(
        parameters=parameters, counts=counter.summary(), per_scenario=per, objects=outputs["objects"],
        n_ingested=len(ingested), n_set_up=len(cb_keys), study=study, space_weather=sw_params,
        runtime_s=time.perf_counter() - t0, table2=table2,
        extra={"cb_source": parameters["cb_source"], "discos": discos_summary, "space_weather_rows": sw_rows,
               "solar_forecast": parameters["solar_forecast"], "cb_method": cb_method,
               "driver_fluctuations": driver_fluctuations,
               "cb_correction": getattr(correction_for(cb_method), "label", None),
               "cb_comparison": [{k: v for k, v in c.items() if k != "table2"} for c in comparison],
               "test_set": test_set},
        paths={"histories": hist_dir, "artefacts": str(store.url), "out": out})
    rep.summary_json(Path(out) / "summary.json", summary)
    rep.exclusions_csv(Path(out) / rep.EXCLUSIONS_FILE, summary["excluded"])
    if executor.uses_prefect:
        _publish(counter, summary, per, Path(out))
    if not per:
        log.error("backtest: no object could be scored (%d ingested, %d set up, %d excluded); outputs in %s",
                  len(ingested), len(cb_keys), summary["n_excluded"], out)
    log.info("backtest: done in %.0f s; outputs in %s (summary.json, table2.md); report artifact %r",
             summary["runtime_s"], out, REPORT_KEY)
    return summary


def _publish(counter: RunCounter, summary: dict, per: dict, out: Path) -> None:
    from tasks.artefact_tasks import publish_markdown, publish_stage_counts, publish_table

    publish_stage_counts(counter, key="backtest-stage-counts")
    if per:
        publish_table(rr.sweep_table(per), key="backtest-table2",
                      description="Every scenario and dispersion of this run (rounded); the reported d is marked")
    publish_markdown(rep.report_markdown(out, summary, REPORT_KEY), key=REPORT_KEY,
                     description=f"Backtest report; outputs in {out}")
