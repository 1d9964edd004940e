"""The damaged inputs measured by fuzzing (issue 12): each costs its record only, is
quarantined with file, line and code, and implausible values are rejected."""

from __future__ import annotations

import re

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from sgp4.io import compute_checksum as tle_checksum

from leonid_core.catalog.discos import load_discos_cb
from leonid_core.catalog.satcat import load_satcat
from leonid_core.elements.omm import parse_gp_csv_text, parse_gp_json_text
from leonid_core.elements.tle import parse_tle_text
from leonid_core.spaceweather.celestrak_format import load_sw_csv

DATA = Path(__file__).parent / "data"
CSV = (DATA / "tle" / "histories" / "46719.csv").read_text()
TLE = (DATA / "tle" / "histories" / "4814.tle").read_text()


def _accounted(rep) -> bool:
    return rep.n_read == rep.n_ok + rep.n_duplicates + rep.n_quarantined + rep.n_skipped_other


def _with_checksum(line: str) -> str:
    return line[:68] + str(tle_checksum(line))


def test_stray_quote_in_gp_history_csv_costs_one_row():
    lines = CSV.splitlines()
    clean, rep0 = parse_gp_csv_text(CSV, "g.csv")
    bad = list(lines)
    bad[3] = bad[3].replace(",", ',"', 1)  # a field starting with a stray quote
    df, rep = parse_gp_csv_text("\n".join(bad), "g.csv")
    assert rep.n_read == rep0.n_read and rep.n_quarantined == 1 and _accounted(rep)
    (e,) = rep.quarantine
    assert (e.source, e.line, e.code) == ("g.csv", 4, "parse_error") and "stray" in e.reason
    assert len(df) + rep.n_duplicates == len(clean) + rep0.n_duplicates - 1
    # a large file: the quote used to open a field across > 131072 characters (field-limit error)
    big = [lines[0]] + lines[1:] * 60
    big[3] = big[3].replace(",", ',"', 1)
    df, rep = parse_gp_csv_text("\n".join(big), "big.csv")
    assert rep.n_read == len(big) - 1 and rep.n_quarantined == 1 and _accounted(rep)
    assert rep.n_ok == len(clean)


def test_cr_only_line_ends_parse_like_lf():
    a, ra = parse_gp_csv_text(CSV, "g.csv")
    b, rb = parse_gp_csv_text(CSV.replace("\n", "\r"), "g.csv")
    assert (ra.n_read, ra.n_ok, ra.n_duplicates) == (rb.n_read, rb.n_ok, rb.n_duplicates) and rb.n_quarantined == 0
    pd.testing.assert_frame_equal(a, b)
    t1, r1 = parse_tle_text(TLE, "t.tle")
    t2, r2 = parse_tle_text(TLE.replace("\n", "\r"), "t.tle")
    assert r2.n_quarantined == 0 and len(t2) == len(t1)


def test_blank_inside_a_tle_field_costs_that_element_set_only():
    lines = TLE.splitlines()
    # line index 4 is line 1 of the 2nd set: epoch day "194.53614485" -> "1 4.53614485", checksum repaired
    l1 = lines[4]
    assert l1.startswith("1 ")
    lines[4] = _with_checksum(l1[:20] + "1 4" + l1[23:])
    df, rep = parse_tle_text("\n".join(lines), "t.tle")
    clean, rep0 = parse_tle_text(TLE, "t.tle")
    (e,) = rep.quarantine
    assert (e.line, e.code) == (5, "field_format") and "epoch" in e.reason
    assert rep.n_ok == rep0.n_ok - 1 and _accounted(rep)


def _gp_rows():
    lines = CSV.splitlines()
    header = lines[0].split(",")
    return lines, header


def _set_field(line: str, header: list[str], name: str, value: str) -> str:
    import csv
    import io

    row = next(csv.reader([line]))
    row[header.index(name)] = value
    out = io.StringIO()
    csv.writer(out, lineterminator="").writerow(row)
    return out.getvalue()


@pytest.mark.parametrize("field, value, code", [
    ("EPOCH_MICROSECONDS", "99999999999999999999", "field_format"),
    ("NORAD_CAT_ID", "1e999", "id_range"),
    ("NORAD_CAT_ID", "-5", "id_range"),
    ("MEAN_MOTION", "nan", "field_format"),
])
def test_overflowing_and_non_finite_fields_are_quarantined(field, value, code):
    lines, header = _gp_rows()
    lines[2] = _set_field(lines[2], header, field, value)
    df, rep = parse_gp_csv_text("\n".join(lines), "g.csv")
    (e,) = rep.quarantine
    assert (e.line, e.code) == (3, code), e
    assert _accounted(rep)
    # the same in JSON (an OMM record without TLE lines goes through the OMM-field path)
    recs = [dict(zip(header, next(__import__("csv").reader([ln])))) for ln in lines[1:4]]
    for r in recs:
        r.pop("TLE_LINE1"), r.pop("TLE_LINE2")
    recs[1][field] = value
    import json

    df, rep = parse_gp_json_text(json.dumps(recs, indent=1), "g.json")
    assert [q.code for q in rep.quarantine] == [code] and rep.n_ok + rep.n_duplicates == 2


def _tle_pair_with(epoch_field: str | None = None, ecc: str | None = None):
    l1, l2 = TLE.splitlines()[1:3]
    if epoch_field is not None:
        l1 = _with_checksum(l1[:18] + epoch_field + l1[32:])
    if ecc is not None:
        l2 = _with_checksum(l2[:26] + ecc + l2[33:])
    return f"{l1}\n{l2}\n"


@pytest.mark.parametrize("epoch, code", [
    ("57150.00000000", "epoch_range"),  # 1957-05-30, before Sputnik
    ("56150.00000000", "epoch_range"),  # 2056
    ("57300.00000000", None),  # 1957-10-27: plausible
])
def test_tle_epoch_plausibility(epoch, code):
    df, rep = parse_tle_text(_tle_pair_with(epoch_field=epoch), "t.tle")
    if code is None:
        assert len(df) == 1 and str(df["epoch"].iloc[0])[:10] == "1957-10-27"
    else:
        assert [e.code for e in rep.quarantine] == [code] and len(df) == 0


def test_perigee_below_the_surface_is_quarantined():
    # n = 15.37 rev/day (a ~ 6760 km) with e = 0.45 -> perigee radius ~ 3700 km
    df, rep = parse_tle_text(_tle_pair_with(ecc="4500000"), "t.tle")
    assert [e.code for e in rep.quarantine] in (["perigee_below_surface"], ["sgp4_error"])
    assert len(df) == 0


def test_satcat_json_of_non_objects_is_a_clear_error(tmp_path):
    p = tmp_path / "satcat.json"
    p.write_text("[1,2,3]")
    with pytest.raises(ValueError, match=r"satcat.json: SATCAT lacks columns .*3 record\(s\) unreadable.*"
                                         r"satcat.json:1: record is a int"):
        load_satcat(p)


def test_satcat_id_overflow_is_quarantined_not_wrapped(tmp_path):
    p = tmp_path / "s.csv"
    p.write_text("NORAD_CAT_ID,OBJECT_TYPE,LAUNCH_DATE,DECAY_DATE\n"
                 "99999999999999999999,DEB,2000-01-01,2001-06-01\n"
                 "5,DEB,2000-01-01,2001-06-01\n")
    sc = load_satcat(p)
    assert sc.table["norad_id"].tolist() == [5]
    (e,) = sc.report.quarantine
    assert (e.line, e.code) == (2, "id_range")


def test_damaged_discos_parquet_names_the_file(tmp_path):
    raw = (DATA / "catalog" / "discos_excerpt.parquet").read_bytes()
    p = tmp_path / "d.parquet"
    p.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(ValueError, match=r"d.parquet: not a readable DISCOS table"):
        load_discos_cb(p)
    p.write_bytes(b"PAR1" + raw[4:40])
    with pytest.raises(ValueError, match=r"d.parquet: not a readable DISCOS table"):
        load_discos_cb(p)


def test_discos_non_finite_and_implausible_mass(tmp_path):
    p = tmp_path / "d.csv"
    pd.DataFrame({"satno": [1, 2, 3, 4], "mass": ["inf", "1e-300", "500", "100"],
                  "xSectAvg": ["1", "1", "nan", "2"]}).to_csv(p, index=False)
    d = load_discos_cb(p)
    reasons = dict(zip(d.problems["norad_id"], d.problems["reason"]))
    assert reasons[1] == "mass not finite" and reasons[2].startswith("mass implausible")
    assert reasons[3] == "xSectAvg missing"
    assert d.as_mapping() == {4: pytest.approx(2.2 * 2 / 100)}
    assert np.isfinite(d.table["cb_m2_per_kg"]).all()


@pytest.mark.parametrize("value", ["5.0", "1e-300", "99999", "nan", "inf"])
def test_implausible_f107_is_quarantined_naming_line_and_field(tmp_path, value):
    """F10.7 of 5 sfu or 1e-300 (measured in issue 12): that row is quarantined (sw_range) with
    file, line and field; its day is a gap, the other days load unchanged."""
    src = (DATA / "spaceweather" / "SW-All_excerpt.csv").read_text().splitlines()
    head = src[0].split(",")
    i = head.index("F10.7_OBS")
    row = src[5].split(",")
    row[i] = value
    src[5] = ",".join(row)
    p = tmp_path / "SW-All.csv"
    p.write_text("\n".join(src) + "\n")
    h = load_sw_csv(p)
    (q,) = h.report.quarantine
    assert (q.source, q.line, q.code) == (str(p), 6, "sw_range")
    assert re.fullmatch(r"field F10.7_obs: .* outside the plausible 30..2000 sfu \(missing or damaged value\?\)", q.reason)
    assert list(h.missing_dates) == [np.datetime64(row[0])] and np.isnan(h.f107_obs[4])
    assert f"SW-All.csv:6: sw_range: field F10.7_obs" in h.gaps[row[0]]
    assert h.valid.sum() == h.ndays - 1


def test_damaged_index_rows_cost_their_object_only(tmp_path):
    """index.csv of a histories directory: a stray quote, an overflowing id, an unparsable
    decay date each cost that object (an object problem naming index.csv:line), the rest load."""
    import shutil

    from leonid_core.io.tle_store import load_histories_dir

    src = DATA / "tle"
    dst = tmp_path / "hist"
    shutil.copytree(src / "histories", dst / "histories")
    lines = (src / "index.csv").read_text().splitlines()
    header, rows = lines[0], lines[1:]
    ids = [int(r.split(",")[0]) for r in rows]
    col = header.split(",").index("decay_date")
    bad = list(rows)
    bad[0] = bad[0].replace(",", ',"', 1)  # stray quote
    f = bad[1].split(",")
    f[col] = "2024-13-45"
    bad[1] = ",".join(f)
    bad.append("99999999999999999999,X,DEBRIS,2020-01-01,3le,test")
    (dst / "index.csv").write_text("\n".join([header, *bad]) + "\n")
    hs = load_histories_dir(dst)
    problems = {p.source.rsplit(":", 1)[-1]: p for p in hs.report.object_problems}
    assert "unreadable index row" in problems["2"].reason
    assert problems["3"].norad_id == ids[1] and "decay_date '2024-13-45'" in problems["3"].reason
    assert "is not an integer in 1..999999999" in problems[str(len(bad) + 1)].reason
    assert set(hs.histories) == set(ids[2:])
    unlisted = [p for p in hs.report.object_problems if "not listed" in p.reason]
    assert [p.norad_id for p in unlisted] == [ids[0]]  # its index row was unreadable
