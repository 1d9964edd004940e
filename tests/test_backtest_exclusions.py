"""An object that cannot be ingested or set up is an exclusion with its reason; the run
goes on with the other objects (no StageFailedError), and the summary counts it."""

from __future__ import annotations

import errno
import shutil
from pathlib import Path

import pandas as pd
import pytest

from flows import stages
from leonid_core.io.tle_store import embedded_sample_dir
from flows.runtime import DirectExecutor
from leonid_core.backtest.predict import ObjectExcluded
from leonid_core.store.artefact_store import ArtefactStore
from leonid_core.store.steps import RunCounter
from tasks import backtest_tasks as bt

GOOD, BAD = 4814, 42775


def _histories(tmp_path, damage) -> Path:
    """Two real objects; ``damage(path)`` damages the second one's history file."""
    src = embedded_sample_dir()
    dst = tmp_path / "hist"
    (dst / "histories").mkdir(parents=True)
    idx = pd.read_csv(src / "index.csv")
    idx[idx["norad_id"].isin([GOOD, BAD])].to_csv(dst / "index.csv", index=False)
    for nid in (GOOD, BAD):
        shutil.copy(src / "histories" / f"{nid}.tle", dst / "histories")
    damage(dst / "histories" / f"{BAD}.tle")
    return dst


def _not_utf8(path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[:500] + b"\xff\xfe\x00garbage" + data[500:])


def test_excluding_turns_object_errors_into_exclusions_but_not_transient_ones():
    with pytest.raises(ObjectExcluded, match=r"object 7: set-up failed: ZeroDivisionError: boom"):
        with bt.excluding(7, "set-up"):
            raise ZeroDivisionError("boom")
    with pytest.raises(ObjectExcluded, match="object 7: already"):
        with bt.excluding(7, "set-up"):
            raise ObjectExcluded(7, "already")
    with pytest.raises(TimeoutError):  # retried by the task machinery, never cached as excluded
        with bt.excluding(7, "ingest"):
            raise TimeoutError("slow disk")
    with pytest.raises(OSError):
        with bt.excluding(7, "ingest"):
            raise OSError(errno.EIO, "I/O error")


def test_unreadable_history_is_an_ingest_exclusion_and_the_rest_is_ingested(tmp_path):
    hist = _histories(tmp_path, _not_utf8)
    store, counter = ArtefactStore(tmp_path / "art"), RunCounter(["ingest"])
    ingested = stages.ingest_stage(DirectExecutor(), store, counter, str(hist))
    assert sorted(ingested) == [GOOD]
    (ex,) = counter.excluded
    assert ex["stage"] == "ingest" and ex["item"] == str(BAD)
    assert "not UTF-8" in ex["reason"] and f"{BAD}.tle" in ex["reason"]
    # the exclusion is an artefact: a rerun reuses it (not recomputed, not fatal)
    again = RunCounter(["ingest"])
    assert sorted(stages.ingest_stage(DirectExecutor(), store, again, str(hist))) == [GOOD]
    assert again.computed("ingest") == 0 and again.reused("ingest") == 1 and len(again.excluded) == 1


def test_setup_failure_is_an_exclusion_and_the_rest_is_set_up(tmp_path, monkeypatch):
    import leonid_core.backtest.setup as predict  # the cb stage's set-up

    real = predict.prepare_object

    def flaky(norad_id, *a, **kw):
        if norad_id == BAD:
            raise IndexError("index 3 is out of bounds for axis 0 with size 3")
        return real(norad_id, *a, **kw)

    monkeypatch.setattr(predict, "prepare_object", flaky)
    hist = _histories(tmp_path, lambda p: None)
    store, counter = ArtefactStore(tmp_path / "art"), RunCounter(["ingest", "cb"])
    ingested = stages.ingest_stage(DirectExecutor(), store, counter, str(hist))
    assert sorted(ingested) == [GOOD, BAD]
    cb_keys = stages.cb_stage(DirectExecutor(), store, counter, ingested)
    assert sorted(cb_keys) == [GOOD]
    (ex,) = counter.excluded
    assert ex["stage"] == "cb" and ex["item"] == str(BAD)
    assert f"object {BAD}: set-up failed: IndexError: index 3 is out of bounds" in ex["reason"]


@pytest.mark.slow
def test_backtest_completes_for_the_healthy_object_and_reports_the_excluded_one(tmp_path):
    from flows.backtest import backtest

    hist = _histories(tmp_path, _not_utf8)
    s = backtest(DirectExecutor(), histories=str(hist), out=str(tmp_path / "out"), scenarios=["historical"],
                 dispersions=[0.1], cases=2, n_boot=10, artefacts=str(tmp_path / "art"), figures=False)
    assert s["n_objects"] == 1
    assert s["n_excluded"] == 1
    assert s["excluded"][0]["norad_id"] == BAD and "not UTF-8" in s["excluded"][0]["reason"]
    pred = pd.read_parquet(tmp_path / "out" / "predictions.parquet")
    assert set(pred["norad_id"]) == {GOOD}


def test_backtest_with_no_scorable_object_exits_1_with_a_clear_message(tmp_path, capsys):
    """`leonid backtest` over a directory whose only object cannot be ingested: the run
    completes, summary.json lists the exclusion, the exit status is 1 with one error line."""
    import json

    from flows.cli import main

    hist = _histories(tmp_path, _not_utf8)
    (hist / "histories" / f"{GOOD}.tle").unlink()
    idx = pd.read_csv(hist / "index.csv")
    idx[idx["norad_id"] == BAD].to_csv(hist / "index.csv", index=False)
    out = tmp_path / "out"
    rc = main(["backtest", "--histories", str(hist), "--scenario", "historical", "--dispersion", "0.1",
               "--cases", "2", "--no-figures", "--no-prefect", "--artefacts", str(tmp_path / "art"),
               "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 1
    assert "leonid backtest: error: no object could be scored (0 ingested, 0 set up, 1 excluded" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_excluded"] == 1 and summary["excluded"][0]["norad_id"] == BAD


def test_exit_status_is_4_when_objects_were_scored_with_exclusions(capsys):
    from flows.commands.backtest import backtest_exit_status

    assert backtest_exit_status({"table2": [{"scenario": "historical"}], "excluded": [{"norad_id": 1}],
                                 "n_objects_total": 3}, "o") == 4
    assert capsys.readouterr().out == "1 of 3 objects excluded (see o/exclusions.csv)\n"
    assert backtest_exit_status({"table2": [{"scenario": "historical"}], "excluded": []}, "o") == 0
