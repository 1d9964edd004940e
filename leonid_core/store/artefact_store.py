"""Content-addressed artefact store: every stage output, keyed by what produced it.

Layout
------
``<root>/<stage>/<key>/`` holds one artefact: readable files (Parquet for tables,
JSON for summaries) and a ``meta.json`` describing it::

    {"stage": "propagate", "key": "3f9c0a1b2c3d4e5f", "params": {...},
     "code_version": "propagate-3", "upstream": {"cb": "91ab..."},
     "created_utc": "2026-01-02T03:04:05Z", "leonid_version": "0.1.0",
     "files": {"cases": {"file": "cases.parquet", "kind": "table", "rows": 21,
                         "bytes": 4096}, ...}}

An artefact **exists iff** ``<root>/<stage>/<key>/meta.json`` exists.

Keys are :func:`leonid_core.store.keys.make_key`.

Atomicity and concurrency
-------------------------
Files are written into a private temporary directory ``<root>/.tmp/<stage>.<key>.<host>.<pid>.<rand>``
on the same filesystem, flushed and fsynced, ``meta.json`` last; then the whole
directory is renamed to ``<root>/<stage>/<key>``. ``rename`` of a directory onto an
existing non-empty one fails, so when two workers compute the same key the first
rename wins and the second discards its copy (both report the same key; the loser
reports ``computed=False``). An exception inside :meth:`ArtefactStore.writer`
discards the temporary directory; a killed process leaves only a temporary
directory, which is ignored by every reader and removed by :meth:`ArtefactStore.clean_temp`
(automatically for dead processes on this host, or by age).
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import enum
import errno
import json
import math
import os
import pathlib
import re
import secrets
import shutil
import socket
import threading
import time
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np

from leonid_core.store.keys import (
    KEY_HEX_DIGITS,
    KEY_RE,
    canonical,
    make_key,
    validate_key,
    validate_stage,
)

__all__ = [
    "ARTEFACTS_ENV",
    "ArtefactNotFoundError",
    "ArtefactStore",
    "ArtefactWriter",
    "default_root",
]

#: environment variable naming the default artefact root
ARTEFACTS_ENV = "LEONID_ARTEFACTS"
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,127}$")
_TMP_DIR = ".tmp"
_META = "meta.json"


class ArtefactNotFoundError(FileNotFoundError):
    """The requested artefact (or a file inside it) does not exist in the store."""


def default_root() -> pathlib.Path:
    """``$LEONID_ARTEFACTS`` if set, else ``platformdirs.user_cache_dir("leonid")/artefacts``."""
    env = os.environ.get(ARTEFACTS_ENV)
    if env:
        return pathlib.Path(env).expanduser()
    import platformdirs

    return pathlib.Path(platformdirs.user_cache_dir("leonid")) / "artefacts"


# --------------------------------------------------------------------------- JSON files
def _jsonable(value: Any, where: str) -> Any:
    """Convert numpy/paths/dates for JSON output; non-finite floats are an error."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, np.integer)) and not isinstance(value, np.bool_):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (float, np.floating)):
        x = float(value)
        if not math.isfinite(x):
            raise ValueError(
                f"{where}: non-finite float {x!r} cannot be written as JSON; "
                "write None (null) with an explicit status field instead"
            )
        return x
    if isinstance(value, pathlib.PurePath):
        return value.as_posix()
    if isinstance(value, (_dt.datetime, _dt.date)):
        return value.isoformat()
    if isinstance(value, np.datetime64):
        return str(value)
    if isinstance(value, enum.Enum):
        return _jsonable(value.value, where)
    if isinstance(value, np.ndarray):
        return [_jsonable(v, f"{where}[{i}]") for i, v in enumerate(value.tolist())]
    if isinstance(value, Mapping):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise TypeError(f"{where}: JSON object key {k!r} is not a str")
            out[k] = _jsonable(v, f"{where}.{k}")
        return out
    if isinstance(value, (list, tuple)):
        return [_jsonable(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _jsonable(dataclasses.asdict(value), where)
    raise TypeError(f"{where}: cannot write a {type(value).__qualname__} as JSON")


def _write_bytes_durable(path: pathlib.Path, data: bytes) -> None:
    with open(path, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


def _fsync_dir(path: pathlib.Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


# --------------------------------------------------------------------------- store
class ArtefactWriter:
    """Collects the files of one artefact in a private temporary directory.

    Obtain one from :meth:`ArtefactStore.writer` (a context manager that commits on a
    clean exit and discards on an exception) or :meth:`ArtefactStore.begin`.
    """

    def __init__(self, store: ArtefactStore, stage: str, key: str):
        self.store = store
        self.stage = stage
        self.key = key
        tmp_root = store.root / _TMP_DIR
        tmp_root.mkdir(parents=True, exist_ok=True)
        host = re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname())[:32] or "host"
        self.tmp_dir = tmp_root / f"{stage}.{key}.{host}.{os.getpid()}.{secrets.token_hex(4)}"
        self.tmp_dir.mkdir()
        self.files: dict[str, dict[str, Any]] = {}
        self.closed = False
        #: metadata committed by :meth:`ArtefactStore.writer` on a clean exit
        self.meta: dict[str, Any] = {}
        #: after commit: True if this writer created the artefact, False if another had
        self.won: bool | None = None

    def _target(self, name: str, suffix: str) -> pathlib.Path:
        if self.closed:
            raise RuntimeError(f"artefact {self.stage}/{self.key} is already committed or aborted")
        if not isinstance(name, str) or not _NAME_RE.match(name) or name == "meta":
            raise ValueError(f"artefact file name {name!r} must match {_NAME_RE.pattern} and not be 'meta'")
        if name in self.files:
            raise ValueError(f"artefact {self.stage}/{self.key}: file {name!r} written twice")
        return self.tmp_dir / f"{name}{suffix}"

    def write_table(self, name: str, df) -> None:
        """Write a pandas DataFrame as ``<name>.parquet`` (pyarrow; the index is kept
        when it is not a default RangeIndex)."""
        import pandas as pd

        if not isinstance(df, pd.DataFrame):
            raise TypeError(f"write_table({name!r}) expects a pandas DataFrame, got {type(df).__qualname__}")
        path = self._target(name, ".parquet")
        df.to_parquet(path, engine="pyarrow")
        with open(path, "rb+") as fh:
            os.fsync(fh.fileno())
        self.files[name] = {"file": path.name, "kind": "table", "rows": len(df),
                            "columns": [str(c) for c in df.columns], "bytes": path.stat().st_size}

    def write_json(self, name: str, obj: Any) -> None:
        """Write a JSON document ``<name>.json`` (indented, sorted keys; numpy scalars and
        arrays converted; non-finite floats are refused -- write null and a status)."""
        path = self._target(name, ".json")
        text = json.dumps(_jsonable(obj, f"{self.stage}/{self.key}/{name}.json"), indent=2,
                          sort_keys=True, allow_nan=False) + "\n"
        _write_bytes_durable(path, text.encode("utf-8"))
        self.files[name] = {"file": path.name, "kind": "json", "bytes": path.stat().st_size}

    def write(self, name: str, value: Any) -> None:
        """A DataFrame -> :meth:`write_table`; anything else -> :meth:`write_json`."""
        import pandas as pd

        if isinstance(value, pd.DataFrame):
            self.write_table(name, value)
        else:
            self.write_json(name, value)

    def commit(self, meta: Mapping[str, Any]) -> bool:
        """Write ``meta.json`` and rename the directory into place.

        Returns True when this writer's rename created the artefact, False when another
        writer had already committed the same key (this copy is then discarded).
        """
        if self.closed:
            raise RuntimeError(f"artefact {self.stage}/{self.key} is already committed or aborted")
        full = dict(meta)
        full.update(stage=self.stage, key=self.key, files=self.files)
        full.setdefault("created_utc", _dt.datetime.now(_dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"))
        canonical(full, f"{self.stage}/{self.key}/meta")  # credential guard on every entry
        text = json.dumps(_jsonable(full, f"{self.stage}/{self.key}/meta.json"), indent=2,
                          sort_keys=True, allow_nan=False) + "\n"
        _write_bytes_durable(self.tmp_dir / _META, text.encode("utf-8"))
        _fsync_dir(self.tmp_dir)
        final = self.store.path(self.stage, self.key)
        final.parent.mkdir(parents=True, exist_ok=True)
        self.closed = True
        for attempt in range(2):
            try:
                os.rename(self.tmp_dir, final)
            except OSError as exc:
                if exc.errno not in (errno.ENOTEMPTY, errno.EEXIST, errno.EACCES, errno.EPERM):
                    shutil.rmtree(self.tmp_dir, ignore_errors=True)
                    raise
                if (final / _META).is_file() or attempt == 1:
                    # another writer won (or the target cannot be replaced): discard ours
                    shutil.rmtree(self.tmp_dir, ignore_errors=True)
                    if not (final / _META).is_file():
                        raise
                    self.won = False
                    return False
                # a directory without meta.json is not an artefact (debris): move it aside
                debris = self.store.root / _TMP_DIR / f"debris.{self.stage}.{self.key}.{secrets.token_hex(4)}"
                with contextlib.suppress(OSError):
                    os.rename(final, debris)
                    shutil.rmtree(debris, ignore_errors=True)
            else:
                _fsync_dir(final.parent)
                self.won = True
                return True
        raise AssertionError("unreachable")  # pragma: no cover

    def abort(self) -> None:
        """Discard everything written so far (idempotent)."""
        self.closed = True
        shutil.rmtree(self.tmp_dir, ignore_errors=True)


class ArtefactStore:
    """An artefact store rooted at ``root`` (default :func:`default_root`).

    The store object holds only its root path: it pickles cheaply to Dask workers.
    """

    def __init__(self, root: str | os.PathLike | None = None):
        self.root = pathlib.Path(root).expanduser() if root is not None else default_root()
        self.root = self.root.absolute()
        self._pending: dict[tuple[str, str, int], ArtefactWriter] = {}
        self._lock = threading.Lock()

    def __repr__(self) -> str:
        return f"ArtefactStore({str(self.root)!r})"

    def __reduce__(self):
        return (ArtefactStore, (str(self.root),))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, ArtefactStore) and other.root == self.root

    def __hash__(self) -> int:
        return hash(self.root)

    # keys and paths ------------------------------------------------------------------
    @staticmethod
    def key(stage: str, params: Mapping[str, Any], code_version: str,
            upstream: Mapping[str, str | list[str]] | None = None) -> str:
        """See :func:`make_key`."""
        return make_key(stage, params, code_version, upstream)

    def path(self, stage: str, key: str) -> pathlib.Path:
        """Final directory of artefact ``stage/key`` (whether or not it exists)."""
        validate_stage(stage)
        validate_key(key)
        return self.root / stage / key

    def exists(self, stage: str, key: str) -> bool:
        """True iff the artefact is committed (its meta.json is in the final location)."""
        return (self.path(stage, key) / _META).is_file()

    def keys(self, stage: str) -> list[str]:
        """Committed keys of ``stage``, sorted."""
        validate_stage(stage)
        d = self.root / stage
        if not d.is_dir():
            return []
        return sorted(p.name for p in d.iterdir() if KEY_RE.match(p.name) and (p / _META).is_file())

    # writing -------------------------------------------------------------------------
    @contextlib.contextmanager
    def writer(self, stage: str, key: str, meta: Mapping[str, Any] | None = None
               ) -> Iterator[ArtefactWriter]:
        """Context manager: write files with the yielded writer; on a clean exit the
        artefact is committed with ``meta`` (plus stage/key/files); on an exception
        nothing is committed and the temporary files are removed.

        ``meta`` may be updated inside the block through ``writer.meta`` (a dict).
        After the block, ``writer.won`` says whether this writer created the artefact.
        """
        self.path(stage, key)  # validates
        w = ArtefactWriter(self, stage, key)
        w.meta = dict(meta or {})
        try:
            yield w
        except BaseException:
            w.abort()
            raise
        if not w.closed:
            w.commit(w.meta)

    def begin(self, stage: str, key: str) -> ArtefactWriter:
        """Start writing an artefact explicitly (call ``commit(meta)`` or ``abort()``)."""
        self.path(stage, key)
        return ArtefactWriter(self, stage, key)

    def _pending_writer(self, stage: str, key: str) -> ArtefactWriter:
        ident = (stage, key, threading.get_ident())
        with self._lock:
            w = self._pending.get(ident)
            if w is None or w.closed:
                w = self._pending[ident] = self.begin(stage, key)
            return w

    def write_table(self, stage: str, key: str, name: str, df) -> None:
        """Stage a table into the pending (uncommitted) artefact of this thread."""
        self._pending_writer(stage, key).write_table(name, df)

    def write_json(self, stage: str, key: str, name: str, obj: Any) -> None:
        """Stage a JSON document into the pending (uncommitted) artefact of this thread."""
        self._pending_writer(stage, key).write_json(name, obj)

    def commit(self, stage: str, key: str, meta: Mapping[str, Any]) -> bool:
        """Commit this thread's pending artefact ``stage/key`` (see :meth:`ArtefactWriter.commit`)."""
        with self._lock:
            w = self._pending.pop((stage, key, threading.get_ident()), None)
        if w is None:
            w = self.begin(stage, key)  # an artefact with only meta.json
        return w.commit(meta)

    def abort(self, stage: str, key: str) -> None:
        """Discard this thread's pending artefact ``stage/key``, if any."""
        with self._lock:
            w = self._pending.pop((stage, key, threading.get_ident()), None)
        if w is not None:
            w.abort()

    # reading -------------------------------------------------------------------------
    def read_meta(self, stage: str, key: str) -> dict[str, Any]:
        """The artefact's meta.json; ArtefactNotFoundError if it is not committed."""
        p = self.path(stage, key) / _META
        try:
            return json.loads(p.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise ArtefactNotFoundError(f"no artefact {stage}/{key} in {self.root}") from None

    def _file(self, stage: str, key: str, name: str, kind: str) -> pathlib.Path:
        meta = self.read_meta(stage, key)
        entry = meta.get("files", {}).get(name)
        if entry is None or entry.get("kind") != kind:
            have = ", ".join(f"{n} ({e.get('kind')})" for n, e in meta.get("files", {}).items()) or "none"
            raise ArtefactNotFoundError(f"artefact {stage}/{key} has no {kind} {name!r}; it has: {have}")
        return self.path(stage, key) / entry["file"]

    def read_table(self, stage: str, key: str, name: str):
        """Read table ``name`` of a committed artefact as a pandas DataFrame."""
        import pandas as pd

        return pd.read_parquet(self._file(stage, key, name, "table"), engine="pyarrow")

    def read_json(self, stage: str, key: str, name: str) -> Any:
        """Read JSON document ``name`` of a committed artefact."""
        return json.loads(self._file(stage, key, name, "json").read_text(encoding="utf-8"))

    # run summaries -------------------------------------------------------------------
    def write_run_summary(self, run_name: str, summary: Mapping[str, Any]) -> pathlib.Path:
        """Write a run's ``summary.json`` (e.g. ``RunCounter.summary()`` plus results) to
        ``<root>/runs/<UTC yyyymmddTHHMMSSZ>-<run_name>-<4 hex>/summary.json`` atomically;
        returns the path. Runs are records, not cached artefacts: every run writes one."""
        validate_stage(run_name)
        stamp = _dt.datetime.now(_dt.UTC).strftime("%Y%m%dT%H%M%SZ")
        final = self.root / "runs" / f"{stamp}-{run_name}-{secrets.token_hex(2)}"
        w = ArtefactWriter(self, "runs", "0" * KEY_HEX_DIGITS)
        try:
            w.write_json("summary", summary)
            final.parent.mkdir(parents=True, exist_ok=True)
            os.rename(w.tmp_dir, final)
        finally:
            w.abort()  # no-op after the rename
        return final / "summary.json"

    # housekeeping --------------------------------------------------------------------
    def clean_temp(self, older_than_s: float = 24 * 3600.0) -> int:
        """Remove temporary directories left by crashed writers; return how many.

        A temporary directory is removed when its writer process (same host) is no
        longer alive, or when it is older than ``older_than_s`` (other hosts sharing
        the store). Live writers' directories are kept.
        """
        tmp_root = self.root / _TMP_DIR
        if not tmp_root.is_dir():
            return 0
        host = re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname())[:32] or "host"
        now = time.time()
        removed = 0
        for d in tmp_root.iterdir():
            parts = d.name.split(".")
            stale = False
            if len(parts) == 5 and parts[2] == host and parts[3].isdigit():
                stale = not _pid_alive(int(parts[3]))
            try:
                stale = stale or (now - d.stat().st_mtime) > older_than_s
            except FileNotFoundError:
                continue
            if stale:
                shutil.rmtree(d, ignore_errors=True)
                removed += 1
        return removed

