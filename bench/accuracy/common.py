"""Shared helpers of the C_B-drift analysis (issue 11): object set-ups from the artefact
store, the space weather, per-object C_B tables and the folds.

The set-ups are the backtest's own ``cb`` stage artefacts (``leonid stage cb --histories
DIR --no-prefect`` writes them), so the analysis sees exactly the pairs the backtest uses.
"""

from __future__ import annotations

import json
import os
from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd

from leonid_core.backtest.setup import setup_from_artefact

TABLES = ("sets_to_start", "pairs_to_start", "sets_to_truth", "pairs_to_truth")


def artefact_root(root: str | None = None) -> Path:
    from leonid_core.store.artefacts import default_root

    return Path(root or os.environ.get("LEONID_ARTEFACTS") or default_root())


def load_setups(root: str | None = None, norad_ids=None) -> dict:
    """{norad_id: ObjectSetup} from every committed cb artefact (newest per object)."""
    base = artefact_root(root) / "cb"
    found = {}
    for d in sorted(base.iterdir(), key=lambda p: p.stat().st_mtime):
        if not (d / "setup.json").exists() or not all((d / f"{t}.parquet").exists() for t in TABLES):
            continue
        meta = json.loads((d / "setup.json").read_text())
        nid = int(meta["norad_id"])
        if norad_ids is not None and nid not in norad_ids:
            continue
        found[nid] = (meta, d)
    out = {}
    for nid, (meta, d) in sorted(found.items()):
        out[nid] = setup_from_artefact(meta, {t: pd.read_parquet(d / f"{t}.parquet") for t in TABLES})
    return out


@lru_cache(maxsize=1)
def history():
    from tasks.backtest_tasks import _history, space_weather_params

    return _history(space_weather_params()["space_weather_file"])


@lru_cache(maxsize=1)
def observed_sw():
    from leonid_core.spaceweather.history import HistoricalSpaceWeather

    return HistoricalSpaceWeather(history())


def daily_drivers(t0_mjd: float, t1_mjd: float) -> pd.DataFrame:
    """Daily (noon) f107, f107a, Ap over [t0, t1) from the observed history."""
    t = np.arange(np.floor(t0_mjd), np.ceil(t1_mjd)) + 0.5
    d = observed_sw().msis_inputs(t)
    return pd.DataFrame({"mjd": t, "f107": d.f107, "f107a": d.f107a, "ap": d.ap[:, 0]})


def time_folds(df: pd.DataFrame, n_splits: int = 4) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """Forward-chaining folds by time: split dates at the quantiles of the start dates; train =
    objects whose TRUTH (their whole data) precedes the split date, test = objects STARTING at or
    after it (so nothing a test object could not have known at its start is used)."""
    qs = np.quantile(df["start_mjd"], np.linspace(0, 1, n_splits + 2)[1:-1])
    out = []
    for q in qs:
        train = np.flatnonzero(df["truth_mjd"].to_numpy() < q)
        test = np.flatnonzero(df["start_mjd"].to_numpy() >= q)
        out.append((float(q), train, test))
    return out


def object_folds(ids, k: int = 5, seed: int = 11) -> np.ndarray:
    """Fold number per object (random by object, fixed seed)."""
    rng = np.random.default_rng(seed)
    perm = rng.permutation(len(ids))
    fold = np.empty(len(ids), int)
    fold[perm] = np.arange(len(ids)) % k
    return fold


def drift_rows(setups: dict, lookback_days: float, terms) -> pd.DataFrame:
    """One row per object whose window C_B and final-year C_B both converged: ``y`` =
    ln(C_B of the ``lookback_days`` before the start / C_B from the start to the truth), the
    object's dates, and the regressors ``terms(setup)`` returns (a dict)."""
    from leonid_core.drag.filtering import estimate_cb

    rows = []
    for nid, s in setups.items():
        w = estimate_cb(s.inst_to_start, at_mjd=s.start_mjd, lookback_days=lookback_days)
        yr = estimate_cb(s.inst_to_truth, at_mjd=s.truth_mjd, lookback_days=s.remaining_days)
        if not (w.converged and yr.converged):
            continue
        rows.append({"norad_id": nid, "start_mjd": s.start_mjd, "truth_mjd": s.truth_mjd,
                     "y": np.log(w.cb_m2_per_kg / yr.cb_m2_per_kg), **terms(s)})
    return pd.DataFrame(rows)


def drift_folds(df: pd.DataFrame, n_folds: int = 5):
    """(y, object folds, the median truth date, the by-time fold split there) of ``drift_rows``:
    the by-object k-fold and the train-before / test-after split every candidate is scored on."""
    from leonid_core.drag.correction_fit import object_folds
    from leonid_core.drag.correction_fit import time_folds as split_by_time

    y = df["y"].to_numpy()
    split = float(np.sort(df["truth_mjd"])[len(df) // 2])
    return y, object_folds(len(df), n_folds), split, split_by_time(df["truth_mjd"], df["start_mjd"], [split])[0]
