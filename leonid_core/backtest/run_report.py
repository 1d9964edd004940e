"""A backtest run's report logic (pure: no store, no Prefect): which d a sweep chooses, the
whitepaper's Table 2, the C_B lookback study, the example object, the run summary and the
markdown report's text. The flows gather the score summaries; this module decides.

Numbers in ``summary.json`` stay unrounded (recomputable from ``predictions.parquet``);
tables meant for people (Table 2 markdown, the Prefect artifacts) are rounded here.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from leonid_core.backtest.scenarios import AUTO_DISPERSION_SOURCE, SCENARIO_TITLES, STAGE_TITLES

#: the per-(scenario, d) numbers carried into summaries and tables
SUMMARY_FIELDS = ("scenario", "dispersion", "cases", "n_objects", "median_crps_days", "median_crps_pct",
                  "p90_crps_days", "median_error_days", "cvm")

#: how the reported d was chosen -> the words shown in tables
CHOICE_WORDS = {"auto": "auto", "given": "given", "sweep": "CvM-optimal"}


def choose_dispersion(sweep: Sequence[Mapping[str, Any]]) -> Mapping[str, Any]:
    """The CvM-optimal entry of a dispersion sweep (ties: the smaller d)."""
    if not sweep:
        raise ValueError("empty dispersion sweep")
    return min(sweep, key=lambda s: (s["cvm"], s["dispersion"]))


def scenario_result(scenario: str, sweep: Sequence[Mapping[str, Any]], choice: str) -> dict:
    """One scenario's entry of the run summary: the chosen d (``choice``: auto / given /
    sweep), the whole sweep, each entry with the SUMMARY_FIELDS."""
    best = choose_dispersion(sweep)
    return {"chosen": {**{k: best[k] for k in SUMMARY_FIELDS}, "dispersion_choice": choice},
            "dispersion_choice": choice,
            "sweep": [{k: s[k] for k in SUMMARY_FIELDS} for s in sorted(sweep, key=lambda s: s["dispersion"])],
            "chosen_score_key": best.get("score_key"), "chosen_summary": dict(best)}


def table2_rows(per_scenario: Mapping[str, Mapping[str, Any]]) -> list[dict]:
    """Table 2: one row per scenario at its chosen d (with how d was chosen)."""
    return [{**v["chosen"], "propagation_compute_s": round(float(v.get("propagation_compute_s", 0.0)), 1),
             "cb_source": v.get("cb_source", "tle"), **({"label": v["label"]} if v.get("label") else {})}
            for v in per_scenario.values()]


def _pct(d: float) -> str:
    return f"{100 * d:.0f} %" if abs(100 * d - round(100 * d)) < 1e-9 else f"{100 * d:.1f} %"


def table2_markdown(rows: Sequence[Mapping[str, Any]], cb_method: str | None = None) -> str:
    """Table 2 in markdown. The d column says how d was chosen: ``CvM-optimal`` only when a
    sweep chose it, ``auto`` (the calibrated per-scenario value) or ``given``; rows with a
    ``label`` (e.g. the catalog-C_B rows) show it after the scenario. A comparison row
    without ``dispersion_choice`` is taken at its run's CvM-optimal d. ``cb_method`` (the run's
    ``--cb-method``) is named under the table with what it means."""
    lines = ["| Scenario | d | d chosen by | CvM | objects | median CRPS | 90th pct CRPS | median error |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        how = CHOICE_WORDS.get(r.get("dispersion_choice", "sweep"), r.get("dispersion_choice", ""))
        name = SCENARIO_TITLES.get(r["scenario"], r["scenario"]) + (f", {r['label']}" if r.get("label") else "")
        lines.append(f"| {name} | {_pct(r['dispersion'])} | {how} | "
                     f"{r['cvm']:.3f} | {r['n_objects']} | {r['median_crps_days']:.1f} d ({r['median_crps_pct']:.1f} %) | "
                     f"{r['p90_crps_days']:.1f} d | {r['median_error_days']:+.1f} d |")
    if any(r.get("dispersion_choice") == "auto" for r in rows):
        lines += ["", f"auto d: {AUTO_DISPERSION_SOURCE}."]
    if cb_method:
        from leonid_core.drag.solar_correction import CB_METHOD_HELP

        what = CB_METHOD_HELP.get(cb_method)
        lines += ["", f"C_B method (TLE C_B): `{cb_method}`" + (f" = {what}." if what else ".")]
    return "\n".join(lines)


def sweep_table(per_scenario: Mapping[str, Mapping[str, Any]]) -> list[dict]:
    """Every (scenario, d) of the run, rounded for people, the chosen d marked."""
    rows = []
    for v in per_scenario.values():
        chosen = v["chosen"]["dispersion"]
        title = SCENARIO_TITLES.get(v["chosen"]["scenario"], v["chosen"]["scenario"])
        for s in v["sweep"]:
            rows.append({
                "scenario": title + (f" ({v['label']})" if v.get("label") else ""),
                "d": _pct(s["dispersion"]),
                "chosen": ("yes (" + CHOICE_WORDS.get(v["dispersion_choice"], "") + ")")
                if s["dispersion"] == chosen else "",
                "objects": int(s["n_objects"]),
                "median CRPS [d]": round(float(s["median_crps_days"]), 1),
                "median CRPS [%]": round(float(s["median_crps_pct"]), 1),
                "p90 CRPS [d]": round(float(s["p90_crps_days"]), 1),
                "median error [d]": round(float(s["median_error_days"]), 1),
                "CvM": round(float(s["cvm"]), 3),
            })
    return rows


def run_parameters(*, histories: str, out: str, scenarios: Sequence[str], dispersions: Sequence[float],
                   cases: int, predictive_cases: int, lookback_days: float, lead_days: float, n_boot: int,
                   norad_ids: Sequence[int], lookback_study: Sequence[float], refresh: Sequence[str], figures: bool,
                   cb_source: str, discos: str | None, solar_forecast: str, cb_method: str,
                   driver_fluctuations: str = "none") -> dict:
    """The ``parameters`` entry of ``summary.json``: the run's resolved parameters, empty
    dispersions as ``"auto"`` and empty ids as ``"all"``."""
    return {"histories": histories, "out": out, "scenarios": list(scenarios),
            "dispersions": list(dispersions) or "auto", "cases": int(cases),
            "predictive_cases": int(predictive_cases), "lookback_days": float(lookback_days),
            "lead_days": float(lead_days), "n_boot": int(n_boot), "norad_ids": list(norad_ids) or "all",
            "lookback_study": list(lookback_study), "refresh": list(refresh), "figures": bool(figures),
            "cb_source": cb_source, "discos": discos or None, "solar_forecast": solar_forecast,
            "cb_method": cb_method, "driver_fluctuations": driver_fluctuations}


def lookback_study_entry(lookback_days: float, sweep: Sequence[Mapping[str, Any]]) -> dict:
    """One window of the C_B lookback study (whitepaper Figure 11): its CvM-optimal d and the sweep."""
    best = choose_dispersion(sweep)
    return {"lookback_days": float(lookback_days), "label": f"{lookback_days:g} d",
            **{k: best[k] for k in SUMMARY_FIELDS},
            "sweep": [{k: x[k] for k in SUMMARY_FIELDS} for x in sweep]}


def example_object(scores_rows: Iterable[Mapping[str, Any]]) -> int | None:
    """Figure 8's object: the one whose CRPS is nearest the median CRPS (ties: smaller id)."""
    rows = [(float(r["crps_days"]), int(r["norad_id"])) for r in scores_rows]
    if not rows:
        return None
    import numpy as np

    med = float(np.median([c for c, _ in rows]))
    return min(rows, key=lambda r: (abs(r[0] - med), r[1]))[1]


def exclusions(excluded: Iterable[Mapping[str, Any]]) -> list[dict]:
    """The run's exclusions, one per (object, reason): ``norad_id`` (int when the item names
    one), ``reason``, ``stage``."""
    seen, out = set(), []
    for e in excluded:
        head = str(e.get("item")).split(":")[0]
        nid = int(head) if head.isdigit() else e.get("item")
        k = (nid, e["reason"])
        if k not in seen:
            seen.add(k)
            out.append({"norad_id": nid, "reason": e["reason"], "stage": e["stage"]})
    return out


def run_summary(*, parameters: Mapping[str, Any], counts: Mapping[str, Any], per_scenario: Mapping[str, Any],
                objects: Mapping[str, Any], n_ingested: int, n_set_up: int, study: Sequence[Mapping[str, Any]],
                space_weather: Mapping[str, Any], runtime_s: float, paths: Mapping[str, str],
                table2: Sequence[Mapping[str, Any]] | None = None, extra: Mapping[str, Any] | None = None) -> dict:
    """The run-level ``summary.json``: one entry per scenario run under ``scenarios`` (chosen d,
    how it was chosen, the sweep); when the run has exactly one scenario its chosen numbers
    (of the TLE-C_B run when sources are compared) are also at the top level (``scenario``,
    ``dispersion``, ``median_crps_days``, ...).
    ``table2``: rows replacing the default one-per-run Table 2 (e.g. a C_B-source comparison's);
    ``extra``: further run-level entries."""
    table2 = list(table2) if table2 is not None else table2_rows(per_scenario)
    excluded = exclusions(counts.get("excluded", []))
    summary: dict[str, Any] = {
        "parameters": dict(parameters),
        "stages": counts.get("stages", {}),
        "scenarios": {s: {"chosen": v["chosen"], "dispersion_choice": v["dispersion_choice"], "sweep": v["sweep"],
                          "propagation_compute_s": v.get("propagation_compute_s", 0.0)}
                      for s, v in per_scenario.items()},
        "table2": table2,
        "excluded": excluded,
        "n_excluded": len(excluded),
        # N of M for the exclusions line: distinct objects excluded (any stage or scenario) of
        # the objects the run started with (ingested + those whose ingest failed)
        "n_objects_excluded": len({e["norad_id"] for e in excluded}),
        "n_objects_total": int(n_ingested) + len({e["norad_id"] for e in excluded if e["stage"] == "ingest"}),
        "n_objects_ingested": int(n_ingested),
        "n_objects_set_up": int(n_set_up),
        "objects": dict(objects),
        "lookback_study": [{k: v for k, v in r.items() if k != "sweep"} for r in study],
        "space_weather": dict(space_weather),
        "runtime_s": float(runtime_s),
        **dict(extra or {}),
        **dict(paths),
    }
    runs = list(per_scenario.values())
    if len({v["chosen"]["scenario"] for v in runs}) == 1:  # one scenario (e.g. its TLE and DISCOS runs)
        top = next((v for v in runs if v.get("cb_source", "tle") == "tle"), runs[0])
        summary.update({k: top["chosen"][k] for k in SUMMARY_FIELDS})
        summary["dispersion_choice"] = top["dispersion_choice"]
    return summary


def report_header(summary: Mapping[str, Any], report_key: str) -> str:
    """The top of the markdown report: where the outputs are, the report artifact's key and
    the run's parameters."""
    p = summary.get("parameters", {})
    lines = ["# Backtest report", "",
             f"**Output folder:** `{summary.get('out')}`  ", f"**Report artifact:** `{report_key}`  ",
             f"**Histories:** `{summary.get('histories')}`  ", f"**Artefact store:** `{summary.get('artefacts')}`  ",
             f"**Space weather:** `{summary.get('space_weather', {}).get('space_weather_file')}`", "",
             "## Parameters", "", "| parameter | value |", "|---|---|"]
    # values as JSON, as the run's Parameters tab and `leonid trigger --param KEY=VALUE` spell them
    lines += [f"| {k} | `{v if isinstance(v, str) else json.dumps(v)}` |" for k, v in p.items()]
    counts = summary.get("stages", {})
    if counts:
        lines += ["", "## Artefacts", "", "| stage | computed | reused |", "|---|---|---|"]
        lines += [f"| {STAGE_TITLES.get(s, s)} | {c['computed']} | {c['reused']} |" for s, c in counts.items()]
    lines += ["", f"Objects: {summary.get('n_objects_ingested', 0)} ingested, {summary.get('n_objects_set_up', 0)} "
              f"set up, {summary.get('n_excluded', 0)} excluded (reasons in summary.json)."]
    return "\n".join(lines)


#: what each figure of a run shows (by file stem, after a scenario prefix)
FIGURE_TITLES = {
    "calibration": "percentile histogram and calibration curve",
    "scores": "CRPS and median-error histograms",
    "dispersion_sweep": "dispersion sweep",
    "cb_comparison": "TLE vs DISCOS C_B",
    "example_propagation": "Example propagation",
    "lookback_study": "Lookback study (C_B window x dispersion)",
    "test_set_sma_traces": "Test set: mean SMA altitude over each prediction year",
    "test_set_characteristics": "Test set: object types and start orbits",
}


def figure_heading(stem: str) -> str:
    """``historical_calibration`` -> ``Historical conditions: percentile histogram and calibration
    curve``; an unknown stem reads as words."""
    for s, title in SCENARIO_TITLES.items():
        if stem.startswith(s + "_"):
            rest = stem[len(s) + 1:]
            return f"{title}: {FIGURE_TITLES.get(rest, rest.replace('_', ' '))}"
    return FIGURE_TITLES.get(stem) or stem.replace("_", " ").capitalize()
