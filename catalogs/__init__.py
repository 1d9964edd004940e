"""Reference object lists and catalog filter definitions, shipped as data.

* ``whitepaper_934.csv`` -- the 934 NORAD ids of the whitepaper's test set (Appendix 1),
  columns ``norad_id`` and ``in_discos`` (the ``*`` flag: mass and area available in
  DISCOS; 591 of them).  :func:`load_whitepaper_934`.
* the whitepaper's eight selection filters with their thresholds live with the code that
  applies them (``leonid_core/data/whitepaper_filters.json``, leonid_core never imports this
  package); :func:`load_filter_definitions` is :func:`leonid_core.catalog.satcat.load_filter_definitions`.
"""

from __future__ import annotations

from importlib import resources

import pandas as pd

from leonid_core.catalog.satcat import FILTER_SETS, load_filter_definitions

__all__ = ["FILTER_SETS", "load_filter_definitions", "load_whitepaper_934"]


def load_whitepaper_934() -> pd.DataFrame:
    """The whitepaper's 934-object test set: ``norad_id`` (int64, unique, ascending) and
    ``in_discos`` (bool: the Appendix-1 ``*`` flag)."""
    with resources.files(__name__).joinpath("whitepaper_934.csv").open("r", encoding="utf-8") as fh:
        df = pd.read_csv(fh, dtype={"norad_id": "int64", "in_discos": "str"})
    flags = df["in_discos"].str.strip().str.lower()
    bad = ~flags.isin(["true", "false"])
    if bad.any():
        raise ValueError(f"whitepaper_934.csv: in_discos must be true/false, got {flags[bad].unique()[:5].tolist()}")
    df["in_discos"] = flags == "true"
    if df["norad_id"].duplicated().any():
        raise ValueError("whitepaper_934.csv: duplicated NORAD ids")
    return df
