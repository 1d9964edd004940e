"""Settings of the instantaneous C_B estimate: path sampling (:mod:`leonid_core.drag.estimation`)
and element-set screening (:mod:`leonid_core.drag.screening`)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class CbPairConfig:
    """Sampling and screening settings for :func:`leonid_core.drag.estimation.instantaneous_cb`
    (the rules are in that module's docstring)."""

    samples_per_orbit: int = 24
    #: samples per orbit for pairs whose first element set has mean eccentricity below
    #: ``near_circular_ecc``: the density along a near-circular orbit is smooth (no perigee
    #: peak), and 12 samples give the same C_B estimates as 48 to within the floor that 24
    #: already has (bench/cb_sampling_convergence.py: historical C_B estimate median 3.5e-5,
    #: 24 per orbit 4.7e-5, on 27 real objects); eccentric pairs keep ``samples_per_orbit``
    #: (with 12 their p99 pair error grew to 4.7e-3 from 5.9e-4). Set it equal to
    #: ``samples_per_orbit`` for one rule for all.
    samples_per_orbit_near_circular: int = 12
    #: eccentricity bound of that rule (the propagator's 12-node periodic quadrature uses the same)
    near_circular_ecc: float = 0.003
    max_orbits_per_pair: int = 24
    #: orbits per pair for pairs ending before ``coarse_before_mjd`` (instantaneous_cb)
    coarse_orbits_per_pair: int = 4
    min_interval_days: float = 0.5
    max_interval_days: float = 21.0
    #: plane-consistency threshold [deg] for element sets/pairs (mean-element noise is
    #: ~0.001 deg; 0.2 deg is > 50 sigma but far below the plane separation of
    #: objects from different launches)
    max_plane_change_deg: float = 0.2
    #: SMA spike: robust z (local MAD over +-``spike_window`` sets) and absolute floor
    spike_z: float = 8.0
    spike_floor_km: float = 0.1
    spike_window: int = 25
    spike_passes: int = 4
    #: "mean" (default, see module doc) or "osculating" (|r x v| from SGP4 at each epoch)
    momentum: str = "mean"
    #: geometry the density is sampled on: "sgp4" (default: SGP4 with drag zeroed, i.e.
    #: the osculating path incl. J2 short-period terms, whose orbit-mean radius lies
    #: ~4.6 km above the Brouwer mean a in LEO) or "mean_kepler" (the Keplerian ellipse
    #: of the mean elements, as a mean-element propagator sees it; for consistency
    #: studies with such a propagator)
    path: str = "sgp4"
    #: pairs per pymsis batch (memory bound: <= 576 samples per pair)
    chunk_pairs: int = 1500
