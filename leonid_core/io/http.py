"""The one HTTP contract of every download (CelesTrak GP, CelesTrak space weather, NASA MSFC).

An *opener* is ``opener(url, timeout_s) -> bytes``: the whole body of a successful reply.
Failures raise :class:`DownloadError` (an :class:`OSError` naming the URL; ``status`` is the
HTTP status code, or None for a network error). The default opener is :func:`http_get`
(stdlib :mod:`urllib`, which also serves ``file://`` URLs); tests and proxies pass their own.
Space-Track is the exception: it needs a logged-in, rate-limited session and goes through
the ``spacetrack`` client (:mod:`leonid_core.io.spacetrack`).
"""

from __future__ import annotations

import urllib.error
import urllib.request
from collections.abc import Callable

__all__ = ["DEFAULT_TIMEOUT_S", "USER_AGENT", "DownloadError", "Opener", "http_get"]

#: opener(url, timeout_s) -> body bytes; raises DownloadError (or any OSError)
Opener = Callable[[str, float], bytes]

DEFAULT_TIMEOUT_S = 60.0
USER_AGENT = "leonid-lifetime-pipeline/0.1 (python-urllib; caches its downloads)"


class DownloadError(OSError):
    """A download failed; the message names the URL, ``status`` is the HTTP code (or None)."""

    def __init__(self, url: str, reason: str, status: int | None = None):
        super().__init__(f"{url}: {reason}")
        self.url = url
        self.status = status


def http_get(url: str, timeout_s: float = DEFAULT_TIMEOUT_S, *, max_bytes: int | None = None) -> bytes:
    """GET ``url`` (timeout ``timeout_s`` seconds); at most ``max_bytes`` are accepted.

    HTTP errors raise :class:`DownloadError` with ``status``; network errors and a reply
    larger than ``max_bytes`` raise it with ``status=None``.
    """
    req = urllib.request.Request(url, headers={"User-Agent": USER_AGENT})
    try:
        with urllib.request.urlopen(req, timeout=timeout_s) as resp:  # noqa: S310 (URLs built by the callers)
            data = resp.read() if max_bytes is None else resp.read(max_bytes + 1)
    except urllib.error.HTTPError as exc:
        raise DownloadError(url, f"HTTP {exc.code} {exc.reason}", exc.code) from exc
    except (urllib.error.URLError, TimeoutError, OSError) as exc:
        raise DownloadError(url, f"download failed ({exc})") from exc
    if max_bytes is not None and len(data) > max_bytes:
        raise DownloadError(url, f"reply larger than {max_bytes} bytes")
    return data
