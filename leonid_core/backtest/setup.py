"""The scenario-independent set-up of one object's backtest (the ``cb`` stage; pure domain).

1. TLE filters 6-8 of the whitepaper on the object's history (orbit regime at the
   first and last element set); object-type/RCS filters belong to catalog filtering.
2. Ground truth: the persistent 300 km crossing of the mean SMA altitude
   (:func:`leonid_core.backtest.truth.find_truth`; decay-date fallback when the history stops
   above 300 km).
3. Start state: the element set nearest before truth - ``lead_days`` (offset reported);
   its SGP4 (Brouwer) mean elements are the propagator's initial mean elements.
4. Instantaneous C_B over the history up to the start (causal: used for the estimated
   scenarios) and over the history up to the truth (perfect knowledge, and the
   manoeuvre check of the prediction year); each TLE pair is sampled once for both, pairs
   ending more than ``FULL_SAMPLING_DAYS`` before the start on fewer orbits. An object whose prediction year shows a
   manoeuvre (a mean-SMA raise beyond the TLE noise, :mod:`leonid_core.drag.filtering`) is
   excluded with that reason.

Every exclusion is raised as an :class:`ObjectExcluded` naming the object and the reason (the
stages record it in the run's exclusions); nothing is dropped silently. This module does not import the propagator: the set-up's code version
(part of its artefact keys) does not change when the propagator does.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from leonid_core.backtest.scenarios import DEFAULT_LEAD_DAYS
from leonid_core.backtest.truth import TruthResult, find_truth, start_state_index
from leonid_core.catalog.satcat import apply_tle_filters
from leonid_core.constants import DEORBIT_ALTITUDE_KM
from leonid_core.drag.estimation import InstantaneousCb, instantaneous_cb
from leonid_core.drag.filtering import REASON_MANOEUVRE, flag_pairs
from leonid_core.dynamics.mean_elements import MeanElements
from leonid_core.errors import LeonidError
from leonid_core.jsonable import to_jsonable
from leonid_core.spaceweather.source import SpaceWeatherCoverageError, SpaceWeatherSource
from leonid_core.timeutil import mjd_to_iso


#: TLE pairs ending within this many days before the start (and every pair after it) are sampled
#: on up to ``CbPairConfig.max_orbits_per_pair`` orbits; older pairs on ``coarse_orbits_per_pair``:
#: they enter a start's C_B only through the noise / process-scatter levels of the filter, unless a
#: C_B window (``lookback_days``) reaches further back than this
FULL_SAMPLING_DAYS = 365.0


class ObjectExcluded(LeonidError):
    """An object cannot be backtested; ``reason`` says why (reported, never silent)."""

    def __init__(self, norad_id: int, reason: str):
        super().__init__(f"object {norad_id}: {reason}")
        self.norad_id = int(norad_id)
        self.reason = reason


@dataclass
class ObjectSetup:
    """Scenario-independent backtest inputs of one object (times UTC MJD)."""

    norad_id: int
    truth: TruthResult
    start_index: int
    start_offset_days: float
    start_mjd: float
    elements: MeanElements
    inst_to_start: InstantaneousCb
    inst_to_truth: InstantaneousCb
    decay_mjd: float = float("nan")
    notes: dict = field(default_factory=dict)

    @property
    def truth_mjd(self) -> float:
        return float(self.truth.truth_mjd)

    @property
    def remaining_days(self) -> float:
        return self.truth_mjd - self.start_mjd


def mean_elements_from_row(row) -> MeanElements:
    """A tidy TLE row (see :mod:`leonid_core.elements.tidy`) -> the propagator's mean elements.

    Uses SGP4's (Brouwer, un-Kozai'd) mean semi-major axis ``sma_km`` and the TLE's mean
    e, i, RAAN, argument of perigee: the same definition of "mean SMA" as the truth.
    """
    return MeanElements(
        a_km=float(row["sma_km"]),
        e=float(row["eccentricity"]),
        inc_rad=np.deg2rad(float(row["inclination_deg"])),
        raan_rad=np.deg2rad(float(row["raan_deg"])),
        argp_rad=np.deg2rad(float(row["argp_deg"])),
    )


def prepare_object(
    norad_id: int,
    table: pd.DataFrame,
    decay_mjd: float | None,
    space_weather: SpaceWeatherSource,
    *,
    lead_days: float = DEFAULT_LEAD_DAYS,
    threshold_km: float = DEORBIT_ALTITUDE_KM,
    check_manoeuvres: bool = True,
) -> ObjectSetup:
    """Steps 1-4 of the module docstring. Raises :class:`ObjectExcluded` with the reason."""
    norad_id = int(norad_id)
    if table is None or len(table) == 0:
        raise ObjectExcluded(norad_id, "no element sets")
    table = table.sort_values("epoch_mjd").reset_index(drop=True)
    filt = apply_tle_filters([norad_id], {norad_id: table})
    if norad_id not in filt.selected:
        failed = [f for f, ids in filt.removed.items() if norad_id in ids]
        desc = {s.filter: s.description for s in filt.steps}
        raise ObjectExcluded(norad_id, "failed TLE filter " + "; ".join(
            f"{f} (requires: {desc.get(f, '?')})" for f in failed))

    epoch = table["epoch_mjd"].to_numpy(float)
    try:
        truth = find_truth(epoch, table["sma_alt_km"].to_numpy(float), decay_mjd,
                           threshold_km=threshold_km, label=f"object {norad_id}")
    except ValueError as exc:
        raise ObjectExcluded(norad_id, f"no ground truth: {exc}") from None
    if truth.truth_mjd - lead_days < epoch[0]:
        raise ObjectExcluded(
            norad_id,
            f"history starts {mjd_to_iso(epoch[0])[:10]}, less than {lead_days:g} days before the "
            f"300 km crossing {mjd_to_iso(truth.truth_mjd)[:10]}",
        )
    idx, offset = start_state_index(epoch, truth.truth_mjd, lead_days)
    start_mjd = float(epoch[idx])

    before_start = table.iloc[: idx + 1]
    to_truth = table[table["epoch_mjd"] <= truth.truth_mjd]
    # the pairs before the start are the same in both histories: sampled once (pair_cache;
    # a pair's physics depends only on its two element sets, so the start's C_B is unchanged);
    # pairs ending more than FULL_SAMPLING_DAYS before the start on fewer orbits (coarse_before_mjd)
    pair_cache: dict = {}
    coarse = start_mjd - FULL_SAMPLING_DAYS
    try:
        inst_start = instantaneous_cb(before_start["line1"], before_start["line2"], space_weather,
                                      epoch_mjd=before_start["epoch_mjd"].to_numpy(float),
                                      object_id=str(norad_id), pair_cache=pair_cache, coarse_before_mjd=coarse)
        inst_truth = instantaneous_cb(to_truth["line1"], to_truth["line2"], space_weather,
                                      epoch_mjd=to_truth["epoch_mjd"].to_numpy(float),
                                      object_id=str(norad_id), pair_cache=pair_cache, coarse_before_mjd=coarse)
    except SpaceWeatherCoverageError as exc:
        raise ObjectExcluded(norad_id, f"space weather: {exc}") from None

    setup = ObjectSetup(
        norad_id=norad_id, truth=truth, start_index=int(idx), start_offset_days=float(offset),
        start_mjd=start_mjd, elements=mean_elements_from_row(table.iloc[idx]),
        inst_to_start=inst_start, inst_to_truth=inst_truth,
        decay_mjd=float("nan") if decay_mjd is None else float(decay_mjd),
        notes={"truth_method": truth.method},
    )
    if check_manoeuvres:
        flagged = flag_pairs(inst_truth, at_mjd=truth.truth_mjd)
        year = flagged[(flagged["t2_mjd"] > start_mjd) & (flagged["t1_mjd"] < truth.truth_mjd)]
        man = year[year["filter_reason"] == REASON_MANOEUVRE] if "filter_reason" in year else year.iloc[:0]
        if len(man):
            raise ObjectExcluded(
                norad_id,
                f"manoeuvre in the prediction year: {len(man)} mean-SMA raise(s) beyond the TLE "
                f"noise, first {mjd_to_iso(float(man['t1_mjd'].iloc[0]))[:10]}",
            )
    return setup


# --------------------------------------------------------------------------- serialisation
def setup_to_artefact(setup: ObjectSetup) -> tuple[dict, dict[str, pd.DataFrame]]:
    """An ObjectSetup as (JSON-ready meta, {name: table}) for the artefact store."""
    import dataclasses

    truth = {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
             for k, v in dataclasses.asdict(setup.truth).items()}
    el = setup.elements
    meta = {
        "norad_id": setup.norad_id,
        "truth": truth,
        "start_index": setup.start_index,
        "start_offset_days": setup.start_offset_days,
        "start_mjd": setup.start_mjd,
        "elements": {"a_km": float(el.a_km), "e": float(el.e), "inc_rad": float(el.inc_rad),
                     "raan_rad": float(el.raan_rad), "argp_rad": float(el.argp_rad)},
        "decay_mjd": None if not np.isfinite(setup.decay_mjd) else setup.decay_mjd,
        "notes": setup.notes,
        "counts_to_start": to_jsonable(setup.inst_to_start.counts, "counts_to_start"),
        "counts_to_truth": to_jsonable(setup.inst_to_truth.counts, "counts_to_truth"),
    }
    tables = {
        "sets_to_start": setup.inst_to_start.sets, "pairs_to_start": setup.inst_to_start.pairs,
        "sets_to_truth": setup.inst_to_truth.sets, "pairs_to_truth": setup.inst_to_truth.pairs,
    }
    return meta, tables


def setup_from_artefact(meta: dict, tables: dict[str, pd.DataFrame]) -> ObjectSetup:
    t = {k: (float("nan") if v is None else v) for k, v in meta["truth"].items()}
    nid = str(meta["norad_id"])
    return ObjectSetup(
        norad_id=int(meta["norad_id"]),
        truth=TruthResult(**t),
        start_index=int(meta["start_index"]),
        start_offset_days=float(meta["start_offset_days"]),
        start_mjd=float(meta["start_mjd"]),
        elements=MeanElements(**meta["elements"]),
        inst_to_start=InstantaneousCb(tables["sets_to_start"], tables["pairs_to_start"],
                                      dict(meta["counts_to_start"]), nid),
        inst_to_truth=InstantaneousCb(tables["sets_to_truth"], tables["pairs_to_truth"],
                                      dict(meta["counts_to_truth"]), nid),
        decay_mjd=float("nan") if meta.get("decay_mjd") is None else float(meta["decay_mjd"]),
        notes=dict(meta.get("notes", {})),
    )

