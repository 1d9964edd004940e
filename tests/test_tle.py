"""TLE ingest: parsers, validation/quarantine, tidy table, Parquet store, histories dirs.

All samples are real element sets copied from the project's shared data into
tests/data/tle (see tests/data/tle/README.md).
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from leonid_core.elements import history, tidy, tle

from leonid_core.io import tle_store
from leonid_core.constants import R_EARTH_KM

DATA = Path(__file__).parent / "data" / "tle"
HIST = DATA / "histories"


def checksum(line: str) -> int:
    """Independent mod-10 TLE checksum: digits count their value, '-' counts 1."""
    return sum(int(c) if c.isdigit() else (1 if c == "-" else 0) for c in line[:68]) % 10


def fix(line: str) -> str:
    return line[:68] + str(checksum(line))


def first_pair(path=HIST / "19822.tle"):
    lines = path.read_text().splitlines()
    return lines[0], lines[1], lines[2]


# ---------------------------------------------------------------------------
# line validation
# ---------------------------------------------------------------------------


def test_every_real_line_passes_independent_checksum_and_validation():
    lines = [ln for ln in (HIST / "4814.tle").read_text().splitlines() if ln[:2] in ("1 ", "2 ")]
    assert len(lines) > 200
    assert all(int(ln[68]) == checksum(ln) for ln in lines)
    for l1, l2 in zip(lines[::2], lines[1::2]):
        assert tle.validate_tle_pair(l1, l2) == []


def test_checksum_failure_detected_when_one_digit_corrupted():
    _, l1, l2 = first_pair()
    # corrupt one digit of the inclination (col 11), keep the old checksum
    bad = l2[:10] + ("1" if l2[10] != "1" else "2") + l2[11:]
    problems = tle.validate_tle_pair(l1, bad)
    assert [c for c, _ in problems] == ["checksum"]
    assert "line 2 checksum" in problems[0][1]
    # the same corruption with a recomputed checksum is format-valid again
    assert tle.validate_tle_pair(l1, fix(bad)) == []


def test_fast_checksum_equals_python_sgp4_on_every_character():
    """tle.tle_checksum (bytes summed in C) against python-sgp4's reader, character by
    character: every ASCII character in every column, real lines, and non-ASCII lines
    (a non-ASCII digit counts its value in both; '²' makes both raise ValueError)."""
    from sgp4.io import compute_checksum

    lines = [ln for ln in (HIST / "4814.tle").read_text().splitlines() if ln[:2] in ("1 ", "2 ")]
    for ln in lines:
        assert tle.tle_checksum(ln) == compute_checksum(ln) == int(ln[68])
    base = lines[0]
    for col in range(69):
        for code in range(128):
            ln = base[:col] + chr(code) + base[col + 1:]
            assert tle.tle_checksum(ln) == compute_checksum(ln), (col, code)
    for odd in ("\u0663", "\u00e9", "\u2013"):  # Arabic-Indic three, e acute, en dash
        ln = base[:20] + odd + base[21:]
        assert tle.tle_checksum(ln) == compute_checksum(ln)
    ln = base[:20] + "\u00b2" + base[21:]
    with pytest.raises(ValueError):
        compute_checksum(ln)
    with pytest.raises(ValueError):
        tle.tle_checksum(ln)
    assert tle.tle_checksum("1 " + "9" * 66 + "-") == (9 * 66 + 1) % 10


def test_wrong_line_number_detected():
    _, l1, l2 = first_pair()
    problems = tle.validate_tle_pair(l1, fix("3" + l2[1:]))
    assert [c for c, _ in problems] == ["line_number"]
    assert "'3'" in problems[0][1] and "expected '2'" in problems[0][1]


def test_mismatched_catalog_numbers_detected():
    _, l1, l2 = first_pair()
    other = fix(l2[:2] + "19823" + l2[7:])
    problems = tle.validate_tle_pair(l1, other)
    assert [c for c, _ in problems] == ["catalog_mismatch"]
    assert "19822" in problems[0][1] and "19823" in problems[0][1]


def test_field_format_and_range_checks():
    _, l1, l2 = first_pair()
    # decimal point of the mean motion moved: a field format error
    moved = fix(l2[:52] + l2[52:63].replace(".", "") + "0" + l2[63:])[:69]
    assert "field_format" in [c for c, _ in tle.validate_tle_pair(l1, fix(moved))]
    # inclination 181 deg: well formed but out of range
    inc = fix(l2[:8] + "181.0000" + l2[16:])
    codes = tle.validate_tle_pair(l1, inc)
    assert [c for c, _ in codes] == ["range"] and "inclination" in codes[0][1]
    # truncated line
    assert tle.validate_tle_pair(l1[:60], l2)[0][0] == "length"


def test_alpha5_catalog_numbers_are_decoded():
    _, l1, l2 = first_pair()
    a1 = fix(l1[:2] + "A0001" + l1[7:])
    a2 = fix(l2[:2] + "A0001" + l2[7:])
    df, rep = tle.parse_tle_text(f"{a1}\n{a2}\n", "alpha5")
    assert rep.n_ok == 1 and df["norad_id"].iloc[0] == 100001


# ---------------------------------------------------------------------------
# TLE text parsing, quarantine and strict mode
# ---------------------------------------------------------------------------


def _records(path=HIST / "19822.tle", n=5):
    lines = path.read_text().splitlines()
    return [lines[3 * k : 3 * k + 3] for k in range(n)]


def test_quarantine_counts_and_locations():
    recs = _records(n=6)
    recs[1][2] = recs[1][2][:20] + ("9" if recs[1][2][20] != "9" else "8") + recs[1][2][21:]  # checksum
    recs[3][2] = fix("3" + recs[3][2][1:])  # wrong line number
    lines = [ln for r in recs for ln in r]
    lines.insert(12, lines[13])  # a stray duplicate line 1 before record 4's line 1
    text = "\n".join(lines) + "\nDANGLING NAME\n"
    df, rep = tle.parse_tle_text(text, "sample.tle", "3le")
    by_line = {e.line: e for e in rep.quarantine}
    assert by_line[5].code == "checksum"  # record 2's line 1 is at line 5
    assert by_line[11].code == "line_number"
    assert by_line[13].code == "orphan_line"
    assert by_line[20].code == "orphan_line" and "name line" in by_line[20].reason
    assert all(e.source == "sample.tle" for e in rep.quarantine)
    assert rep.n_quarantined == len(rep.quarantine) == 4
    assert rep.n_ok == len(df) == 4
    assert rep.n_read == rep.n_ok + rep.n_quarantined + rep.n_duplicates
    assert rep.reason_counts() == {"orphan_line": 2, "checksum": 1, "line_number": 1}
    assert df["object_name"].iloc[0] == "EXOS D (AKEBONO)"


def test_truncated_line_reported_as_length_error_not_as_name():
    recs = _records(n=2)
    recs[1][1] = recs[1][1][:50]
    _df, rep = tle.parse_tle_text("\n".join(ln for r in recs for ln in r), "t.tle")
    assert rep.n_ok == 1 and [(e.line, e.code) for e in rep.quarantine] == [(5, "length")]
    assert "line 1 has 50 characters" in rep.quarantine[0].reason


def test_strict_raises_with_file_and_line():
    recs = _records(n=3)
    recs[2][1] = fix(recs[2][1][:2] + "99999" + recs[2][1][7:])
    text = "\n".join(ln for r in recs for ln in r)
    with pytest.raises(tle.TLEFormatError, match=r"x\.tle:8: .*catalog numbers differ"):
        tle.parse_tle_text(text, "x.tle", strict=True)


def test_2le_format_quarantines_name_lines_and_keeps_elements():
    recs = _records(n=3)
    two = "\n".join(ln for r in recs for ln in r[1:])
    df, rep = tle.parse_tle_text(two, "x.2le", "2le")
    assert rep.n_ok == 3 and rep.n_quarantined == 0 and df["object_name"].isna().all()
    three = "\n".join(ln for r in recs for ln in r)
    _df3, rep3 = tle.parse_tle_text(three, "x.2le", "2le")
    assert rep3.n_ok == 3 and rep3.n_quarantined == 3
    assert {e.code for e in rep3.quarantine} == {"orphan_line"}


def test_element_set_of_other_object_quarantined_in_per_object_history():
    a = _records(n=2)
    b = _records(HIST / "4814.tle", n=1)
    text = "\n".join(ln for r in a + b for ln in r)
    _df, rep = tle.parse_tle_text(text, "19822.tle", expected_norad_id=19822)
    assert rep.n_ok == 2 and [e.code for e in rep.quarantine] == ["object_mismatch"]
    assert "4814" in rep.quarantine[0].reason


def test_duplicates_removed_sorted_by_epoch_raw_lines_kept():
    recs = _records(n=8)
    shuffled = [recs[k] for k in (5, 0, 7, 2, 1, 6, 3, 4)]
    text = "\n".join(ln for r in shuffled + recs[:3] for ln in r)  # 3 exact duplicates
    df, rep = tle.parse_tle_text(text, "x.tle")
    assert rep.n_read == 11 and rep.n_duplicates == 3 and rep.n_ok == 8
    assert df["epoch"].is_monotonic_increasing
    assert df["line1"].tolist() == [r[1] for r in recs]
    assert df["line2"].tolist() == [r[2] for r in recs]


def test_csv_duplicates_match_independent_count():
    raw = pd.read_csv(HIST / "46719.csv")
    key = raw["TLE_LINE1"].str.slice(18, 63) + raw["TLE_LINE2"].str.slice(8, 63)
    expected_dups = int(key.duplicated().sum())
    assert expected_dups > 0  # the excerpt holds re-published element sets (different rev numbers)
    df, rep = history.parse_history_file(HIST / "46719.csv", "spacetrack-gp-history-csv")
    assert rep.n_duplicates == expected_dups
    assert rep.n_ok == len(raw) - expected_dups == len(df)
    assert df["epoch"].is_monotonic_increasing


# ---------------------------------------------------------------------------
# epochs and elements: TLE vs CSV vs JSON vs CelesTrak OMM
# ---------------------------------------------------------------------------

#: what must agree whichever format an element set came from: every column of the tidy table
#: but its provenance (file, line, whether the lines were synthesised from OMM fields)
ELEMENT_COLS = [c for c in tidy.TIDY_COLUMNS if c not in ("source_file", "source_line", "lines_synthesized")]
#: the fields an OMM record and its TLE carry (both exact): id, epoch and the mean elements
OMM_TLE_COLS = ["norad_id", "epoch", "mean_motion_rev_per_day", "eccentricity", "inclination_deg", "raan_deg",
                "argp_deg", "mean_anomaly_deg", "bstar_per_earth_radii", "ndot_tle_rev_per_day2",
                "nddot_tle_rev_per_day3"]


def test_csv_json_and_tle_text_give_identical_elements():
    csv_df, _ = history.parse_history_file(HIST / "46719.csv", "spacetrack-gp-history-csv")
    json_df, _ = history.parse_history_file(DATA / "examples" / "46719_gp_history.json", "gp-history-json")
    raw = pd.read_csv(HIST / "46719.csv")
    text = "\n".join(f"{a}\n{b}\n{c}" for a, b, c in zip(raw["TLE_LINE0"], raw["TLE_LINE1"], raw["TLE_LINE2"]))
    tle_df, _ = tle.parse_tle_text(text, "from_csv.3le", "3le")
    both = csv_df.merge(json_df, on=["line1", "line2"], suffixes=("_c", "_j"))
    assert len(both) >= 20  # overlap of the two excerpts
    for c in ELEMENT_COLS:
        if c not in ("line1", "line2"):
            assert (both[f"{c}_c"] == both[f"{c}_j"]).all(), c
    pd.testing.assert_frame_equal(csv_df[ELEMENT_COLS], tle_df[ELEMENT_COLS])
    assert (tle_df["object_name"] == "STARLINK-1822").all()  # '0 NAME' prefix stripped


def test_epoch_exact_against_spacetrack_epoch_fields():
    raw = pd.read_csv(HIST / "46719.csv")
    df, _ = tle.parse_tle_text(
        "\n".join(f"{a}\n{b}" for a, b in zip(raw["TLE_LINE1"], raw["TLE_LINE2"])), "x", "2le"
    )
    expect = pd.to_datetime(raw["EPOCH"]) + pd.to_timedelta(raw["EPOCH_MICROSECONDS"], unit="us")
    got = df.drop_duplicates("line1").set_index("line1")["epoch"].reindex(raw["TLE_LINE1"]).to_numpy()
    assert df["epoch"].dtype == "datetime64[ns]"
    assert np.all(np.abs((got - expect.to_numpy()) / np.timedelta64(1, "us")) <= 1)
    # epoch_mjd: 2000-01-01T12:00 is MJD 51544.5
    e = df["epoch"].iloc[0]
    assert df["epoch_mjd"].iloc[0] == pytest.approx(51544.5 + (e - pd.Timestamp("2000-01-01T12:00")) / pd.Timedelta(days=1), abs=1e-9)


def test_celestrak_omm_without_lines_matches_tle():
    omm, rep = history.parse_history_file(DATA / "celestrak" / "gp_CATNR-48252.json", "omm-json")
    txt, _ = history.parse_history_file(DATA / "celestrak" / "gp_CATNR-48252.tle", "3le")
    assert rep.n_ok == 1 and bool(omm["lines_synthesized"].iloc[0]) and not bool(txt["lines_synthesized"].iloc[0])
    for c in OMM_TLE_COLS:
        assert omm[c].iloc[0] == txt[c].iloc[0], c
    assert omm["sma_km"].iloc[0] == pytest.approx(txt["sma_km"].iloc[0], abs=1e-6)
    # the exported lines are valid TLE lines carrying the same elements
    assert tle.validate_tle_pair(omm["line1"].iloc[0], omm["line2"].iloc[0]) == []
    assert omm["line2"].iloc[0][8:63] == txt["line2"].iloc[0][8:63]


def test_omm_field_disagreeing_with_tle_lines_is_quarantined(tmp_path):
    lines = (HIST / "46719.csv").read_text().splitlines()
    hdr = lines[0].split(",")
    row = lines[3].split(",")
    row[hdr.index("MEAN_MOTION")] = "15.60000000"
    p = tmp_path / "x.csv"
    p.write_text("\n".join([lines[0], lines[1], ",".join(row), "1,2,3"]) + "\n")
    _df, rep = history.parse_history_file(p, "spacetrack-gp-history-csv")
    codes = {e.line: e.code for e in rep.quarantine}
    assert codes == {3: "omm_mismatch", 4: "parse_error"}
    assert "MEAN_MOTION" in rep.quarantine[0].reason
    assert rep.n_read == 3 and rep.n_ok == 1


def test_json_quarantine_reports_line_of_object(tmp_path):
    objs = json.loads((DATA / "examples" / "46719_gp_history.json").read_text())[:3]
    objs[1]["TLE_LINE2"] = objs[1]["TLE_LINE2"][:30] + "X" + objs[1]["TLE_LINE2"][31:]
    objs[2]["BSTAR"] = None
    text = "[\n" + ",\n".join(json.dumps(o, indent=0) for o in objs) + "\n]\n"
    p = tmp_path / "x.json"
    p.write_text(text)
    starts = [i + 1 for i, ln in enumerate(text.splitlines()) if ln.startswith("{")]
    _df, rep = history.parse_history_file(p, "gp-history-json")
    assert [(e.line, e.code) for e in rep.quarantine] == [(starts[1], "checksum"), (starts[2], "missing_field")]
    assert rep.n_ok == 1


# ---------------------------------------------------------------------------
# derived semi-major axis and altitudes
# ---------------------------------------------------------------------------

WGS72_RE_KM = 6378.135
WGS72_MU = 398600.8
WGS72_J2 = 0.001082616


def brouwer_sma_km(n_kozai_rev_day, e, i_deg):
    """Un-Kozai the TLE mean motion (Spacetrack Report #3, WGS-72) -> mean a [km]."""
    xke = 60.0 / math.sqrt(WGS72_RE_KM**3 / WGS72_MU)
    n = np.asarray(n_kozai_rev_day) * 2 * np.pi / 1440.0  # rad/min
    cosi = np.cos(np.radians(i_deg))
    b2 = 1.0 - np.asarray(e) ** 2
    d1 = 0.75 * WGS72_J2 * (3 * cosi**2 - 1) / (np.sqrt(b2) * b2)
    ak = (xke / n) ** (2 / 3)
    dl = d1 / ak**2
    adel = ak * (1 - dl * dl - dl * (1 / 3 + 134 * dl * dl / 81))
    dl = d1 / adel**2
    n0 = n / (1 + dl)
    return (xke / n0) ** (2 / 3) * WGS72_RE_KM


def test_sma_matches_independent_unkozai_and_spacetrack_kepler_column():
    raw = pd.read_csv(HIST / "46719.csv").drop_duplicates("TLE_LINE1")
    df, _ = history.parse_history_file(HIST / "46719.csv", "spacetrack-gp-history-csv")
    m = df.merge(raw, left_on="line1", right_on="TLE_LINE1")
    assert len(m) == len(df)
    a_ind = brouwer_sma_km(m["MEAN_MOTION"], m["ECCENTRICITY"], m["INCLINATION"])
    np.testing.assert_allclose(m["sma_km"], a_ind, atol=1e-6)
    # Space-Track's SEMIMAJOR_AXIS is Kepler's law on the Kozai mean motion
    n_rad_s = m["MEAN_MOTION"] * 2 * np.pi / 86400.0
    a_kepler = (398600.4418 / n_rad_s**2) ** (1 / 3)
    np.testing.assert_allclose(a_kepler, m["SEMIMAJOR_AXIS"], atol=1e-3)
    # the Brouwer (SGP4) value differs from it only by the J2 term: well under 1 km here
    assert np.all(np.abs(m["sma_km"] - m["SEMIMAJOR_AXIS"]) < 1.0)
    # altitudes: a - R, a(1-e) - R, a(1+e) - R; Space-Track's PERIGEE/APOGEE use its own a and R=6378.135
    np.testing.assert_allclose(m["sma_alt_km"], m["sma_km"] - R_EARTH_KM)
    shift = (m["sma_km"] - a_kepler) * (1 - m["ECCENTRICITY"]) - (R_EARTH_KM - WGS72_RE_KM)
    np.testing.assert_allclose(m["perigee_alt_km"] - m["PERIGEE"], shift, atol=2e-3)
    shift = (m["sma_km"] - a_kepler) * (1 + m["ECCENTRICITY"]) - (R_EARTH_KM - WGS72_RE_KM)
    np.testing.assert_allclose(m["apogee_alt_km"] - m["APOGEE"], shift, atol=2e-3)


# ---------------------------------------------------------------------------
# histories directory and Parquet store
# ---------------------------------------------------------------------------


def test_load_histories_dir_all_formats():
    hs = tle_store.load_histories_dir(DATA)
    assert sorted(hs.histories) == [4814, 19822, 34602, 37820, 46719, 48252]
    assert hs.report.object_problems == [] and hs.report.n_quarantined == 0
    assert hs.report.n_objects == 6
    r = hs.report
    assert r.n_read == r.n_ok + r.n_duplicates + r.n_quarantined
    assert r.n_ok == sum(len(h) for h in hs.histories.values())
    assert hs.index["decay_date"].dtype == "datetime64[ns]"
    assert hs.index.set_index("norad_id").loc[37820, "format"] == "gp-history-json"
    for nid, h in hs.histories.items():
        assert (h["norad_id"] == nid).all() and h["epoch"].is_monotonic_increasing


def test_histories_dir_problems_reported_per_object(tmp_path):
    root = tmp_path / "h"
    shutil.copytree(DATA / "histories", root / "histories")
    idx = (DATA / "index.csv").read_text().splitlines()
    idx = [ln for ln in idx if not ln.startswith("48252,")]  # its file becomes unlisted
    idx.append("99999,MISSING OBJECT,DEBRIS,2020-01-01,3le,none")
    idx.append("4815,ODD FORMAT,DEBRIS,2020-01-01,fancy-format,none")
    idx.append("19822,AKEBONO AGAIN,PAYLOAD,2024-11-26,3le,none")
    (root / "index.csv").write_text("\n".join(idx) + "\n")
    hs = tle_store.load_histories_dir(root)
    probs = {p.norad_id: p.reason for p in hs.report.object_problems}
    assert "no history file" in probs[99999]
    assert "unknown history format 'fancy-format'" in probs[4815]
    assert "more than once" in probs[19822]
    assert "not listed in index.csv" in probs[48252]
    assert sorted(hs.histories) == [4814, 19822, 34602, 37820, 46719]
    with pytest.raises(tle.TLEFormatError, match="99999"):
        tle_store.load_histories_dir(root, strict=True)


def test_index_without_required_column_is_an_error(tmp_path):
    (tmp_path / "index.csv").write_text("norad_id,format\n4814,3le\n")
    with pytest.raises(ValueError, match="decay_date"):
        tle_store.load_histories_dir(tmp_path)


def test_parquet_store_round_trip(tmp_path):
    hs = tle_store.load_histories_dir(DATA)
    store = tmp_path / "store"
    paths = tle_store.write_store(store, hs.histories)
    assert sorted(p.parent.name for p in paths) == sorted(f"norad_id={i}" for i in hs.histories)
    assert tle_store.list_objects(store) == sorted(hs.histories)
    for nid, h in hs.histories.items():
        back = tle_store.read_object(store, nid)
        pd.testing.assert_frame_equal(back, h)
    both = tle_store.read_store(store, [19822, 46719])
    assert sorted(both["norad_id"].unique()) == [19822, 46719]
    pd.testing.assert_frame_equal(both[both["norad_id"] == 46719].reset_index(drop=True), hs.histories[46719])
    assert len(tle_store.read_store(store)) == sum(len(h) for h in hs.histories.values())
    # a rewrite replaces the partition (no stale rows, no temporary files left)
    tle_store.write_object(store, 4814, hs.histories[4814].iloc[:5])
    assert len(tle_store.read_object(store, 4814)) == 5
    assert not [p for p in store.rglob("*") if p.name.startswith(".")]
    with pytest.raises(ValueError, match="NORAD ids"):
        tle_store.write_object(store, 4814, hs.histories[19822])
    with pytest.raises(FileNotFoundError, match="NORAD 12345"):
        tle_store.read_object(store, 12345)


def test_failed_write_leaves_previous_partition_intact(tmp_path, monkeypatch):
    hs = tle_store.load_histories_dir(DATA, norad_ids=[19822])
    store = tmp_path / "s"
    tle_store.write_object(store, 19822, hs.histories[19822])
    import pyarrow.parquet as pq

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(pq, "write_table", boom)
    with pytest.raises(OSError):
        tle_store.write_object(store, 19822, hs.histories[19822].iloc[:3])
    monkeypatch.undo()
    assert len(tle_store.read_object(store, 19822)) == len(hs.histories[19822])
    assert [p.name for p in (store / "norad_id=19822").iterdir()] == ["data.parquet"]


def test_ingest_cli_writes_store_and_prints_report(tmp_path, capsys):
    from flows.cli import main

    store = tmp_path / "store"
    assert main(["ingest", "--histories", str(DATA), "--out", str(store), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n_objects"] == 6 and out["n_quarantined"] == 0
    assert out["n_read"] == out["n_ok"] + out["n_duplicates"]
    assert tle_store.list_objects(store) == [4814, 19822, 34602, 37820, 46719, 48252]
    assert json.loads((store / "_ingest_report.json").read_text())["n_ok"] == out["n_ok"]
