"""The backtest flow: scenarios x dispersion sweeps over a histories directory, incrementally.

ingest -> cb (set-up) -> for each scenario and dispersion: propagate -> score, then the run's
outputs (OUTDIR: predictions.parquet, scores.parquet, summary.json, figures, table2.md).
Every stage step is a cached artefact, so changing the dispersion recomputes only
propagation and scoring, and adding an object computes only that object.
"""

from __future__ import annotations

import time
from pathlib import Path

from prefect import flow

from flows import stages
from flows.runtime import PrefectExecutor, default_task_runner
from leonid_core.backtest.cb_source import CATALOG_CB_METHOD, CB_SOURCES, check_cb_source
from leonid_core.drag.solar_correction import DEFAULT_CB_METHOD
from leonid_core.spaceweather.forecast_methods import resolve_method
from leonid_core.store.steps import RunCounter
from tasks import backtest_tasks as bt
from tasks import report_tasks as rep
from tasks.cb_comparison_tasks import comparison_table2, run_name, write_cb_comparisons
from tasks.testset_tasks import write_test_set

STAGES = ["ingest", "cb", "propagate", "score"]


def backtest(executor, histories: str | None = None, out: str | None = None, scenarios=("historical",), dispersions=(0.08,),
             cases: int = 20, predictive_cases: int | None = None, lookback_days: float = 30.0,
             lead_days: float = 365.0, n_boot: int = 100, norad_ids=None, artefacts: str | None = None,
             figures: bool = True, lookback_study: list[float] | None = None, cb_source: str = "tle",
             discos: str | None = None, compare_cb_sources: bool = False,
             refresh: list[str] | None = None, solar_forecast: str = "default",
             cb_method: str = DEFAULT_CB_METHOD) -> dict:
    """Run the backtest on ``executor`` (see module docstring); returns the summary dict.

    ``solar_forecast``: the predictive scenario's solar-cycle forecast method (msfc, anchored,
    default = anchored; :mod:`leonid_core.spaceweather.forecast_methods`).

    ``cb_source``: ``tle`` (C_B estimated from the element sets) or ``discos`` (2.2 xSectAvg /
    mass from the DISCOS table ``discos``; objects without mass/area excluded with the reason).
    ``compare_cb_sources``: both sources in one run over the same set-ups, plus the comparison
    report (``cb_comparison.*``: per-object CRPS of both, the ratio of median CRPS, Table 2 rows).
    ``artefacts``: the artefact store, a directory or an fsspec URL (``s3://BUCKET/PREFIX``);
    ``refresh``: stages recomputed even when their artefacts are committed and intact.

    ``lookback_study``: C_B lookback windows [days] for the whitepaper's Figure 11 study: the
    historical scenario with each window over the same dispersion sweep, each at its
    CvM-optimal d (written to ``lookback_study.json`` and ``lookback_study.png``).
    """
    t0 = time.perf_counter()
    store = stages.open_store(artefacts, refresh)
    histories = str(histories or stages.embedded_sample_dir())
    if out is None:  # e.g. a run triggered from the UI without an output folder
        out = str(stages.default_runs_dir(store) / time.strftime("backtest-%Y%m%dT%H%M%SZ", time.gmtime()))
    counter = RunCounter(STAGES)
    log = executor.logger()
    sw_params = bt.space_weather_params()
    ingested = stages.ingest_stage(executor, store, counter, histories, norad_ids)
    cb_keys = stages.cb_stage(executor, store, counter, ingested, lead_days, sw_params)
    log.info("backtest: %d objects ingested, %d set up", len(ingested), len(cb_keys))
    sources = list(CB_SOURCES) if compare_cb_sources else [check_cb_source(cb_source)]
    catalog, discos_summary = (stages.discos_cb_stage(counter, cb_keys, discos) if "discos" in sources
                               else ({}, None))
    runs: dict[str, list] = {}
    for src in sources:
        for scenario in scenarios:
            n = int(predictive_cases) if (scenario == "predictive" and predictive_cases) else int(cases)
            name = run_name(scenario, src, len(sources) > 1)
            runs[name] = []
            for d in dispersions:
                pk = stages.propagate_stage(executor, store, counter, cb_keys, scenario, float(d), n,
                                            lookback_days, sw_params, catalog_cb=catalog, cb_source=src,
                                            solar_forecast=solar_forecast, cb_method=cb_method)
                sk = stages.score_stage(executor, store, counter, pk, scenario, float(d), n_boot, cb_source=src)
                runs[name].append({"dispersion": float(d), "score_key": sk, "propagate_keys": pk, "cases": n,
                                   "cb_source": src})
                log.info("backtest: %s d=%g (C_B %s): %d objects scored", scenario, d, src, len(pk))

    def example(out_dir: Path) -> None:
        """Figure 8: the object with the median CRPS, first scenario, at its CvM-optimal d."""
        name = next(iter(runs), None)
        entries = [e for e in runs.get(name, []) if e["score_key"]]
        if not entries:
            return
        best = min(entries, key=lambda e: (store.read_json("score", e["score_key"], "summary")["cvm"],
                                           e["dispersion"]))
        scenario = store.read_json("score", best["score_key"], "summary")["scenario"]
        sc = store.read_table("score", best["score_key"], "scores")
        mid = sc.iloc[(sc["crps_days"] - sc["crps_days"].median()).abs().argsort().iloc[0]]
        nid = int(mid["norad_id"])
        rep.example_propagation_figure(store, cb_keys[nid], scenario, best["dispersion"],
                                       best["cases"], sw_params["space_weather_file"],
                                       out_dir / "example_propagation.png", lookback_days,
                                       catalog_cb=catalog.get(nid) if best["cb_source"] != "tle" else None,
                                       solar_forecast=solar_forecast,
                                       cb_method=cb_method if best["cb_source"] == "tle" else CATALOG_CB_METHOD)

    study = []
    for lb in lookback_study or []:
        sweep = []
        for d in dispersions:
            pk = stages.propagate_stage(executor, store, counter, cb_keys, "historical", float(d), int(cases),
                                        float(lb), sw_params, cb_method=cb_method)
            sk = stages.score_stage(executor, store, counter, pk, "historical", float(d), n_boot,
                                    label=f"lookback{lb:g}:{d:g}")
            if sk:
                sweep.append(store.read_json("score", sk, "summary"))
        if sweep:
            best = rep.choose_dispersion(sweep)
            study.append({"lookback_days": float(lb), "label": f"{lb:g} d",
                          **{k: best[k] for k in rep.SUMMARY_FIELDS},
                          "sweep": [{k: x[k] for k in rep.SUMMARY_FIELDS} for x in sweep]})

    outputs = rep.write_backtest_outputs(store, out, runs, figures=figures, example_history=example,
                                         cb_keys=cb_keys)
    test_set = write_test_set(store, out, ingested, cb_keys, catalog, figures=figures)
    comparison = []
    if compare_cb_sources:
        comparison = write_cb_comparisons(store, out, scenarios, outputs["per_scenario"], n_boot=n_boot,
                                          figures=figures)
        outputs["table2"] = comparison_table2(outputs["table2"], comparison)
        rep.write_table2(out, outputs["table2"])
    if study:
        rep.summary_json(Path(out) / "lookback_study.json", {"lookback_study": study})
        if figures:
            import pandas as pd

            from leonid_core.plotting.backtest import plot_lookback_study

            plot_lookback_study(pd.DataFrame(study), Path(out) / "lookback_study.png",
                                title="C_B lookback window (historical scenario, CvM-optimal d)")
    per = outputs["per_scenario"]
    head = per[scenarios[0]]["chosen"] if scenarios and scenarios[0] in per else {}
    summary = {
        **counter.summary(),
        **{k: head.get(k) for k in rep.SUMMARY_FIELDS},
        "cases": int(cases),
        "excluded": [{"norad_id": int(e["item"].split(":")[0]) if str(e["item"]).split(":")[0].isdigit()
                      else e["item"], "reason": e["reason"], "stage": e["stage"]} for e in counter.excluded],
        "n_excluded": len(counter.excluded),
        "n_objects_ingested": len(ingested),
        "n_objects_set_up": len(cb_keys),
        "scenarios": {s: {"chosen": v["chosen"], "sweep": v["sweep"],
                          "propagation_compute_s": v["propagation_compute_s"]} for s, v in per.items()},
        "objects": outputs["objects"],
        "table2": outputs["table2"],
        "lookback_days": float(lookback_days),
        "cb_source": "tle,discos" if compare_cb_sources else sources[0],
        "discos": discos_summary,
        "cb_comparison": [{k: v for k, v in c.items() if k != "table2"} for c in comparison],
        "test_set": test_set,
        "solar_forecast": resolve_method(solar_forecast),
        "cb_method": cb_method,
        "lookback_study": [{k: v for k, v in r.items() if k != "sweep"} for r in study],
        "lead_days": float(lead_days),
        "space_weather": sw_params,
        "runtime_s": time.perf_counter() - t0,
        "histories": str(Path(histories).resolve()),
        "artefacts": store.url,
        "out": str(out),
    }
    summary["excluded"] = _dedupe_exclusions(summary["excluded"])
    rep.summary_json(Path(out) / "summary.json", summary)
    if executor.uses_prefect:
        from tasks.artefact_tasks import publish_markdown, publish_stage_counts, publish_table

        publish_stage_counts(counter, key="backtest-stage-counts")
        if outputs["table2"]:
            publish_table(outputs["table2"], key="backtest-table2",
                          description="Median CRPS per scenario at the CvM-optimal dispersion (whitepaper Table 2)")
        publish_markdown(_report_markdown(Path(out), outputs["table2"]), key="backtest-report",
                         description="Backtest results and key figures")
    return summary


def _dedupe_exclusions(rows: list[dict]) -> list[dict]:
    seen, out = set(), []
    for r in rows:
        k = (r["norad_id"], r["reason"])
        if k not in seen:
            seen.add(k)
            out.append(r)
    return out


def _report_markdown(out: Path, table2: list[dict]) -> str:
    import base64

    parts = ["# Backtest", "", rep.table2_markdown(table2), ""]
    for png in sorted(out.glob("*.png")):
        data = base64.b64encode(png.read_bytes()).decode()
        parts += [f"## {png.stem}", f"![{png.stem}](data:image/png;base64,{data})", ""]
    return "\n".join(parts)


@flow(name="leonid-backtest", task_runner=default_task_runner())
def backtest_flow(histories: str | None = None, out: str | None = None, scenarios: list[str] = ["historical"],  # noqa: B006
                  dispersions: list[float] = [0.08], cases: int = 20,  # noqa: B006
                  predictive_cases: int | None = None, lookback_days: float = 30.0, lead_days: float = 365.0,
                  n_boot: int = 100, norad_ids: list[int] | None = None, artefacts: str | None = None,
                  figures: bool = True, lookback_study: list[float] | None = None, cb_source: str = "tle",
                  discos: str | None = None, compare_cb_sources: bool = False,
                  refresh: list[str] | None = None, solar_forecast: str = "default",
                  cb_method: str = DEFAULT_CB_METHOD) -> dict:
    """Backtest flow (Prefect): see :func:`backtest`."""
    return backtest(PrefectExecutor(), histories, out, scenarios, dispersions, cases, predictive_cases,
                    lookback_days, lead_days, n_boot, norad_ids, artefacts, figures, lookback_study,
                    cb_source, discos, compare_cb_sources, refresh, solar_forecast, cb_method)
