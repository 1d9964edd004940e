"""Catalog filtering (whitepaper filters 1-8), the 934-object reference list, DISCOS C_B.

SATCAT samples: tests/data/catalog/satcat_excerpt.csv holds 21 real rows of the
CelesTrak-derived SATCAT (no RCS_SIZE column); satcat_spacetrack_excerpt.json holds the
same objects in Space-Track's SATCAT layout with hand-assigned RCS_SIZE values.
The expected per-filter outcomes below were worked out by hand from those rows.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import catalogs
from leonid_core.catalog import discos
from leonid_core.catalog import satcat as catalog
from leonid_core.io import tle_store

DATA = Path(__file__).parent / "data"
CAT = DATA / "catalog"
SATCAT_CSV = CAT / "satcat_excerpt.csv"
SATCAT_ST = CAT / "satcat_spacetrack_excerpt.json"
DISCOS = CAT / "discos_excerpt.parquet"

PAYLOADS = {2, 19822, 34602, 37820, 46719}
NO_DECAY = {12, 51, 52, 46719}
DECAY_2025 = {4190, 6396}
SHORT_LIFE = {1, 7, 1436}  # 58, 202 and 441 days (< 1 year + 90 days)
SMALL_RCS = {51, 52, 1436, 4190}  # hand-assigned in the Space-Track excerpt


def steps(res):
    return [(s.filter, s.removed, s.remaining, s.applied) for s in res.steps]


# ---------------------------------------------------------------------------
# the whitepaper's 934 objects
# ---------------------------------------------------------------------------


def test_whitepaper_934_list():
    df = catalogs.load_whitepaper_934()
    assert len(df) == 934 and df["norad_id"].is_unique
    assert int(df["in_discos"].sum()) == 591
    assert df["norad_id"].is_monotonic_increasing
    flags = dict(zip(df["norad_id"], df["in_discos"]))
    # spot checks against Appendix 1: "23*, 28*, 30*, 64*, 79, 129, ..., 57423, 57536*"
    assert [flags[i] for i in (23, 28, 30, 64, 79, 129, 57423, 57536)] == [True] * 4 + [False] * 2 + [False, True]
    assert 20358 in flags  # the highest-eccentricity object named in the text


def test_filter_definitions_are_data():
    d = catalogs.load_filter_definitions()
    assert d["satcat"]["1"]["object_types"] == ["DEBRIS", "ROCKET BODY", "UNKNOWN", "OTHER"]
    assert d["satcat"]["3"]["decay_before"] == "2025-01-01T00:00:00"
    assert (d["tle"]["6"]["min_alt_km"], d["tle"]["6"]["max_alt_km"]) == (80.0, 2000.0)
    with pytest.raises(ValueError, match="unknown filter set"):
        catalogs.load_filter_definitions("nope")


# ---------------------------------------------------------------------------
# SATCAT loading and filters 1-4
# ---------------------------------------------------------------------------


def test_load_celestrak_satcat_detects_missing_rcs_size():
    sc = catalog.load_satcat(SATCAT_CSV)
    assert len(sc.table) == 21 and not sc.has_rcs_size
    assert catalog.RCS_ABSENT_NOTE in sc.notes
    assert sc.table["launch_date"].dtype == "datetime64[ns]"
    assert sc.table["decay_date"].isna().sum() == len(NO_DECAY)


def test_filters_1_to_4_on_celestrak_excerpt():
    res = catalog.apply_satcat_filters(catalog.load_satcat(SATCAT_CSV))
    assert steps(res) == [("1", 5, 16, True), ("2", 0, 16, False), ("3", 5, 11, True), ("4", 3, 8, True)]
    assert res.steps[1].note == "RCS_SIZE column absent: filter 2 not applied"
    assert set(res.removed["1"]) == PAYLOADS
    assert set(res.removed["3"]) == (NO_DECAY | DECAY_2025) - PAYLOADS
    assert set(res.removed["4"]) == SHORT_LIFE
    assert res.selected == [23, 28, 79, 140, 4814, 20358, 41025, 48252]
    assert res.table["norad_id"].tolist() == res.selected


def test_filters_1_to_4_on_spacetrack_layout_with_rcs_size():
    sc = catalog.load_satcat(SATCAT_ST)
    assert sc.has_rcs_size and sc.notes == []
    res = catalog.apply_satcat_filters(sc)
    assert steps(res) == [("1", 5, 16, True), ("2", 4, 12, True), ("3", 2, 10, True), ("4", 2, 8, True)]
    assert set(res.removed["2"]) == SMALL_RCS
    assert "1 object(s) with empty RCS_SIZE kept" in res.steps[1].note  # 41025 has no RCS_SIZE
    assert 41025 in res.selected
    assert set(res.removed["4"]) == {1, 7}  # 1436 already went at filter 2
    assert res.selected == [23, 28, 79, 140, 4814, 20358, 41025, 48252]


def test_rcs_size_derived_from_numeric_rcs_is_noted():
    raw = pd.read_csv(SATCAT_CSV, dtype=str, keep_default_na=False)
    raw["RCS"] = ["0.05", "", "2.3", "0.5"] + ["1.0"] * (len(raw) - 4)
    sc = catalog.load_satcat(raw)
    assert sc.table["rcs_size"].tolist()[:5] == ["SMALL", None, "LARGE", "MEDIUM", "MEDIUM"]
    assert any("derived from the numeric RCS" in n for n in sc.notes)


def test_filter_4_boundary_is_one_calendar_year_plus_90_days():
    rows = pd.DataFrame(
        {
            "NORAD_CAT_ID": [1, 2, 3],
            "OBJECT_TYPE": ["DEBRIS"] * 3,
            "LAUNCH_DATE": ["2020-01-01"] * 3,
            # 2021-01-01 + 90 days = 2021-04-01
            "DECAY_DATE": ["2021-04-01", "2021-03-31", "2024-12-31"],
        }
    )
    res = catalog.apply_satcat_filters(rows)
    assert res.selected == [1, 3] and res.removed["4"] == [2]


def test_object_type_abbreviations_and_bad_input():
    rows = pd.DataFrame(
        {"NORAD_CAT_ID": [1, 2, 3, 4], "OBJECT_TYPE": ["PAY", "R/B", "DEB", "UNK"],
         "LAUNCH_DATE": ["1990-01-01"] * 4, "DECAY_DATE": ["2000-01-01"] * 4}
    )
    sc = catalog.load_satcat(rows)
    assert sc.table["object_type"].tolist() == ["PAYLOAD", "ROCKET BODY", "DEBRIS", "UNKNOWN"]
    assert catalog.apply_satcat_filters(sc).selected == [2, 3, 4]
    with pytest.raises(ValueError, match="lacks columns"):
        catalog.load_satcat(rows.drop(columns="DECAY_DATE"), source="x.csv")
    # identical repeats are duplicates (kept once); a conflicting repeat quarantines every copy
    sc = catalog.load_satcat(pd.concat([rows, rows, rows.iloc[[0]].assign(OBJECT_TYPE="DEB")]))
    r = sc.report
    assert (r.n_read, r.n_ok, r.n_duplicates, r.n_quarantined) == (9, 3, 3, 3)
    assert sorted(sc.table["norad_id"]) == [2, 3, 4]
    assert {e.code for e in r.quarantine} == {"duplicate_id"} and {e.line for e in r.quarantine} == {1, 5, 9}
    # an unparsable date costs that row only, naming the row and the value
    sc = catalog.load_satcat(rows.assign(DECAY_DATE=["2000-01-01", "soon", "", ""]), source="s.csv")
    assert sc.table["norad_id"].tolist() == [1, 3, 4]
    (e,) = sc.report.quarantine
    assert (e.source, e.line, e.code) == ("s.csv", 2, "field_format") and "unparsable or implausible decay date 'soon'" in e.reason


# ---------------------------------------------------------------------------
# filters 5-8 on TLE histories
# ---------------------------------------------------------------------------


def _hist(first, last):
    """Minimal tidy-like table: two element sets with (perigee, apogee, sma) altitudes [km]."""
    return pd.DataFrame(
        {
            "epoch": pd.to_datetime(["2020-01-01", "2021-01-01"]),
            "perigee_alt_km": [first[0], last[0]],
            "apogee_alt_km": [first[1], last[1]],
            "sma_alt_km": [first[2], last[2]],
        }
    )


def test_filters_5_to_8_thresholds():
    h = {
        10: _hist((350, 400, 375), (200, 220, 210)),  # passes
        11: _hist((79.9, 400, 240), (100, 120, 110)),  # 6: perigee < 80
        12: _hist((400, 2000.5, 1200), (300, 400, 350)),  # 6: apogee > 2000
        13: _hist((290, 310, 300.0), (150, 160, 155)),  # 7: SMA altitude not > 300
        14: _hist((500, 700, 600), (500.0, 600, 550)),  # 8: last perigee not < 500
        15: _hist((80, 2000, 1040), (499.9, 600, 550)),  # passes (inclusive 80/2000 bounds)
        17: _hist((350, 400, 375), (200, 220, 210)).iloc[:0],  # empty history
    }
    res = catalog.apply_tle_filters([10, 11, 12, 13, 14, 15, 16, 17], h)
    assert steps(res) == [("5", 2, 6, True), ("6", 2, 4, True), ("7", 1, 3, True), ("8", 1, 2, True)]
    assert res.removed == {"5": [16, 17], "6": [11, 12], "7": [13], "8": [14]}
    assert res.selected == [10, 15]


def test_first_and_last_taken_by_epoch_not_row_order():
    h = _hist((350, 400, 375), (600, 700, 650)).iloc[::-1].reset_index(drop=True)
    # by epoch: first (350,400,375), last perigee 600 -> removed by 8
    assert catalog.apply_tle_filters([1], {1: h}).removed["8"] == [1]


def test_select_test_set_on_real_histories():
    hs = tle_store.load_histories_dir(DATA / "tle")
    res = catalog.select_test_set(catalog.load_satcat(SATCAT_CSV), hs.histories)
    assert [s.filter for s in res.steps] == list("12345678")
    assert res.steps[4].removed == 6  # of the 8 SATCAT survivors only 4814 and 48252 have histories
    assert res.selected == [4814, 48252]
    assert res.table["norad_id"].tolist() == [4814, 48252]
    first = hs.histories[4814].iloc[0]
    assert 80 <= first["perigee_alt_km"] <= first["apogee_alt_km"] <= 2000 and first["sma_alt_km"] > 300
    assert hs.histories[4814].iloc[-1]["perigee_alt_km"] < 500


def test_catalog_cli_json(capsys):
    from flows.cli import main

    assert main(["catalog", "--satcat", str(SATCAT_CSV), "--histories", str(DATA / "tle"), "--json", "--ids"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [(s["filter"], s["removed"], s["remaining"]) for s in out["steps"]] == [
        ("1", 5, 16), ("2", 0, 16), ("3", 5, 11), ("4", 3, 8), ("5", 6, 2), ("6", 0, 2), ("7", 0, 2), ("8", 0, 2)
    ]
    assert out["steps"][1]["applied"] is False
    assert "RCS_SIZE column absent: filter 2 not applied" in out["notes"]
    assert out["selected"] == [4814, 48252]


def test_catalog_cli_text_mentions_unapplied_filter(capsys):
    from flows.cli import main

    assert main(["catalog", "--satcat", str(SATCAT_CSV)]) == 0
    text = capsys.readouterr().out
    assert "[NOT APPLIED]" in text and "selected: 8" in text


# ---------------------------------------------------------------------------
# DISCOS ballistic coefficients
# ---------------------------------------------------------------------------


def test_discos_cb_values_and_problems():
    raw = pd.read_parquet(DISCOS)
    d = discos.load_discos_cb(DISCOS)
    assert d.n_rows == len(raw) and d.n_without_norad_id == int(raw["satno"].isna().sum())
    ok = raw.dropna(subset=["satno", "mass", "xSectAvg"])
    expect = dict(zip(ok["satno"].astype(int), 2.2 * ok["xSectAvg"] / ok["mass"]))
    got = d.as_mapping()
    assert got.keys() == expect.keys()
    for k, v in expect.items():
        assert got[k] == pytest.approx(v, rel=1e-12)
    # Tiangong-1: 8500 kg, 42.0 m^2 -> 0.01087 m^2/kg
    assert d.cb_m2_per_kg(37820) == pytest.approx(2.2 * 42.004176 / 8500.0, rel=1e-6)
    reasons = dict(zip(d.problems["norad_id"], d.problems["reason"]))
    assert reasons[79] == "xSectAvg missing" and reasons[129] == "mass missing"
    assert not d.problems["norad_id"].isin(d.table["norad_id"]).any()
    assert np.isfinite(d.table["cb_m2_per_kg"]).all()
    with pytest.raises(KeyError, match="NORAD 79: no DISCOS C_B .xSectAvg missing"):
        d.cb_m2_per_kg(79)


def test_discos_flags_agree_with_whitepaper_appendix():
    wp = catalogs.load_whitepaper_934().set_index("norad_id")["in_discos"]
    d = discos.load_discos_cb(DISCOS, norad_ids=[23, 28, 30, 64, 79, 129, 135, 999999])
    have = set(d.table["norad_id"])
    for i in (23, 28, 30, 64, 79, 129, 135):
        assert (i in have) == bool(wp[i]), i
    assert dict(zip(d.problems["norad_id"], d.problems["reason"]))[999999] == "not in DISCOS"


def test_discos_zero_mass_and_conflicting_duplicates(tmp_path):
    rows = pd.DataFrame(
        {"satno": [1.0, 2.0, 3.0, 3.0, 4.0, 4.0], "mass": [0.0, 10.0, 5.0, 6.0, 2.0, 2.0],
         "xSectAvg": [1.0, -1.0, 1.0, 1.0, 0.5, 0.5]}
    )
    p = tmp_path / "d.csv"
    rows.to_csv(p, index=False)
    d = discos.load_discos_cb(p)
    reasons = dict(zip(d.problems["norad_id"], d.problems["reason"]))
    assert reasons == {1: "mass not positive", 2: "xSectAvg not positive", 3: "conflicting duplicate DISCOS rows"}
    assert d.as_mapping() == {4: pytest.approx(2.2 * 0.5 / 2.0)}
    with pytest.raises(ValueError, match="lacks columns"):
        rows.drop(columns="mass").to_csv(p, index=False)
        discos.load_discos_cb(p)
