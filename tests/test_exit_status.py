"""Exit statuses (issue 12: "the summary and exit status say how many were excluded"):
0 all fine, 1 data error / nothing scored, 2 usage, 4 completed with N of M objects
excluded (the printed line and exclusions.csv), the same for backtest, forecast, ingest and
stage."""

from __future__ import annotations

import csv
import shutil
from pathlib import Path

import pandas as pd
import pytest

from flows.cli import main
from flows.commands._exit import EXIT_DATA, EXIT_EXCLUDED, EXIT_OK, EXIT_USAGE, exclusions_line
from leonid_core.io.tle_store import embedded_sample_dir

SAMPLE = embedded_sample_dir()


def _hist(tmp_path, ids, bad=()) -> Path:
    """A histories directory with the sample objects ``ids``; those in ``bad`` not UTF-8."""
    dst = tmp_path / "hist"
    (dst / "histories").mkdir(parents=True)
    idx = pd.read_csv(SAMPLE / "index.csv")
    idx[idx["norad_id"].isin(ids)].to_csv(dst / "index.csv", index=False)
    for nid in ids:
        data = (SAMPLE / "histories" / f"{nid}.tle").read_bytes()
        if nid in bad:
            data = data[:500] + b"\xff\xfe\x00garbage" + data[500:]
        (dst / "histories" / f"{nid}.tle").write_bytes(data)
    return dst


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_the_statuses_are_distinct_and_documented():
    assert len({EXIT_OK, EXIT_DATA, EXIT_USAGE, EXIT_EXCLUDED, 3, 130}) == 6  # 3: cb not converged, trigger
    readme = (Path(__file__).parents[1] / "README.md").read_text()
    assert "| **4** | completed with exclusions" in readme and "| **130** | interrupted" in readme
    assert exclusions_line(2, 6, "OUT/exclusions.csv") == "2 of 6 objects excluded (see OUT/exclusions.csv)"


def test_backtest_exit_status(capsys):
    from flows.commands.backtest import backtest_exit_status

    scored = {"table2": [{"scenario": "historical"}], "n_objects_total": 6}
    assert backtest_exit_status({**scored, "excluded": []}, "o") == EXIT_OK
    assert capsys.readouterr().out == ""
    ex = [{"norad_id": 1, "stage": "cb", "reason": "x"}, {"norad_id": 1, "stage": "propagate", "reason": "y"},
          {"norad_id": 2, "stage": "ingest", "reason": "z"}]
    assert backtest_exit_status({**scored, "excluded": ex}, "o") == EXIT_EXCLUDED
    assert capsys.readouterr().out == "2 of 6 objects excluded (see o/exclusions.csv)\n"
    assert backtest_exit_status({"table2": [], "excluded": ex}, "o") == EXIT_DATA
    assert "leonid backtest: error: no object could be scored" in capsys.readouterr().err


def test_ingest_with_an_unusable_history_exits_4_naming_it(tmp_path, capsys):
    hist = _hist(tmp_path, [4814, 42775], bad=[42775])
    store = tmp_path / "store"
    rc = main(["ingest", "--histories", str(hist), "--out", str(store)])
    out = capsys.readouterr().out
    assert rc == EXIT_EXCLUDED
    assert out.strip().splitlines()[-1] == f"1 of 2 objects excluded (see {store / 'exclusions.csv'})"
    (row,) = _rows(store / "exclusions.csv")
    assert row["norad_id"] == "42775" and row["stage"] == "ingest" and "not UTF-8" in row["reason"]
    # all fine: 0 and an empty exclusions.csv (header only)
    rc = main(["ingest", "--histories", str(_hist(tmp_path / "ok", [4814])), "--out", str(tmp_path / "s2")])
    assert rc == EXIT_OK and _rows(tmp_path / "s2" / "exclusions.csv") == []
    assert "excluded" not in capsys.readouterr().out


def test_stage_with_an_exclusion_exits_4(tmp_path, capsys):
    hist = _hist(tmp_path, [4814, 42775], bad=[42775])
    rc = main(["stage", "ingest", "--histories", str(hist), "--no-prefect", "--artefacts", str(tmp_path / "art")])
    cap = capsys.readouterr()
    assert rc == EXIT_EXCLUDED
    assert "1 of 2 objects excluded (see the JSON's 'excluded')" in cap.err


def test_forecast_with_an_object_not_flying_exits_4(tmp_path, capsys):
    """41459 decayed 2024-05-05: at 2024-05-20 it is not forecast (excluded with its reason);
    42775 is: the run completed with 1 of 2 objects excluded."""
    out = tmp_path / "fc"
    rc = main(["forecast", "--histories", str(SAMPLE), "--norad-ids", "41459,42775", "--at", "2024-05-20",
               "--cases", "3", "--out", str(out), "--no-prefect"])
    text = capsys.readouterr().out
    assert rc == EXIT_EXCLUDED
    assert f"1 of 2 objects excluded (see {out / 'exclusions.csv'})" in text
    (row,) = _rows(out / "exclusions.csv")
    assert row["norad_id"] == "41459" and "object 41459: already below 300 km" in row["reason"]


@pytest.mark.slow
def test_backtest_cli_with_an_excluded_object_exits_4(tmp_path, capsys):
    hist = _hist(tmp_path, [4814, 42775], bad=[42775])
    out = tmp_path / "out"
    rc = main(["backtest", "--histories", str(hist), "--scenario", "historical", "--dispersion", "0.1",
               "--cases", "2", "--no-figures", "--no-prefect", "--artefacts", str(tmp_path / "art"),
               "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == EXIT_EXCLUDED
    assert f"1 of 2 objects excluded (see {out / 'exclusions.csv'})" in text
    (row,) = _rows(out / "exclusions.csv")
    assert row["norad_id"] == "42775" and row["stage"] == "ingest"
    import json

    s = json.loads((out / "summary.json").read_text())
    assert s["n_objects_excluded"] == 1 and s["n_objects_total"] == 2 and s["space_weather_rows"]["n_quarantined"] == 0
