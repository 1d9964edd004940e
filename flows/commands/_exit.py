"""Exit statuses of the ``leonid`` command, defined once, and the exclusions line.

* 0 -- success: everything asked for was done;
* 1 -- data error (one line ``leonid CMD: error: ...``), including a run in which no object
  could be scored / forecast / ingested;
* 2 -- usage error (bad or inconsistent arguments);
* 4 -- completed with exclusions: the run finished, but N of its M objects were excluded
  (each with its stage and reason in ``exclusions.csv`` / the JSON); the line
  ``N of M objects excluded (see OUT/exclusions.csv)`` is printed. (3 stays what it already
  means for two commands: ``leonid cb`` not converged, ``leonid trigger --wait`` not finished.)
* 130 -- interrupted.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable, Mapping
from typing import Any

EXIT_OK = 0
EXIT_DATA = 1
EXIT_USAGE = 2
EXIT_EXCLUDED = 4
EXIT_INTERRUPTED = 130


def object_ids(excluded: Iterable[Mapping[str, Any]]) -> set:
    """The distinct objects of exclusion records (``norad_id``, else the item's NORAD id)."""
    out = set()
    for e in excluded:
        nid = e.get("norad_id", e.get("item"))
        head = str(nid).split(":")[0]
        out.add(int(head) if head.isdigit() else str(nid))
    return out


def exclusions_line(n_excluded: int, n_total: int, where: str) -> str:
    """``N of M objects excluded (see WHERE)``."""
    return f"{n_excluded} of {n_total} objects excluded (see {where})"


def exclusions_status(excluded: Iterable[Mapping[str, Any]], n_total: int, where: str, *, stream=None) -> int:
    """Print the exclusions line when there are exclusions and return 4 (else 0)."""
    ids = object_ids(excluded)
    if not ids:
        return EXIT_OK
    print(exclusions_line(len(ids), max(n_total, len(ids)), where), file=stream or sys.stdout)
    return EXIT_EXCLUDED
