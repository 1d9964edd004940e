"""The per-user cache folder shared by every download path (one rule for all).

``$LEONID_CACHE/<kind>`` if ``LEONID_CACHE`` is set, else
``$XDG_CACHE_HOME/leonid/<kind>`` (``~/.cache/leonid/<kind>`` when ``XDG_CACHE_HOME``
is unset). Nothing is created here.
"""

from __future__ import annotations

import os
from pathlib import Path


def cache_root() -> Path:
    root = os.environ.get("LEONID_CACHE")
    if root:
        return Path(root).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "leonid"


def cache_dir(kind: str) -> Path:
    """Cache folder for one kind of downloaded data, e.g. ``spaceweather``, ``msfc``."""
    return cache_root() / kind


def resolve_cache_dir(kind: str, override: str | os.PathLike | None = None) -> Path:
    """``override`` (a caller's explicit folder) if given, else :func:`cache_dir` of ``kind``."""
    return Path(override) if override is not None else cache_dir(kind)
