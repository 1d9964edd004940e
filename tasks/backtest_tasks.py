"""The pipeline's cached stage steps (thin: read upstream artefacts, call leonid_core, return tables).

Stages and their artefacts (one per object unless said otherwise):

``ingest``     the object's tidy TLE table (``tle.parquet``) + ingest report (``report.json``);
               key: the history file's content fingerprint and format.
``cb``         backtest set-up: truth, start state, causal instantaneous-C_B traces
               (``setup.json`` + four tables); key: ingest key, lead time, space-weather file.
``propagate``  the predictions of one object for one scenario / dispersion / number of
               cases (``predictions.parquet`` + ``cb.json``); key: cb key + those parameters.
``score``      per-object scores and the ensemble summary of one scenario / dispersion
               over all objects (``scores.parquet`` + ``summary.json``); key: the sorted
               propagate keys.

Code versions are hashes of the source of the leonid_core modules each stage runs (the
named ones and every leonid_core module they import, transitively), so a change of the
numerics invalidates exactly the stages it affects.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path

import pandas as pd

from leonid_core.store.artefact_store import ArtefactStore
from leonid_core.store.code_versions import code_version
from leonid_core.store.keys import file_fingerprint
from leonid_core.backtest.setup import ObjectExcluded
from tasks.artefact_tasks import is_transient_error, stage_task


# each stage's entry modules; what they import is included by code_version
INGEST_VERSION = code_version("leonid_core.io.tle_store")
CB_VERSION = code_version("leonid_core.backtest.setup")  # the set-up does not run the propagator
PROPAGATE_VERSION = code_version("leonid_core.backtest.predict", "leonid_core.backtest.cb_source")
SCORE_VERSION = code_version("leonid_core.backtest.report")


# --------------------------------------------------------------------------- inputs
@lru_cache(maxsize=4)
def _history(ref: str):
    """The space-weather history of a file path or of an input published to the store."""
    from leonid_core.spaceweather.celestrak_format import load_space_weather
    from leonid_core.store.inputs import local_input

    return load_space_weather(local_input(ref))


def msfc_archive(params: dict):
    """The MSFC archive for a task: the folders published with it (``params["msfc_archive"]``,
    remote stores) or this machine's default archive."""
    from leonid_core.io.msfc_files import default_archive

    refs = params.get("msfc_archive")
    return _published_archive(tuple(refs)) if refs else default_archive()


@lru_cache(maxsize=2)
def _published_archive(refs: tuple[str, ...]):
    from leonid_core.io.msfc_files import load_archive
    from leonid_core.store.inputs import local_input

    return load_archive([local_input(r) for r in refs])


def space_weather_params(path: Path | str | None = None) -> dict:
    """The space-weather file: ``space_weather_sha`` (its content fingerprint, part of the keys)
    and ``space_weather_file`` (its path, a non-key input: moving the file changes nothing)."""
    from leonid_core.io.spaceweather_files import space_weather_file

    path = space_weather_file(path)  # the one rule: explicit file, else newest of cache and packaged
    return {"space_weather_file": str(path.resolve()), "space_weather_sha": file_fingerprint(path)}


def split_sw(sw: dict, store: ArtefactStore | None = None) -> tuple[dict, dict]:
    """(key params, non-key inputs) of :func:`space_weather_params`; with a remote ``store``
    the file is published to it and the input is its URL (workers share no filesystem)."""
    ref = sw["space_weather_file"]
    if store is not None and not store.local:
        from leonid_core.store.inputs import publish_input

        ref = publish_input(store, ref)
    return {"space_weather_sha": sw["space_weather_sha"]}, {"space_weather_file": ref}


def msfc_inputs(store: ArtefactStore) -> dict:
    """Non-key inputs for steps that read the MSFC archive: none for a local store (workers use
    their default archive); for a remote store the archive folders published to it."""
    if store.local:
        return {}
    from leonid_core.io.msfc_files import archive_dirs
    from leonid_core.store.inputs import publish_dir

    return {"msfc_archive": [publish_dir(store, d) for d in archive_dirs()]}


def msfc_archive_sha() -> str:
    """Content id (16 hex) of the MSFC archive this machine reads (every issue file's name and
    bytes, packaged and downloaded): part of the predictive keys, so a newly downloaded or
    changed issue recomputes the predictive artefacts instead of reusing ones built without it."""
    import hashlib

    from leonid_core.io.msfc_files import archive_dirs

    h = hashlib.sha256()
    for d in archive_dirs():
        for f in sorted(p for p in d.iterdir() if p.is_file()):
            h.update(f"{f.name}\0{file_fingerprint(f)}\n".encode())
    return h.hexdigest()[:16]


# --------------------------------------------------------------------------- stages
@contextmanager
def excluding(norad_id: int, what: str) -> Iterator[None]:
    """An object whose ingest or set-up fails is an exclusion with its reason (the run goes
    on with the other objects), not a failed stage: any error of this object's own data or
    numerics becomes :class:`ObjectExcluded` naming the error. Transient errors (timeouts,
    dropped connections, busy I/O: :func:`tasks.artefact_tasks.is_transient_error`) and
    MemoryError stay failures, so they are retried and never cached as an exclusion."""
    try:
        yield
    except ObjectExcluded:
        raise
    except MemoryError:
        raise
    except Exception as exc:  # noqa: BLE001 - every other error is this object's problem
        if is_transient_error(exc):
            raise
        raise ObjectExcluded(norad_id, f"{what} failed: {type(exc).__name__}: {exc}") from exc


@stage_task("ingest", code_version=INGEST_VERSION, exclude_on=(ObjectExcluded,))
def ingest_object(store: ArtefactStore, params: dict, upstream: dict) -> dict:
    """Parse one history file (params: norad_id, format, sha of the content; input: path)."""
    from leonid_core.elements.history import parse_history_file
    from leonid_core.store.inputs import local_input

    nid = int(params["norad_id"])
    with excluding(nid, "ingest"):
        df, report = parse_history_file(local_input(params["path"]), params["format"], expected_norad_id=nid)
    if len(df) == 0:
        raise ObjectExcluded(nid, f"no valid element sets in {params['path']} ({report.summary(5)})")
    return {"tle": df, "report": report.to_dict(max_entries=200)}


@stage_task("cb", code_version=CB_VERSION, exclude_on=(ObjectExcluded,))
def prepare_cb(store: ArtefactStore, params: dict, upstream: dict) -> dict:
    """Truth, start state and C_B traces of one object (upstream: ingest)."""
    from leonid_core.backtest.setup import prepare_object, setup_to_artefact
    from leonid_core.spaceweather.history import historical_space_weather

    table = store.read_table("ingest", upstream["ingest"], "tle")
    sw = historical_space_weather(_history(params["space_weather_file"]))
    nid = int(params["norad_id"])
    with excluding(nid, "set-up"):
        setup = prepare_object(nid, table, params.get("decay_mjd"), sw, lead_days=float(params["lead_days"]))
        meta, tables = setup_to_artefact(setup)
    return {"setup": meta, **tables}


def load_setup(store: ArtefactStore, key: str):
    from leonid_core.backtest.setup import setup_from_artefact

    names = ("sets_to_start", "pairs_to_start", "sets_to_truth", "pairs_to_truth")
    return setup_from_artefact(store.read_json("cb", key, "setup"),
                               {n: store.read_table("cb", key, n) for n in names})


@stage_task("propagate", code_version=PROPAGATE_VERSION, exclude_on=(ObjectExcluded,))
def propagate_object(store: ArtefactStore, params: dict, upstream: dict) -> dict:
    """All dispersed cases of one object for one scenario (upstream: cb) -> predictions.

    ``params["cb_source"]`` (absent = ``tle``): ``discos`` propagates with the object's catalog
    C_B ``params["catalog_cb_m2_per_kg"]`` instead of the TLE estimate (part of the key)."""
    from leonid_core.backtest.cb_source import DEFAULT_CB_SOURCE, catalog_cb_estimate, check_cb_source
    from leonid_core.backtest.predict import predict_object
    setup = load_setup(store, upstream["cb"])
    cb_source = check_cb_source(params.get("cb_source", DEFAULT_CB_SOURCE))
    cb = None
    if cb_source != DEFAULT_CB_SOURCE:
        cb = catalog_cb_estimate(params["catalog_cb_m2_per_kg"], setup.start_mjd, str(setup.norad_id), cb_source)
    out = predict_object(setup, params["scenario"], float(params["dispersion"]), int(params["cases"]),
                         _history(params["space_weather_file"]),
                         archive=msfc_archive(params) if params["scenario"] == "predictive" else None,
                         lookback_days=float(params["lookback_days"]), cb=cb,
                         solar_forecast=params.get("solar_forecast", "msfc"),  # only predictive keys carry it
                         cb_method=params["cb_method"],
                         fluctuations=params.get("driver_fluctuations", "none"))  # absent: smooth
    return {"predictions": out.predictions.assign(cb_source=cb_source),
            "cb": {**out.cb.to_dict(), "cb_source": cb_source, "space_weather": out.space_weather}}


@stage_task("score", code_version=SCORE_VERSION)
def score_run(store: ArtefactStore, params: dict, upstream: dict) -> dict:
    """Scores of one scenario/dispersion over all objects (upstream: propagate keys)."""
    from leonid_core.backtest.report import score_predictions

    pred = pd.concat([store.read_table("propagate", k, "predictions") for k in upstream["propagate"]],
                     ignore_index=True)
    table, summary = score_predictions(pred, n_boot=int(params["n_boot"]))
    return {"scores": table, "summary": summary}
