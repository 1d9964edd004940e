"""C_B sources (TLE estimate vs DISCOS catalog), the comparison report and the test-set summary.

Fast tests on constructed inputs; the end-to-end runs on two real sample objects with their real
DISCOS rows (``tests/data/catalog/discos_sample_objects.parquet``) are marked slow.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from leonid_core.backtest.cb_comparison import compare_scores
from leonid_core.backtest.cb_source import CB_SOURCE_LABELS, catalog_cb_estimate, check_cb_source
from leonid_core.backtest.testset import characterise, prediction_year_trace
from leonid_core.store.artefacts import RunCounter

DATA = Path(__file__).parent / "data"
DISCOS = DATA / "catalog" / "discos_sample_objects.parquet"
IDS = [4814, 42775]


def test_catalog_cb_estimate_is_the_given_value_and_refuses_bad_ones():
    est = catalog_cb_estimate(0.0161, 60000.0, "4814")
    assert est.cb_m2_per_kg == 0.0161 and est.converged and est.n_pairs_used == 0
    assert est.to_dict()["cb_sigma_m2_per_kg"] is None  # unknown, never a NaN in JSON
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="object 4814: discos C_B must be finite and positive"):
            catalog_cb_estimate(bad, 60000.0, "4814")
    assert check_cb_source("discos") == "discos"
    with pytest.raises(ValueError, match="unknown C_B source 'drama'; choose from tle, discos"):
        check_cb_source("drama")


def _scores(ids, crps, cb, scenario="historical"):
    n = len(ids)
    return pd.DataFrame({"norad_id": ids, "scenario": scenario, "crps_days": crps, "crps_pct": np.asarray(crps) / 3.65,
                         "median_error_days": -np.asarray(crps), "nominal_error_days": -2 * np.asarray(crps),
                         "rank_percentile": np.full(n, 0.5), "cb_m2_per_kg": cb, "remaining_days": np.full(n, 365.0)})


def test_compare_scores_pairs_common_objects_and_takes_the_ratio_of_medians():
    tle = _scores([1, 2, 3, 4], [10.0, 20.0, 30.0, 1000.0], [0.01, 0.02, 0.03, 0.04])
    cat = _scores([2, 3, 4, 5], [40.0, 15.0, 90.0, 7.0], [0.03, 0.03, 0.02, 0.05])
    table, s = compare_scores(tle, cat)
    assert table["norad_id"].tolist() == [2, 3, 4]  # 1 has no catalog C_B, 5 no TLE score
    assert (s["n_scored_tle"], s["n_scored_discos"], s["n_common"]) == (4, 4, 3)
    assert s["median_crps_days_tle"] == 30.0 and s["median_crps_days_discos"] == 40.0
    assert s["ratio_median_crps"] == pytest.approx(40.0 / 30.0)
    assert s["n_catalog_better"] == 2  # objects 3 (15 < 30) and 4 (90 < 1000)
    assert table["cb_ratio"].tolist() == pytest.approx([1.5, 1.0, 0.5])
    assert s["cb_ratio_median"] == pytest.approx(1.0)
    assert s["median_nominal_abs_error_days_tle"] == 60.0 and s["ratio_median_nominal_abs_error"] == pytest.approx(4 / 3)


def test_compare_scores_refuses_disjoint_or_mixed_tables():
    with pytest.raises(ValueError, match="no object was scored with both"):
        compare_scores(_scores([1], [1.0], [0.01]), _scores([2], [1.0], [0.01]))
    with pytest.raises(ValueError, match="different scenarios"):
        compare_scores(_scores([1], [1.0], [0.01]), _scores([1], [1.0], [0.01], scenario="perfect"))


def test_discos_cb_is_2_2_area_over_mass_and_missing_objects_are_excluded_with_the_reason(tmp_path):
    from flows.stages import discos_cb_stage

    raw = pd.read_parquet(DISCOS)
    raw.loc[raw["satno"] == 42775, "mass"] = np.nan
    bad = tmp_path / "discos.parquet"
    raw[raw["satno"] != 39364].to_parquet(bad)
    counter = RunCounter(["propagate"])
    cb, summary = discos_cb_stage(counter, {4814: "0" * 16, 42775: "1" * 16, 39364: "2" * 16}, str(bad))
    row = raw[raw["satno"] == 4814].iloc[0]
    assert cb == {4814: pytest.approx(2.2 * row["xSectAvg"] / row["mass"])}
    reasons = {e["item"]: e["reason"] for e in counter.excluded}
    assert reasons == {"39364:discos": "no DISCOS C_B (not in DISCOS); excluded from the catalog-C_B (discos) runs",
                       "42775:discos": "no DISCOS C_B (mass missing); excluded from the catalog-C_B (discos) runs"}
    assert summary["n_with_cb"] == 1 and summary["problems_by_reason"] == {"mass missing": 1, "not in DISCOS": 1}
    with pytest.raises(ValueError, match="needs a DISCOS object table"):
        discos_cb_stage(counter, {4814: "0" * 16}, None)


def test_backtest_cli_needs_a_discos_table_for_the_discos_source(capsys, tmp_path):
    from flows.cli import main

    # usage errors (exit 2), found before anything starts
    assert main(["backtest", "--cb-source", "discos", "--out", str(tmp_path)]) == 2
    assert "--cb-source discos and --compare-cb-sources need --discos FILE" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["backtest", "--compare-cb-sources", "--discos", str(tmp_path / "nope.parquet"), "--out", str(tmp_path)])
    assert exc.value.code == 2
    assert "nope.parquet: no such file" in capsys.readouterr().err
    assert main(["forecast", "--cb-source", "discos"]) == 2
    assert "--cb-source discos needs --discos FILE" in capsys.readouterr().err


def test_prediction_year_trace_and_characterise():
    table = pd.DataFrame({"epoch_mjd": [99.0, 100.0, 200.0, 465.0, 470.0], "sma_alt_km": [451, 450, 420, 301, 299]})
    t = prediction_year_trace(7, table, start_mjd=100.0, truth_mjd=465.5)
    assert t["epoch_mjd"].tolist() == [100.0, 200.0, 465.0]
    assert t["days_to_truth"].tolist() == [-365.5, -265.5, -0.5]
    objects = pd.DataFrame({"norad_id": [1, 2, 3], "object_type": ["PAYLOAD", "ROCKET BODY", None],
                            "start_sma_alt_km": [400.0, 500.0, 450.0], "start_e": [0.001, 0.01, 0.002],
                            "start_inc_deg": [51.6, 97.5, 82.0], "has_discos_cb": [True, True, False],
                            "truth_epoch": pd.to_datetime(["2023-05-01", "2024-01-02", "2024-03-04"])})
    s = characterise(objects)
    assert s["object_types"] == {"PAYLOAD": 1, "ROCKET BODY": 1, "not given": 1}
    assert s["start_sma_alt_km"] == {"min": 400.0, "median": 450.0, "max": 500.0}
    assert s["truth_years"] == {"2023": 1, "2024": 2}
    assert s["n_with_discos_cb"] == 2 and s["with_discos_cb_by_type"]["not given"] == 0


# --------------------------------------------------------------------------- end to end (slow)
def _sample(tmp_path, ids) -> Path:
    from leonid_core.io.tle_store import embedded_sample_dir

    src, dst = embedded_sample_dir(), tmp_path / "hist"
    (dst / "histories").mkdir(parents=True)
    idx = pd.read_csv(src / "index.csv")
    idx[idx["norad_id"].isin(ids)].to_csv(dst / "index.csv", index=False)
    for nid in ids:
        shutil.copy(src / "histories" / f"{nid}.tle", dst / "histories")
    return dst


def _direct(**kw):
    from flows.backtest import backtest
    from flows.runtime import DirectExecutor

    return backtest(DirectExecutor(), **kw)


@pytest.mark.slow
def test_cb_sources_share_set_ups_and_the_comparison_is_recomputable(tmp_path):
    from leonid_core.backtest.report import score_predictions

    hist = _sample(tmp_path, IDS)
    common = dict(histories=str(hist), scenarios=["historical"], dispersions=[0.1], cases=4, n_boot=20,
                  artefacts=str(tmp_path / "art"), discos=str(DISCOS))
    s1 = _direct(out=str(tmp_path / "tle"), figures=False, **common)
    assert s1["cb_source"] == "tle" and s1["stages"]["propagate"] == {"computed": 2, "reused": 0, "recomputed_damaged": 0}

    # the comparison adds only the DISCOS propagations and their score
    out = tmp_path / "cmp"
    s2 = _direct(out=str(out), figures=True, compare_cb_sources=True, **common)
    assert s2["stages"]["ingest"] == {"computed": 0, "reused": 2, "recomputed_damaged": 0}
    assert s2["stages"]["cb"] == {"computed": 0, "reused": 2, "recomputed_damaged": 0}
    assert s2["stages"]["propagate"] == {"computed": 2, "reused": 2, "recomputed_damaged": 0}
    assert s2["stages"]["score"] == {"computed": 1, "reused": 1, "recomputed_damaged": 0}
    assert s2["median_crps_days"] == s1["median_crps_days"]  # the TLE numbers on top, unchanged
    for name in ("cb_comparison.json", "cb_comparison.parquet", "historical_cb_comparison.png",
                 "historical_discos_scores.png", "test_set.parquet", "test_set_traces.parquet",
                 "test_set_sma_traces.png", "test_set_characteristics.png", "table2.md"):
        assert (out / name).is_file(), name

    # the catalog C_B is propagated against plain NRLMSISE-00, whatever C_B method the TLE runs use
    from leonid_core.store.artefact_store import ArtefactStore

    st = ArtefactStore(common["artefacts"])
    methods = {(m["params"].get("cb_source", "tle"), m["params"]["cb_method"])
               for m in (st.read_meta("propagate", k) for k in st.keys("propagate"))}
    assert methods == {("tle", "solar-corrected"), ("discos", "seed")}

    # catalog C_B = 2.2 xSectAvg / mass, from the same start state and truth
    pred = pd.read_parquet(out / "predictions.parquet")
    raw = pd.read_parquet(DISCOS).set_index("satno")
    nominal = pred[pred["case"] == 0].set_index(["cb_source", "norad_id"])
    for nid in IDS:
        d, t = nominal.loc[("discos", nid)], nominal.loc[("tle", nid)]
        assert d["cb_m2_per_kg"] == pytest.approx(2.2 * raw.loc[nid, "xSectAvg"] / raw.loc[nid, "mass"], rel=1e-12)
        assert d["start_mjd"] == t["start_mjd"] and d["truth_mjd"] == t["truth_mjd"]

    # the comparison's numbers are recomputable from predictions.parquet
    c = json.loads((out / "cb_comparison.json").read_text())["cb_comparison"][0]
    med = {src: float(score_predictions(pred[pred["cb_source"] == src], n_boot=20)[0]["crps_days"].median())
           for src in ("tle", "discos")}
    assert c["n_common"] == 2
    assert c["median_crps_days_tle"] == pytest.approx(med["tle"], rel=1e-12)
    assert c["median_crps_days_discos"] == pytest.approx(med["discos"], rel=1e-12)
    assert c["ratio_median_crps"] == pytest.approx(med["discos"] / med["tle"], rel=1e-12)
    labels = [r.get("label") for r in s2["table2"]]
    assert CB_SOURCE_LABELS["discos"] in labels and "catalog C_B (DISCOS, Cd 2.2)" in (out / "table2.md").read_text()
    ts = pd.read_parquet(out / "test_set.parquet")
    assert sorted(ts["norad_id"]) == IDS and set(ts["object_type"]) == {"ROCKET BODY", "PAYLOAD"}
    assert ts["has_discos_cb"].all()

    # the DISCOS source alone reuses everything; an object without mass is excluded with the reason
    s3 = _direct(out=str(tmp_path / "discos"), figures=False, cb_source="discos", **common)
    assert all(v["computed"] == 0 for v in s3["stages"].values())
    raw = pd.read_parquet(DISCOS)
    raw.loc[raw["satno"] == 42775, "mass"] = np.nan
    raw.to_parquet(tmp_path / "discos_no_mass.parquet")
    s4 = _direct(out=str(tmp_path / "discos2"), figures=False, cb_source="discos",
                 **{**common, "discos": str(tmp_path / "discos_no_mass.parquet")})
    assert s4["n_objects"] == 1 and s4["stages"]["propagate"] == {"computed": 0, "reused": 1, "recomputed_damaged": 0}
    assert any(e["norad_id"] == 42775 and "mass missing" in e["reason"] for e in s4["excluded"])

    # every scenario takes the same catalog C_B (only the space weather differs)
    s5 = _direct(out=str(tmp_path / "all"), figures=False, cb_source="discos",
                 **{**common, "scenarios": ["perfect", "predictive"], "norad_ids": [4814], "cases": 2})
    p5 = pd.read_parquet(tmp_path / "all" / "predictions.parquet")
    assert set(p5["scenario"]) == {"perfect", "predictive"} and set(p5["cb_source"]) == {"discos"}
    assert np.allclose(p5["cb_m2_per_kg"], 2.2 * raw.set_index("satno").loc[4814, "xSectAvg"] / 1427.16, rtol=1e-12)
    assert p5[p5["scenario"] == "predictive"]["flux_k"].abs().max() > 0  # the forecast is dispersed
    assert {r["scenario"] for r in s5["table2"]} == {"perfect", "predictive"}


@pytest.mark.slow
def test_forecast_with_the_discos_source(tmp_path):
    from flows.forecast import forecast
    from flows.runtime import DirectExecutor

    hist = _sample(tmp_path, IDS)
    raw = pd.read_parquet(DISCOS)
    raw[raw["satno"] != 42775].to_parquet(tmp_path / "d.parquet")
    s = forecast(DirectExecutor(), histories=str(hist), at="2023-09-01", cases=4, artefacts=str(tmp_path / "art"),
                 cb_source="discos", discos=str(tmp_path / "d.parquet"))
    (f,) = s["forecasts"]
    row = raw[raw["satno"] == 4814].iloc[0]
    assert f["norad_id"] == 4814 and f["cb_source"] == "discos" and f["cb_sigma_m2_per_kg"] is None
    assert f["cb_m2_per_kg"] == pytest.approx(2.2 * row["xSectAvg"] / row["mass"], rel=1e-12)
    assert [e["item"] for e in s["excluded"]] == ["42775:discos"] and "not in DISCOS" in s["excluded"][0]["reason"]
    t = forecast(DirectExecutor(), histories=str(hist), at="2023-09-01", cases=4, artefacts=str(tmp_path / "art"),
                 norad_ids=[4814])
    # the TLE C_B of 4814 is smaller than the catalog one: its nominal deorbit is later
    assert t["forecasts"][0]["cb_source"] == "tle" and t["forecasts"][0]["cb_m2_per_kg"] < f["cb_m2_per_kg"]
    assert t["forecasts"][0]["nominal_deorbit"] > f["nominal_deorbit"]


DESIGN = ["design", "--perigee-km", "340", "--apogee-km", "360", "--inc-deg", "51.6", "--launch-from", "2027-01-15",
          "--launch-to", "2027-01-15", "--cases", "3", "--json"]


def test_design_takes_the_c_b_of_a_reference_object(capsys):
    from flows.cli import main
    from leonid_core.io.tle_store import embedded_sample_dir

    raw = pd.read_parquet(DISCOS).set_index("satno")
    assert main([*DESIGN, "--cb-source", "discos", "--discos", str(DISCOS), "--norad-ids", "4814"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["cb_m2_per_kg"] == pytest.approx(2.2 * raw.loc[4814, "xSectAvg"] / raw.loc[4814, "mass"], rel=1e-12)
    assert d["cb_source"].startswith("DISCOS 2.2 x xSectAvg / mass of NORAD 4814")
    assert main([*DESIGN, "--cb-source", "tle", "--histories", str(embedded_sample_dir()), "--norad-ids", "4814"]) == 0
    t = json.loads(capsys.readouterr().out)
    assert t["cb_source"].startswith("TLE estimate of NORAD 4814") and 0.005 < t["cb_m2_per_kg"] < 0.05
    assert t["cb_m2_per_kg"] != d["cb_m2_per_kg"]
    # a larger C_B on the same orbit and launch date comes down sooner
    faster, slower = sorted((d, t), key=lambda x: -x["cb_m2_per_kg"])
    assert faster["rows"][0]["lifetime_years"]["p50"] < slower["rows"][0]["lifetime_years"]["p50"]


def test_design_reference_object_errors_are_clear(capsys):
    from flows.cli import main

    assert main([*DESIGN, "--cb-source", "discos", "--discos", str(DISCOS)]) == 1
    assert "--cb-source discos needs --norad-ids" in capsys.readouterr().err
    assert main([*DESIGN, "--cb-source", "discos", "--discos", str(DISCOS), "--norad-ids", "99999"]) == 1
    assert "NORAD 99999: no DISCOS C_B (not in DISCOS" in capsys.readouterr().err
    assert main([*DESIGN, "--cb-source", "tle", "--norad-ids", "4814"]) == 1
    assert "--cb-source tle needs --histories DIR" in capsys.readouterr().err
    assert main([*DESIGN, "--cb", "0.01", "--cb-source", "discos", "--discos", str(DISCOS), "--norad-ids", "4814"]) == 1
    assert "not both" in capsys.readouterr().err
    assert main([*DESIGN, "--cb", "0.01", "--norad-ids", "4814"]) == 1
    assert "name the reference object of --cb-source" in capsys.readouterr().err
