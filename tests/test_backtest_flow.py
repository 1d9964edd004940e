"""End-to-end: the backtest flow on the embedded real sample, through Prefect and directly;
incremental reruns proven by the computed/reused counts; summary recomputable from predictions."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from leonid_core.io.tle_store import embedded_sample_dir
from leonid_core.backtest.report import score_predictions

pytestmark = pytest.mark.slow

IDS = [4814, 42775]
REQUIRED = ("scenario", "dispersion", "cases", "n_objects", "median_crps_days", "median_crps_pct",
            "p90_crps_days", "median_error_days", "cvm", "excluded", "runtime_s")


def _sample(tmp_path, ids) -> Path:
    src = embedded_sample_dir()
    dst = tmp_path / "hist"
    (dst / "histories").mkdir(parents=True)
    idx = pd.read_csv(src / "index.csv")
    idx = idx[idx["norad_id"].isin(ids)]
    idx.to_csv(dst / "index.csv", index=False)
    for nid in ids:
        shutil.copy(src / "histories" / f"{nid}.tle", dst / "histories")
    return dst


def _direct(**kw):
    from flows.backtest import backtest
    from flows.runtime import DirectExecutor

    return backtest(DirectExecutor(), **kw)


def test_direct_backtest_incremental_and_recomputable(tmp_path):
    hist = _sample(tmp_path, IDS)
    art = str(tmp_path / "art")
    common = dict(histories=str(hist), scenarios=["historical"], cases=4, n_boot=20, artefacts=art, figures=False)
    s1 = _direct(out=str(tmp_path / "o1"), dispersions=[0.1], **common)
    for k in REQUIRED:
        assert k in s1
    assert s1["stages"]["ingest"] == {"computed": 2, "reused": 0, "recomputed_damaged": 0}
    assert s1["stages"]["cb"] == {"computed": 2, "reused": 0, "recomputed_damaged": 0}
    assert s1["n_objects"] == 2

    # same run again: everything reused
    s2 = _direct(out=str(tmp_path / "o2"), dispersions=[0.1], **common)
    assert all(v["computed"] == 0 for v in s2["stages"].values())
    assert s2["median_crps_days"] == s1["median_crps_days"]

    # changing the dispersion recomputes only propagation and scoring
    s3 = _direct(out=str(tmp_path / "o3"), dispersions=[0.2], **common)
    assert s3["stages"]["ingest"] == {"computed": 0, "reused": 2, "recomputed_damaged": 0}
    assert s3["stages"]["cb"] == {"computed": 0, "reused": 2, "recomputed_damaged": 0}
    assert s3["stages"]["propagate"]["computed"] == 2 and s3["stages"]["score"]["computed"] == 1

    # adding one object computes only that object (plus the new score over all objects)
    hist3 = _sample(tmp_path / "more", IDS + [41459])
    s4 = _direct(out=str(tmp_path / "o4"), dispersions=[0.2], **{**common, "histories": str(hist3)})
    assert s4["stages"]["ingest"] == {"computed": 1, "reused": 2, "recomputed_damaged": 0}
    assert s4["stages"]["cb"] == {"computed": 1, "reused": 2, "recomputed_damaged": 0}
    assert s4["stages"]["propagate"] == {"computed": 1, "reused": 2, "recomputed_damaged": 0}

    # summary.json numbers are recomputable from predictions.parquet
    out = tmp_path / "o4"
    summary = json.loads((out / "summary.json").read_text())
    pred = pd.read_parquet(out / "predictions.parquet")
    assert set(pred.columns) >= {"norad_id", "case", "scale", "flux_k", "predicted_epoch", "truth_epoch",
                                 "start_epoch", "cb_m2_per_kg"}
    _, again = score_predictions(pred, n_boot=20)
    for k in ("median_crps_days", "median_crps_pct", "p90_crps_days", "median_error_days", "cvm", "n_objects"):
        assert again[k] == pytest.approx(summary[k], rel=1e-12), k
    # the truth is a real crossing about one year after the start
    rem = (pred["truth_epoch"] - pred["start_epoch"]).dt.total_seconds() / 86400
    assert np.all((rem > 360) & (rem < 380))


def test_one_bad_object_is_reported_not_fatal(tmp_path):
    hist = _sample(tmp_path, IDS)
    idx = pd.read_csv(hist / "index.csv")
    idx = pd.concat([idx, pd.DataFrame([{"norad_id": 99999, "object_name": "MISSING", "object_type": "DEBRIS",
                                         "decay_date": "2024-01-01", "format": "3le", "source": "test"}])])
    idx.to_csv(hist / "index.csv", index=False)
    # a history that exists but is garbage: excluded with its reason
    (hist / "histories" / "88888.tle").write_text("not a tle\n")
    idx = pd.concat([idx, pd.DataFrame([{"norad_id": 88888, "object_name": "GARBAGE", "object_type": "DEBRIS",
                                         "decay_date": "2024-01-01", "format": "3le", "source": "test"}])])
    idx.to_csv(hist / "index.csv", index=False)
    s = _direct(histories=str(hist), out=str(tmp_path / "o"), scenarios=["historical"], dispersions=[0.1],
                cases=2, n_boot=10, artefacts=str(tmp_path / "art"), figures=False)
    reasons = {e["norad_id"]: e["reason"] for e in s["excluded"]}
    assert 99999 in reasons and "missing" in reasons[99999]
    assert 88888 in reasons
    assert s["n_objects"] == 2


def test_prefect_backtest_flow_on_dask_with_figures(tmp_path, prefect_api):
    from flows.backtest import backtest_flow
    from flows.runtime import make_task_runner

    hist = _sample(tmp_path, IDS)
    out = tmp_path / "out"
    flow = backtest_flow.with_options(task_runner=make_task_runner("dask", n_workers=2))
    s = flow(histories=str(hist), out=str(out), scenarios=["perfect", "predictive"], dispersions=[0.08],
             cases=4, predictive_cases=6, n_boot=20, artefacts=str(tmp_path / "art"))
    assert {r["scenario"] for r in s["table2"]} == {"perfect", "predictive"}
    assert s["stages"]["propagate"]["computed"] == 4
    for name in ("predictions.parquet", "scores.parquet", "summary.json", "perfect_scores.png",
                 "perfect_calibration.png", "example_propagation.png", "table2.md"):
        assert (out / name).is_file(), name
    pred = pd.read_parquet(out / "predictions.parquet")
    pr = pred[pred["scenario"] == "predictive"]
    assert pr.groupby("norad_id")["flux_k"].apply(lambda k: (k.iloc[0] == 0) and k.iloc[1:].std() > 0).all()


def test_lookback_study_windows_and_reuse(tmp_path):
    """The C_B lookback study (whitepaper Figure 11): one entry per window at its CvM-optimal d;
    the 30 d window is the run's own lookback, so it reuses the main run's propagations and
    reports exactly the main run's numbers."""
    hist = _sample(tmp_path, [42775])
    out = tmp_path / "o"
    s = _direct(histories=str(hist), out=str(out), scenarios=["historical"], dispersions=[0.1, 0.3], cases=2,
                n_boot=10, artefacts=str(tmp_path / "art"), lookback_study=[7, 30])
    study = json.loads((out / "lookback_study.json").read_text())["lookback_study"]
    assert [e["lookback_days"] for e in study] == [7.0, 30.0]
    assert [e["lookback_days"] for e in s["lookback_study"]] == [7.0, 30.0]
    main = s["scenarios"]["historical"]
    assert study[1]["sweep"] == sorted(main["sweep"], key=lambda x: x["dispersion"])
    assert study[1]["dispersion"] == main["chosen"]["dispersion"]
    assert s["stages"]["propagate"] == {"computed": 4, "reused": 2, "recomputed_damaged": 0}
    assert (out / "lookback_study.png").is_file()
