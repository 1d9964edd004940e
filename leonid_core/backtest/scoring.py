"""Scores for dispersed deorbit predictions (whitepaper "Validation Approach / Scoring").

All times are UTC MJD float days; every error, CRPS and lifetime value is in **days**.
Rank percentiles are dimensionless in [0, 1].

Array convention: the ensemble of one object is the *last* axis. ``predicted_mjd`` has
shape ``(..., n)`` (``n`` cases: the nominal case and the dispersed cases, all treated
alike), ``truth_mjd`` has shape ``(...)`` (one true deorbit epoch per object) and every
per-object score has shape ``(...)``. A 1-D ``predicted_mjd`` is one object.

Rules (whitepaper):

* error ``e_i = x_i - y`` (predicted minus true deorbit epoch, i.e. the predicted minus the
  true remaining lifetime); positive means the object decayed *earlier* than predicted
  (the lifetime was over-predicted), the whitepaper's convention ("a median error of
  5-6 days ... we overestimate the lifetime by this much"). The issue's wording
  "truth - predicted" is read through this stated meaning of the sign.
* empirical CRPS ``(1/n) sum_i |x_i - y| - (1/(2 n^2)) sum_i sum_j |x_i - x_j|``; for a
  single case it equals the absolute error.
* rank percentile ``p = count{x_i <= y} / n``; ``p < 0.5`` means the ensemble predicted a
  longer life than reality.
* Cramér-von Mises of the m rank percentiles against U(0, 1):
  ``1/(12 m) + sum_k (p_(k) - (2k - 1)/(2 m))^2``.
* median error and CRPS (and rank percentile) of one object are bootstrapped: the n cases
  are resampled with replacement ``n_boot`` times and the scores averaged.

Censored cases (never deorbited within the propagation's maximum duration, reported by
the propagator as NaN): the scoring functions *refuse* NaN. Call
:func:`apply_censoring` first; it replaces each NaN by the censoring epoch
``c = start + max_duration`` (a lower bound on that case's true deorbit epoch) and counts
them. Provided ``c > y`` (checked), the censored scores are exact or bounded:

* rank percentile: exact (a censored case has ``x > c > y`` and is counted as above the
  truth either way);
* median error: exact while fewer than half of the cases are censored (censored cases stay
  the largest values, so the middle order statistics do not move); otherwise it is a lower
  bound on the true (larger) median error;
* CRPS: a *lower* bound of the CRPS of the uncensored ensemble (moving a case from
  ``x > c`` down to ``c > y`` brings the ensemble CDF closer to the step at ``y``), i.e. it is
  optimistic, which is why the number of censored cases is always reported with the scores.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np
import scipy.stats

from leonid_core.backtest.scenarios import DEFAULT_N_BOOT  # bootstrap resamples per object

#: The whitepaper's lead time: true remaining lifetime at the start state [days]
DEFAULT_REMAINING_LIFETIME_DAYS = 365.0


# --------------------------------------------------------------------------- helpers
def _ensemble(predicted_mjd, truth_mjd, *, name: str = "predicted_mjd") -> tuple[np.ndarray, np.ndarray]:
    """Validate and broadcast to ``x (..., n)``, ``y (...)``; NaN is an error (see module doc)."""
    x = np.asarray(predicted_mjd, dtype=float)
    y = np.asarray(truth_mjd, dtype=float)
    if x.ndim == 0:
        raise ValueError(f"{name} must have at least one case (last axis), got a scalar")
    if x.shape[-1] == 0:
        raise ValueError(f"{name} has no cases (last axis has length 0)")
    try:
        shape = np.broadcast_shapes(x.shape[:-1], y.shape)
    except ValueError as exc:
        raise ValueError(
            f"{name} shape {x.shape} (objects..., cases) does not match truth_mjd shape {y.shape} (objects...)"
        ) from exc
    x = np.broadcast_to(x, shape + x.shape[-1:])
    y = np.broadcast_to(y, shape)
    if np.isnan(x).any():
        bad = np.argwhere(np.isnan(x))[0]
        raise ValueError(
            f"{name} contains {int(np.isnan(x).sum())} NaN case(s) (first at index {tuple(int(i) for i in bad)}): "
            "censored cases (no deorbit within the maximum duration) must be replaced with "
            "apply_censoring(predicted, censor_mjd) before scoring"
        )
    if not np.isfinite(x).all():
        raise ValueError(f"{name} contains infinite values")
    if not np.isfinite(y).all():
        raise ValueError("truth_mjd contains NaN or infinite values")
    return x, y


def _as_rng(rng) -> np.random.Generator:
    """numpy Generator from a Generator, an int seed or None (fresh entropy)."""
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or isinstance(rng, (int, np.integer)):
        return np.random.default_rng(rng)
    raise TypeError(f"rng must be a numpy Generator, an int seed or None, got {type(rng).__name__}")


# --------------------------------------------------------------------------- censoring
@dataclass(frozen=True)
class CensoredPredictions:
    """Predictions with NaN (never deorbited) replaced by the censoring epoch.

    ``predicted_mjd`` (..., n) [MJD]; ``censored`` (..., n) bool mask of replaced cases;
    ``n_censored`` (...) int, censored cases per object.
    """

    predicted_mjd: np.ndarray
    censored: np.ndarray
    n_censored: np.ndarray


def apply_censoring(predicted_mjd, censor_mjd, truth_mjd=None) -> CensoredPredictions:
    """Replace NaN predictions by the censoring epoch and count them.

    ``censor_mjd`` (...) or scalar [MJD] is ``start_mjd + max_duration_days`` of the
    propagation: a NaN case did not reach the threshold before it, so ``censor_mjd`` is a
    lower bound on its deorbit epoch. Finite predictions later than ``censor_mjd`` are
    inconsistent and raise. If ``truth_mjd`` is given, ``censor_mjd <= truth_mjd`` for an
    object with a censored case raises, because then neither the rank percentile nor the
    CRPS of that object can be bounded (the maximum duration is too short to score it).
    """
    x = np.asarray(predicted_mjd, dtype=float)
    if x.ndim == 0:
        raise ValueError("predicted_mjd must have at least one case (last axis), got a scalar")
    c = np.broadcast_to(np.asarray(censor_mjd, dtype=float), x.shape[:-1])
    if not np.isfinite(c).all():
        raise ValueError("censor_mjd contains NaN or infinite values")
    mask = np.isnan(x)
    late = ~mask & (x > c[..., None] + 1e-9)
    if late.any():
        i = tuple(int(k) for k in np.argwhere(late)[0])
        raise ValueError(
            f"predicted_mjd at index {i} = {x[i]:.6f} is later than the censoring epoch "
            f"{c[i[:-1]]:.6f}: a finite prediction cannot exceed start + max_duration"
        )
    n_cens = mask.sum(axis=-1)
    if truth_mjd is not None:
        y = np.broadcast_to(np.asarray(truth_mjd, dtype=float), x.shape[:-1])
        bad = (n_cens > 0) & ~(c > y)
        if bad.any():
            i = tuple(int(k) for k in np.argwhere(bad)[0])
            raise ValueError(
                f"object at index {i} has {int(n_cens[i])} censored case(s) but its censoring epoch "
                f"{c[i]:.6f} is not after the truth {y[i]:.6f}: increase the maximum duration"
            )
    filled = np.where(mask, c[..., None], x)
    return CensoredPredictions(predicted_mjd=filled, censored=mask, n_censored=n_cens)


# --------------------------------------------------------------------------- per-object scores
def errors_days(predicted_mjd, truth_mjd) -> np.ndarray:
    """Prediction errors predicted - truth [days], shape (..., n). Positive = decayed earlier
    than predicted (lifetime over-predicted)."""
    x, y = _ensemble(predicted_mjd, truth_mjd)
    return x - y[..., None]


def crps_empirical(predicted_mjd, truth_mjd) -> np.ndarray:
    """Empirical CRPS [days], shape (...), exactly the whitepaper formula.

    ``(1/n) sum_i |x_i - y| - (1/(2 n^2)) sum_ij |x_i - x_j|``, with the double sum computed in
    O(n log n) from the sorted cases: ``sum_ij |x_i - x_j| = 2 sum_k (2k - n - 1) x_(k)``
    (k = 1..n). For n = 1 this is the absolute error ``|x - y|``.
    """
    x, y = _ensemble(predicted_mjd, truth_mjd)
    n = x.shape[-1]
    xs = np.sort(x, axis=-1)
    # centre on the truth to keep the weighted sum well conditioned (MJD ~ 6e4 days)
    d = xs - y[..., None]
    term1 = np.mean(np.abs(d), axis=-1)
    w = 2.0 * np.arange(1, n + 1) - n - 1  # sum(w) = 0, so the shift cancels
    spread = np.sum(w * d, axis=-1)  # = (1/2) sum_ij |x_i - x_j|
    return term1 - spread / n**2


def rank_percentile(predicted_mjd, truth_mjd) -> np.ndarray:
    """Rank percentile of the truth in the ensemble, count{x_i <= y} / n, shape (...)."""
    x, y = _ensemble(predicted_mjd, truth_mjd)
    return np.mean(x <= y[..., None], axis=-1)


def median_error_days(predicted_mjd, truth_mjd) -> np.ndarray:
    """Median of the errors predicted - truth [days], shape (...) (numpy median: mean of the
    two middle values for even n)."""
    return np.median(errors_days(predicted_mjd, truth_mjd), axis=-1)


@dataclass(frozen=True)
class BootstrapScores:
    """Bootstrap means over resamples of one object's cases; each array has shape (...).

    ``median_error_days`` [days], ``crps_days`` [days], ``rank_percentile`` [-], ``n_boot``.
    """

    median_error_days: np.ndarray
    crps_days: np.ndarray
    rank_percentile: np.ndarray
    n_boot: int


def bootstrap_scores(predicted_mjd, truth_mjd, n_boot: int = DEFAULT_N_BOOT, rng=None) -> BootstrapScores:
    """Bootstrapped median error, CRPS and rank percentile (whitepaper: 100 resamples).

    For each object the n cases are resampled with replacement ``n_boot`` times (indices
    drawn by ``rng.integers`` as one array of shape ``(..., n_boot, n)``); each score is
    computed per resample and averaged over the resamples. ``rng`` is a numpy Generator or
    an int seed: the same seed and the same input give identical results.
    """
    if int(n_boot) != n_boot or n_boot < 1:
        raise ValueError(f"n_boot must be a positive integer, got {n_boot!r}")
    n_boot = int(n_boot)
    x, y = _ensemble(predicted_mjd, truth_mjd)
    gen = _as_rng(rng)
    n = x.shape[-1]
    idx = gen.integers(0, n, size=x.shape[:-1] + (n_boot, n))
    xb = np.take_along_axis(np.broadcast_to(x[..., None, :], idx.shape), idx, axis=-1)
    yb = np.broadcast_to(y[..., None], xb.shape[:-1])
    return BootstrapScores(
        median_error_days=np.mean(median_error_days(xb, yb), axis=-1),
        crps_days=np.mean(crps_empirical(xb, yb), axis=-1),
        rank_percentile=np.mean(rank_percentile(xb, yb), axis=-1),
        n_boot=n_boot,
    )


@dataclass(frozen=True)
class ObjectScores:
    """Per-object scores for m objects (each array has shape (m,)).

    Bootstrapped (the primary metrics): ``crps_days``, ``median_error_days``,
    ``rank_percentile``. Raw (all cases, no resampling): ``crps_raw_days``,
    ``median_error_raw_days``, ``rank_percentile_raw``, ``nominal_error_days`` (case 0).
    ``truth_mjd``, ``start_mjd`` [MJD] (start may be None), ``n_cases`` per object and
    ``n_censored`` cases per object (see module doc for what censoring does to each score).
    """

    crps_days: np.ndarray
    median_error_days: np.ndarray
    rank_percentile: np.ndarray
    crps_raw_days: np.ndarray
    median_error_raw_days: np.ndarray
    rank_percentile_raw: np.ndarray
    nominal_error_days: np.ndarray
    truth_mjd: np.ndarray
    start_mjd: np.ndarray | None
    n_cases: int
    n_censored: np.ndarray
    n_boot: int

    def as_dict(self) -> dict[str, Any]:
        """Plain dict of the arrays (for a DataFrame: ``pandas.DataFrame(scores.as_dict())``)."""
        d = {k: v for k, v in asdict(self).items() if k not in ("n_cases", "n_boot")}
        if d["start_mjd"] is None:
            d.pop("start_mjd")
        d["n_cases"] = np.full(len(self.truth_mjd), self.n_cases)
        return d


def score_objects(
    predicted_mjd,
    truth_mjd,
    start_mjd=None,
    *,
    max_duration_days: float | None = None,
    n_boot: int = DEFAULT_N_BOOT,
    rng=None,
    bootstrap_seeds: Sequence[int] | None = None,
) -> ObjectScores:
    """Score m objects with n cases each: ``predicted_mjd`` (m, n) [MJD], case 0 = nominal.

    NaN predictions are censored at ``start_mjd + max_duration_days`` (both required if any
    case is NaN; see :func:`apply_censoring`). Bootstrap randomness: either one ``rng``
    (Generator or int seed) used for the objects in order, or ``bootstrap_seeds`` (m ints),
    one independent seed per object, which makes each object's scores independent of which
    other objects are scored with it (recommended; e.g. from
    :func:`leonid_core.backtest.dispersion.stable_seed`).
    """
    x = np.asarray(predicted_mjd, dtype=float)
    if x.ndim != 2:
        raise ValueError(f"predicted_mjd must have shape (objects, cases), got {x.shape}")
    m, n = x.shape
    y = np.asarray(truth_mjd, dtype=float).reshape(-1)
    if y.shape != (m,):
        raise ValueError(f"truth_mjd must have shape ({m},), got {np.shape(truth_mjd)}")
    s = None if start_mjd is None else np.asarray(start_mjd, dtype=float).reshape(-1)
    if s is not None and s.shape != (m,):
        raise ValueError(f"start_mjd must have shape ({m},), got {np.shape(start_mjd)}")
    if np.isnan(x).any():
        if s is None or max_duration_days is None:
            raise ValueError(
                f"{int(np.isnan(x).sum())} NaN (censored) predictions: pass start_mjd and max_duration_days "
                "so they can be censored at start + max_duration"
            )
        cp = apply_censoring(x, s + float(max_duration_days), y)
        x, n_cens = cp.predicted_mjd, cp.n_censored
    else:
        n_cens = np.zeros(m, dtype=int)
    if bootstrap_seeds is not None:
        seeds = list(bootstrap_seeds)
        if len(seeds) != m:
            raise ValueError(f"bootstrap_seeds has {len(seeds)} seeds for {m} objects")
        parts = [bootstrap_scores(x[k], y[k], n_boot, np.random.default_rng(int(seeds[k]))) for k in range(m)]
    else:
        gen = _as_rng(rng)
        parts = [bootstrap_scores(x[k], y[k], n_boot, gen) for k in range(m)]
    return ObjectScores(
        crps_days=np.array([float(p.crps_days) for p in parts]),
        median_error_days=np.array([float(p.median_error_days) for p in parts]),
        rank_percentile=np.array([float(p.rank_percentile) for p in parts]),
        crps_raw_days=crps_empirical(x, y),
        median_error_raw_days=median_error_days(x, y),
        rank_percentile_raw=rank_percentile(x, y),
        nominal_error_days=x[:, 0] - y,
        truth_mjd=y,
        start_mjd=s,
        n_cases=n,
        n_censored=np.asarray(n_cens, dtype=int),
        n_boot=int(n_boot),
    )


# --------------------------------------------------------------------------- ensemble scores
def _percentiles(percentiles) -> np.ndarray:
    p = np.asarray(percentiles, dtype=float).reshape(-1)
    if p.size == 0:
        raise ValueError("no rank percentiles given")
    if not np.isfinite(p).all() or (p < 0).any() or (p > 1).any():
        raise ValueError("rank percentiles must be finite and within [0, 1]")
    return p


def cramer_von_mises(percentiles) -> float:
    """Cramér-von Mises statistic of m rank percentiles against U(0, 1) [-].

    ``1/(12 m) + sum_k (p_(k) - (2k - 1)/(2 m))^2`` with p sorted ascending (the same as
    ``scipy.stats.cramervonmises(p, 'uniform').statistic``).
    """
    p = np.sort(_percentiles(percentiles))
    m = p.size
    k = np.arange(1, m + 1)
    return float(1.0 / (12.0 * m) + np.sum((p - (2.0 * k - 1.0) / (2.0 * m)) ** 2))


def calibration_ecdf(percentiles) -> tuple[np.ndarray, np.ndarray]:
    """Calibration curve: the ECDF of the rank percentiles (scipy.stats.ecdf).

    Returns ``(x, y)``: the distinct percentile values ascending and the fraction of objects
    with a percentile <= x. A calibrated ensemble lies on y = x.
    """
    res = scipy.stats.ecdf(_percentiles(percentiles))
    return np.asarray(res.cdf.quantiles, dtype=float), np.asarray(res.cdf.probabilities, dtype=float)


def percentile_histogram(percentiles, bins: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Histogram of the rank percentiles over [0, 1]: ``(counts (bins,), edges (bins+1,))``.

    Bins are equal-width and right-open except the last, which includes 1.0 (numpy rule).
    A calibrated ensemble has m/bins per bin.
    """
    counts, edges = np.histogram(_percentiles(percentiles), bins=int(bins), range=(0.0, 1.0))
    return counts, edges


@dataclass(frozen=True)
class EnsembleSummary:
    """Ensemble scores over the objects of one run (units in the names; JSON-ready).

    ``median_crps_days`` median of the per-object (bootstrapped) CRPS [days];
    ``median_crps_pct`` median of CRPS / true remaining lifetime [%];
    ``p90_crps_days`` 90th percentile CRPS (linear interpolation) [days];
    ``median_error_days`` median of the per-object median errors [days];
    ``cvm`` Cramér-von Mises of the rank percentiles [-]; ``n_objects``;
    ``n_censored_cases`` and ``n_objects_with_censored`` (censored = never deorbited).
    """

    median_crps_days: float
    median_crps_pct: float
    p90_crps_days: float
    median_error_days: float
    cvm: float
    n_objects: int
    n_censored_cases: int = 0
    n_objects_with_censored: int = 0
    remaining_lifetime: str = field(default="default_365_days")

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _get(scores, key):
    if isinstance(scores, Mapping):
        return scores.get(key)
    return getattr(scores, key, None)


def summarise(scores: ObjectScores | Mapping[str, Any], remaining_lifetime_days=None) -> EnsembleSummary:
    """Summarise per-object scores across objects (an :class:`ObjectScores` or a mapping with
    ``crps_days``, ``median_error_days``, ``rank_percentile`` and optionally ``truth_mjd``,
    ``start_mjd``, ``n_censored``).

    The CRPS percentage uses each object's true remaining lifetime: ``remaining_lifetime_days``
    if given (scalar or (m,)), else ``truth_mjd - start_mjd`` when both are present, else the
    whitepaper's 365 days. The field ``remaining_lifetime`` says which was used.
    """
    crps = np.asarray(_get(scores, "crps_days"), dtype=float).reshape(-1)
    med = np.asarray(_get(scores, "median_error_days"), dtype=float).reshape(-1)
    pct = np.asarray(_get(scores, "rank_percentile"), dtype=float).reshape(-1)
    m = crps.size
    if m == 0:
        raise ValueError("no objects to summarise")
    if med.size != m or pct.size != m:
        raise ValueError(f"score arrays differ in length: crps {m}, median error {med.size}, percentile {pct.size}")
    for name, a in (("crps_days", crps), ("median_error_days", med)):
        if not np.isfinite(a).all():
            raise ValueError(f"{name} contains NaN or infinite values")
    truth, start = _get(scores, "truth_mjd"), _get(scores, "start_mjd")
    if remaining_lifetime_days is not None:
        life = np.broadcast_to(np.asarray(remaining_lifetime_days, dtype=float), (m,))
        how = "given"
    elif truth is not None and start is not None:
        life = np.asarray(truth, dtype=float).reshape(-1) - np.asarray(start, dtype=float).reshape(-1)
        how = "truth_minus_start"
    else:
        life = np.full(m, DEFAULT_REMAINING_LIFETIME_DAYS)
        how = "default_365_days"
    if life.shape != (m,) or not np.isfinite(life).all() or (life <= 0).any():
        raise ValueError("true remaining lifetimes must be finite and positive, one per object")
    n_cens = _get(scores, "n_censored")
    n_cens = np.zeros(m, dtype=int) if n_cens is None else np.asarray(n_cens, dtype=int).reshape(-1)
    return EnsembleSummary(
        median_crps_days=float(np.median(crps)),
        median_crps_pct=float(np.median(100.0 * crps / life)),
        p90_crps_days=float(np.percentile(crps, 90.0)),
        median_error_days=float(np.median(med)),
        cvm=cramer_von_mises(pct),
        n_objects=int(m),
        n_censored_cases=int(n_cens.sum()),
        n_objects_with_censored=int((n_cens > 0).sum()),
        remaining_lifetime=how,
    )
