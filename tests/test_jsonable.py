"""The one JSON coercer (leonid_core.jsonable) used by the artefact payloads, reports and C_B results."""

import dataclasses
import datetime as dt
import enum
import json
import math
from pathlib import Path

import numpy as np
import pytest

from leonid_core.jsonable import to_jsonable


class Colour(enum.Enum):
    RED = "red"


@dataclasses.dataclass
class Point:
    x: float
    n: int


def test_numpy_paths_dates_enums_dataclasses_become_plain_json():
    value = {"i": np.int64(3), "f": np.float32(0.5), "b": np.bool_(True), "a": np.arange(3),
             "p": Path("/tmp/x"), "d": dt.date(2024, 1, 2), "t": np.datetime64("2024-01-02T03:04"),
             "e": Colour.RED, "dc": Point(1.5, 2), 42: "int key", "nested": [(np.float64(1.0),)]}
    out = to_jsonable(value)
    assert out == {"i": 3, "f": 0.5, "b": True, "a": [0, 1, 2], "p": "/tmp/x", "d": "2024-01-02",
                   "t": "2024-01-02T03:04", "e": "red", "dc": {"x": 1.5, "n": 2}, "42": "int key",
                   "nested": [[1.0]]}
    assert json.loads(json.dumps(out)) == out
    assert type(out["i"]) is int and type(out["b"]) is bool


def test_non_finite_floats_error_or_null_never_nan_tokens():
    with pytest.raises(ValueError, match=r"summary\.scores\[1\]: non-finite float nan"):
        to_jsonable({"scores": [1.0, math.nan]}, "summary")
    assert to_jsonable({"scores": [1.0, np.inf, -np.inf, np.float64("nan")]}, non_finite="null") == \
        {"scores": [1.0, None, None, None]}


def test_unsupported_values_name_their_location():
    with pytest.raises(TypeError, match=r"meta\.obj: cannot write a object"):
        to_jsonable({"obj": object()}, "meta")
    with pytest.raises(TypeError, match="key"):
        to_jsonable({(1, 2): 3})
    with pytest.raises(ValueError, match="non_finite"):
        to_jsonable(1.0, non_finite="zero")


def test_report_json_uses_it_and_writes_no_nan_tokens(tmp_path):
    from tasks.report_tasks import summary_json

    summary_json(tmp_path / "summary.json", {"median_crps_days": np.float64(3.5), "cvm": np.nan,
                                             "objects": {np.int64(4814): {"n": np.int32(2)}}})
    text = (tmp_path / "summary.json").read_text()
    assert "NaN" not in text
    assert json.loads(text) == {"median_crps_days": 3.5, "cvm": None, "objects": {"4814": {"n": 2}}}
