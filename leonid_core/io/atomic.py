"""Atomic file writes (temporary file in the same folder + ``os.replace``): a reader or a
crash never leaves a half-written file under the final name.

The temporary file is created by :func:`tempfile.mkstemp`, which makes it mode 0600; it is
given the mode an ordinary ``open(path, "w")`` would create (0666 minus the umask, i.e.
0644 under the usual umask 022) before it is moved into place, so outputs are readable
like any other file the user writes (:func:`new_file_mode`, :func:`make_temp_file`).
"""

from __future__ import annotations

import io
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def _current_umask() -> int:
    try:  # Linux: read it without changing it (os.umask is process-wide and racy with threads)
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    old = os.umask(0o022)
    os.umask(old)
    return old


def new_file_mode() -> int:
    """Permission bits of a newly created ordinary file: 0o666 & ~umask (0o644 for umask 022)."""
    return 0o666 & ~_current_umask()


def make_temp_file(target: Path, suffix: str = ".tmp") -> tuple[int, str]:
    """``mkstemp`` next to ``target`` (hidden name), chmod'ed to :func:`new_file_mode`:
    ``(fd, path)``."""
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix, dir=target.parent)
    try:
        os.fchmod(fd, new_file_mode())
    except BaseException:
        os.close(fd)
        Path(tmp).unlink(missing_ok=True)
        raise
    return fd, tmp


@contextmanager
def atomic_output(path: str | Path, suffix: str = ".tmp") -> Iterator[Path]:
    """The one atomic writer: yields a temporary path next to ``path`` (hidden name, mode
    :func:`new_file_mode`; the folder is created if needed) for the caller to write -- and,
    e.g., check by parsing it. On a normal exit it is fsync'd and moved onto ``path`` with
    ``os.replace``; on an exception it is removed and ``path`` is left as it was."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = make_temp_file(path, suffix)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (:func:`atomic_output`)."""
    path = Path(path)
    with atomic_output(path) as tmp:
        tmp.write_bytes(data)
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_parquet(path: str | Path, df) -> Path:
    """A DataFrame as Parquet (pyarrow), atomically."""
    buf = io.BytesIO()
    df.to_parquet(buf, index=False)
    return atomic_write_bytes(path, buf.getvalue())
