"""Latest element sets of flying objects: CelesTrak GP (and Space-Track gp_history when
credentials are configured) appended to a cached histories folder (``index.csv`` +
``histories/<norad_id>.tle``) that grows with every online run.

Offline (a network or HTTP failure) the cached folder is used as it is, with one note saying
so; with nothing cached for the objects a :class:`LatestElementsUnavailable` (a ValueError:
one clear line on the command line) names the failure.
"""

from __future__ import annotations

import datetime as dt
import logging
from pathlib import Path

import pandas as pd

from leonid_core.elements.report import IngestReport

log = logging.getLogger("leonid")


class LatestElementsUnavailable(ValueError):
    """No element sets can be had for the objects (offline and nothing cached)."""


def _append(root: Path, table: pd.DataFrame) -> set[int]:
    from leonid_core.io.atomic import atomic_write_text

    done = set()
    for nid, g in table.groupby("norad_id"):
        path = root / "histories" / f"{int(nid)}.tle"
        old = path.read_text() if path.exists() else ""
        new = "".join(f"{r.object_name or nid}\n{r.line1}\n{r.line2}\n" for r in g.itertuples() if r.line1 not in old)
        if new:
            atomic_write_text(path, old + new)
        done.add(int(nid))
    return done


def fetch_latest_element_sets(norad_ids, root: Path, *, history_days: float = 60.0,
                              notes: list[str] | None = None, spacetrack_credentials=None) -> Path:
    """Update ``root`` with the objects' latest element sets; returns ``root``.

    CelesTrak: the current GP set of each object. Space-Track (only when credentials are
    configured: ``spacetrack_credentials`` is a getter, e.g. ``flows.credentials.spacetrack_credentials``
    (environment, else a Prefect Secret); default the environment,
    :func:`leonid_core.io.spacetrack.credentials_from_env`): the ``gp_history`` of the last
    ``history_days``, so C_B has pairs on the first run. ``notes`` collects what happened
    (offline, objects without data, Space-Track not configured)."""
    from leonid_core.io.celestrak import CelesTrakError, fetch_gp_many

    notes = notes if notes is not None else []
    ids = sorted({int(i) for i in norad_ids})
    (root / "histories").mkdir(parents=True, exist_ok=True)
    offline = None
    try:
        table, report = fetch_gp_many(ids, fmt="tle")
        _append(root, table)
        for p in report.object_problems:
            notes.append(f"CelesTrak: {p}")
    except CelesTrakError as exc:
        offline = f"offline: CelesTrak unreachable ({exc})"
        notes.append(f"{offline}; using the cached element sets in {root}")
    try:
        from leonid_core.io.spacetrack import SpaceTrackCredentialsError, SpaceTrackSource, resolve_credentials

        resolve_credentials(spacetrack_credentials)  # configured? (read again by the source, never logged)
    except SpaceTrackCredentialsError:
        notes.append("Space-Track not used (credentials not configured)")
    else:
        end = dt.datetime.now(dt.timezone.utc).replace(tzinfo=None)
        try:
            with SpaceTrackSource(spacetrack_credentials) as st:
                table, _ = st.gp_history(ids, epoch_range=(end - dt.timedelta(days=history_days), end), fmt="json")
            _append(root, table)
        except Exception as exc:  # noqa: BLE001 - network/auth failures of the client: reported, cache used
            notes.append(f"Space-Track unreachable ({type(exc).__name__}: {exc}); using the cached element sets")
    have = [i for i in ids if (root / "histories" / f"{i}.tle").exists()]
    if not have:
        why = offline if offline else (notes[0] if notes else "nothing fetched")
        raise LatestElementsUnavailable(
            f"no element sets for the {len(ids)} requested object(s): {why}, and none cached in {root}; "
            "give --histories DIR with local element-set histories")
    # merged, not rewritten: an object missing from this reply keeps its earlier row and history
    _merge_index(root, [{"norad_id": i, "decay_date": "", "format": "3le",
                         "source": f"latest element sets {dt.date.today()}"} for i in have])
    missing = sorted(set(ids) - set(have))
    if missing:
        notes.append(f"{len(missing)} object(s) without any element set: {missing[:10]}{' ...' if len(missing) > 10 else ''}")
    for n in notes:
        log.warning("latest element sets: %s", n)
    return root


def fetch_spacetrack_histories(norad_ids, root: Path, *, source=None, spacetrack_credentials=None,
                               epoch_range=None) -> tuple[Path, IngestReport]:
    """Space-Track as the source of ingest: the objects' ``gp_history`` (all of it, or
    ``epoch_range`` (start, end) UTC) into a histories directory ``root`` that
    :func:`leonid_core.io.tle_store.ingest_histories_dir` reads.

    ``histories/<norad_id>.tle`` gets Space-Track's own TLE lines (element sets already in the
    file are kept, new ones appended, atomically); ``index.csv`` gets one row per object
    fetched (``decay_date`` from Space-Track's ``decay`` record of type Historical, else empty;
    ``source`` names Space-Track and the date), rows of other objects are kept. Raw replies
    are cached by the source (``gp_history`` is downloaded once, as Space-Track asks).
    ``source``: a :class:`~leonid_core.io.spacetrack.SpaceTrackSource` (default: one built with
    ``spacetrack_credentials``, a getter; default the environment). Returns ``(root, report)``;
    objects without any element set are in ``report.object_problems``."""
    from leonid_core.elements.report import ObjectProblem
    from leonid_core.io.spacetrack import SpaceTrackSource

    ids = sorted({int(i) for i in norad_ids})
    if not ids:
        raise ValueError("fetch_spacetrack_histories: no NORAD ids given")
    root = Path(root)
    (root / "histories").mkdir(parents=True, exist_ok=True)
    own = source is None
    st = SpaceTrackSource(spacetrack_credentials) if own else source
    try:
        table, report = st.gp_history(ids, epoch_range=epoch_range, fmt="json")
        decays = st.decay(ids)
    finally:
        if own:
            st.close()
    got = _append(root, table)
    hist = decays[decays["msg_type"] == "Historical"].drop_duplicates("norad_id") if len(decays) else decays
    decay_date = {int(r.norad_id): str(r.decay_epoch.date()) for r in hist.itertuples()}
    for nid in sorted(set(ids) - got):
        report.object_problems.append(ObjectProblem(nid, "spacetrack:gp_history", "Space-Track returned no element sets"))
    rows = [{"norad_id": i, "decay_date": decay_date.get(i, ""), "format": "3le",
             "source": f"spacetrack gp_history {dt.date.today()}"} for i in sorted(got)]
    _merge_index(root, rows)
    return root, report


def _merge_index(root: Path, rows: list[dict]) -> None:
    """Add/replace ``rows`` (by norad_id) in ``root/index.csv``, keeping every other row; atomic."""
    from leonid_core.io.atomic import atomic_write_text

    path = root / "index.csv"
    new = pd.DataFrame(rows, columns=["norad_id", "decay_date", "format", "source"])
    if path.exists():
        old = pd.read_csv(path, dtype=str, keep_default_na=False)
        old = old[~old["norad_id"].astype(int).isin(new["norad_id"])]
        new = pd.concat([old, new.astype(str)], ignore_index=True)
    new = new.sort_values("norad_id", key=lambda c: c.astype(int), kind="stable")
    atomic_write_text(path, new.to_csv(index=False))
