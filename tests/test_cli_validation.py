"""Validate before compute: bad arguments and inputs fail with one line
``leonid CMD: error: ...`` -- exit 2 for usage errors, 1 for data errors -- before any Prefect
server, Dask cluster or stage starts, and without a traceback unless --debug."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from flows import runtime
from flows.backtest import check_parameters  # imported here: the module builds its task runner at import
from flows.cli import main

SEED = ["propagate", "--perigee-km", "480", "--apogee-km", "620", "--inc-deg", "51.5", "--cb", "0.033",
        "--f107", "180", "--ap", "4", "--days", "365", "--epoch", "2020-01-01", "--json"]


@pytest.fixture(autouse=True)
def nothing_starts(monkeypatch):
    """Any attempt to start a Prefect server, a task runner or a flow fails the test."""
    def refuse(*a, **k):
        raise AssertionError("a server / runner / flow was started before the arguments were validated")

    monkeypatch.setattr(runtime, "prefect_api", refuse)
    monkeypatch.setattr(runtime, "make_task_runner", refuse)
    monkeypatch.setattr(runtime, "run_flow", refuse)


def _fails(capsys, argv, status, *words):
    with pytest.raises(SystemExit) as exc:
        rc = main(argv)
        raise SystemExit(rc)
    assert exc.value.code == status, argv
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith(f"leonid {argv[0]}: error: "), err
    assert "Traceback" not in err
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


@pytest.mark.parametrize("argv, words", [
    (["backtest", "--out", "OUT", "--cases", "-5"], ["--cases", ">= 1", "-5"]),
    (["backtest", "--out", "OUT", "--histories", "/nonexistent"], ["--histories", "/nonexistent", "no such directory"]),
    (["backtest", "--out", "OUT", "--dispersion", "nan"], ["--dispersion", "not a finite number"]),
    (["backtest", "--out", "OUT", "--scenario", "historical", "--lookback-days", "0"], ["--lookback-days", "> 0"]),
    (["backtest", "--out", "OUT", "--scenario", "optimistic"], ["--scenario", "optimistic"]),
    (["backtest", "--out", "OUT", "--norad-ids", "4814,abc"], ["--norad-ids", "'abc'"]),
    (["forecast", "--at", "15/12/2026"], ["--at", "15/12/2026", "ISO 8601"]),
    (["forecast", "--lookback-days", "0"], ["--lookback-days", "'all'"]),
    (SEED[:6] + ["200"] + SEED[7:], ["--inc-deg", "[0, 180]", "200"]),
    (SEED[:-4] + ["-10", "--epoch", "2020-01-01"], ["--days", "> 0", "-10"]),
    (SEED[:10] + ["-100"] + SEED[11:], ["--f107", "-100"]),
    (SEED[:8] + ["1e300"] + SEED[9:], ["--cb", "1e300"]),
    (SEED[:8] + ["nan"] + SEED[9:], ["--cb", "not a finite number"]),
    (["stage", "score", "--dispersion", "-0.1"], ["--dispersion"]),
    (["catalog", "--satcat", "/nonexistent.csv"], ["--satcat", "no such file"]),
])
def test_usage_errors_exit_2_with_one_line_naming_the_flag(capsys, tmp_path, argv, words):
    argv = [str(tmp_path / "out") if a == "OUT" else a for a in argv]
    _fails(capsys, argv, 2, *words)


def test_cb_history_directory_is_a_usage_error(capsys, tmp_path):
    _fails(capsys, ["cb", "--history", str(tmp_path)], 2, "--history", "is a directory")


def test_out_must_be_a_directory(capsys, tmp_path):
    f = tmp_path / "file.txt"
    f.write_text("x")
    _fails(capsys, ["backtest", "--out", str(f)], 2, "--out", "is a file")


def test_empty_backtest_is_refused_before_anything_runs(capsys, tmp_path):
    """``--norad-ids 12345`` (not in the index) would run nothing and exit 0: a usage error."""
    _fails(capsys, ["backtest", "--out", str(tmp_path / "o"), "--norad-ids", "12345"], 2, "12345", "index.csv")


def test_lookback_study_needs_a_sweep(capsys, tmp_path):
    _fails(capsys, ["backtest", "--out", str(tmp_path / "o"), "--lookback-study", "7,30"], 2, "--lookback-study")


def test_propagate_apogee_below_perigee(capsys):
    _fails(capsys, SEED[:2] + ["700"] + SEED[3:], 2, "--apogee-km")


def test_propagate_already_below_threshold_is_a_clear_result(capsys):
    import json

    argv = ["propagate", "--perigee-km", "250", "--apogee-km", "280", "--inc-deg", "51.5", "--cb", "0.03",
            "--epoch", "2020-01-01", "--json"]
    assert main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "already_below" and out["lifetime_days"] == 0.0
    assert "already" in out["note"]


def test_data_error_exits_1_and_debug_prints_the_traceback(capsys, monkeypatch):
    from flows.commands import propagate as cmd
    from leonid_core.errors import InputDataError

    def boom(args):
        raise InputDataError("file X line 3: broken")

    monkeypatch.setattr(cmd, "run", boom)
    argv = SEED
    import argparse  # the parser binds func at registration: patch through set_defaults

    real = argparse.ArgumentParser.parse_args

    def parse(self, *a, **k):
        ns = real(self, *a, **k)
        if getattr(ns, "command", None) == "propagate":
            ns.func = boom
        return ns

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", parse)
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.strip() == "leonid propagate: error: file X line 3: broken"
    assert main(["--debug"] + argv) == 1
    assert "Traceback" in capsys.readouterr().err
    assert main(argv + ["--debug"]) == 1
    assert "Traceback" in capsys.readouterr().err


def test_score_blames_space_weather_coverage_not_max_duration():
    """Space weather ending before the truth: the error says so (not 'increase the maximum duration')."""
    from leonid_core.backtest.report import score_predictions
    from leonid_core.errors import LeonidError

    n = 3
    pred = pd.DataFrame({
        "norad_id": 4814, "case": np.arange(n), "scenario": "historical", "dispersion": 0.1,
        "predicted_mjd": [np.nan, np.nan, 60100.0], "status": ["coverage_end", "coverage_end", "deorbited"],
        "censor_mjd": [60050.0, 60050.0, np.nan], "truth_mjd": 60080.0, "start_mjd": 59715.0,
        "cb_m2_per_kg": 0.02})
    with pytest.raises(LeonidError, match="space weather ends") as exc:
        score_predictions(pred, n_boot=5)
    assert "maximum duration" not in str(exc.value)
    pred["status"] = ["max_duration", "max_duration", "deorbited"]
    with pytest.raises(LeonidError, match="maximum duration"):
        score_predictions(pred, n_boot=5)


def test_every_option_of_every_command_has_help():
    from flows.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    missing = [f"{name} {a.option_strings or a.dest}" for name, p in sub.choices.items() for a in p._actions
               if not a.help and a.dest != "help"]
    assert not missing, missing


def test_help_of_every_command_renders_without_importing_prefect(capsys):
    import subprocess
    import sys

    from flows.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    for name in sub.choices:
        with pytest.raises(SystemExit) as exc:
            main([name, "--help"])
        assert exc.value.code == 0, name
        assert "--debug" in capsys.readouterr().out
    code = ("import sys\nfrom flows.cli import main\ntry:\n    main(['backtest', '--help'])\nexcept SystemExit:\n"
            "    pass\nprint('prefect' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().endswith("False")


@pytest.mark.parametrize("cmd", [["backtest", "--out", "OUT", "--cb-source", "discos"],
                                 ["backtest", "--out", "OUT", "--compare-cb-sources"],
                                 ["forecast", "--cb-source", "discos"]])
def test_damaged_discos_table_is_a_data_error_before_anything_runs(capsys, tmp_path, cmd):
    """A damaged --discos parquet failed only after the ingest and set-up stages (measured by
    hand: 49 s): it is read before anything starts, one line naming the file, exit 1."""
    bad = tmp_path / "discos.parquet"
    bad.write_bytes(b"PAR1" + bytes(range(256)) * 8)
    argv = [str(tmp_path / "out") if a == "OUT" else a for a in cmd] + ["--discos", str(bad)]
    _fails(capsys, argv, 1, str(bad), "not a readable DISCOS table")


def test_driver_fluctuations_choice_is_checked_before_anything_runs(capsys, tmp_path):
    """``--driver-fluctuations`` (backtest and forecast) takes none or bootstrap; the flow's own
    check (runs started from the UI) says the same before any stage starts."""
    from leonid_core.errors import UsageError

    for cmd in (["backtest", "--out", str(tmp_path / "o")], ["forecast"]):
        with pytest.raises(SystemExit) as exc:
            main(cmd + ["--driver-fluctuations", "gaussian", "--no-prefect"])
        assert exc.value.code == 2 and "--driver-fluctuations" in capsys.readouterr().err
    ok = dict(histories="", scenarios=["predictive"], dispersions=[], cases=2, predictive_cases=2,
              lookback_days=30.0, lead_days=365.0, n_boot=10, lookback_study=[], space_weather_file="")
    assert check_parameters(**ok, driver_fluctuations="bootstrap") == ["predictive"]
    with pytest.raises(UsageError, match="driver_fluctuations 'gaussian'"):
        check_parameters(**ok, driver_fluctuations="gaussian")
