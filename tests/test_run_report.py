"""The run report's decisions (pure): how d was chosen is said honestly, a multi-scenario run
has one summary entry per scenario and no single scenario's numbers on top, human headings."""

from __future__ import annotations

from leonid_core.backtest import run_report as rr
from leonid_core.backtest.scenarios import auto_dispersion, dispersions_for, resolve_scenarios


def _s(scenario, d, cvm, crps=10.0):
    return {"scenario": scenario, "dispersion": d, "cases": 20, "n_objects": 5, "median_crps_days": crps,
            "median_crps_pct": crps / 3.65, "p90_crps_days": 2 * crps, "median_error_days": -1.23456,
            "cvm": cvm, "score_key": f"{scenario}{d}"}


def test_choice_words_cvm_optimal_only_for_a_sweep():
    per = {"perfect": rr.scenario_result("perfect", [_s("perfect", 0.08, 0.5)], "auto"),
           "historical": rr.scenario_result("historical", [_s("historical", d, c) for d, c in
                                                           [(0.1, 0.9), (0.3, 0.2), (0.5, 0.4)]], "sweep"),
           "predictive": rr.scenario_result("predictive", [_s("predictive", 0.2, 1.0)], "given")}
    md = rr.table2_markdown(rr.table2_rows(per))
    lines = md.splitlines()
    assert "| d | d chosen by |" in lines[0] and "CvM-optimal)" not in lines[0]
    assert "| Perfect knowledge | 8 % | auto |" in md and "| Historical conditions | 30 % | CvM-optimal |" in md
    assert "| Fully predictive | 20 % | given |" in md and "auto d:" in md
    assert "C_B method" not in md
    named = rr.table2_markdown(rr.table2_rows(per), "response-corrected")
    assert "C_B method (TLE C_B): `response-corrected` = NRLMSISE-00 x exp(-0.47 S(h, F81))" in named
    assert "`solar-corrected` = NRLMSISE-00 x (F81 / 150 sfu)^-0.88" in rr.table2_markdown(rr.table2_rows(per),
                                                                                          "solar-corrected")
    sweep = rr.sweep_table(per)
    assert [r["chosen"] != "" for r in sweep] == [True, False, True, False, True]
    assert sweep[2]["chosen"] == "yes (CvM-optimal)" and sweep[2]["median error [d]"] == -1.2


def test_all_scenarios_summary_has_one_entry_each_and_no_single_scenario_on_top():
    names = resolve_scenarios(["all"])
    per = {s: rr.scenario_result(s, [_s(s, auto_dispersion(s), 0.3)], dispersions_for(s, [])[1]) for s in names}
    common = dict(parameters={"scenarios": names}, counts={"stages": {}, "excluded": []}, per_scenario=per,
                  objects={}, n_ingested=5, n_set_up=5, study=[], space_weather={}, runtime_s=1.0, paths={})
    s = rr.run_summary(**common)
    assert list(s["scenarios"]) == ["perfect", "historical", "predictive"]
    assert [s["scenarios"][n]["chosen"]["dispersion"] for n in names] == [auto_dispersion(n) for n in names]
    assert "scenario" not in s and "median_crps_days" not in s
    one = rr.run_summary(**{**common, "per_scenario": {"historical": per["historical"]}})
    assert one["scenario"] == "historical" and one["dispersion"] == auto_dispersion("historical")
    assert one["dispersion_choice"] == "auto"


def test_headings_and_example_object():
    assert rr.figure_heading("historical_calibration") == \
        "Historical conditions: percentile histogram and calibration curve"
    assert rr.figure_heading("perfect_scores") == "Perfect knowledge: CRPS and median-error histograms"
    assert rr.figure_heading("example_propagation") == "Example propagation"
    assert rr.figure_heading("test_set_sma_traces") == "Test set: mean SMA altitude over each prediction year"
    assert rr.figure_heading("historical_new_plot") == "Historical conditions: new plot"
    assert rr.figure_heading("something_else") == "Something else"
    rows = [{"norad_id": 3, "crps_days": 1.0}, {"norad_id": 1, "crps_days": 5.0}, {"norad_id": 2, "crps_days": 9.0}]
    assert rr.example_object(rows) == 1
    assert rr.exclusions([{"item": "4814:historical:0.1", "reason": "r", "stage": "propagate"},
                          {"item": "4814:perfect:0.1", "reason": "r", "stage": "propagate"}]) == [
        {"norad_id": 4814, "reason": "r", "stage": "propagate"}]


def test_run_parameters_say_auto_and_all_for_empty_lists():
    common = dict(histories="H", out="O", scenarios=("historical",), cases=20, predictive_cases=100,
                  lookback_days=30, lead_days=365, n_boot=100, lookback_study=(), refresh=(), figures=True,
                  cb_source="tle", discos="", solar_forecast="anchored", cb_method="seed")
    p = rr.run_parameters(dispersions=(), norad_ids=(), **common)
    assert p["dispersions"] == "auto" and p["norad_ids"] == "all" and p["discos"] is None
    assert p["scenarios"] == ["historical"] and isinstance(p["lookback_days"], float)
    q = rr.run_parameters(dispersions=(0.1, 0.3), norad_ids=(4814,), **common)
    assert q["dispersions"] == [0.1, 0.3] and q["norad_ids"] == [4814]


class _Scores:
    """The score summaries of a store, by key (what the lookback-study writer reads)."""

    def __init__(self, summaries):
        self.summaries, self.read = summaries, []

    def read_json(self, stage, key, name):
        assert (stage, name) == ("score", "summary")
        self.read.append(key)
        return self.summaries[key]


def test_lookback_study_written_from_the_score_artefacts(tmp_path):
    """Each window at its CvM-optimal d with its sweep; a d that scored nothing is left out of
    its sweep, a window that scored nothing is left out of the study; no file without a window."""
    import json

    from tasks.report_tasks import write_lookback_study

    store = _Scores({"a": _s("historical", 0.1, 0.4), "b": _s("historical", 0.3, 0.2),
                     "c": _s("historical", 0.1, 0.1)})
    runs = [{"lookback_days": 7.0, "entries": [{"dispersion": 0.1, "score_key": "a"},
                                               {"dispersion": 0.3, "score_key": "b"}]},
            {"lookback_days": 30.0, "entries": [{"dispersion": 0.1, "score_key": "c"},
                                                {"dispersion": 0.3, "score_key": None}]},
            {"lookback_days": 365.0, "entries": [{"dispersion": 0.1, "score_key": None}]}]
    study = write_lookback_study(store, tmp_path, runs, figures=False)
    assert [(e["lookback_days"], e["label"], e["dispersion"]) for e in study] == [(7.0, "7 d", 0.3), (30.0, "30 d", 0.1)]
    assert [len(e["sweep"]) for e in study] == [2, 1] and store.read == ["a", "b", "c"]
    assert json.loads((tmp_path / "lookback_study.json").read_text()) == {"lookback_study": study}
    assert not (tmp_path / "lookback_study.png").exists()
    empty = tmp_path / "empty"
    assert write_lookback_study(store, empty, runs[2:], figures=True) == [] and not empty.exists()


def test_report_header_names_the_outputs_and_spells_parameters_as_json():
    """The report's top: output folder, report artifact, and the parameters as the run's
    Parameters tab and `leonid trigger --param` spell them (JSON, not Python reprs)."""
    summary = {"out": "/o", "histories": "/h", "artefacts": "/a", "space_weather": {"space_weather_file": "/sw"},
               "parameters": {"scenarios": ["historical"], "figures": True, "discos": None, "cb_source": "tle",
                              "norad_ids": [4814, 42775], "cases": 5}}
    text = rr.report_header(summary, "backtest-report")
    assert "**Output folder:** `/o`" in text and "**Report artifact:** `backtest-report`" in text
    for row in ('| scenarios | `["historical"]` |', "| figures | `true` |", "| discos | `null` |",
                "| cb_source | `tle` |", "| norad_ids | `[4814, 42775]` |", "| cases | `5` |"):
        assert row in text, (row, text)
