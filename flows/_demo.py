"""A small, real, cheap two-stage flow that exercises the artefact machinery end to end.

It is the reference for how stage flows are written (tests and the server/worker-kill
tests run it; it is not a ``leonid`` subcommand -- the module name starts with ``_``):

* stage ``demo-orbit`` (one artefact per orbit): for a circular orbit at ``altitude_km``
  the Keplerian period [min] and the J2 secular nodal rate [deg/day] over a grid of
  inclinations, as a Parquet table, plus a JSON summary. ``work_seconds`` adds wall time
  to mimic a costly object task (the worker-kill test needs tasks that last ~1-2 s).
  An altitude below 100 km is a domain error: the item is excluded with its reason.
* stage ``demo-total`` (one artefact): reads every orbit artefact through its key and
  tabulates the periods; its key depends on all upstream keys, so adding an orbit
  recomputes only that orbit and the total.

The flow body :func:`demo` takes an executor, so the same code runs under Prefect
(:func:`demo_flow`) and directly (``DirectExecutor``, i.e. ``--no-prefect``).
"""

from __future__ import annotations

import time

import numpy as np
import pandas as pd
from prefect import flow

from flows.runtime import DirectExecutor, PrefectExecutor, default_task_runner
from flows.stages import open_store
from leonid_core.store.artefact_store import ArtefactStore
from leonid_core.store.steps import RunCounter
from leonid_core.constants import J2, MU_EARTH_KM3_S2, R_EARTH_KM
from tasks.artefact_tasks import publish_stage_counts, stage_task

_INC_GRID_DEG = np.arange(0.0, 181.0, 15.0)


class DemoOrbitError(ValueError):
    """An orbit the demo refuses (below 100 km)."""


@stage_task("demo-orbit", code_version="demo-orbit-1", exclude_on=(DemoOrbitError,))
def demo_orbit(store: ArtefactStore, params: dict, upstream: dict) -> dict:
    """Period [min] and J2 nodal rate [deg/day] of a circular orbit (see module docstring)."""
    alt_km = float(params["altitude_km"])
    if alt_km < 100.0:
        raise DemoOrbitError(f"altitude {alt_km} km is below 100 km")
    if params.get("work_seconds", 0.0) > 0:
        time.sleep(float(params["work_seconds"]))
    a_km = R_EARTH_KM + alt_km
    n_rad_s = np.sqrt(MU_EARTH_KM3_S2 / a_km**3)
    inc = np.deg2rad(_INC_GRID_DEG)
    raan_rate = -1.5 * n_rad_s * J2 * (R_EARTH_KM / a_km) ** 2 * np.cos(inc)
    table = pd.DataFrame({
        "inc_deg": _INC_GRID_DEG,
        "period_min": np.full(inc.shape, 2 * np.pi / n_rad_s / 60.0),
        "raan_rate_deg_per_day": np.rad2deg(raan_rate) * 86400.0,
    })
    return {"orbit": table, "summary": {"altitude_km": alt_km, "a_km": a_km,
                                        "period_min": float(2 * np.pi / n_rad_s / 60.0)}}


@stage_task("demo-total", code_version="demo-total-1")
def demo_total(store: ArtefactStore, params: dict, upstream: dict) -> dict:
    """Table of altitude and period of every upstream orbit artefact."""
    rows = [store.read_json("demo-orbit", k, "summary") for k in upstream["orbits"]]
    return {"periods": pd.DataFrame(rows).sort_values("altitude_km", ignore_index=True)}


def demo(executor, artefacts: str | None, altitudes_km: list[float], work_seconds: float = 0.0,
         batch_size: int = 1) -> dict:
    """The demo pipeline on ``executor``; returns the run summary (stages, keys, excluded)."""
    store = open_store(artefacts)  # None: $LEONID_ARTEFACTS, else the per-user cache; debris cleaned
    counter = RunCounter(["demo-orbit", "demo-total"])
    items = [{"params": {"altitude_km": float(h), "work_seconds": float(work_seconds)},
              "item": f"{float(h):g}km"} for h in altitudes_km]
    orbits = executor.map_steps(demo_orbit, store, items, batch_size=batch_size, counter=counter,
                                progress_key="demo-orbit-progress")
    ok = sorted(r.key for r in orbits if r.ok)
    total = executor.map_steps(demo_total, store, [{"params": {}, "upstream": {"orbits": ok},
                                                    "item": "total"}], counter=counter)[0]
    summary = counter.summary()
    summary["keys"] = {"demo-orbit": [r.key for r in orbits], "demo-total": total.key}
    if executor.uses_prefect:
        publish_stage_counts(counter, key="demo-stage-counts")
    return summary


@flow(name="leonid-demo", task_runner=default_task_runner())
def demo_flow(altitudes_km: list[float], artefacts: str = "", work_seconds: float = 0.0,
              batch_size: int = 1) -> dict:
    """Seconds-long check of an installation: two tiny stages through the artefact store.

    Args:
        altitudes_km: Circular-orbit altitudes [km]; below 100 km an orbit is excluded with its reason.
        artefacts: Artefact store directory. Empty: $LEONID_ARTEFACTS, else the per-user cache folder.
        work_seconds: Extra wall time per orbit [s] (to mimic a costly task).
        batch_size: Orbits per task.
    """
    return demo(PrefectExecutor(), artefacts or None, altitudes_km, work_seconds, batch_size)


def demo_direct(altitudes_km: list[float], artefacts: str | None = None, work_seconds: float = 0.0,
                batch_size: int = 1) -> dict:
    """:func:`demo` without Prefect."""
    return demo(DirectExecutor(), artefacts, altitudes_km, work_seconds, batch_size)
