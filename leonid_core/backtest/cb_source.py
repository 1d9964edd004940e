"""Where a prediction's ballistic coefficient comes from (pure; no I/O).

``tle``     (default) C_B estimated from the object's own element sets
            (:mod:`leonid_core.drag.filtering`, the window the scenario defines).
``discos``  the catalog value the DRAMA / DAS users of the whitepaper's "Comparison against
            other Lifetime Tools" take: ``C_B = 2.2 * xSectAvg / mass`` [m^2/kg] from an ESA
            DISCOS object table (:func:`leonid_core.catalog.discos.load_discos_cb`), the same
            for every scenario; objects without a usable mass and average cross-section have
            no such C_B and are excluded with that reason.

A catalog C_B is wrapped into a :class:`~leonid_core.drag.filtering.CbEstimate` (no pairs,
no window, sigma unknown) so the propagation and the predictions table are the same code
path for both sources.
"""

from __future__ import annotations

import math

from leonid_core.drag.filtering import CbEstimate

CB_SOURCES = ("tle", "discos")
#: density model a catalog C_B is propagated against: plain NRLMSISE-00 (``seed``), as DRAMA does
#: with it -- a catalog C_B is a physical Cd A / m; the solar-activity density correction belongs
#: to C_B estimated against that corrected density, whatever ``--cb-method`` the TLE runs use
CATALOG_CB_METHOD = "seed"
DEFAULT_CB_SOURCE = "tle"
#: label of the catalog rows in reports (Table 2)
CB_SOURCE_LABELS = {"tle": "TLE C_B (estimated from element sets)",
                    "discos": "catalog C_B (DISCOS, Cd 2.2)"}


def check_cb_source(cb_source: str) -> str:
    """``cb_source`` if known, else ValueError naming the choices."""
    if cb_source not in CB_SOURCES:
        raise ValueError(f"unknown C_B source {cb_source!r}; choose from {', '.join(CB_SOURCES)}")
    return cb_source


def catalog_cb_estimate(cb_m2_per_kg: float, at_mjd: float, object_id: str = "",
                        source: str = "discos") -> CbEstimate:
    """A fixed catalog C_B [m^2/kg] as a CbEstimate (ValueError if not finite and positive)."""
    cb = float(cb_m2_per_kg)
    if not (math.isfinite(cb) and cb > 0):
        raise ValueError(f"object {object_id}: {source} C_B must be finite and positive, got {cb_m2_per_kg!r}")
    nan = float("nan")
    return CbEstimate(
        cb_m2_per_kg=cb, cb_sigma_m2_per_kg=nan, n_pairs_used=0, n_pairs_rejected={}, converged=True,
        reason="", at_mjd=float(at_mjd), lookback_days=None, window_start_mjd=nan, segment_start_mjd=nan,
        n_level_steps=0, decay_snr=nan, sigma_sma_km=nan, process_scatter=nan, cb_bstar_m2_per_kg=nan,
        cb_instantaneous_median_m2_per_kg=nan, n_sets_in_window=0, object_id=str(object_id),
    )
